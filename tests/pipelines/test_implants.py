"""Real implant surfaces (metres, open, metal on polyethylene) load and solve."""

import numpy as np
import pytest

from articular.contact import ElasticFoundation, Layer, plane_regions, regional_metrics, solve_equilibrium, surface_metrics
from articular.contact.orientation import facing_score
from articular.geometry.transforms import translation
from articular.io.surfaces import read_surface

UHMWPE = dict(modulus_MPa=463.0, poisson=0.46)


@pytest.fixture(scope="module")
def tka(shared_data):
    d = shared_data / "tka_dm"
    fem = read_surface(d / "femoral_component_contact.stl", units="m")
    ins = read_surface(d / "tibial_insert_contact.stl", units="m")
    # The files are in each implant's own body frame; put the insert just below the component.
    gap = ins.vertices[:, 1].max() - fem.vertices[:, 1].min()
    return fem, ins.transformed(translation([0.0, -gap - 3.0, 0.0]))


def test_implant_files_are_oriented_towards_each_other(tka):
    fem, ins = tka
    assert facing_score(fem, ins) > 0 and facing_score(ins, fem) > 0


def test_metal_on_polyethylene_solves_under_axial_load(tka):
    fem, ins = tka
    model = ElasticFoundation(fem, ins, layer_a=None, layer_b=Layer(5.0, **UHMWPE))
    res = solve_equilibrium(model, [0.0, -2000.0, 0.0])
    m = surface_metrics(res.state.b)
    np.testing.assert_allclose(m.force_N, [0, -2000.0, 0], atol=5.0)
    # both condyles carry load; medial/lateral split within 35–65 %
    regions = regional_metrics(res.state.b, plane_regions(res.state.b.centroids_mm, [0, 0, 0], [0, 0, 1]))
    shares = np.array([-r.force_N[1] for r in regions.values()]) / 2000.0
    assert np.all((shares > 0.35) & (shares < 0.65))
    # polyethylene contact: ~100–600 mm² and peak 10–40 MPa at 2 kN (published TKA ranges)
    assert 100.0 < m.contact_area_mm2 < 600.0
    assert 10.0 < m.peak_pressure_MPa < 40.0
