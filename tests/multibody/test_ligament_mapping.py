"""Lenhart's knee ligaments carried onto the MRI knee by the anatomical frames.

Closed form first (a target knee that is Lenhart's own frames, moved and scaled, gets back
the moved and scaled points, and every bundle keeps its reference strain), then the real
check: on the shared MRI the mapped footprints must lie on this knee's bones, and a wrong
mapping (femoral ends moved 10 mm) must be visibly worse.
"""

import numpy as np
import pytest

from articular.errors import InputError
from articular.geometry.anatomical_frames import AnatomicalFrame
from articular.geometry.transforms import random_rigid
from articular.multibody.lenhart import plateau_centres
from articular.multibody.ligament_mapping import attachment_distances, map_ligaments

LENHART = ("jam_lenhart2015", "lenhart2015.osim")
CARTILAGE = ("jam_lenhart2015", "lenhart2015-R-tibia-cartilage.stl")
MRI = ("knee_mri", "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd")


@pytest.fixture(scope="module")
def lenhart(shared_data):
    from articular.io.surfaces import read_surface
    from articular.multibody.lenhart import read_ligament_bundles

    return read_ligament_bundles(shared_data.joinpath(*LENHART)), read_surface(shared_data.joinpath(*CARTILAGE), units="m")


def test_lenharts_own_frames_moved_and_scaled(lenhart):
    """Target = Lenhart's frames under a rigid motion M and a scale 1.1: exact images, strains kept."""
    bundles, cartilage = lenhart
    med, lat = plateau_centres(cartilage)
    origin = 0.5 * (med + lat)
    M = random_rigid(4)
    R, t = M[:3, :3], M[:3, 3]
    width = np.linalg.norm(lat - med)
    femur = AnatomicalFrame("femur", "right", t.copy(), R.copy())              # femur_distal_r moved
    tibia = AnatomicalFrame("tibia", "right", R @ origin + t, R.copy(), fit={"plateau_width_mm": 1.1 * width})
    m = map_ligaments(bundles, cartilage, femur, tibia)
    assert m.scale == pytest.approx(1.1, rel=1e-12)
    src = {b.name: b for b in bundles}
    for b in m.bundles:
        p = src[b.name].points_mm
        assert np.allclose(b.femoral_mm, t + R @ (1.1 * p[0]), atol=1e-9)
        assert np.allclose(b.tibial_mm, R @ origin + t + R @ (1.1 * (p[-1] - origin)), atol=1e-9)
    # at the reference pose the femoral frame's origin sits where the tibial frame's origin is
    # moved by 1.1: only a pure scaling about a common point keeps strains; here the two frames
    # scale about different origins, so compare with a target whose origins coincide like Lenhart's
    tibia0 = AnatomicalFrame("tibia", "right", R @ (1.1 * origin) + t, R.copy(), fit={"plateau_width_mm": 1.1 * width})
    for b in map_ligaments(bundles, cartilage, femur, tibia0).bundles:
        assert b.strain == pytest.approx(b.reference_strain, abs=1e-12)
    assert {"PT1", "ITB"} & set(m.skipped) and all(b.family != "PT" for b in m.bundles)
    with pytest.raises(InputError, match="the femur is right, the tibia left"):
        map_ligaments(bundles, cartilage, femur, AnatomicalFrame("tibia", "left", tibia.origin_mm, tibia.axes,
                                                                 fit=tibia.fit))
    with pytest.raises(InputError, match="superior-facing"):
        plateau_centres(cartilage.flipped())


@pytest.mark.realdata
def test_mapped_footprints_lie_on_the_mri_bones(lenhart, shared_data):
    """Measured: median 1.2 mm (femoral ends to the femur; max 3.3), 1.6 mm (tibial ends to
    tibia or fibula; 90th percentile 4.3, max 5.7); with the femoral ends moved 10 mm
    anteriorly 3.6 mm. Strains at the scan (an extended knee) against Lenhart's reference
    strains: cruciates and superficial MCL within −0.04…+0.075, the LCL +0.14…+0.17 — this
    knee's lateral side is more open (4° adduction in the scan). With the tibia's y from its
    30 mm of shaft instead of the plateau the tibial ends reach 7.8 mm and the LCL +0.21."""
    from articular.geometry.segmentation import extract_label
    from articular.io.labelmap import read_label_map
    from articular.pipelines.knee_frames import knee_frames

    bundles, cartilage = lenhart
    s = knee_frames(shared_data.joinpath(*MRI), side="right")
    femur, tibia = AnatomicalFrame.from_dict(s["femur"]), AnatomicalFrame.from_dict(s["tibia"])
    m = map_ligaments(bundles, cartilage, femur, tibia)
    assert 0.85 < m.scale < 1.05
    lm = read_label_map(shared_data.joinpath(*MRI))
    bone = {lab: extract_label(lm, lab, target_faces=40_000).surface for lab in (5, 6, 8)}
    d_f, d_t = attachment_distances(m, bone[5], [bone[6], bone[8]])
    assert np.median(d_f) < 2.0 and d_f.max() < 5.0
    assert np.median(d_t) < 2.5 and np.percentile(d_t, 90) < 5.0 and d_t.max() < 6.5
    moved = AnatomicalFrame("femur", "right", femur.origin_mm + 10.0 * femur.anterior, femur.axes)
    d_wrong, _ = attachment_distances(map_ligaments(bundles, cartilage, moved, tibia), bone[5], [bone[6]])
    assert np.median(d_wrong) > np.median(d_f) + 1.5
    fam = m.families()
    for name in ("ACLam", "ACLpl", "PCLal", "PCLpm", "MCLs"):
        gap = [b.strain - b.reference_strain for b in fam[name]]
        assert np.max(np.abs(gap)) < 0.09, name
    assert all(b.strain > b.reference_strain + 0.1 for b in fam["LCL"])
    # the patellar tendon's tuberosity, carried as the tibial ends are, lands on this tibia too
    from articular.multibody.ligament_mapping import map_tibial_point, patellar_tendon_insertion

    T = map_tibial_point(m, patellar_tendon_insertion(bundles), tibia)
    from scipy.spatial import cKDTree

    assert cKDTree(bone[6].centroids).query(T)[0] < 5.0   # measured 2.6 mm


def test_scan_slack_gives_lenharts_reference_strain_as_scanned(lenhart):
    """at_scan_strain: l₀ = L_scan / (1 + ε_ref), so every bundle holds its reference strain at the
    target's pose as given (round-off), with the same ends and stiffness."""
    from articular.multibody.ligament_mapping import at_scan_strain

    bundles, cartilage = lenhart
    med, lat = plateau_centres(cartilage)
    origin = 0.5 * (med + lat)
    femur = AnatomicalFrame("femur", "right", np.array([0.0, 0.0, 0.0]), np.eye(3))
    tibia = AnatomicalFrame("tibia", "right", origin + [0.0, -3.0, 0.0], np.eye(3),
                            fit={"plateau_width_mm": 1.1 * np.linalg.norm(lat - med)})
    m = map_ligaments(bundles, cartilage, femur, tibia)
    s = at_scan_strain(m)
    assert len(s.bundles) == len(m.bundles) and "reference strain" in s.method
    for a, b in zip(m.bundles, s.bundles, strict=True):
        assert b.strain == pytest.approx(a.reference_strain, abs=1e-12)
        assert b.stiffness_N == a.stiffness_N and np.array_equal(b.femoral_mm, a.femoral_mm)
    assert any(abs(a.strain - a.reference_strain) > 0.01 for a in m.bundles)   # it changed something
