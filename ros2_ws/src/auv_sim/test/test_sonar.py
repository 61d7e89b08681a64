"""The sonar model (auv_sim.sonar): what is seen, where it is fitted, how often it errs, and that
a ping is a pure, vectorised function of its inputs and the generator's state."""

from dataclasses import replace

import numpy as np
import pytest

from auv_common.world import Obstacle, World
from auv_sim import sonar
from auv_sim.current import CurrentParams
from auv_sim.sonar import FALSE_ALARM, SonarSpec, ping, rotation_from_yaw
from auv_sim.vehicle import Vehicle, VehicleConfig

SURE = SonarSpec(detection_probability=1.0, false_alarm_rate=0.0)
EXACT = replace(SURE, range_noise_m=0.0, bearing_noise_deg=0.0)
HERE = np.zeros(3)


def world(*centers, radius=10.0):
    return World(tuple(Obstacle(radius, center=c) for c in centers))


def shot(spec, w, *, t=0.0, p=HERE, yaw=0.0, seed=0, **kw):
    return ping(spec, w, t, p, rotation_from_yaw(yaw), np.random.default_rng(seed), **kw)


def test_a_sphere_ahead_at_60_m_is_seen_and_fitted_near_its_centre():
    # at yaw 90 deg, east (+y in map_ned) is straight ahead: x forward in the sonar frame
    w = world([100.0, 160.0, 50.0])
    errors = []
    for seed in range(50):
        r = shot(SURE, w, p=[100.0, 100.0, 50.0], yaw=np.pi / 2, seed=seed)
        assert r.source.tolist() == [0]
        errors.append(r.centers[0] - [60.0, 0.0, 0.0])
        assert abs(r.radii[0] - 10.0) < 3.0 and r.quality[0] == 1.0
        # every return on the near side of the sphere, within the noise
        gap = np.linalg.norm(r.returns - [60.0, 0.0, 0.0], axis=1) - 10.0
        assert len(r.returns) == sonar.RETURNS_PER_SPHERE and np.all(np.abs(gap) < 3.0)
        assert np.all(r.returns[:, 0] < 60.0)
    e = np.array(errors)
    # one return's noise: 0.5 m in range, 0.5 deg (0.52 m at 60 m) across
    assert np.all(np.abs(e.mean(axis=0)) < 0.3)
    assert np.sqrt(np.mean(e ** 2, axis=0)) == pytest.approx([0.5, 0.52, 0.52], rel=0.35)


@pytest.mark.parametrize(('center', 'why'), [
    ([-60.0, 0.0, 0.0], 'behind'),
    ([0.0, 60.0, 0.0], 'abeam, outside the 130 deg cone'),
    ([60.0, 0.0, 30.0], 'below the 20 deg cone'),
    ([135.0, 0.0, 0.0], 'near surface at 125 m, beyond range'),
])
def test_a_sphere_out_of_the_cone_or_range_is_not_seen(center, why):
    r = shot(SURE, world(center))
    assert len(r.centers) == 0 and len(r.returns) == 0, why


def test_the_near_surface_decides_the_range():
    # centre at 125 m, radius 10: the near surface at 115 m is within 120 m
    r = shot(SURE, world([125.0, 0.0, 0.0]))
    assert r.source.tolist() == [0]
    assert np.all(np.linalg.norm(r.returns, axis=1) <= 120.0 + 3.0)
    assert 0 < r.quality[0] < 1                     # the cap's rim is beyond range


def test_detection_probability_zero_gives_no_detections():
    spec = replace(SonarSpec(), detection_probability=0.0, false_alarm_rate=0.0)
    w = world([60.0, 0.0, 0.0], [80.0, 30.0, 0.0])
    for seed in range(100):
        r = shot(spec, w, seed=seed)
        assert len(r.centers) == len(r.radii) == len(r.quality) == len(r.source) == 0
        assert len(r.returns) > 0                   # the returns are there, undetected


def test_detections_follow_the_probability():
    spec = replace(SURE, detection_probability=0.9)
    hits = sum(len(shot(spec, world([60.0, 0.0, 0.0]), seed=s).centers) for s in range(2000))
    assert hits / 2000 == pytest.approx(0.9, abs=4 * np.sqrt(0.09 / 2000))


def test_false_alarms_follow_the_rate_and_stay_in_the_cone():
    spec = replace(SonarSpec(), false_alarm_rate=0.5)
    rng = np.random.default_rng(3)
    counts, all_c = [], []
    for k in range(4000):
        r = ping(spec, World(), 0.5 * k, HERE, np.eye(3), rng)
        counts.append(len(r.centers))
        assert np.all(r.source == FALSE_ALARM) and np.all(r.radii == sonar.FALSE_ALARM_RADIUS_M)
        assert np.all((r.quality >= 0) & (r.quality <= 1))
        all_c.append(r.centers)
    counts = np.array(counts)
    assert counts.mean() == pytest.approx(0.5, abs=4 * np.sqrt(0.5 / 4000))
    assert counts.var() == pytest.approx(0.5, rel=0.15)            # Poisson: var = mean
    c = np.concatenate(all_c)
    rho = np.linalg.norm(c, axis=1)
    az = np.degrees(np.arctan2(c[:, 1], c[:, 0]))
    el = np.degrees(np.arctan2(c[:, 2], np.hypot(c[:, 0], c[:, 1])))
    assert np.all(rho <= 120.0) and np.all(np.abs(az) <= 65.0) and np.all(np.abs(el) <= 10.0)


