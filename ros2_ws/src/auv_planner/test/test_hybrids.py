"""The GWO hybrids' operators (auv_planner.pso_gwo, auv_planner.igwo), one property each."""

import numpy as np
import pytest

from auv_planner.gwo import GWOConfig, gwo
from auv_planner.igwo import IGWOConfig, dlh_move, gwo_move, igwo, igwo_iterations
from auv_planner.pso_gwo import PSOGWOConfig, guided_positions, pso_gwo, velocity

RNG = np.random.default_rng(11)
LEADERS = RNG.random((3, 4))
X = RNG.random((6, 4))


def test_guided_positions_at_a_zero_are_the_leaders_and_grow_with_a():
    r = RNG.random((2, 3, 6, 4))
    g0 = guided_positions(LEADERS, X, 0.0, 0.7, r)
    assert np.array_equal(g0, np.broadcast_to(LEADERS[:, None, :], (3, 6, 4)))
    # K = 2 a r1 - a, L = |J X_j - w X|: the step is at most a |J X_j - w X| per coordinate
    g2 = guided_positions(LEADERS, X, 2.0, 0.7, r)
    L = np.abs(2.0 * r[1] * LEADERS[:, None, :] - 0.7 * X)
    assert np.all(np.abs(g2 - LEADERS[:, None, :]) <= 2.0 * L + 1e-12)
    # the inertia enters the distance: w = 0 leaves |J X_j| alone
    gw = guided_positions(LEADERS, X, 1.0, 0.0, r)
    assert np.allclose(gw, LEADERS[:, None, :] - (2 * r[0] - 1) * 2 * r[1] * LEADERS[:, None, :])


def test_velocity_keeps_inertia_and_pulls_towards_the_guided_positions():
    V = RNG.normal(size=(6, 4))
    assert np.allclose(velocity(V, X, np.zeros((3, 6, 4)), 0.6, 0.5, np.zeros((3, 6, 4))),
                       0.6 * V)
    target = np.broadcast_to(LEADERS[0], (3, 6, 4))
    v = velocity(np.zeros((6, 4)), X, target, 1.0, 0.5, np.ones((3, 6, 4)))
    assert np.allclose(v, 1.5 * (LEADERS[0] - X))   # three pulls of c = 0.5 each


def test_gwo_move_at_a_zero_is_the_leaders_mean():
    assert np.allclose(gwo_move(LEADERS, X, 0.0, RNG.random((2, 3, 6, 4))),
                       LEADERS.mean(axis=0))


def test_dlh_learns_each_coordinate_from_a_neighbour_and_a_random_wolf():
    rng = np.random.default_rng(3)
    # radius 0: each wolf is its only neighbour, so X_DLH,i,d = X_i,d + u (X_i,d - X_r,d)
    out = dlh_move(X, X, rng)
    lo = np.minimum(X[:, None, :], 2 * X[:, None, :] - X[None, :, :]).min(axis=1)
    hi = np.maximum(X[:, None, :], 2 * X[:, None, :] - X[None, :, :]).max(axis=1)
    assert np.all(out >= lo - 1e-12) and np.all(out <= hi + 1e-12)
    # a pack in one point learns nothing
    same = np.tile(X[0], (6, 1))
    assert np.array_equal(dlh_move(same, same + 1.0, rng), same)
    # a wide radius: every coordinate moves by u (X_n,d - X_r,d) within the pack's spread
    wide = dlh_move(X, X + 10.0, rng)
    spread = X.max(axis=0) - X.min(axis=0)
    assert np.all(np.abs(wide - X) <= spread + 1e-12)
    assert not np.array_equal(wide, X)


def _sphere(X):
    return np.sum((X - 0.3) ** 2, axis=1)


def test_igwo_spends_s_plus_2s_per_iteration_and_only_improves():
    rows = []

    def fun(P):
        rows.append(len(P))
        return _sphere(P)

    res = igwo(fun, np.zeros(5), np.ones(5), IGWOConfig(10, 8), rng=np.random.default_rng(1))
    assert rows == [10] + [20] * 7 and res.nfev == 10 + 2 * 10 * 7
    assert np.all(np.diff(res.history) <= 0) and res.fun == res.history[-1]
    assert igwo_iterations(5000, 100) == 25 and igwo_iterations(150, 100) == 1


@pytest.mark.parametrize('hybrid', ['pso-gwo', 'i-gwo'])
def test_each_hybrid_reaches_the_optimum_of_a_sphere_from_x0_and_alone(hybrid):
    lo, up = -np.ones(6), np.ones(6)

    def run(rng, x0=None):
        if hybrid == 'pso-gwo':
            return pso_gwo(_sphere, lo, up, PSOGWOConfig(20, 60), rng=rng, x0=x0)
        return igwo(_sphere, lo, up, IGWOConfig(20, 30), rng=rng, x0=x0)

    res = run(np.random.default_rng(4))
    assert res.fun < 1e-3 and np.all(np.abs(res.x - 0.3) < 0.05)
    assert res.fun == pytest.approx(float(_sphere(res.x[None])[0]))
    assert run(np.random.default_rng(4), x0=np.full((1, 6), 0.3)).fun == 0.0
    ref = gwo(_sphere, lo, up, GWOConfig(20, 60), rng=np.random.default_rng(4))
    assert ref.nfev == 1200 and res.nfev <= 1200            # same budget as GWO's
