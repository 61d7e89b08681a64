"""The navigation filter against a synthetic trajectory: dead reckoning, consistency, delayed
fixes, bottom lock, ranges to beacons, stale sensors and configuration errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_common.errors import InputError, ParameterError
from auv_common.navreadings import DepthReading, DvlReading, ImuReading, Readings, UsblFix
from auv_nav.ekf import BPSI, Navigator, NavigatorConfig, config_vector, wrap_angle

DT, DT_NS = 0.1, 100_000_000


def nu_of(t):
    """Body velocity [u, v, w, r] at times t (s): a smooth, turning, diving track."""
    t = np.asarray(t, dtype=float)
    return np.stack([1.0 + 0.3 * np.sin(0.05 * t), 0.1 * np.cos(0.07 * t),
                     0.05 * np.sin(0.03 * t), 0.02 * np.sin(0.04 * t)], axis=-1)


def truth(n, pose0=(10.0, -5.0, 20.0, 0.3), sub=50):
    """(eta (n, 4), nu (n, 4)) at steps 0..n-1, integrated on a grid `sub` times finer."""
    h = DT / sub
    t = np.arange((n - 1) * sub + 1) * h
    nu = nu_of(t)
    psi = pose0[3] + 0.5 * (1.0 - np.cos(0.04 * t))          # the integral of r(t)
    vx = nu[:, 0] * np.cos(psi) - nu[:, 1] * np.sin(psi)
    vy = nu[:, 0] * np.sin(psi) + nu[:, 1] * np.cos(psi)
    pos = [np.concatenate([[p0], p0 + np.cumsum(0.5 * h * (d[1:] + d[:-1]))])
           for p0, d in zip(pose0[:3], (vx, vy, nu[:, 2]), strict=True)]
    eta = np.stack([*pos, psi], axis=-1)
    return eta[::sub], nu[::sub]


@pytest.fixture(scope='module')
def track():
    return truth(3001)


def make_readings(eta, nu, rng=None, *, heading=0.0, gyro=0.0, gyro_bias=0.0, accel=0.0,
                  accel_bias=0.0, dvl=0.0, water=0.05, depth=0.0, lock=None, floor=1e-12,
                  heading_bias=0.0):
    """Readings per step as the contract draws them (noises as standard deviations); a
    variance of at least `floor` so the perfect sensors still count as measurements."""
    rng = rng or np.random.default_rng(0)
    n = len(eta)
    acc = np.vstack([np.zeros((1, 3)), np.diff(nu[:, :3], axis=0) / DT])
    ab = accel_bias * rng.choice([-1.0, 1.0], 3)
    out = []
    for k in range(n):
        bottom = True if lock is None else bool(lock[k])
        sd = dvl if bottom else water
        imu = ImuReading(k * DT_NS, wrap_angle(eta[k, 3] + heading_bias
                                               + heading * rng.standard_normal()),
                         max(heading ** 2, floor), nu[k, 3] + gyro_bias
                         + gyro * rng.standard_normal(), max(gyro ** 2, floor),
                         acc[k] + ab + accel * rng.standard_normal(3),
                         np.full(3, max(accel ** 2, floor)))
        d = None
        if k % 2 == 0:       # DVL and depth at 5 Hz
            d = DvlReading(k * DT_NS, nu[k, :3] + sd * rng.standard_normal(3),
                           np.full(3, max(sd ** 2, floor)), bottom)
        z = None if k % 2 else DepthReading(k * DT_NS, eta[k, 2] + depth * rng.standard_normal(),
                                            max(depth ** 2, floor))
        out.append(Readings(imu=imu, dvl=d, depth=z))
    return out


def fly(nav, readings, upto=None):
    return [nav.step(k, r) for k, r in enumerate(readings[:upto])]


def test_dead_reckoning_with_perfect_sensors_tracks_the_trajectory(track):
    eta, nu = track
    nav = Navigator(NavigatorConfig(dt=DT, initial_pose=tuple(eta[0]),
                                    initial_sigma=(1e-6, 1e-6, 1e-6, 1e-6)))
    est = fly(nav, make_readings(eta, nu))
    pos = np.array([e.position for e in est])
    err = np.linalg.norm(pos - eta[:, :3], axis=1)
    assert err.max() < 0.01, err.max()                    # 3 km of track in 300 s
    yaw_err = [abs(wrap_angle(e.yaw - p)) for e, p in zip(est, eta[:, 3], strict=True)]
    assert max(yaw_err) < 1e-5
    vel = np.array([e.velocity for e in est])
    assert np.abs(vel - nu).max() < 1e-4


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_noisy_dead_reckoning_drifts_inside_its_three_sigma(track, seed):
    eta, nu = track
    rng = np.random.default_rng(seed)
    readings = make_readings(eta, nu, rng, heading=math.radians(0.5), gyro=0.005,
                             gyro_bias=0.0005, accel=0.02, accel_bias=0.005, dvl=0.01,
                             depth=0.05)
    nav = Navigator(NavigatorConfig(dt=DT, initial_pose=tuple(eta[0]),
                                    initial_sigma=(0.01, 0.01, 0.01, 0.01)))
    est = fly(nav, readings)
    mean = np.array([[*e.position, e.yaw] for e in est])
    err = mean - eta
    err[:, 3] = [wrap_angle(a) for a in err[:, 3]]
    sig = np.sqrt(np.array([np.diag(e.pose_cov) for e in est]))
    horiz = np.linalg.norm(err[:, :2], axis=1)
    assert np.median(horiz[-300:]) > 3 * np.median(horiz[:300])      # dead reckoning drifts
    assert sig[-1, 0] > 5 * sig[100, 0]                                # and knows it
    inside = np.abs(err) <= 3 * sig
    assert np.all(inside.mean(axis=0) >= 0.9), inside.mean(axis=0)


def test_a_heading_bias_is_dead_reckoned_inside_three_sigma_and_estimated_from_fixes(track):
    eta, nu = track
    bias = math.radians(2.0)
    readings = make_readings(eta, nu, np.random.default_rng(4), heading=math.radians(0.5),
                             dvl=0.01, depth=0.05, heading_bias=bias)

    def inside(told):
        nav = Navigator(NavigatorConfig(dt=DT, initial_pose=tuple(eta[0]),
                                        initial_sigma=(0.01, 0.01, 0.01, 0.01),
                                        heading_bias_sigma=told))
        est = fly(nav, readings)
        err = np.array([e.position for e in est])[:, :2] - eta[:, :2]
        sig = np.sqrt(np.array([np.diag(e.pose_cov)[:2] for e in est]))
        return (np.abs(err) <= 3 * sig).mean()

    # told the bias's law, dead reckoning knows how far sideways it may have gone; the
    # control, told nothing of it, is sure of a track the bias bent away from the truth
    assert inside(math.radians(2.0)) >= 0.95
    assert inside(0.0) < 0.5
    fixed = list(readings)
    for k in range(100, len(fixed), 100):                    # a fix every 10 s
        fixed = _with_fix(fixed, k, _fix(eta, k))
    nav = Navigator(NavigatorConfig(dt=DT, initial_pose=tuple(eta[0]),
                                    initial_sigma=(0.01, 0.01, 0.01, 0.01),
                                    heading_bias_sigma=math.radians(2.0)))
    fly(nav, fixed)
    assert abs(nav.x[BPSI] - bias) < math.radians(0.5), math.degrees(nav.x[BPSI])


def _fix(eta, k, sd=0.5, rng=None):
    rng = rng or np.random.default_rng(k)
    return UsblFix(k * DT_NS, eta[k, :3] + sd * rng.standard_normal(3), np.full(3, sd ** 2))


def _with_fix(readings, at, fix):
    out = list(readings)
    r = out[at]
    out[at] = Readings(imu=r.imu, dvl=r.dvl, depth=r.depth, fix=fix)
    return out


def test_a_late_fix_is_fused_at_its_measurement_time(track):
    eta, nu = track
    readings = make_readings(eta, nu, np.random.default_rng(7), heading=math.radians(0.5),
                             gyro=0.005, accel=0.02, dvl=0.01, depth=0.05)[:1200]
    m, L = 1000, 10
    fix = _fix(eta, m)
    start = tuple(eta[0] + [1.5, -1.0, 0.05, 0.0])         # launched 1.8 m off
    cfg = NavigatorConfig(dt=DT, initial_pose=start, buffer_steps=2 * L)
    on_time = fly(Navigator(cfg), _with_fix(readings, m, fix), m + L + 1)[-1]
    late = fly(Navigator(cfg), _with_fix(readings, m + L, fix), m + L + 1)[-1]
    ignored = fly(Navigator(cfg), readings, m + L + 1)[-1]
    np.testing.assert_allclose(late.position, on_time.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(late.pose_cov, on_time.pose_cov, rtol=0, atol=1e-9)
    np.testing.assert_allclose(late.velocity, on_time.velocity, rtol=0, atol=1e-9)
    assert late.fixes_fused == 1 and late.fixes_dropped == 0
    e_late = np.linalg.norm(late.position - eta[m + L, :3])
    e_none = np.linalg.norm(ignored.position - eta[m + L, :3])
    assert e_late < e_none
    assert np.trace(late.pose_cov[:3, :3]) < np.trace(ignored.pose_cov[:3, :3])


def test_a_fix_older_than_the_buffer_is_dropped_and_counted(track):
    eta, nu = track
    readings = make_readings(eta, nu)[:60]
    nav = Navigator(NavigatorConfig(dt=DT, initial_pose=tuple(eta[0]), buffer_steps=5))
    before = fly(nav, readings[:50])[-1]
    est = nav.step(50, Readings(imu=readings[50].imu, fix=_fix(eta, 40)))
    assert est.fixes_dropped == 1 and est.fixes_fused == 0
    assert np.trace(est.pose_cov[:3, :3]) >= np.trace(before.pose_cov[:3, :3])
    est = nav.step(51, Readings(imu=readings[51].imu, fix=_fix(eta, 47)))
    assert est.fixes_fused == 1 and est.fixes_dropped == 1


def test_water_track_grows_the_covariance_and_bottom_lock_shrinks_it(track):
    eta, nu = track
    lock = np.ones(len(eta), dtype=bool)
    lock[600:1200] = False
    readings = make_readings(eta, nu, np.random.default_rng(4), heading=math.radians(0.5),
                             gyro=0.005, accel=0.02, dvl=0.01, water=0.05, depth=0.05, lock=lock)
    est = fly(Navigator(NavigatorConfig(dt=DT, initial_pose=tuple(eta[0]))), readings, 1800)
    vel_sd = np.array([math.sqrt(e.velocity_cov[0, 0]) for e in est])
    pos_var = np.array([e.pose_cov[0, 0] + e.pose_cov[1, 1] for e in est])
    locked, water, back = vel_sd[590], vel_sd[1190], vel_sd[1790]
    assert water > 2 * locked and back < 0.6 * water
    # the position uncertainty grows faster while out of bottom lock
    assert (pos_var[1190] - pos_var[600]) > 1.2 * (pos_var[600] - pos_var[0])
    assert (pos_var[1790] - pos_var[1190]) < 0.8 * (pos_var[1190] - pos_var[600])


@pytest.mark.parametrize('independent', [False, True])
def test_a_range_to_a_beacon_pulls_the_estimate_onto_its_sphere(independent):
    nav = Navigator(NavigatorConfig(dt=DT, initial_pose=(0.0, 0.0, 10.0, 0.0),
                                    initial_sigma=(5.0, 5.0, 0.1, 0.01)))
    imu = ImuReading(0, 0.0, 1e-4, 0.0, 1e-6, np.zeros(3), np.full(3, 1e-4))
    nav.step(0, Readings(imu=imu))
    beacon, rho = np.array([100.0, 0.0, 10.0]), 95.0                  # truth: 5 m closer
    before = abs(np.linalg.norm(nav.estimate().position - beacon) - rho)
    for _ in range(5):
        est = nav.fuse_range(beacon, np.zeros((3, 3)), rho, 0.01, independent=independent)
    after = abs(np.linalg.norm(est.position - beacon) - rho)
    assert before == pytest.approx(5.0) and after < 0.05, after
    assert est.pose_cov[0, 0] < 1.0                     # along the line of sight: known now
    assert est.pose_cov[1, 1] > 1.0                     # across it: still unknown


def test_covariance_intersection_is_more_cautious_than_the_plain_update():
    def one(independent):
        nav = Navigator(NavigatorConfig(dt=DT, initial_sigma=(3.0, 3.0, 0.1, 0.01)))
        nav.step(0, Readings())
        return nav.fuse_range([50.0, 0.0, 0.0], np.eye(3) * 4.0, 48.0, 0.5,
                              independent=independent)
    ci, plain = one(False), one(True)
    assert np.trace(ci.pose_cov[:3, :3]) > np.trace(plain.pose_cov[:3, :3])
    assert np.trace(ci.pose_cov[:3, :3]) < 3.0 ** 2 * 2 + 0.1 ** 2


def test_ranges_to_uncertain_beacons_never_inflate_what_no_range_sees(track):
    """Covariance intersection inflates the position it shares with the beacons, not the
    heading's split between psi and the AHRS bias: ranges every second to two neighbours
    abreast, on water-track for 300 s, leave that split within its prior and the heading
    within 1.5 deg (inflating the whole state, the split grows range after range, to 11 deg
    here, and the believed heading goes 10-13 deg off)."""
    eta, nu = track
    n, bias = len(eta) - 1, math.radians(1.0)
    readings = make_readings(eta[:n], nu[:n], heading=math.radians(0.5), dvl=0.01, water=0.01,
                             depth=0.01, heading_bias=bias, lock=np.zeros(n))
    nav = Navigator(NavigatorConfig(dt=DT, initial_pose=tuple(eta[0]), heading_bias_sigma=bias))
    rng = np.random.default_rng(3)
    split, heading = [], []
    for k, r in enumerate(readings):
        nav.step(k, r)
        if k % 10 == 0:
            for side in (-40.0, 40.0):           # the neighbours' own estimates, 2 m off
                beacon = eta[k, :3] + np.array([0.0, side, 0.0]) + rng.normal(0.0, 2.0, 3)
                rho = float(np.linalg.norm(eta[k, :3] - beacon))
                nav.fuse_range(beacon, np.eye(3) * 4.0, rho + rng.normal(0.0, 0.5), 0.5)
        split.append(math.sqrt(nav.P[BPSI, BPSI]))
        heading.append(abs(wrap_angle(nav.estimate().yaw - eta[k, 3])))
    assert max(split) <= bias * (1 + 1e-9)
    assert max(heading) < math.radians(1.5)


def test_a_silent_sensor_is_stale_after_the_timeout(track):
    eta, nu = track
    readings = make_readings(eta, nu)[:40]
    nav = Navigator(NavigatorConfig(dt=DT, initial_pose=tuple(eta[0]), sensor_timeout=0.5,
                                    fix_timeout=2.0))
    for k, r in enumerate(readings):
        dvl = r.dvl if k < 10 else None                     # the DVL falls silent after 0.8 s
        est = nav.step(k, Readings(imu=r.imu, dvl=dvl, depth=r.depth))
        if k <= 13:
            assert 'dvl' not in est.stale, k                # 8 + 5 steps: 0.5 s, not more
        else:
            assert 'dvl' in est.stale, k
        assert 'imu' not in est.stale and 'depth' not in est.stale
        assert ('usbl' in est.stale) == (k > 20), k


@pytest.mark.parametrize('key, value, text', [
    ('dt', 0.0, 'positive'),
    ('dvl_config', config_vector('x', 'vx'), "['x']"),
    ('imu_config', (True,) * 3, '15 booleans'),
    ('usbl_config', config_vector('roll'), "['roll']"),
    ('process_noise', (1e-3,) * 8, '12 finite numbers'),
    ('process_noise', (-1.0,) * 12, '>= 0'),
    ('initial_sigma', (1.0, 1.0, 0.0, 0.1), '> 0'),
    ('buffer_steps', 0, 'integer >= 1'),
    ('sensor_timeout', math.nan, 'positive'),
])
def test_bad_configuration_is_refused_naming_the_key(key, value, text):
    with pytest.raises(ParameterError) as err:
        NavigatorConfig(**{'dt': DT, key: value})
    assert err.value.key == key and text in str(err.value), str(err.value)


def test_bad_steps_and_readings_raise_input_errors():
    nav = Navigator(NavigatorConfig(dt=DT))
    nav.step(0, Readings())
    with pytest.raises(InputError):
        nav.step(0, Readings())
    with pytest.raises(InputError):
        nav.step(1, Readings(depth=DepthReading(DT_NS, math.nan, 0.01)))
    with pytest.raises(InputError):
        nav.step(1, Readings(fix=UsblFix(DT_NS + 1, np.zeros(3), np.ones(3))))


def test_readings_one_by_one_are_the_same_step():
    imu = ImuReading(DT_NS, 0.1, 1e-4, 0.01, 1e-6, np.array([0.1, 0.0, 0.0]), np.full(3, 1e-4))
    dvl = DvlReading(DT_NS, np.array([0.5, 0.0, 0.0]), np.full(3, 1e-4), True)
    a, b = Navigator(NavigatorConfig(dt=DT)), Navigator(NavigatorConfig(dt=DT))
    a.step(0, Readings())
    b.step(0)
    ea, eb = a.step(1, Readings(imu=imu, dvl=dvl)), b.step(1, imu=imu, dvl=dvl)
    np.testing.assert_array_equal(ea.position, eb.position)
    np.testing.assert_array_equal(ea.pose_cov, eb.pose_cov)
    assert ea.velocity[0] > 0.4 and ea.yaw > 0.05
