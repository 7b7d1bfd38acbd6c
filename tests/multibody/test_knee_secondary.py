"""COMAK-style balance of a knee at one flexion: closed-form statics, then the MRI knee with Lenhart's ligaments."""

import numpy as np
import pytest

from articular.contact import ElasticFoundation, Layer
from articular.errors import EquilibriumError
from articular.geometry.anatomical_frames import AnatomicalFrame
from articular.geometry.knee import concatenate_surfaces
from articular.geometry.primitives import plane_grid, spherical_cap
from articular.geometry.transforms import rotation_matrix, translation
from articular.multibody.knee_secondary import balance_knee
from articular.multibody.ligament_mapping import LigamentMapping, MappedBundle

R, D = 20.0, 40.0   # condyle radius, condyle spacing (mm)


def _bundle(name, femoral, tibial, stiffness=1000.0, strain=0.1):
    femoral, tibial = np.asarray(femoral, float), np.asarray(tibial, float)
    slack = np.linalg.norm(femoral - tibial) / (1 + strain)
    return MappedBundle(name, name.rstrip("0123456789"), femoral, tibial, femoral, tibial, stiffness, slack, strain)


@pytest.fixture(scope="module")
def two_condyles():
    """Two spheres (R 20 mm, 40 mm apart) on two flat 2 mm layers, held horizontally by six
    pre-tensioned bundles at the spheres' centre height (no vertical force, no adduction moment)."""
    caps = [spherical_cap(R, 40.0, 40, name="condyle").transformed(
        translation([0.0, R, z]) @ rotation_matrix([1, 0, 0], np.pi / 2)) for z in (-D / 2, D / 2)]
    plates = [plane_grid(24.0, 60, name="plate").transformed(translation([0.0, 0.0, z]) @ rotation_matrix(
        [1, 0, 0], -np.pi / 2)) for z in (-D / 2, D / 2)]
    femoral = concatenate_surfaces(caps, name="femoral")
    tibial = concatenate_surfaces(plates, name="tibial")
    compartment = np.where(tibial.centroids[:, 2] < 0, "medial", "lateral")   # a right knee: medial is −z
    model = ElasticFoundation(femoral, tibial, layer_a=None, layer_b=Layer(2.0, 10.0, 0.45))
    L, a = 100.0, 15.0
    bundles = (_bundle("X1", [0, R, 0], [L, R, 0]), _bundle("X2", [0, R, 0], [-L, R, 0]),
               _bundle("Z1", [a, R, 0], [a, R, L]), _bundle("Z2", [a, R, 0], [a, R, -L]),
               _bundle("Z3", [-a, R, 0], [-a, R, L]), _bundle("Z4", [-a, R, 0], [-a, R, -L]))
    mapping = LigamentMapping(bundles, 1.0, 1.0, 1.0, np.zeros(3), ())
    femur = AnatomicalFrame("femur", "right", np.array([0.0, R, 0.0]), np.eye(3))
    tibia = AnatomicalFrame("tibia", "right", np.zeros(3), np.eye(3))
    start = translation([0.0, 1.0, 0.0])   # 1 mm above contact
    return model, femur, tibia, compartment, mapping, start


@pytest.mark.parametrize("moment", [0.0, 3000.0, -4000.0])
def test_an_adduction_moment_shifts_the_load_between_compartments(two_condyles, moment):
    """Statics: F_lateral − F_medial = 2 M_x / d, so the medial share is ½ − M_x/(F d)."""
    model, femur, tibia, compartment, mapping, start = two_condyles
    F = 600.0
    b = balance_knee(model, femur, tibia, compartment, [0, -F, 0], moment_Nmm=[moment, 0, 0], ligaments=mapping,
                     pose_femur=start, about_mm=[0.0, R + 1.0, 0.0])
    # EF discretisation of each patch's centre of force, and the tilt's change of lever (< 0.1°)
    assert b.medial_share == pytest.approx(0.5 - moment / (F * D), abs=0.005)
    # the bundles are horizontal: the contact carries the whole load, and load = contact + ligaments
    np.testing.assert_allclose(b.contact_force_N + b.ligament_force_N, [0, -F, 0], atol=0.05 * 1e-2 * F + 0.3)
    # symmetric restraint: no internal rotation; the tilt that shares the moment (≈ 0.1°) moves the
    # femoral origin sideways by a fraction of a millimetre (measured ≤ 0.08 mm)
    assert abs(b.angles["internal_rotation_deg"]) < 0.01 and abs(b.angles["medial_mm"]) < 0.2


def test_without_restraint_the_knee_is_not_in_equilibrium(two_condyles):
    """Frictionless condyles on flat plates cannot hold an internal rotation or a shear:
    without the bundles the solve must fail, not return a pose."""
    model, femur, tibia, compartment, _, start = two_condyles
    with pytest.raises(EquilibriumError):
        balance_knee(model, femur, tibia, compartment, [50.0, -600.0, 0.0], pose_femur=start,
                     about_mm=[0.0, R + 1.0, 0.0])


