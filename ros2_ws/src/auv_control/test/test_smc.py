"""Properties of the sliding-mode law (no rclpy): closed loop on the auv_sim model."""

import math

import numpy as np
import pytest

from auv_common.reference import Reference
from auv_control.errors import GainError, InputError
from auv_control.smc import (
    SlidingModeController,
    SmcGains,
    Switching,
    VelocityFilter,
    estimate_gains,
    layer_entry_time,
    reaching_time_bound,
)
from auv_sim.dynamics import saturate
from auv_sim.integrator import vehicle_step
from auv_sim.params import load_vehicle_params

P = load_vehicle_params()
DT = 0.1


def closed_loop(gains, eta0, ref_fn, seconds, current=(0.0, 0.0, 0.0)):
    ctl = SlidingModeController(P, gains)
    eta, nu = np.asarray(eta0, float), np.zeros(4)
    outs = []
    for k in range(int(round(seconds / DT))):
        out = ctl.compute(eta, nu, ref_fn(k * DT))
        outs.append(out)
        s = vehicle_step(P, eta, nu, saturate(P, out.tau), DT, current)
        eta, nu = s.eta, s.nu
    return outs, eta, nu


def straight(t):
    """Along x at depth 5, heading 0: 0.02 m/s^2 from rest for 50 s, then 1 m/s (35 N drag)."""
    if t < 50.0:
        return Reference(pose=(0.01 * t * t, 0.0, 5.0, 0.0), velocity=(0.02 * t, 0.0, 0.0, 0.0),
                         acceleration=(0.02, 0.0, 0.0, 0.0))
    return Reference(pose=(25.0 + (t - 50.0), 0.0, 5.0, 0.0), velocity=(1.0, 0.0, 0.0, 0.0))


def test_gains_must_be_positive_and_finite():
    with pytest.raises(GainError, match='lam'):
        SmcGains(lam=(1, 1, 0, 1))
    with pytest.raises(GainError, match='k'):
        SmcGains(k=(1, 1, float('nan'), 1))
    with pytest.raises(GainError, match='phi'):
        SmcGains(phi=(1, 1, 1))
    with pytest.raises(GainError, match='switching'):
        SmcGains(switching='bang')
    assert SmcGains(switching='sgn').switching is Switching.SIGN


def test_non_finite_input_is_refused():
    ctl = SlidingModeController(P, SmcGains())
    ref = Reference.hold((0, 0, 5, 0))
    with pytest.raises(InputError):
        ctl.compute([0, 0, float('nan'), 0], [0, 0, 0, 0], ref)
    with pytest.raises(InputError):
        ctl.compute([0, 0, 5, 0], [0, float('inf'), 0, 0], ref)
    with pytest.raises(InputError):
        ctl.compute([0, 0, 5, 0], [0, 0, 0, 0], Reference(pose=(0, 0, 5, 0),
                                                         velocity=(float('nan'), 0, 0, 0)))


def test_output_stays_within_the_actuator_limits():
    ctl = SlidingModeController(P, SmcGains())
    rng = np.random.default_rng(3)
    limit = np.array(P.max_thrust)
    clipped = 0
    for _ in range(500):
        eta = rng.normal(size=4) * [100, 100, 50, 3]
        nu = rng.normal(size=4) * [2, 1, 1, 0.5]
        out = ctl.compute(eta, nu, Reference.hold(rng.normal(size=4) * 50))
        assert np.all(np.abs(out.tau) <= limit)
        clipped += out.saturated
    assert clipped > 0      # the sample really exercised the clipping


def test_yaw_error_wraps():
    ctl = SlidingModeController(P, SmcGains())
    out = ctl.compute([0, 0, 5, math.pi - 0.01], [0, 0, 0, 0],
                      Reference.hold((0, 0, 5, -math.pi + 0.01)))
    assert out.error[3] == pytest.approx(-0.02)


