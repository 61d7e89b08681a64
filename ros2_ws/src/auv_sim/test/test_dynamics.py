"""Properties of the vehicle model, the integrator and the current (no rclpy)."""

import dataclasses
import math

import numpy as np
import pytest

from auv_common.errors import ParameterError
from auv_sim.current import CurrentParams, OceanCurrent
from auv_sim.dynamics import (
    coriolis,
    damping,
    kinetic_energy,
    mass_matrix,
    nu_dot,
    restoring,
    saturate,
    state_derivative,
)
from auv_sim.integrator import rk4_step, vehicle_step
from auv_sim.kinematics import eta_dot, rotation, wrap_angle
from auv_sim.params import DEFAULT_PARAMS_FILE, load_vehicle_params

P = load_vehicle_params()


def run(p, eta, nu, tau, seconds, h=0.1, current=(0.0, 0.0, 0.0)):
    eta, nu = np.asarray(eta, float), np.asarray(nu, float)
    for _ in range(int(round(seconds / h))):
        s = vehicle_step(p, eta, nu, tau, h, current)
        eta, nu = s.eta, s.nu
    return eta, nu


def test_shipped_file_carries_table_2():
    assert DEFAULT_PARAMS_FILE.is_file()
    assert P.mass == 2234.5 and P.X_uu == -35.4 and P.Y_vdot == -1715.4 and P.N_vr == -686.08
    # Table 2's X_vr is the added-mass Coriolis term -Y_vdot (used as such in C_A).
    assert P.X_vr == -P.Y_vdot


def test_matrix_form_matches_the_fast_path():
    rng = np.random.default_rng(1)
    m = mass_matrix(P)
    for _ in range(50):
        eta = rng.normal(size=4) * [50, 50, 20, 3]
        nu = rng.normal(size=4) * [1.5, 0.5, 0.5, 0.2]
        tau = rng.normal(size=4) * [100, 100, 100, 200]
        current = rng.normal(size=3) * 0.3
        jt = rotation(eta[3]).T
        nu_c = np.concatenate([jt[:3, :3] @ current, [0.0]])
        nu_r = nu - nu_c
        expect = np.linalg.solve(m, tau - coriolis(P, nu_r) @ nu_r - damping(P, nu_r) @ nu_r
                                 - restoring(P, eta))
        expect += [nu[3] * nu_c[1], -nu[3] * nu_c[0], 0.0, 0.0]   # d/dt nu_c (rotating frame)
        np.testing.assert_allclose(nu_dot(P, eta, nu, tau, current), expect, rtol=1e-12,
                                   atol=1e-12)
        np.testing.assert_allclose(state_derivative(P, np.r_[eta, nu], tau, current)[:4],
                                   eta_dot(eta, nu), atol=1e-12)


def test_coriolis_is_skew_and_damping_dissipates_for_every_velocity():
    rng = np.random.default_rng(2)
    for nu in rng.normal(size=(2000, 4)) * [2.0, 1.0, 1.0, 0.5]:
        c = coriolis(P, nu)
        np.testing.assert_allclose(c, -c.T)
        assert nu @ damping(P, nu) @ nu >= 0.0


@pytest.mark.parametrize('seed', range(5))
def test_unforced_kinetic_energy_never_increases(seed):
    rng = np.random.default_rng(seed)
    eta = np.zeros(4)
    nu = rng.normal(size=4) * [1.5, 0.6, 0.6, 0.3]
    energy = start = kinetic_energy(P, nu)
    for _ in range(600):
        s = vehicle_step(P, eta, nu, (0, 0, 0, 0), 0.1)
        eta, nu = s.eta, s.nu
        e = kinetic_energy(P, nu)
        assert e <= energy * (1 + 1e-12)
        energy = e
    assert energy < 0.5 * start          # and damping really takes energy out


@pytest.mark.parametrize('thrust', [50.0, 120.0, 200.0])
def test_constant_surge_thrust_settles_at_the_damping_speed(thrust):
    _, nu = run(P, np.zeros(4), np.zeros(4), (thrust, 0, 0, 0), 600.0)
    assert nu[0] == pytest.approx(math.sqrt(thrust / -P.X_uu), rel=1e-3)
    np.testing.assert_allclose(nu[1:], 0.0, atol=1e-12)


def test_top_speed_is_sane():
    u_max = math.sqrt(P.max_thrust[0] / -P.X_uu)
    assert 2.0 <= u_max <= 2.5


@pytest.mark.parametrize('moment', [20.0, 200.0])
def test_constant_yaw_moment_turns_at_the_predicted_rate(moment):
    eta, nu = run(P, np.zeros(4), np.zeros(4), (0, 0, 0, moment), 300.0)
    assert nu[3] == pytest.approx(math.sqrt(moment / -P.N_rr), rel=1e-3)
    np.testing.assert_allclose(nu[:3], 0.0, atol=1e-12)
    assert -math.pi < eta[3] <= math.pi


