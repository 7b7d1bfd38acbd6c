"""Surface maps a biomechanist can read: anatomical labels on the right edges, a scale bar in mm,
one colour range shared by the panels of a figure."""

import numpy as np
import pytest

from articular.geometry.primitives import plane_grid
from articular.reports.figures import _pyplot, draw_surface_map, shared_ranges, surface_maps_png


def _texts(ax) -> dict:
    return {t.get_text(): t.get_position() for t in ax.texts}


def test_a_right_tibia_seen_from_above_has_medial_on_the_left():
    """OpenSim's tibia axes (x anterior, y superior, z right): seen from above with anterior up, a
    right knee's medial side (−z) is on the viewer's left, lateral on the right, posterior below."""
    plt = _pyplot()
    plate = plane_grid(30.0, 10, name="plate")          # in the x–y plane, normal +z
    # turn it so that its normal is the tibia's superior axis (+y)
    R = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    plate = plate.transformed(np.block([[R, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
    assert np.allclose(plate.face_normals.mean(axis=0), [0, 1, 0])
    fig, ax = plt.subplots()
    draw_surface_map(ax, plate, np.ones(plate.n_faces), view_dir=(0, -1, 0), up=(1, 0, 0),
                     orientation={"anterior": (1, 0, 0), "medial": (0, 0, -1)}, scale_bar_mm=10)
    pos = _texts(ax)
    assert pos["medial"][0] < 0.1 and pos["lateral"][0] > 0.9
    assert pos["anterior"][1] > 0.9 and pos["posterior"][1] < 0.1
    bar = [line for line in ax.lines if len(line.get_xdata()) == 2][0]
    assert np.ptp(bar.get_xdata()) == pytest.approx(10.0)   # 10 mm in the view's own (mm) coordinates
    assert "10 mm" in pos
    plt.close(fig)


def test_a_direction_along_the_line_of_sight_is_not_labelled():
    plt = _pyplot()
    plate = plane_grid(30.0, 4, name="plate")
    fig, ax = plt.subplots()
    draw_surface_map(ax, plate, np.ones(plate.n_faces), view_dir=(0, 0, -1),
                     orientation={"superior": (0, 0, 1), "anterior": (0, 1, 0)})
    assert "superior" not in _texts(ax) and "anterior" in _texts(ax)
    plt.close(fig)


def test_panels_of_one_quantity_share_a_colour_range(tmp_path):
    a = dict(values=np.array([0.0, 2.0, 5.0]), label="pressure (MPa)")
    b = dict(values=np.array([0.0, 9.0, np.nan]), label="pressure (MPa)")
    c = dict(values=np.array([1.0, 3.0]), label="∫p dt (MPa·s)")
    assert shared_ranges([a, b, c]) == [9.0, 9.0, 3.0]
    plate = plane_grid(20.0, 4, name="plate")
    n = plate.n_faces
    path = surface_maps_png(tmp_path / "maps.png", [
        dict(surface=plate, values=np.linspace(0, 2, n), view_dir=(0, 0, -1), label="pressure (MPa)"),
        dict(surface=plate, values=np.linspace(0, 8, n), view_dir=(0, 0, -1), label="pressure (MPa)"),
    ])
    assert path.stat().st_size > 5_000