def test_the_vectorised_ping_equals_a_loop_over_spheres():
    centers = [[60.0, 0.0, 0.0], [-50.0, 0.0, 0.0], [90.0, 40.0, 5.0], [30.0, -20.0, 2.0],
               [200.0, 0.0, 0.0], [70.0, 0.0, 14.0]]
    whole = shot(EXACT, world(*centers, radius=6.0), p=[1.0, 2.0, 3.0], yaw=0.3)
    returns, found, fitted = [], [], []
    for i, c in enumerate(centers):
        one = shot(EXACT, world(c, radius=6.0), p=[1.0, 2.0, 3.0], yaw=0.3)
        returns.append(one.returns)
        found += [i] * len(one.centers)
        fitted.append(one.centers)
    assert len(whole.source) >= 3
    np.testing.assert_allclose(whole.returns, np.concatenate(returns), atol=1e-9)
    assert whole.source.tolist() == found
    np.testing.assert_allclose(whole.centers, np.concatenate(fitted), atol=1e-9)


def test_the_same_generator_state_gives_the_same_ping():
    spec = replace(SonarSpec(), false_alarm_rate=2.0)
    w = world([60.0, 0.0, 0.0], [80.0, 30.0, 0.0])
    a, b, c = (shot(spec, w, seed=s) for s in (11, 11, 12))
    for field in ('returns', 'centers', 'radii', 'quality', 'source'):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not np.array_equal(a.returns, c.returns)


def test_moving_and_pop_up_obstacles_are_seen_where_and_when_they_are():
    w = World((Obstacle(8.0, center=[0.0, 0.0, 0.0], velocity=[1.0, 0.0, 0.0]),
               Obstacle(8.0, center=[60.0, 20.0, 0.0], appear_at=100.0)))
    early = shot(EXACT, w, t=60.0)           # the drifter at 60 m ahead, no pop-up yet
    assert early.source.tolist() == [0]
    np.testing.assert_allclose(early.centers[0], [60.0, 0.0, 0.0], atol=1e-9)
    late = shot(EXACT, w, t=100.0)           # the drifter at 100 m, the pop-up there
    assert late.source.tolist() == [0, 1]
    np.testing.assert_allclose(late.centers, [[100.0, 0.0, 0.0], [60.0, 20.0, 0.0]], atol=1e-9)


def test_other_vehicles_are_small_spheres_with_their_own_source():
    r = shot(EXACT, World(), others=[[40.0, 0.0, 0.0], [-40.0, 0.0, 0.0], [50.0, 5.0, 0.0]])
    assert r.source.tolist() == [-1, -3]
    np.testing.assert_allclose(r.radii, sonar.HULL_RADIUS_M)


def test_a_vehicle_without_a_sonar_keeps_its_current_draws_and_one_with_pings_on_the_grid():
    current = CurrentParams(mean=(0.1, 0.0, 0.0), sigma=(0.05, 0.05, 0.01))
    base = VehicleConfig(dt=0.1, initial_pose=(0.0, 0.0, 20.0, 0.0), current=current, seed=4)
    with_sonar = replace(base, world=world([60.0, 0.0, 20.0]), sonar=SonarSpec())
    a, b = Vehicle(base), Vehicle(with_sonar)
    pinged = []
    for _ in range(12):
        assert a.ping() is None
        p = b.ping()
        if p is not None:
            pinged.append(b.k)
            assert p.t == pytest.approx(b.k * 0.1)
        a.step((100.0, 0.0, 0.0, 0.0))
        b.step((100.0, 0.0, 0.0, 0.0))
    np.testing.assert_array_equal(a.eta, b.eta)
    assert pinged == [0, 5, 10]


def test_the_sonar_frame_and_its_static_transform():
    assert sonar.sonar_frame('/auv1') == 'auv1/sonar'
    (t,) = sonar.static_transforms(['/auv1'])
    assert (t['parent'], t['child'], t['rotation']) == ('auv1/base_link_frd', 'auv1/sonar',
                                                        [0.0, 0.0, 0.0, 1.0])


def test_the_simulator_parameters_round_trip_the_spec():
    spec = SonarSpec(range_m=80.0, fov_deg=(90.0, 12.0), rate_hz=1.0)
    params = sonar.sim_parameters(spec, world([60.0, 0.0, 0.0]))
    assert SonarSpec.from_parameters(params) == spec
    assert SonarSpec.from_parameters({'sonar_range': 0.0}) is None
    cfg = VehicleConfig.from_parameters({
        'dt': 0.1, 'initial_pose': [0, 0, 0, 0], 'current_mean': [0, 0, 0],
        'current_sigma': [0, 0, 0], 'current_time_constant': 60.0, 'seed': 0,
        'plant': [1, 1, 1], 'thrust_fault_at': -1.0, 'thrust_fault_scale': 1.0,
        'lost_at': -1.0, **params})
    assert cfg.sonar == spec and len(cfg.world) == 1