def test_reaching_bound_is_where_eq31_crosses_zero():
    g = SmcGains()
    s0 = np.array([0.3, -0.2, 0.1, 0.05])
    t = reaching_time_bound(g, s0)
    c, k = np.array(g.c), np.array(g.k)
    s_t = (np.abs(s0) + k / c) * np.exp(-c * t) - k / c          # eq. 31
    np.testing.assert_allclose(s_t, 0.0, atol=1e-12)
    assert np.all(layer_entry_time(g, s0) <= t)
    assert np.all(layer_entry_time(g, np.array(g.phi) * 0.5) == 0.0)


def test_surface_decays_and_enters_the_layer_within_the_bound():
    g = SmcGains()
    # small enough that no actuator saturates: surge has 200 N = 0.084 m/s^2, of which K
    # takes 0.055 and the reference 0.02, leaving c |s0| <= 0.009 (|e0| < 0.09 m)
    eta0 = (-0.07, 0.3, 5.2, 0.05)
    outs, _, _ = closed_loop(g, eta0, straight, 90.0)
    assert not any(o.saturated for o in outs)
    s = np.array([o.surface for o in outs])
    phi = np.array(g.phi)
    bound = reaching_time_bound(g, s[0])
    for i in range(4):
        assert abs(s[0, i]) > phi[i]
        inside = np.flatnonzero(np.abs(s[:, i]) <= phi[i])
        entry = inside[0] * DT
        assert entry <= bound[i] + DT, (i, entry, bound[i])
        # Outside the layer |s| only shrinks; once inside it stays there.
        assert np.all(np.diff(np.abs(s[: inside[0] + 1, i])) < 0)
        assert np.all(np.abs(s[inside[0]:, i]) <= phi[i])
    assert np.all(np.abs(s[-100:]) < 1e-3)
    e = np.array([o.error for o in outs])
    assert np.all(np.abs(e[-100:]) < 1e-3)                  # on the reference


def test_boundary_layer_does_not_chatter_where_sgn_does():
    def dtau_rms(switching):
        outs, _, _ = closed_loop(SmcGains(switching=switching), (0.2, 0, 5, 0), straight, 90.0,
                                 current=(0.05, 0.05, 0.0))
        tau = np.array([o.tau for o in outs])[100:]        # after reaching
        return np.sqrt(np.mean(np.diff(tau, axis=0) ** 2, axis=0))

    smooth, sign = dtau_rms(Switching.BOUNDARY_LAYER), dtau_rms(Switching.SIGN)
    assert np.all(smooth < 2.0)                             # N per step, every axis
    horizontal = [0, 1, 3]      # heave sees no disturbance here: s_z is exactly 0 in both
    assert np.all(sign[horizontal] > 10 * smooth[horizontal])


def test_holds_against_a_current_with_bounded_error():
    outs, eta, _ = closed_loop(SmcGains(), (0, 0, 5, 0), lambda t: Reference.hold((0, 0, 5, 0)),
                               200.0, current=(0.1, -0.1, 0.0))
    e = np.array([o.error for o in outs])[-500:]
    assert np.all(np.abs(e[:, :3]) < 0.3) and np.all(np.abs(e[:, 3]) < 0.05)


def test_the_velocity_filter_is_a_first_order_low_pass_from_its_first_sample():
    f = VelocityFilter(3.0)
    assert f(0, (1.0, 2.0, 0.0, 0.1)) == (1.0, 2.0, 0.0, 0.1)    # the first sample as it is
    out = [f(k * 100_000_000, (0.0, 0.0, 1.0, 0.1)) for k in range(1, 31)]
    # a step: after one time constant 1 - 1/e of the way, whatever the step count
    assert out[-1][2] == pytest.approx(1 - math.exp(-1.0), rel=1e-12)
    assert out[-1][0] == pytest.approx(math.exp(-1.0), rel=1e-12)
    assert out[-1][3] == pytest.approx(0.1, rel=1e-12)               # a constant stays
    assert all(a[2] < b[2] for a, b in zip(out, out[1:], strict=False))
    # noise: white step-to-step changes shrink by about sqrt(a / (2 - a)), a = 1 - e^(-dt/tau)
    rng = np.random.default_rng(0)
    noisy = rng.normal(0.0, 0.01, (4000, 4))
    g = VelocityFilter(3.0)
    smooth = np.array([g(k * 100_000_000, row) for k, row in enumerate(noisy)])[200:]
    a = -math.expm1(-0.1 / 3.0)
    assert np.std(np.diff(smooth, axis=0)) < 0.1 * np.std(np.diff(noisy, axis=0))
    assert np.std(smooth) == pytest.approx(0.01 * math.sqrt(a / (2 - a)), rel=0.15)