@pytest.mark.realdata
def test_mri_knee_balances_with_lenharts_ligaments(shared_data):
    """1 and 2 BW along the tibia's axis at the scan's flexion: frictionless contact alone slides
    off (no equilibrium), with the mapped Lenhart ligaments it balances in 0.2 s. Measured at
    1 BW: anterior translation 3.6 mm, internal rotation −5°, ACL (posterolateral) 179 N, LCL
    187 N; medial share 0.35 (an axial load without the adduction moment of gait, and an LCL
    mapped long: this knee's scan opens its lateral side)."""
    from articular.geometry.knee import knee_from_label_map
    from articular.multibody.ligament_mapping import map_lenhart_ligaments
    from articular.pipelines.knee_frames import knee_frames

    nrrd = shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"
    s = knee_frames(nrrd, side="right")
    femur, tibia = AnatomicalFrame.from_dict(s["femur"]), AnatomicalFrame.from_dict(s["tibia"])
    k = knee_from_label_map(nrrd)
    model = ElasticFoundation(k.femoral, k.tibial, layer_a=Layer(k.femoral_thickness.thickness_mm, 10.0, 0.45),
                              layer_b=Layer(k.tibial_thickness.thickness_mm, 10.0, 0.45))
    lig = map_lenhart_ligaments(shared_data / "jam_lenhart2015" / "lenhart2015.osim",
                                shared_data / "jam_lenhart2015" / "lenhart2015-R-tibia-cartilage.stl", femur, tibia)
    bw = 70.0 * 9.80665
    with pytest.raises(EquilibriumError):
        balance_knee(model, femur, tibia, k.tibial_compartment, -bw * tibia.superior)
    previous = None
    for multiple in (1.0, 2.0):
        load = -multiple * bw * tibia.superior
        b = balance_knee(model, femur, tibia, k.tibial_compartment, load, ligaments=lig, initial_q=previous)
        previous = b.q
        # load = contact + ligaments on the tibia: the solver's tolerance (stall 0.2 %) and the
        # tibial surface's own integration (the primary surface)
        assert np.linalg.norm(b.contact_force_N + b.ligament_force_N - load) < 5e-3 * np.linalg.norm(load)
        assert abs(b.angles["flexion_deg"] - s["knee_angles"]["flexion_deg"]) < 1.0   # flexion held (≈)
        assert 0.0 < b.angles["anterior_mm"] < 10.0 and -20.0 < b.angles["internal_rotation_deg"] < 0.0
        assert 0.2 < b.medial_share < 0.7
        assert all(c["contact_area_mm2"] > 50.0 for c in b.compartments.values())
        assert b.ligament_tension_N["ACLpl"] > 50.0 and b.ligament_tension_N["PCLpm"] < 1.0   # extension: ACL taut


def test_ligament_stiffness_is_the_derivative_of_the_ligament_load():
    """The analytic K of the bundles' load (which replaced finite differences in the Newton
    steps) against central differences of the load itself, at a pose where bundles sit in
    the toe region, the linear region and slack. Tolerance 1e-5 relative: central
    differences with h = 1e-4 mm / 1e-6 rad leave O(h²) ≈ 1e-8 plus round-off."""
    from scipy.spatial.transform import Rotation

    from articular.multibody.knee_secondary import LigamentLoad

    rng = np.random.default_rng(3)
    bundles = tuple(_bundle(f"B{i}", rng.normal(0, 20, 3), rng.normal(0, 20, 3) + [0, -40, 0],
                            stiffness=rng.uniform(500, 3000), strain=s)
                    for i, s in enumerate((-0.05, 0.01, 0.02, 0.04, 0.08, 0.15)))
    load = LigamentLoad(LigamentMapping(bundles, 1.0, 1.0, 1.0, np.zeros(3), ()), about_mm=np.array([1.0, 2.0, 3.0]))
    pose = translation([0.3, -0.5, 0.2]) @ rotation_matrix([0.2, 1.0, 0.1], 0.1)
    f, m, K = load.stiffness(pose)
    f0, m0 = load(pose)
    np.testing.assert_allclose(np.concatenate([f, m]), np.concatenate([f0, m0]), rtol=1e-12)
    assert np.count_nonzero(np.abs(K) > 1e-9) > 20   # not a zero matrix that trivially "matches"

    def moved(delta):   # a rigid motion: translation, then rotation about the load's centre
        T = np.eye(4)
        R = Rotation.from_rotvec(delta[3:]).as_matrix()
        T[:3, :3], T[:3, 3] = R, load.about - R @ load.about + delta[:3]
        return np.concatenate(load(T @ pose))

    fd = np.zeros((6, 6))
    for i, h in enumerate([1e-4] * 3 + [1e-6] * 3):
        d = np.zeros(6)
        d[i] = h
        fd[:, i] = (moved(d) - moved(-d)) / (2 * h)
    np.testing.assert_allclose(K, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())
