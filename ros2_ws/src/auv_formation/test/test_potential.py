"""The potential alpha_kl keeps the meaning of conditions i-iv (paper section 4), numerically."""

import math

import numpy as np
import pytest

from auv_formation.errors import ConfigError
from auv_formation.potential import PotentialParams, alpha, alpha_self, distance_slope, gradient

P = PotentialParams(collision_distance=10.0, separation_margin=2.0, comm_range=250.0,
                    range_margin=20.0)


def test_i_minimum_on_synchronisation_at_any_spacing_between_the_zones():
    for rho in np.linspace(P.separation_active, P.range_active, 50):
        grid = np.linspace(-5, 5, 201)
        values = [alpha(P, d, rho) for d in grid]
        assert grid[int(np.argmin(values))] == 0.0
        assert alpha(P, 0.0, rho) == 0.0
        assert gradient(P, 3.0, 3.0, (0, 0, 0), (rho, 0, 0), (1.5, 0, 0)) == 0.0


def test_ii_unbounded_as_two_vehicles_close_in():
    rhos = P.collision_distance + np.array([1.5, 1.0, 0.5, 0.2, 0.1])
    values = [alpha(P, 0.0, r) for r in rhos]
    assert np.all(np.diff(values) > 0)
    assert values[-1] > 50.0
    assert alpha(P, 0.0, P.collision_distance + P.clip) > 300.0
    # clipped, not infinite, and still repulsive at and inside the singularity
    for r in (P.collision_distance, P.collision_distance - 3.0, 0.0):
        assert math.isfinite(alpha(P, 0.0, r))
    # moving along the path towards the other vehicle is penalised: G > 0 -> slow down
    assert gradient(P, 0.0, 0.0, (0, 0, 0), (11.0, 0, 0), (1.0, 0, 0)) > 0
    assert gradient(P, 0.0, 0.0, (0, 0, 0), (11.0, 0, 0), (-1.0, 0, 0)) < 0


def test_iii_unbounded_near_the_range_and_flat_beyond():
    H = P.comm_range
    rhos = H - np.array([15.0, 5.0, 1.0, 0.5, 0.1])
    values = [alpha(P, 0.0, r) for r in rhos]
    assert np.all(np.diff(values) > 0) and values[-1] > 50.0
    assert distance_slope(P, H + 1.0) == 0.0 and distance_slope(P, 2 * H) == 0.0
    # drifting apart along the path is penalised near H: G > 0 -> slow down
    assert gradient(P, 0.0, 0.0, (0, 0, 0), (H - 2.0, 0, 0), (-1.0, 0, 0)) > 0


def test_iv_alpha_kk_is_the_constant_a():
    assert alpha_self(PotentialParams(self_value=2.5)) == 2.5


@pytest.mark.parametrize('rho', [10.3, 10.9, 11.7, 11.99, 12.01, 100.0, 229.0, 231.0, 245.0])
def test_differentiable_slope_matches_finite_differences(rho):
    h = 1e-6
    fd = (alpha(P, 0.0, rho + h) - alpha(P, 0.0, rho - h)) / (2 * h)
    assert distance_slope(P, rho) == pytest.approx(fd, rel=1e-4, abs=1e-6)
    # gradient w.r.t. theta_k through r_k(theta_k) = (rho + v theta, 0, 0)
    v = 1.3
    g = gradient(P, 0.7, 0.2, (rho, 0, 0), (0, 0, 0), (v, 0, 0))
    fd = (alpha(P, 0.7 + h - 0.2, rho + v * h) - alpha(P, 0.7 - h - 0.2, rho - v * h)) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-4, abs=1e-6)


def test_zones_are_continuous_at_their_edges():
    for edge in (P.separation_active, P.range_active):
        assert alpha(P, 0.0, edge - 1e-7) == pytest.approx(0.0, abs=1e-9)
        assert abs(distance_slope(P, edge - 1e-7)) < 1e-4


def test_bad_shapes_are_refused_with_the_parameter_named():
    with pytest.raises(ConfigError, match='comm_range'):
        PotentialParams(collision_distance=10.0, comm_range=30.0, range_margin=20.0)
    with pytest.raises(ConfigError, match='clip'):
        PotentialParams(clip=5.0)
