"""The element-count check before meshing is a lower bound: it never refuses a mesh within the limit."""

import pytest

import articular.fe.mesh as mesh_module
from articular.errors import InputError
from articular.fe.mesh import IndentationMeshSettings, indentation_mesh

GEOMETRY = dict(sphere_radius_mm=40.0, depth_mm=1.0, plane_radius_mm=25.0, plane_bone_mm=5.0, sphere_bone_mm=5.0)


def _estimate(monkeypatch, **kw) -> float:
    monkeypatch.setattr(mesh_module, "MAX_ELEMENTS", 0)  # every mesh is refused: read the estimate
    with pytest.raises(InputError, match="would make at least") as exc:
        indentation_mesh(**GEOMETRY, **kw)
    return float(str(exc.value).split("at least ")[1].split(" ")[0].replace(",", ""))


@pytest.mark.parametrize("size", [0.4, 0.1, 0.05])
@pytest.mark.parametrize("layers", [1, 3, 6])
@pytest.mark.parametrize("hf,ht", [(2.3, 2.1), (0.0, 2.1), (2.3, 0.0)])
def test_estimate_never_exceeds_the_mesh(monkeypatch, size, layers, hf, ht):
    st = IndentationMeshSettings(radial_size_mm=size, cartilage_elements=layers, bone_elements=3)
    actual = indentation_mesh(**GEOMETRY, sphere_cartilage_mm=hf, plane_cartilage_mm=ht, settings=st).n_elements
    estimate = _estimate(monkeypatch, sphere_cartilage_mm=hf, plane_cartilage_mm=ht, settings=st)
    assert 0.5 * actual <= estimate <= actual  # a bound, and not a loose one (measured 0.6–0.93)