def _circle(t):
    """A horizontal circle of radius 60 m at 1 m/s and depth 5, heading along it."""
    w = 1.0 / 60.0
    a = w * t
    return Reference(pose=(60 * math.sin(a), 60 * (1 - math.cos(a)), 5.0, a),
                     velocity=(math.cos(a), math.sin(a), 0.0, w),
                     acceleration=(-w * math.sin(a), w * math.cos(a), 0.0, 0.0))


def _thrust_step_converging(filt):
    """RMS step-to-step change of the force command [N] while the law, reading the true
    velocity through ``filt`` (None: as it is), brings the vehicle from 3 m off the circle."""
    law = SlidingModeController(P, estimate_gains(SmcGains(), 0.3))
    eta, nu = np.array([0.0, 3.0, 6.0, 0.1]), np.array([0.5, 0.0, 0.0, 0.0])
    taus, errors = [], []
    for k in range(2000):
        v = nu if filt is None else filt(k * 100_000_000, nu)
        out = law.compute(eta, v, _circle(k * DT))
        if filt is not None:
            filt.commanded(out.tau)
        taus.append(out.tau[:3])
        errors.append(np.linalg.norm(out.error[:3]))
        s = vehicle_step(P, eta, nu, saturate(P, out.tau), DT, (0.0, 0.0, 0.0))
        eta, nu = s.eta, s.nu
    d = np.diff(np.array(taus), axis=0)
    return float(np.sqrt(np.mean(np.sum(d ** 2, axis=1)))), errors[-1]


def test_the_model_aided_filter_adds_no_lag_to_what_the_model_explains():
    # a lagged velocity in the loop makes the law ring: the plain low-pass (no model) steps
    # the command about twice as much as the unfiltered law; predicting with the model and
    # the command sent removes that
    bare, bare_end = _thrust_step_converging(None)
    plain, _ = _thrust_step_converging(VelocityFilter(3.0))
    aided, aided_end = _thrust_step_converging(VelocityFilter(3.0, P))
    assert plain == pytest.approx(2.2 * bare, rel=0.05)            # the figure the docs give
    assert aided == pytest.approx(bare, rel=0.05)
    assert bare_end < 0.01 and aided_end < 0.01          # both converge onto the circle
    # an accelerating hull under a constant command: the prediction follows it, the plain
    # low-pass trails by about tau times the acceleration
    tau = (150.0, 0.0, 0.0, 0.0)
    eta, nu = np.array([0.0, 0.0, 5.0, 0.0]), np.zeros(4)
    f, g = VelocityFilter(3.0, P), VelocityFilter(3.0)
    for k in range(100):
        fu, gu = f(k * 100_000_000, nu)[0], g(k * 100_000_000, nu)[0]
        f.commanded(tau)
        s = vehicle_step(P, eta, nu, tau, DT, (0.0, 0.0, 0.0))
        eta, nu = s.eta, s.nu
    assert abs(fu - nu[0]) < 0.2 * abs(gu - nu[0])
    # noise the model does not explain is smoothed as by the plain low-pass (the command
    # holds the hull at rest)
    rng = np.random.default_rng(0)
    h = VelocityFilter(3.0, P)
    rows = []
    for k, row in enumerate(rng.normal(0.0, 0.01, (4000, 4))):
        rows.append(h(k * 100_000_000, row))
        h.commanded((0.0, 0.0, -P.net_weight, 0.0))
    smooth = np.array(rows)[200:]
    a = -math.expm1(-0.1 / 3.0)
    assert np.std(smooth[:, 0]) == pytest.approx(0.01 * math.sqrt(a / (2 - a)), rel=0.2)


