"""The navigation sensors (auv_sim.navsensors) and the vehicle that carries them: each
sensor's statistics over many draws, bottom lock against water-track, the USBL's range law,
the schedules, and a vehicle navigating on the truth drawing exactly what it drew before."""

import math
from dataclasses import replace

import numpy as np
import pytest

from auv_common.navspec import DepthSpec, DvlSpec, ImuSpec, NavigationSpec, NavModel, UsblSpec
from auv_common.sonarspec import SonarSpec
from auv_common.world import Obstacle, World
from auv_sim import navsensors
from auv_sim.current import CurrentParams
from auv_sim.vehicle import Vehicle, VehicleConfig

N = 20000
DT = 0.1
#: 4 sigma of a standard deviation's estimate from N draws, relative.
STD_TOL = 4 / math.sqrt(2 * N)


def rng(seed: int = 1) -> np.random.Generator:
    return np.random.default_rng(seed)


def assert_mean_std(samples, mean, std):
    samples = np.asarray(samples)
    assert abs(samples.mean(axis=0) - mean).max() < 4 * std / math.sqrt(len(samples)) + 1e-12
    np.testing.assert_allclose(samples.std(axis=0), std, rtol=STD_TOL)


def test_imu_errors_have_the_bias_as_mean_and_the_noise_as_spread():
    spec = ImuSpec(heading_noise=2.0, gyro_noise=0.01, accel_noise=0.05)
    g = rng()
    accel, bias = np.array([0.1, -0.2, 0.05]), np.array([0.01, -0.02, 0.03])
    out = [navsensors.imu_reading(spec, 0, 0.4, 0.05, accel, 0.003, bias, g) for _ in range(N)]
    assert_mean_std([r.yaw - 0.4 for r in out], 0.0, math.radians(2.0))
    assert_mean_std([r.rate - 0.05 for r in out], 0.003, 0.01)
    assert_mean_std([r.accel - accel for r in out], bias, 0.05)
    r = out[0]
    assert r.yaw_var == pytest.approx(math.radians(2.0) ** 2)
    assert r.rate_var == pytest.approx(1e-4)
    np.testing.assert_allclose(r.accel_var, 0.0025)


def test_the_heading_wraps_and_drifts_at_its_rate():
    spec = ImuSpec(heading_noise=0.0, heading_drift=36.0)                  # deg/h
    r = navsensors.imu_reading(spec, 3600 * 10**9, math.pi - 0.1, 0.0, np.zeros(3), 0.0,
                               np.zeros(3), rng())
    # an hour of 36 deg/h: pi - 0.1 + 0.628 wraps to -pi + 0.528
    assert r.yaw == pytest.approx(-math.pi - 0.1 + math.radians(36.0))


def test_gauss_markov_biases_keep_their_sigma_and_decorrelate_at_tau():
    g = rng(3)
    sigma, tau, period = 0.5, 20.0, 1.0
    b = sigma * g.standard_normal(N)                    # N independent chains, stationary
    start = b.copy()
    for _ in range(20):                                 # 20 s = one time constant
        b = navsensors.gauss_markov(b, sigma, tau, period, g)
    np.testing.assert_allclose(b.std(), sigma, rtol=STD_TOL)
    corr = np.corrcoef(start, b)[0, 1]
    assert corr == pytest.approx(math.exp(-1.0), abs=0.03)


def test_the_dvl_scale_factor_is_uniform_within_its_bound():
    g = rng(5)
    s = np.array([navsensors.scale_factor(DvlSpec(scale_error=0.01), g) for _ in range(N)])
    assert s.min() >= -0.01 and s.max() <= 0.01
    np.testing.assert_allclose(s.std(), 0.01 / math.sqrt(3), rtol=STD_TOL)   # uniform's std
    assert navsensors.scale_factor(DvlSpec(scale_error=0.0), g) == 0.0


def test_bottom_lock_measures_over_the_ground_with_its_noise_and_scale():
    spec = DvlSpec(noise=0.01, bottom_range=50.0)
    nu, current = np.array([1.5, 0.2, -0.1, 0.05]), np.array([0.3, -0.2, 0.0])
    g = rng(7)
    out = [navsensors.dvl_reading(spec, 0, nu, 0.7, current, 460.0, 500.0, 0.002, g)
           for _ in range(N)]
    assert all(r.bottom_lock for r in out)
    assert_mean_std([r.velocity for r in out], nu[:3] * 1.002, 0.01)
    np.testing.assert_allclose(out[0].variance, 1e-4)


