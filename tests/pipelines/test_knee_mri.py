"""Tibiofemoral EF contact on the real knee MRI segmentation, under axial loads of 1–3 BW.

Frictionless EF contact without ligaments: with all three femoral translations free the
femur finds equilibrium on the plateaus at 1 and 2 BW; at 3 BW it slides anteriorly off the
medial plateau (no ligament holds it), which the solver must report rather than hide. With
the axial translation alone free (a compression rig that holds AP and ML), 3 BW solves.
"""

import numpy as np
import pytest

from articular.contact import ElasticFoundation, HeldLoadWarning, Layer, regional_metrics, solve_equilibrium
from articular.errors import EquilibriumError
from articular.geometry.knee import knee_from_label_map

BW = 70.0 * 9.80665  # N, a 70 kg subject
E, NU = 10.0, 0.45  # MPa, healthy cartilage (SPEC §5.1 knee models)


@pytest.fixture(scope="module")
def knee(shared_data):
    k = knee_from_label_map(shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd")
    model = ElasticFoundation(
        k.femoral, k.tibial,
        layer_a=Layer(k.femoral_thickness.thickness_mm, E, NU),
        layer_b=Layer(k.tibial_thickness.thickness_mm, E, NU),
    )
    return k, model


def solve(knee, multiple, free=(True, True, True)):
    k, model = knee
    load = -multiple * BW * k.tibial_normal  # femur pushed onto the plateau
    res = solve_equilibrium(model, load, free_translations=free)
    return load, res, regional_metrics(res.state.b, k.tibial_compartment)


def check_plausible(load, res, regions, free):
    # equilibrium on the free DOFs (force from the tibial map balances the load)
    f = res.force_on_a_N + load
    assert np.linalg.norm(f[list(free)]) <= 2e-3 * np.linalg.norm(load)
    total = sum(r.contact_area_mm2 for r in regions.values())
    for name, r in regions.items():
        assert r.contact_area_mm2 > 50.0, f"no real contact in the {name} compartment"
        # healthy cartilage, 1–3 BW: peak pressures of a few MPa, below 20 MPa
        assert 1.0 < r.peak_pressure_MPa < 20.0, name
    assert 200.0 < total < 1500.0
    medial = regions["medial"].force_N @ load / np.linalg.norm(load)  # force on the tibia
    share = medial / np.linalg.norm(load)
    assert 0.5 < share < 0.9  # the medial compartment carries most of an axial load


@pytest.mark.parametrize("multiple", [1.0, 2.0])
def test_axial_load_free_translations(knee, multiple):
    load, res, regions = solve(knee, multiple)
    check_plausible(load, res, regions, (0, 1, 2))


def test_three_body_weights(knee):
    with pytest.raises(EquilibriumError, match="no equilibrium"):
        solve(knee, 3.0)  # all translations free: slides, as it must without ligaments
    with pytest.warns(HeldLoadWarning, match="held axes"):  # the rig's supports carry x and y, said so
        load, res, regions = solve(knee, 3.0, free=(False, False, True))
    k, _ = knee
    # only the axial (z, LPS superior) component is balanced in this rig
    assert abs(res.force_on_a_N[2] + load[2]) <= 2e-3 * abs(load[2])
    for r in regions.values():
        assert r.contact_area_mm2 > 50.0 and 1.0 < r.peak_pressure_MPa < 20.0


def test_deterministic(knee):
    _, a, ra = solve(knee, 1.0)
    _, b, rb = solve(knee, 1.0)
    np.testing.assert_array_equal(a.pose_a, b.pose_a)
    np.testing.assert_array_equal(a.state.b.pressure_MPa, b.state.b.pressure_MPa)


def test_thickness_maps_physiological(knee):
    k, _ = knee
    for th, surf in ((k.femoral_thickness, k.femoral), (k.tibial_thickness, k.tibial)):
        mean = np.average(th.thickness_mm, weights=surf.areas)
        assert 1.5 < mean < 3.2
        assert th.missing.mean() < 0.05


def test_menisci_join_the_tibial_surface_and_carry_load(shared_data):
    """Labels 9 and 10: each meniscus's femoral surface, one over each compartment, wedge-thick
    (measured: 684 / 650 mm², median height 5.3 / 4.2 mm); under 2 BW along the plateau normal,
    with E 20 MPa, ν 0.3 (SPEC §5.2) they carry 0.80 of the load in this rig (no ligaments, every
    translation free), above the 50–70 % measured in extension (Walker & Erkman 1975) — in stance,
    with ligaments, 0.63–0.69 (tests/pipelines/test_knee_stance.py). Bounds: 0.5–0.85."""
    from articular.contact.metrics import surface_metrics

    path = shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"
    k = knee_from_label_map(path, menisci=(9, 10))
    m = k.meniscus_mask
    assert len(k.tibial_tissue) == k.tibial.n_faces == len(k.tibial_compartment) == len(k.tibial_thickness.thickness_mm)
    for comp in ("medial", "lateral"):
        sel = m & (k.tibial_compartment == comp)
        assert 450.0 < k.tibial.areas[sel].sum() < 900.0, comp
        assert len(np.unique(k.tibial_label[sel])) == 1
        assert 3.0 < np.median(k.tibial_thickness.thickness_mm[sel]) < 7.0, comp
    assert set(np.unique(k.tibial_label[m])) == {9, 10}
    model = ElasticFoundation(k.femoral, k.tibial, layer_a=Layer(k.femoral_thickness.thickness_mm, E, NU),
                              layer_b=Layer(k.tibial_thickness.thickness_mm, np.where(m, 20.0, E), np.where(m, 0.3, NU)))
    load = -2 * BW * k.tibial_normal
    res = solve_equilibrium(model, load)
    assert np.linalg.norm(res.force_on_a_N + load) < 2e-3 * np.linalg.norm(load)
    u = load / np.linalg.norm(load)
    share = surface_metrics(res.state.b, mask=m).force_N @ u / (surface_metrics(res.state.b).force_N @ u)
    assert 0.5 < share < 0.85