def test_a_model_error_biases_the_model_aided_filter_by_about_tau_times_its_acceleration():
    # a plant with 30 % more surge damping than the model, held at 1.5 m/s by its command:
    # the model predicts it slowing down, the samples say it does not, and the filter settles
    # above them; a plain low-pass settles on them
    from auv_sim.dynamics import hydro_forces

    drag = hydro_forces(P, 1.5, 0.0, 0.0, 0.0)[0]
    hold = (1.3 * drag, 0.0, -P.net_weight, 0.0)
    aided, plain = VelocityFilter(3.0, P), VelocityFilter(3.0)
    for k in range(3000):
        u, w = aided(k * 100_000_000, (1.5, 0.0, 0.0, 0.0)), plain(k * 100_000_000,
                                                                  (1.5, 0.0, 0.0, 0.0))
        aided.commanded(hold)
    assert w[0] == pytest.approx(1.5, abs=1e-12)
    assert u[0] == pytest.approx(1.526, abs=5e-4)                   # the figure the docs give
    assert u[0] - 1.5 == pytest.approx(3.0 * 0.3 * drag / P.m11, rel=0.2)   # ~ tau da


def test_learning_the_model_error_from_the_imu_removes_the_bias():
    # the same plant, with the filter told what the accelerometers measure: at a constant
    # 1.5 m/s, nothing but their noise (0.02 m/s^2), then their bias (0.005 m/s^2) too; the
    # filter learns that the model's deceleration is not there and reads the samples again,
    # off by tau times the accelerometers' bias, which does not grow with the command
    from auv_sim.dynamics import hydro_forces

    drag = hydro_forces(P, 1.5, 0.0, 0.0, 0.0)[0]
    hold = (1.3 * drag, 0.0, -P.net_weight, 0.0)
    settled = {}
    for bias in (0.0, 0.005):
        rng = np.random.default_rng(5)
        learnt = VelocityFilter(3.0, P, disturbance=5.0)
        assert learnt.learns
        rows = []
        for k in range(3000):
            learnt.measured(bias + 0.02 * rng.standard_normal(3))
            rows.append(learnt(k * 100_000_000, (1.5, 0.0, 0.0, 0.0))[0])
            learnt.commanded(hold)
        settled[bias] = np.array(rows[1000:])
        assert settled[bias].std() < 0.005                  # the noise, averaged away
    assert settled[0.0].mean() == pytest.approx(1.502, abs=5e-4)    # the figure the docs give
    assert settled[0.005].mean() == pytest.approx(1.516, abs=5e-4)
    assert settled[0.005].mean() - 1.5 == pytest.approx(3.0 * 0.005, rel=0.2)   # tau b_a
    # without a model, or with no time to learn over, there is nothing to learn
    assert not VelocityFilter(3.0, P).learns and not VelocityFilter(3.0, None, 5.0).learns
    assert not VelocityFilter(0.0, P, 5.0).learns
    with pytest.raises(GainError, match='velocity_disturbance'):
        VelocityFilter(3.0, P, disturbance=-1.0)


def test_the_model_error_is_learnt_over_its_time_constant_whatever_the_samples_spacing():
    # a constant model error of 0.1 m/s^2 (the IMU says the vehicle does not slow down, the
    # model that it does), sampled every step or every fifth: after 5 s both have learnt the
    # same share of it, 1 - (1 - dt / 5)^50 against 1 - (1 - 5 dt / 5)^10; a time constant
    # shorter than the spacing takes each sample as it is and stays bounded
    from auv_sim.dynamics import nu_dot

    command = (0.0, 0.0, -P.net_weight, 0.0)
    nu0 = (1.0, 0.0, 0.0, 0.0)
    model = float(nu_dot(P, (0.0, 0.0, 0.0, 0.0), nu0, command)[0])
    learnt = {}
    for every, tau_d in ((1, 5.0), (5, 5.0), (1, 0.01)):
        f = VelocityFilter(3.0, P, disturbance=tau_d)
        for k in range(51):
            if k % every == 0:
                f.measured((model + 0.1, 0.0, 0.0))
            f(k * 100_000_000, nu0)
            f.commanded(command)
        learnt[(every, tau_d)] = f._da[0]
    assert learnt[(1, 5.0)] == pytest.approx(0.1 * (1 - 0.98 ** 50), rel=0.05)
    assert learnt[(5, 5.0)] == pytest.approx(0.1 * (1 - 0.9 ** 10), rel=0.05)
    assert abs(learnt[(1, 5.0)] - learnt[(5, 5.0)]) < 0.01
    assert abs(learnt[(1, 0.01)]) < 1.0                   # bounded, not diverging


