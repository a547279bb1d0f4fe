"""sgnav.portable: snapped transcendental functions and BLAS-free products agree with numpy's within their bound."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sgnav import portable
from sgnav.frontiers import choose_waypoint
from sgnav.stair_discovery import principal_axis

FINITE = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@given(FINITE)
def test_snap_keeps_thirty_significant_bits_and_is_idempotent(value):
    snapped = float(portable.snap(value))
    assert abs(snapped - value) <= abs(value) * 2.0**-portable.SIGNIFICANT_BITS
    assert float(portable.snap(snapped)) == snapped


def test_values_a_few_ulp_apart_snap_to_one_number():
    """What two CPUs' kernels disagree by (a few ulp) vanishes, away from the rare rounding boundary."""
    rng = np.random.default_rng(0)
    values = rng.uniform(-4.0, 4.0, 10_000)
    for ulps in (1, 4):
        nudged = values + ulps * np.spacing(values)
        assert np.mean(portable.snap(values) == portable.snap(nudged)) > 0.999


@pytest.mark.parametrize("function", ["sin", "cos", "tan", "exp", "log"])
def test_snapped_functions_agree_with_numpy(function):
    angles = np.linspace(0.01, 3.0, 500)
    ours, numpys = getattr(portable, function)(angles), getattr(np, function)(angles)
    np.testing.assert_allclose(ours, numpys, rtol=2.0**-29)


def test_arctan2_power_hypot_agree_with_numpy():
    rng = np.random.default_rng(1)
    y, x = rng.normal(size=(2, 400))
    np.testing.assert_allclose(portable.arctan2(y, x), np.arctan2(y, x), rtol=2.0**-29, atol=1e-15)
    np.testing.assert_allclose(portable.power(0.9, np.arange(12)), 0.9 ** np.arange(12), rtol=2.0**-29)
    np.testing.assert_allclose(portable.hypot(y, x), np.hypot(y, x), rtol=1e-15)


def test_dot_norm_and_rotate_agree_with_blas():
    rng = np.random.default_rng(2)
    points, rotation = rng.normal(size=(50, 3)), rng.normal(size=(3, 3))
    np.testing.assert_allclose(portable.rotate(points, rotation), points @ rotation.T, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(portable.dot(points, rotation[0]), points @ rotation[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(portable.norm(points), np.linalg.norm(points, axis=1), rtol=1e-12)


def test_principal_axis_is_the_svd_axis_with_a_fixed_sign():
    rng = np.random.default_rng(3)
    for _ in range(20):
        points = rng.normal(size=(30, 2)) * [3.0, 0.5] @ np.linalg.qr(rng.normal(size=(2, 2)))[0]
        centred = points - points.mean(axis=0)
        axis = principal_axis(centred)
        reference = np.linalg.svd(centred)[2][0]
        assert axis[0] >= 0
        assert abs(abs(float(axis @ reference)) - 1.0) < 1e-9


def test_a_frontier_waypoint_tie_goes_to_the_first_cell_in_row_major_order():
    """Two cells equally near the centroid (448.5): the first, decided in exact integers."""
    cluster = np.array([[446, 446], [446, 447], [446, 448], [446, 449], [446, 450], [446, 451]])
    distance = np.zeros((500, 500))
    assert choose_waypoint(cluster, distance) == (446, 448)
    distance[446, 448] = np.inf  # unreachable: the other of the two
    assert choose_waypoint(cluster, distance) == (446, 449)
