"""Every bad input a user can give the EF engine gets a specific message."""

import numpy as np
import pytest

from articular.contact.ef import ElasticFoundation, Layer, check_deformable
from articular.contact.equilibrium import solve_equilibrium
from articular.errors import InputError
from articular.geometry.primitives import icosphere, plane_grid
from articular.geometry.transforms import translation


@pytest.fixture(scope="module")
def pair():
    return icosphere(10.0, 3), plane_grid(20.0, 10)


def test_zero_and_missing_thickness(pair):
    ball, plane = pair
    with pytest.raises(InputError, match="thickness must be > 0"):
        ElasticFoundation(ball, plane, layer_a=None, layer_b=Layer(0.0, 10, 0.45))
    h = np.full(plane.n_faces, 2.0)
    h[3] = np.nan
    with pytest.raises(InputError, match="1 face\\(s\\) have no thickness"):
        ElasticFoundation(ball, plane, layer_a=None, layer_b=Layer(h, 10, 0.45))
    with pytest.raises(InputError, match="one value per face"):
        ElasticFoundation(ball, plane, layer_a=None, layer_b=Layer(np.ones(5), 10, 0.45))


def test_both_rigid_and_bad_options(pair):
    ball, plane = pair
    with pytest.raises(InputError, match="both surfaces are rigid"):
        ElasticFoundation(ball, plane, layer_a=None, layer_b=None)
    with pytest.raises(InputError, match="law"):
        ElasticFoundation(ball, plane, layer_a=None, layer_b=Layer(2, 10, 0.45), law="cubic")
    with pytest.raises(InputError, match="Poisson"):
        ElasticFoundation(ball, plane, layer_a=None, layer_b=Layer(2, 10, 0.5))


def test_nan_and_non_rigid_poses(pair):
    ball, plane = pair
    model = ElasticFoundation(ball, plane, layer_a=None, layer_b=Layer(2, 10, 0.45))
    bad = translation([0, 0, 9.0])
    bad[0, 3] = np.nan
    with pytest.raises(InputError, match="pose_a: contains 1 NaN"):
        model.evaluate(bad)
    scaled = np.diag([2.0, 1, 1, 1])
    with pytest.raises(InputError, match="not a rotation"):
        model.evaluate(scaled)
    with pytest.raises(InputError, match="load_N: contains"):
        solve_equilibrium(model, [0, np.nan, -1])


def test_closed_volume_where_an_articular_surface_is_needed(pair):
    ball, _ = pair
    with pytest.raises(InputError, match="closed surface.*articular surface"):
        check_deformable(ball, what="cartilage")


def test_crushed_layer_warns_and_stays_finite(pair):
    from articular.contact.laws import CrushedLayerWarning

    ball, plane = pair
    model = ElasticFoundation(ball, plane, layer_a=None, layer_b=Layer(1.0, 10, 0.45), law="log")
    with pytest.warns(CrushedLayerWarning, match="capped"):
        st = model.evaluate(translation([0, 0, 10.0 - 1.5]))  # 1.5 mm into a 1 mm layer
    assert np.all(np.isfinite(st.b.pressure_MPa)) and st.b.crushed.any()
