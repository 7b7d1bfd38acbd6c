"""The parametric hip in 3-D FE (fe.solid3d.hip): the instant, the model as written, and EF on the same surfaces.
CalculiX runs of it are in tests/cli/test_ef_vs_fe_cli.py (slow)."""

import numpy as np
import pytest

from articular.errors import InputError


def test_the_peak_instant_and_its_model():
    from articular.fe.solid3d.deck import write_deck
    from articular.fe.solid3d.hip import hip_instant, hip_model

    inst = hip_instant(None, n_rings=12)
    assert inst.percent_cycle == 15.0 and inst.load_BW == pytest.approx(2.38, abs=0.01)
    assert np.linalg.norm(inst.load_N) == pytest.approx(inst.load_BW * 75.0 * 9.80665, rel=1e-9)
    # the femoral head is posed by the hip flexion about the head centre: still a sphere of radius 25 about it
    r = np.linalg.norm(inst.femoral.vertices - inst.center_mm, axis=1)
    np.testing.assert_allclose(r, 25.0, atol=1e-9)
    model, info = hip_model(inst, layers=3)
    assert info["layers"] == 3 and set(info["wedges"]) == {"femoral", "acetabular"}
    assert info["quality"]["femoral"]["outside"]["scaled_jacobian"]["count"] == 0    # a sphere extrudes cleanly
    # the approach moves the head along the load, a small fraction of the cartilage
    a = np.asarray(info["approach_mm"])
    assert 0.0 < a @ inst.load_N / np.linalg.norm(inst.load_N) < 0.5
    # by default the head is placed at the approach in the deck and one force step loads it (start_pose)
    (load,) = model.steps
    assert load.nlgeom and load.force_N["femoral"] == tuple(inst.load_N)
    assert load.displacement_mm["femoral"] == (None, None, None)              # translations free under the load
    assert model.start_pose["femoral"].translation_mm == pytest.approx(tuple(a), abs=0.0)
    assert info["start"] == "placed"
    stepped, _ = hip_model(inst, layers=3, start="approach_step")
    assert not stepped.start_pose and [s.name for s in stepped.steps] == ["approach", "load"]
    assert stepped.steps[0].displacement_mm["femoral"] == pytest.approx(tuple(a), abs=0.0)
    assert stepped.steps[1] == load
    with pytest.raises(InputError, match="hip FE: start is 'placed'.*got 'halfway'"):
        hip_model(inst, layers=3, start="halfway")
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        write_deck(model, Path(d) / "hip.inp")
        text = (Path(d) / "hip.inp").read_text()
    assert "*HYPERELASTIC, NEO HOOKE" in text and "6.8," in text            # C10 = G/2


def test_ef_of_the_hip_balances_its_load_and_the_fe_constants_are_far_stiffer():
    """EF of the same instant carries the joint reaction; with the FE material's own small-strain constants
    (ν 0.495: confined modulus 1377 MPa) it is 36× stiffer than E 10, ν 0.45 and presses a small patch hard."""
    from articular.fe.solid3d.hip import hip_ef, hip_instant
    from articular.pipelines.hip_fe_vs_ef import _small_strain

    inst = hip_instant(None, n_rings=16)
    soft = hip_ef(inst, modulus_MPa=10.0, poisson=0.45)
    E, nu = _small_strain(13.6, 1359.0)
    assert E == pytest.approx(40.66, abs=0.01) and nu == pytest.approx(0.4950, abs=1e-4)
    stiff = hip_ef(inst, modulus_MPa=E, poisson=nu)
    for r in (soft, stiff):
        assert r["force_N"] == pytest.approx(np.linalg.norm(inst.load_N), rel=0.02) and r["crushed_faces"] == 0
    assert stiff["contact_area_mm2"] < 0.3 * soft["contact_area_mm2"]
    assert stiff["peak_pressure_2mm2_MPa"] > 5.0 * soft["peak_pressure_2mm2_MPa"]
    with pytest.raises(InputError, match="percentage of the walking cycle"):
        hip_instant(130.0)