def test_rk4_global_error_shrinks_with_the_fourth_power_of_the_step():
    x0 = np.array([0.0, 0.0, 5.0, 0.3, 1.0, 0.2, -0.1, 0.1])
    tau = (150.0, 80.0, 40.0, 300.0)

    def f(x):
        return state_derivative(P, x, tau, (0.2, -0.1, 0.0))

    def solve(h, t_end=20.0):
        x = x0.copy()
        for _ in range(int(round(t_end / h))):
            x = rk4_step(f, x, h)
        return x

    exact = solve(0.0125)
    errors = [np.linalg.norm(solve(h) - exact) for h in (0.8, 0.4, 0.2)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(3.5 < q < 4.6 for q in orders), (errors, orders)


def test_psi_is_wrapped_to_minus_pi_pi():
    eta, nu = np.zeros(4), np.zeros(4)
    seen = []
    for _ in range(1200):
        s = vehicle_step(P, eta, nu, (0, 0, 0, -500.0), 0.1)
        eta, nu = s.eta, s.nu
        seen.append(eta[3])
    seen = np.array(seen)
    assert np.all((seen > -math.pi) & (seen <= math.pi))
    assert seen.min() < -3.0 and seen.max() > 3.0        # it really went round
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(3 * math.pi) == math.pi
    arr = wrap_angle(np.array([-math.pi, math.pi, 7.0, -7.0, 0.0]))
    np.testing.assert_allclose(arr, [math.pi, math.pi, 7 - 2 * math.pi, 2 * math.pi - 7, 0])


def test_unforced_vehicle_drifts_with_a_constant_current():
    current = (0.3, -0.2, 0.05)
    eta, nu = run(P, np.zeros(4), np.zeros(4), (0, 0, 0, 0), 2000.0, h=0.2, current=current)
    np.testing.assert_allclose(eta_dot(eta, nu)[:3], current, atol=5e-3)


def test_restoring_force_sinks_a_heavy_vehicle():
    heavy = dataclasses.replace(P, buoyancy_ratio=0.99)
    assert restoring(P)[2] == 0.0
    _, nu = run(heavy, np.zeros(4), np.zeros(4), (0, 0, 0, 0), 300.0)
    assert nu[2] == pytest.approx(math.sqrt(heavy.net_weight / -heavy.Z_ww), rel=1e-3)


def test_saturation_clips_and_masks():
    np.testing.assert_allclose(saturate(P, [1e4, -1e4, 10.0, -1e5]), [200, -400, 10, -1000])
    torpedo = dataclasses.replace(P, actuated=(True, False, True, True))
    np.testing.assert_allclose(saturate(torpedo, [10, 300, 10, 10]), [10, 0, 10, 10])


def test_bad_values_are_refused_with_their_name(tmp_path):
    with pytest.raises(ParameterError, match='X_uu'):
        dataclasses.replace(P, X_uu=35.4)
    with pytest.raises(ParameterError, match='max_thrust'):
        dataclasses.replace(P, max_thrust=(1.0, 2.0, -3.0, 4.0))
    text = DEFAULT_PARAMS_FILE.read_text()
    bad = tmp_path / 'v.yaml'
    bad.write_text(text.replace('mass:   {value: 2234.5, unit: kg}',
                                'mass:   {value: 2234.5, unit: lb}'))
    with pytest.raises(ParameterError, match=r'v\.yaml: mass: unit'):
        load_vehicle_params(bad)
    bad.write_text(text.replace('I_z:    {value: 3400.0', 'I_z:    {value: .nan'))
    with pytest.raises(ParameterError, match='I_z'):
        load_vehicle_params(bad)
    bad.write_text(text + 'extra: {value: 1, unit: m}\n')
    with pytest.raises(ParameterError, match='extra: unknown'):
        load_vehicle_params(bad)


def test_current_is_seeded_and_has_the_stationary_spread():
    params = CurrentParams(mean=(0.2, 0.0, 0.0), sigma=(0.05, 0.05, 0.0), time_constant=10.0)
    a = OceanCurrent(params, np.random.default_rng(7))
    b = OceanCurrent(params, np.random.default_rng(7))
    va = np.array([a.step(0.5) for _ in range(20000)])
    vb = np.array([b.step(0.5) for _ in range(20000)])
    np.testing.assert_array_equal(va, vb)
    np.testing.assert_allclose(va.mean(axis=0), params.mean, atol=0.01)
    np.testing.assert_allclose(va.std(axis=0), params.sigma, rtol=0.1, atol=1e-12)
    lag = int(10.0 / 0.5)        # correlation exp(-1) after one time constant
    x = va[:, 0] - va[:, 0].mean()
    assert np.corrcoef(x[:-lag], x[lag:])[0, 1] == pytest.approx(math.exp(-1), abs=0.08)
    with pytest.raises(ParameterError, match='current_time_constant'):
        CurrentParams(time_constant=0.0)