def test_out_of_bottom_range_the_dvl_water_tracks_and_sees_the_current():
    spec = DvlSpec(noise=0.01, bottom_range=50.0, water_noise=0.05)
    nu, psi, current = np.array([1.5, 0.2, -0.1, 0.0]), 0.7, np.array([0.3, -0.2, 0.1])
    g = rng(8)
    out = [navsensors.dvl_reading(spec, 0, nu, psi, current, 400.0, 500.0, 0.0, g)
           for _ in range(N)]
    assert not any(r.bottom_lock for r in out)
    c, s = math.cos(psi), math.sin(psi)
    body_current = np.array([c * 0.3 + s * -0.2, -s * 0.3 + c * -0.2, 0.1])
    assert_mean_std([r.velocity for r in out], nu[:3] - body_current, 0.05)
    np.testing.assert_allclose(out[0].variance, 0.0025)
    # the switch is at the altitude bottom_range, and no seabed means water-track
    assert navsensors.bottom_lock(spec, 450.0, 500.0)
    assert not navsensors.bottom_lock(spec, 449.9, 500.0)
    assert not navsensors.bottom_lock(spec, 450.0, None)


def test_depth_has_the_noise_about_the_truth():
    g = rng(9)
    out = [navsensors.depth_reading(DepthSpec(noise=0.05), 7, 42.0, g) for _ in range(N)]
    assert_mean_std([r.z for r in out], 42.0, 0.05)
    assert out[0].var == pytest.approx(0.0025) and out[0].t_ns == 7