def test_a_filter_not_learning_is_the_model_aided_one_bit_for_bit():
    a, b = VelocityFilter(3.0, P), VelocityFilter(3.0, P, disturbance=0.0)
    for k in range(50):
        nu = (1.0 + 0.01 * k, 0.1, 0.0, 0.01)
        b.measured((5.0, 5.0, 5.0))                            # ignored: it does not learn
        assert a(k * 100_000_000, nu) == b(k * 100_000_000, nu)
        a.commanded((100.0, 5.0, -P.net_weight, 1.0))
        b.commanded((100.0, 5.0, -P.net_weight, 1.0))


def test_the_model_aided_filter_predicts_with_each_command_over_the_time_it_acted():
    # a step without a sample (odometry that could not be used, answered with zero thrust)
    # leaves two commands for the next prediction: each acts from its stamp to the next
    from auv_sim.dynamics import nu_dot

    f = VelocityFilter(3.0, P)
    nu0, lift = (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, -P.net_weight, 0.0)
    f(0, nu0)
    f.commanded((150.0, 0.0, -P.net_weight, 5.0), 0)
    f.commanded(lift, 100_000_000)
    out = f(200_000_000, (1.2, 0.0, 0.0, 0.0))
    p = list(nu0)
    for command in ((150.0, 0.0, -P.net_weight, 5.0), lift):
        acc = nu_dot(P, (0.0, 0.0, 0.0, 0.0), p, command)
        p = [p[i] + 0.1 * float(acc[i]) for i in range(4)]
    a = -math.expm1(-0.2 / 3.0)
    assert out == pytest.approx([q + a * (x - q) for q, x in zip(p, (1.2, 0.0, 0.0, 0.0),
                                                                  strict=True)], rel=1e-12)
    # a command before any sample, and one without a model, change nothing
    g = VelocityFilter(3.0, P)
    g.commanded((150.0, 0.0, 0.0, 0.0))
    assert g(0, nu0) == nu0
    h = VelocityFilter(3.0)
    h(0, nu0)
    h.commanded((150.0, 0.0, 0.0, 0.0))
    assert h(100_000_000, nu0) == pytest.approx(nu0)


def test_a_zero_time_constant_passes_the_velocity_through_and_bad_ones_are_refused():
    f = VelocityFilter(0)
    assert [f(k, (k, 0, 0, 0))[0] for k in range(5)] == [0.0, 1.0, 2.0, 3.0, 4.0]
    nu = np.array([0.5, 0.0, 0.1, 0.0])
    assert f(9, nu) is nu                                 # nothing made on the hot path
    for bad in (-1.0, math.nan, math.inf, True, '3'):
        with pytest.raises(GainError, match='velocity_filter'):
            VelocityFilter(bad)


def test_gains_on_an_estimate_widen_the_layer_on_x_y_z_only():
    g = estimate_gains(SmcGains(), 0.3)
    assert g.phi == (0.3, 0.3, 0.3, SmcGains().phi[3])
    assert (g.lam, g.c, g.k, g.switching) == (SmcGains().lam, SmcGains().c, SmcGains().k,
                                              SmcGains().switching)
    with pytest.raises(GainError, match='phi'):
        estimate_gains(SmcGains(), 0.0)
