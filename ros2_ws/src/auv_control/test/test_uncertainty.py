"""The model-error bound, the switching gain chosen against it and eq. 32 for a mismatched plant:
checked against the simulator's own equations (auv_sim.dynamics.nu_dot) and in closed loop."""

import math

import numpy as np
import pytest

from auv_common.reference import Reference
from auv_control.errors import GainError
from auv_control.smc import SlidingModeController, SmcGains, layer_entry_time, reaching_time_bound
from auv_control.uncertainty import (
    DESIGN_MARGIN,
    DESIGN_MISMATCH,
    Envelope,
    corners,
    model_error_bound,
    robust_layer_entry_time,
    robust_reaching_time,
    switching_gain,
)
from auv_sim.dynamics import hydro_forces, nu_dot, saturate
from auv_sim.integrator import vehicle_step
from auv_sim.params import load_vehicle_params, scaled

P = load_vehicle_params()
DT = 0.1
S0 = np.array([0.5, -0.5, 0.25, 0.15])


def test_the_shipped_switching_gain_covers_the_design_mismatch():
    bound = model_error_bound(P, DESIGN_MISMATCH)
    k = np.array(SmcGains().k)
    assert np.all(k >= switching_gain(bound, DESIGN_MARGIN))
    assert np.all(bound.mu * k - bound.d >= np.array(DESIGN_MARGIN))    # the margin eta kept
    assert k[0] == k[1]                  # x and y share one bound: the heading mixes them
    # and the design is not vacuous: without K's margin the bound would not be covered
    assert np.all(bound.d > 0) and np.all(bound.mu < 1)


def test_a_perfect_model_in_still_water_gives_eq_32_exactly():
    bound = model_error_bound(P, 0.0)
    np.testing.assert_array_equal(bound.mu, np.ones(4))
    np.testing.assert_allclose(bound.d, 0.0, atol=1e-12)
    g = SmcGains()
    np.testing.assert_allclose(robust_reaching_time(g, bound, S0), reaching_time_bound(g, S0))
    np.testing.assert_allclose(robust_layer_entry_time(g, bound, S0), layer_entry_time(g, S0))


def test_more_mismatch_is_more_uncertain_and_beyond_the_design_nothing_is_guaranteed():
    bounds = [model_error_bound(P, x) for x in (0.0, 0.1, 0.2, 0.3)]
    for a, b in zip(bounds, bounds[1:], strict=False):
        assert np.all(b.d > a.d) and np.all(b.mu < a.mu)
    g = SmcGains()
    times = [robust_reaching_time(g, b, S0) for b in bounds]
    assert np.all(np.diff(np.array(times[:3]), axis=0) > 0)    # slower guarantee with X
    assert np.all(np.isinf(times[3]))                          # 30 %: K does not cover it
    assert np.all(robust_layer_entry_time(g, bounds[2], S0) <= times[2])


@pytest.mark.parametrize('current', [0.0, 0.1])
def test_the_bound_holds_for_sampled_plants_states_and_commands(current):
    """d and mu against nu_dot of plants drawn inside the box, at states drawn inside the
    envelope: the simulator's own equations, not the bound's."""
    env = Envelope(current=current)
    bound = model_error_bound(P, DESIGN_MISMATCH, env)
    rng = np.random.default_rng(11)
    m_model = np.array([P.m11, P.m22, P.m33, P.m44])
    worst, least = np.zeros(4), np.full(4, np.inf)
    lo, hi = 1 - DESIGN_MISMATCH, 1 + DESIGN_MISMATCH
    for _ in range(1000):
        f = rng.uniform(lo, hi, 3)
        if rng.random() < 0.3:                                  # the corners too
            f = np.where(rng.random(3) < 0.5, lo, hi)
        plant = scaled(P, mass=f[0], added_mass=f[1], damping=f[2])
        nu = rng.uniform(-1, 1, 4) * env.velocity
        b = rng.uniform(-1, 1, 4) * env.acceleration
        psi = rng.uniform(-math.pi, math.pi)
        heading = rng.uniform(0, 2 * math.pi)
        water = (current * math.cos(heading), current * math.sin(heading), 0.0)
        tau = m_model * b + np.array(hydro_forces(P, *nu))     # the equivalent control
        d = nu_dot(plant, (0.0, 0.0, 0.0, psi), nu, tau, water) - b
        worst = np.maximum(worst, [math.hypot(d[0], d[1])] * 2 + [abs(d[2]), abs(d[3])])
        ratio = m_model / np.array([plant.m11, plant.m22, plant.m33, plant.m44])
        least = np.minimum(least, [min(ratio[:2])] * 2 + list(ratio[2:]))
    assert np.all(worst <= bound.d * (1 + 1e-9))
    if current == 0.0:              # the design case: the bound is not loose by much
        assert np.all(worst >= 0.6 * bound.d)
    assert np.all(least >= bound.mu)


def test_corners_of_the_box():
    assert corners(0.0) == [(1.0, 1.0, 1.0)]
    c = corners(0.2)
    assert len(set(c)) == 8 and {v for corner in c for v in corner} == {0.8, 1.2}
    with pytest.raises(GainError):
        corners(1.0)
    with pytest.raises(GainError):
        Envelope(velocity=(1, 1, -1, 1))
    with pytest.raises(GainError):
        Envelope(current=float('nan'))


def test_k_may_be_zero_but_not_negative():
    g = SmcGains(k=(0, 0, 0, 0))
    assert np.all(np.isinf(reaching_time_bound(g, S0)))     # no finite-time reaching
    assert reaching_time_bound(g, np.zeros(4)).tolist() == [0.0] * 4
    with pytest.raises(GainError, match='k'):
        SmcGains(k=(0.1, -0.1, 0.1, 0.1))


def test_a_heavy_plant_reaches_its_layer_within_the_robust_bound_and_stays():
    """Still water, the heaviest corner with light damping (the slowest reaching), an offset
    start small enough that nothing saturates, while the reference cruises at 1 m/s."""
    plant = scaled(P, mass=1.2, added_mass=1.2, damping=0.8)
    g = SmcGains()
    ctl = SlidingModeController(P, g)
    bound = model_error_bound(P, DESIGN_MISMATCH)
    eta, nu = np.array([-0.06, 0.05, 5.2, 0.03]), np.array([1.0, 0.0, 0.0, 0.0])
    surfaces, clipped = [], False
    for k in range(900):
        t = k * DT
        out = ctl.compute(eta, nu, Reference(pose=(t, 0.0, 5.0, 0.0),
                                             velocity=(1.0, 0.0, 0.0, 0.0)))
        clipped |= out.saturated
        surfaces.append(out.surface)
        s = vehicle_step(plant, eta, nu, saturate(plant, out.tau), DT)
        eta, nu = s.eta, s.nu
    assert not clipped
    s = np.abs(np.array(surfaces))
    phi = np.array(g.phi)
    entry_bound = robust_layer_entry_time(g, bound, s[0])
    nominal_entry = layer_entry_time(g, s[0])
    for i in range(4):
        assert s[0, i] > phi[i]
        first = np.flatnonzero(s[:, i] <= phi[i])[0]
        assert first * DT <= entry_bound[i] + DT, (i, first * DT, entry_bound[i])
        assert np.all(s[first:, i] <= phi[i])               # the layer is invariant
    # the heavier plant is slower than the nominal eq. 31 allows somewhere: the robust bound
    # is needed, not decoration
    firsts = np.array([np.flatnonzero(s[:, i] <= phi[i])[0] * DT for i in range(4)])
    assert np.any(firsts > nominal_entry)