def test_usbl_noise_grows_with_the_slant_range_and_stops_at_max_range():
    spec = UsblSpec(position=(0.0, 0.0, 0.0), noise=0.01, max_range=500.0)
    g = rng(11)
    for rho in (50.0, 400.0):
        p = np.array([0.6, 0.0, 0.8]) * rho
        out = [navsensors.usbl_fix(spec, 0, p, 0.0, g) for _ in range(N // 4)]
        assert all(f.position is not None for f in out)
        errors = np.array([f.position - p for f in out])
        assert abs(errors.mean(axis=0)).max() < 4 * 0.01 * rho / math.sqrt(len(out))
        np.testing.assert_allclose(errors.std(axis=0), 0.01 * rho, rtol=4 / math.sqrt(N / 2))
        np.testing.assert_allclose(out[0].variance, (0.01 * rho) ** 2)
    far = [navsensors.usbl_fix(spec, 5, [0.0, 0.0, 501.0], 0.0, g) for _ in range(100)]
    assert all(f.position is None and f.t_measured_ns == 5 for f in far)
    np.testing.assert_array_equal(far[0].variance, np.zeros(3))


def test_usbl_fixes_are_lost_at_the_dropout_rate_and_draw_the_same_either_way():
    spec = UsblSpec(max_range=1000.0)
    g = rng(12)
    lost = [navsensors.usbl_fix(spec, 0, [10.0, 0.0, 0.0], 0.3, g).position is None
            for _ in range(N)]
    assert np.mean(lost) == pytest.approx(0.3, abs=4 * math.sqrt(0.3 * 0.7 / N))
    a, b = rng(13), rng(13)
    navsensors.usbl_fix(spec, 0, [2000.0, 0.0, 0.0], 0.0, a)      # out of range: no fix
    navsensors.usbl_fix(spec, 0, [10.0, 0.0, 0.0], 0.0, b)
    assert a.random() == b.random()                               # the streams stay aligned


def test_the_body_acceleration_is_the_last_step_s_finite_difference():
    np.testing.assert_array_equal(navsensors.body_acceleration([1.0, 0, 0, 0], None, DT),
                                  np.zeros(3))
    np.testing.assert_allclose(navsensors.body_acceleration([1.2, -0.1, 0.3, 9.0],
                                                            [1.0, 0.0, 0.3, 0.0], DT),
                               [2.0, -1.0, 0.0])


# --------------------------------------------------------------------------- the vehicle

CURRENT = CurrentParams(mean=(0.1, 0.0, 0.0), sigma=(0.05, 0.05, 0.01))
def test_a_station_range_is_the_slant_range_at_the_assumed_sound_speed():
    spec = UsblSpec(position=(100.0, 0.0, 0.0), max_range=500.0)
    g = rng(14)
    p = np.array([100.0, 300.0, 400.0])                            # 500 m below and across
    r = navsensors.station_range(spec, 7, p, 1.0, 0.0, g)
    assert r.t_sent_ns == 7 and r.range == pytest.approx(500.0, abs=1e-4)
    assert r.range == float(np.float32(r.range))                   # as sensor_msgs/Range has it
    slow = navsensors.station_range(spec, 7, p, 1480.0 / 1500.0, 0.0, g)
    assert slow.range == pytest.approx(500.0 * 1480.0 / 1500.0, abs=1e-4)   # the speed error
    assert navsensors.station_range(spec, 7, p * 1.01, 1.0, 0.0, g).range is None  # too far
    lost = [navsensors.station_range(spec, 0, p, 1.0, 0.3, g).range is None for _ in range(N)]
    assert np.mean(lost) == pytest.approx(0.3, abs=4 * math.sqrt(0.3 * 0.7 / N))
    a, b = rng(15), rng(15)
    navsensors.station_range(spec, 0, p * 2, 1.0, 0.0, a)           # nothing heard
    navsensors.station_range(spec, 0, p, 1.0, 0.0, b)
    assert a.random() == b.random()                                # one uniform either way


NAV = NavigationSpec(model=NavModel.INS_DVL, seabed=100.0,
                     usbl=UsblSpec(position=(0.0, 0.0, 0.0), period=1.0, max_range=300.0),
                     dvl=DvlSpec(rate=5.0, bottom_range=90.0), depth=DepthSpec(rate=2.0))
TAU = (200.0, 0.0, 0.0, 20.0)


def config(**changes) -> VehicleConfig:
    base = VehicleConfig(dt=DT, initial_pose=(0.0, 0.0, 20.0, 0.0), current=CURRENT, seed=4)
    return replace(base, **changes)


def fly(vehicle: Vehicle, steps: int) -> list:
    out = []
    for _ in range(steps):
        out.append((vehicle.k, vehicle.sensors()))
        vehicle.step(TAU)
    return out


def test_a_vehicle_on_the_truth_draws_exactly_what_it_drew_before():
    plain, truth, sensing = (Vehicle(config()),
                             Vehicle(config(navigation=NavigationSpec())),
                             Vehicle(config(navigation=NAV)))
    assert truth.navigation is None and plain.navigation is None
    assert fly(truth, 3)[0][1].imu is None
    fly(plain, 3)
    fly(sensing, 3)
    for _ in range(40):
        sensing.sensors()
        for v in (plain, truth, sensing):
            v.step(TAU)
    # the same current's stream: the same state, bit for bit, whatever the sensors drew
    np.testing.assert_array_equal(plain.eta, truth.eta)
    np.testing.assert_array_equal(plain.eta, sensing.eta)
    assert plain.current.velocity == sensing.current.velocity


def test_the_sensors_draw_on_streams_of_their_own_apart_from_the_sonar_s():
    assert np.random.SeedSequence(4).spawn(1)[0].spawn_key == \
        np.random.SeedSequence(4).spawn(3)[0].spawn_key
    world = World((Obstacle(radius=10.0, center=(60.0, 0.0, 20.0)),))
    sonar_only = Vehicle(config(world=world, sonar=SonarSpec()))
    both = Vehicle(config(world=world, sonar=SonarSpec(), navigation=NAV))
    for _ in range(11):
        a, b = sonar_only.ping(), both.ping()
        both.sensors()
        if a is not None:
            np.testing.assert_array_equal(a.returns, b.returns)
        sonar_only.step(TAU)
        both.step(TAU)


def test_readings_come_on_their_schedules_and_fixes_late_by_the_latency():
    v = Vehicle(config(navigation=NAV, water_sound_speed=1500.0))
    assert (v.imu_every, v.dvl_every, v.depth_every, v.usbl_every, v.usbl_latency) == \
        (1, 2, 5, 10, 2)                              # 300 m at 1500 m/s: 0.2 s = 2 steps
    got = fly(v, 45)
    assert [k for k, r in got if r.imu is not None] == list(range(45))
    assert [k for k, r in got if r.dvl is not None] == list(range(0, 45, 2))
    assert [k for k, r in got if r.depth is not None] == list(range(0, 45, 5))
    fixes = [(k, r.fix) for k, r in got if r.fix is not None]
    assert [k for k, _ in fixes] == [12, 22, 32, 42]
    assert [f.t_measured_ns for _, f in fixes] == [m * 100_000_000 for m in (10, 20, 30, 40)]
    for k, r in got:
        for reading in (r.imu, r.dvl, r.depth):
            assert reading is None or reading.t_ns == k * 100_000_000
    assert v.sensors() is v.sensors()                 # one draw per step
    no_usbl = fly(Vehicle(config(navigation=replace(NAV, fixes=()))), 25)
    assert all(r.fix is None and r.station is None for _, r in no_usbl)
    assert all(r.station is None for _, r in got)                  # no ranging: no range


def test_with_ranging_the_station_range_comes_with_each_fix_from_its_own_stream():
    both = Vehicle(config(navigation=replace(NAV, fixes=('usbl', 'ranging'))))
    usbl = Vehicle(config(navigation=NAV))
    ranging = Vehicle(config(navigation=replace(NAV, fixes=('ranging',))))
    positions = {}
    for _ in range(45):
        positions[both.k] = both.eta[:3].copy()
        a, b, c = both.sensors(), usbl.sensors(), ranging.sensors()
        assert (a.fix is None) == (b.fix is None) and c.fix is None
        if a.fix is not None:                       # the USBL's draws are untouched by ranging
            np.testing.assert_array_equal(a.fix.position, b.fix.position)
        if a.station is not None:
            assert both.k in (12, 22, 32, 42) and c.station == a.station
            m = a.station.t_sent_ns // 100_000_000
            d = float(np.linalg.norm(positions[m] - np.array(NAV.usbl.position)))
            assert a.station.range == pytest.approx(d, abs=1e-4)     # where it was when sent
        else:
            assert both.k not in (12, 22, 32, 42)
        for v in (both, usbl, ranging):
            v.step(TAU)


def test_a_fix_is_measured_where_the_vehicle_was_at_the_measurement_step():
    spec = replace(NAV, usbl=replace(NAV.usbl, noise=0.0))
    v = Vehicle(config(navigation=spec))
    positions, fixes = {}, []
    for _ in range(25):
        positions[v.k] = v.eta[:3].copy()
        r = v.sensors()
        if r.fix is not None:
            fixes.append(r.fix)
        v.step(TAU)
    assert len(fixes) == 2
    for f in fixes:
        m = f.t_measured_ns // 100_000_000
        np.testing.assert_array_equal(f.position, positions[m])
        assert not np.array_equal(f.position, positions[m + 2])     # it moved meanwhile


def test_the_imu_sees_the_vehicle_s_acceleration_and_the_dvl_its_velocity():
    quiet = replace(NAV, imu=ImuSpec(heading_noise=0.0, heading_bias=0.0, gyro_noise=0.0,
                                     gyro_bias=0.0, accel_noise=0.0, accel_bias=0.0),
                    dvl=DvlSpec(noise=0.0, scale_error=0.0, bottom_range=90.0))
    v = Vehicle(config(navigation=quiet))
    first = v.sensors()
    np.testing.assert_array_equal(first.imu.accel, np.zeros(3))      # step 0: no difference
    for _ in range(5):
        before = v.nu.copy()
        v.step(TAU)
    r = v.sensors()
    np.testing.assert_allclose(r.imu.accel, (v.nu[:3] - before[:3]) / DT)
    assert r.imu.yaw == pytest.approx(v.eta[3]) and r.imu.rate == pytest.approx(v.nu[3])
    v.step(TAU)
    r = v.sensors()
    assert r.dvl.bottom_lock                          # 20 m deep over a 100 m seabed
    np.testing.assert_allclose(r.dvl.velocity, v.nu[:3])


def test_the_same_seed_gives_the_same_readings_and_another_seed_others():
    a, b, c = (Vehicle(config(navigation=NAV)), Vehicle(config(navigation=NAV)),
               Vehicle(config(navigation=NAV, seed=5)))
    ra, rb, rc = fly(a, 15), fly(b, 15), fly(c, 15)
    assert [r.imu.yaw for _, r in ra] == [r.imu.yaw for _, r in rb]
    np.testing.assert_array_equal(ra[12][1].fix.position, rb[12][1].fix.position)
    assert [r.imu.yaw for _, r in ra] != [r.imu.yaw for _, r in rc]


def test_the_simulator_parameters_configure_the_vehicle():
    params = navsensors.sim_parameters(NAV, 0.25, 1480.0)
    assert params['nav_usbl_dropout'] == 0.25 and params['nav_water_sound_speed'] == 1480.0
    cfg = VehicleConfig.from_parameters({
        'dt': DT, 'initial_pose': [0, 0, 0, 0], 'current_mean': [0, 0, 0],
        'current_sigma': [0, 0, 0], 'current_time_constant': 60.0, 'seed': 0,
        'plant': [1, 1, 1], 'thrust_fault_at': -1.0, 'thrust_fault_scale': 1.0,
        'lost_at': -1.0, **params})
    assert cfg.navigation == NAV and cfg.usbl_dropout == 0.25
    assert cfg.water_sound_speed == 1480.0
    with pytest.raises(Exception, match='nav_usbl_dropout'):
        config(navigation=NAV, usbl_dropout=1.5)
    with pytest.raises(Exception, match='nav_dvl_rate'):
        config(navigation=replace(NAV, dvl=DvlSpec(rate=4.0)))
