"""In-lockstep re-planning: the space-time block check is exact, a re-plan clears the chart and
the tracks and is the same bytes for the same seed, and the detour packet fits a frame,
round-trips and splices into a path with theta continuous."""

import numpy as np
import pytest

from auv_common import comms
from auv_common.errors import InputError
from auv_planner.planner import PlannerConfigError
from auv_planner.replan import (
    DETOUR,
    VIA_SLOTS,
    Detour,
    ReplanConfig,
    ReplanStatus,
    SpaceTimeCost,
    Tracks,
    apply_detour,
    decode_detour,
    encode_detour,
    remaining_path_blocked,
    replan_path,
    to_detour,
)
from auv_planner.scenario import Scenario

L_MIN = 5.0
SPEED = 1.5


def scenario(centers=(), radii=()):
    return Scenario('replan', np.zeros(3), np.full(3, 500.0), L_MIN,
                    np.asarray(centers, dtype=float).reshape(-1, 3),
                    np.asarray(radii, dtype=float))


def line(start, goal, n=5, t0=0.0, speed=SPEED):
    """A straight path of n points and its nominal times."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    s = np.linspace(0.0, 1.0, n)
    return start + s[:, None] * (goal - start), t0 + s * np.linalg.norm(goal - start) / speed


def one(center, velocity, radius, t=0.0):
    return Tracks(t, [center], [velocity], [radius])


# --------------------------------------------------------------------------- blocked


def test_a_crossing_track_blocks_where_the_distance_first_falls_below_the_reach():
    # vehicle at (t, 0, 0) at 1 m/s; track at (50, t - 50, 0): distance sqrt(2) |t - 50|
    points, times = line([0, 0, 0], [100, 0, 0], n=5, speed=1.0)
    b = remaining_path_blocked(points, times, 0.0, one([50, -50, 0], [0, 1, 0], 5.0), L_MIN)
    assert b is not None
    assert b.time == pytest.approx(50 - 10 / np.sqrt(2)) and b.segment == 1 and b.track == 0


def test_the_check_is_in_space_and_time_not_against_where_tracks_are_now():
    points, times = line([0, 0, 0], [100, 0, 0], n=3, speed=1.0)
    # on the path now, gone by the time the vehicle gets there
    gone = one([50, 0, 0], [0, 2.0, 0], 5.0)
    # far now, on the path when the vehicle passes
    coming = one([50, -100, 0], [0, 2.0, 0], 5.0)
    assert remaining_path_blocked(points, times, 0.0, gone, L_MIN) is None
    b = remaining_path_blocked(points, times, 0.0, coming, L_MIN)
    assert b is not None and 40 < b.time < 50


def test_between_two_samples_the_check_is_exact():
    # one 300 m segment; a still sphere beside its middle at reach +- 1 cm
    points, times = line([0, 0, 0], [300, 0, 0], n=2)
    reach = L_MIN + 4.0
    near = one([150, reach - 0.01, 0], [0, 0, 0], 4.0)
    wide = one([150, reach + 0.01, 0], [0, 0, 0], 4.0)
    assert remaining_path_blocked(points, times, 0.0, near, L_MIN) is not None
    assert remaining_path_blocked(points, times, 0.0, wide, L_MIN) is None


def test_only_the_rest_of_the_path_within_the_horizon_is_checked():
    points, times = line([0, 0, 0], [100, 0, 0], n=5, speed=1.0)
    tracks = one([50, -50, 0], [0, 1, 0], 5.0)
    assert remaining_path_blocked(points, times, 60.0, tracks, L_MIN) is None   # past it
    assert remaining_path_blocked(points, times, 0.0, tracks, L_MIN, horizon=40.0) is None
    b = remaining_path_blocked(points, times, 30.0, tracks, L_MIN, horizon=20.0)
    assert b is not None and b.time == pytest.approx(50 - 10 / np.sqrt(2))
    # already inside at t_now: blocked now, on the segment being flown
    b = remaining_path_blocked(points, times, 48.0, tracks, L_MIN)
    assert b == (48.0, 1, 0)


def test_the_earliest_of_several_tracks_is_returned():
    points, times = line([0, 0, 0], [100, 0, 0], n=5, speed=1.0)
    tracks = Tracks(0.0, [[80, -80, 0], [30, -30, 0], [0, 300, 0]],
                    [[0, 1, 0], [0, 1, 0], [0, 0, 0]], [5.0, 5.0, 5.0])
    b = remaining_path_blocked(points, times, 0.0, tracks, L_MIN)
    assert b is not None and b.track == 1 and b.segment == 0   # 22.9 s, on 0..25 m
    assert remaining_path_blocked(points, times, 0.0, Tracks(0.0, np.empty((0, 3)),
                                  np.empty((0, 3)), []), L_MIN) is None


def test_tracks_from_world_model_like_objects_and_bad_tracks():
    class T:
        def __init__(self, c, v, r):
            self.center, self.velocity, self.radius = np.array(c), np.array(v), r

    tr = Tracks.of(3.0, [T([1, 2, 3], [0, 1, 0], 4.0), T([5, 6, 7], [1, 0, 0], 2.0)])
    assert len(tr) == 2 and tr.time == 3.0
    np.testing.assert_array_equal(tr.centers_at(5.0), [[1, 4, 3], [7, 6, 7]])
    with pytest.raises(ValueError, match='radii'):
        Tracks(0.0, [[0, 0, 0]], [[0, 0, 0]], [0.0])
    with pytest.raises(ValueError, match='must be'):
        Tracks(0.0, [[0, 0, 0]], [[0, 0, 0], [1, 1, 1]], [1.0])


# --------------------------------------------------------------------------- replan


def generated(i):
    """A re-plan case: a 120-200 m stretch, up to two static spheres near it, one to three
    tracks that cross it when the vehicle passes."""
    rng = np.random.default_rng(1000 + i)
    start = rng.uniform(100, 200, 3)
    d = rng.normal(size=3)
    d[2] *= 0.2
    d /= np.linalg.norm(d)
    length = rng.uniform(120, 200)
    goal = start + d * length
    centers, radii = [], []
    for _ in range(int(rng.integers(0, 3))):
        c = start + d * rng.uniform(0.3, 0.7) * length + rng.normal(0, 30, 3)
        r = rng.uniform(8, 15)
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) > r + 10:
            centers.append(c)
            radii.append(r)
    tc, tv, tr = [], [], []
    for _ in range(int(rng.integers(1, 4))):
        f = rng.uniform(0.3, 0.7)
        v = rng.normal(size=3)
        v[2] *= 0.1
        v *= rng.uniform(0.3, 2.5) / np.linalg.norm(v)
        tc.append(start + d * f * length - v * f * length / SPEED)
        tv.append(v)
        tr.append(rng.uniform(5, 12))
    return scenario(centers, radii), start, goal, Tracks(0.0, tc, tv, tr)


@pytest.mark.parametrize('i', range(20))
def test_a_generated_blocked_stretch_is_replanned_clear_of_chart_and_tracks(i):
    sc, start, goal, tracks = generated(i)
    warm, warm_t = line(start, goal, n=2)
    assert remaining_path_blocked(warm, warm_t, 0.0, tracks, L_MIN) is not None
    r = replan_path(sc, start, 0.0, goal, tracks, seed=(7, 1, i), speed=SPEED, warm=warm)
    margin = ReplanConfig().margin
    assert r.found and r.status is ReplanStatus.FOUND and r.clearance >= L_MIN + margin
    np.testing.assert_array_equal(r.points[0], start)
    np.testing.assert_array_equal(r.points[-1], goal)
    assert r.points.shape == (ReplanConfig().n_waypoints + 2, 3)
    seg = np.linalg.norm(np.diff(r.points, axis=0), axis=1)
    np.testing.assert_allclose(np.diff(r.times), seg / SPEED)
    assert r.times[0] == 0.0
    assert remaining_path_blocked(r.points, r.times, 0.0, tracks, L_MIN + margin) is None
    if sc.n_obstacles:
        assert sc.clearance(r.points).min() >= L_MIN + margin   # r.clearance: the segments'
    assert r.evaluations <= ReplanConfig().population * ReplanConfig().iterations


def test_the_same_seed_gives_the_same_bytes_and_another_step_another_path():
    sc, start, goal, tracks = generated(3)
    a = replan_path(sc, start, 12.5, goal, tracks, seed=(7, 2, 125), speed=SPEED)
    b = replan_path(sc, start, 12.5, goal, tracks, seed=(7, 2, 125), speed=SPEED)
    c = replan_path(sc, start, 12.5, goal, tracks, seed=(7, 2, 126), speed=SPEED)
    assert a.points.tobytes() == b.points.tobytes() and a.times.tobytes() == b.times.tobytes()
    assert a.points.tobytes() != c.points.tobytes()
    assert a.times[0] == 12.5


def test_a_leaders_detour_clears_for_the_follower_that_flies_its_translate():
    # a sphere just beside the leader's line in a 10 m thick layer (no room above or
    # below): the short way round is away from the follower, 16 m abeam, and takes the
    # follower's translate through the sphere (the control); planned with the translate,
    # the detour goes the other way, clear for both
    layer = Scenario('layer', np.array([0.0, 0.0, 10.0]), np.array([500.0, 500.0, 20.0]),
                     L_MIN, np.zeros((0, 3)), np.zeros(0))
    start, goal = np.array([100.0, 150, 15]), np.array([220.0, 150, 15])
    still, shift = one([160.0, 152.0, 15], [0, 0, 0], 6.0), np.array([0.0, 16.0, 0.0])
    assert remaining_path_blocked(np.array([start, goal]) + shift, np.array([0.0, 80.0]), 0.0,
                                  still, L_MIN) is None          # its own line was clear
    margin, blocked = ReplanConfig().margin, 0
    for i in range(6):
        fleet = replan_path(layer, start, 0.0, goal, still, seed=(3, 0, i), speed=SPEED,
                            translates=[shift])
        assert fleet.found and fleet.clearance >= L_MIN + margin, i
        assert remaining_path_blocked(fleet.points + shift, fleet.times, 0.0, still,
                                      L_MIN + margin) is None, i
        alone = replan_path(layer, start, 0.0, goal, still, seed=(3, 0, i), speed=SPEED)
        assert alone.found, i
        blocked += remaining_path_blocked(alone.points + shift, alone.times, 0.0, still,
                                          L_MIN) is not None
    assert blocked >= 4, blocked


def test_a_followers_own_detour_keeps_near_its_slot_when_told_it():
    # the slot dives 12 m over the stretch (the leader's detour, translated); a sphere sits
    # beside it: planned with the slot as anchor, the detour stays nearer it than one
    # planned without, and is as clear
    start, goal = np.array([100.0, 150, 30]), np.array([220.0, 150, 30])
    q = np.linspace(0.0, 1.0, 12)
    slot = start + q[:, None] * (goal - start) + np.outer(np.sin(np.pi * q), [0.0, 0.0, 12.0])
    still = one([160.0, 156.0, 42.0], [0, 0, 0], 4.0)
    margin = ReplanConfig().margin
    cost_of = SpaceTimeCost(scenario(), still, 0.0, SPEED, ReplanConfig(), anchor=slot)
    straight = SpaceTimeCost(scenario(), still, 0.0, SPEED, ReplanConfig(),
                             anchor=start + q[:, None] * (goal - start))
    line_w = np.array([[start, start + 0.25 * (goal - start), goal]])
    assert straight.deviation(line_w)[0] == pytest.approx(0.0, abs=1e-9)
    assert straight.deviation(line_w + [0.0, 3.0, 0.0])[0] == pytest.approx(3.0)
    near, far = [], []
    for i in range(6):
        kept = replan_path(scenario(), start, 0.0, goal, still, seed=(5, 1, i), speed=SPEED,
                           warm=slot, anchor=slot)
        free = replan_path(scenario(), start, 0.0, goal, still, seed=(5, 1, i), speed=SPEED,
                           warm=slot)
        assert kept.found and kept.clearance >= L_MIN + margin and free.found
        near.append(cost_of.deviation(kept.points[None])[0])
        far.append(cost_of.deviation(free.points[None])[0])
    assert max(near) < min(far) and np.median(near) < 0.8 * np.median(far), (near, far)


def test_a_goal_inside_a_track_is_not_found_and_says_so():
    start, goal = np.array([100.0, 100, 100]), np.array([250.0, 100, 100])
    parked = one(goal + [3, 0, 0], [0, 0, 0], 8.0)
    r = replan_path(scenario(), start, 0.0, goal, parked, seed=(1, 0, 0), speed=SPEED)
    assert not r.found and r.status is ReplanStatus.NOT_FOUND and r.clearance < L_MIN


def test_a_feasible_warm_path_is_kept_on_the_smallest_budget():
    start, goal = np.array([100.0, 100, 100]), np.array([260.0, 100, 100])
    wall = one([180, 100, 100], [0, 0, 0], 20.0)          # still, on the line
    warm = np.array([start, [150, 140, 100], [210, 140, 100], goal])
    tiny = ReplanConfig(population=4, iterations=2)
    r = replan_path(scenario(), start, 0.0, goal, wall, seed=(1, 0, 0), speed=SPEED,
                    warm=warm, config=tiny)
    assert r.found and r.evaluations <= 8


def test_a_bad_seed_or_setting_is_refused_naming_it():
    sc, start, goal, tracks = generated(0)
    for seed in ((1, 2), (1, -2, 3), (1.0, 2, 3)):
        with pytest.raises(ValueError, match='seed'):
            replan_path(sc, start, 0.0, goal, tracks, seed=seed, speed=SPEED)
    for bad in ({'algorithm': 'nope'}, {'population': 2}, {'spread': 0.0}, {'margin': -1},
                {'algorithm': 'ga', 'population': 21}):
        with pytest.raises(PlannerConfigError) as err:
            ReplanConfig(**bad)
        assert '\n' not in str(err.value)


# --------------------------------------------------------------------------- detour packet


def detour():
    return Detour(3, 100.0, 160.0, 171.2, [[5.0, 20.0, -1.5], [60.0, 22.5, 0.0]],
                  [114.0, 152.0])


def test_the_packet_is_25_bytes_and_fits_the_frames_beside_the_state_packet():
    assert DETOUR.size == len(encode_detour(detour())) == 25 and VIA_SLOTS == 2
    packet = 1 + DETOUR.size                                   # with its kind byte
    acoustic = comms.frame_budget(comms.ChannelModel.ACOUSTIC)
    fixed = comms.frame_budget(comms.ChannelModel.BERNOULLI)
    assert (acoustic, fixed) == (50, 128)
    assert (acoustic - comms.PACKET_BYTES) // packet == 1      # 2 via points per frame
    assert (fixed - comms.PACKET_BYTES) // packet == 4         # 8 via points per frame


def test_the_packet_round_trips_to_a_centisecond_and_a_decimetre_and_then_exactly():
    d = detour()
    back = decode_detour(encode_detour(d))
    assert (back.seq, back.version) == (3, 1)
    assert back.theta_from == 100.0 and back.theta_to == 160.0 and back.rejoin == 171.2
    np.testing.assert_allclose(back.offsets, d.offsets, atol=0.05)
    np.testing.assert_allclose(back.via_times, d.via_times, atol=0.005)
    assert encode_detour(back) == encode_detour(d)
    one_via = Detour(0, 5.0, 9.0, 9.5, [[1, 2, 3]], [7.0])
    assert len(decode_detour(encode_detour(one_via)).offsets) == 1
    none = decode_detour(encode_detour(Detour(15, 5.0, 9.0, 9.5, np.empty((0, 3)), [])))
    assert none.seq == 15 and none.offsets.shape == (0, 3)


def test_a_bad_packet_or_detour_is_refused():
    body = bytearray(encode_detour(detour()))
    with pytest.raises(InputError, match='25 bytes'):
        decode_detour(bytes(body[:-1]))
    wrong = bytearray(body)
    wrong[0] = (2 << 4) | 3
    with pytest.raises(InputError, match='version 2'):
        decode_detour(bytes(wrong))
    gap = bytearray(body)
    gap[15:17] = b'\x00\x00'                 # the first slot's time: unused before a used one
    with pytest.raises(InputError, match='unused'):
        decode_detour(bytes(gap))
    with pytest.raises(InputError):
        Detour(16, 100.0, 160.0, 171.0, [], [])
    with pytest.raises(InputError):
        Detour(0, 100.0, 90.0, 171.0, [], [])
    with pytest.raises(InputError):
        Detour(0, 100.0, 160.0, 171.0, [[0, 0, 0]], [180.0])
    with pytest.raises(InputError, match='does not fit'):
        encode_detour(Detour(0, 100.0, 900.0, 901.0, [], []))
    with pytest.raises(InputError, match='does not fit'):
        encode_detour(Detour(0, 100.0, 160.0, 171.0, [[4000.0, 0, 0]], [120.0]))


def test_a_detour_splices_in_with_theta_continuous_and_the_rest_shifted():
    points, times = line([0, 0, 50], [300, 0, 50], n=7, speed=1.5)
    d = decode_detour(encode_detour(detour()))
    p, t = apply_detour(points, times, d)
    assert np.all(np.diff(t) > 0)
    before, after = times < d.theta_from, times > d.theta_to
    k = int(before.sum())
    np.testing.assert_array_equal(p[:k], points[before])
    np.testing.assert_array_equal(t[:k], times[before])
    anchor = np.array([150.0, 0, 50])                      # 100 s at 1.5 m/s
    np.testing.assert_allclose(p[k], anchor)
    np.testing.assert_allclose(p[k + 1:k + 3], anchor + d.offsets)
    np.testing.assert_array_equal(t[k:k + 4], [d.theta_from, *d.via_times, d.rejoin])
    np.testing.assert_allclose(p[k + 3], [240.0, 0, 50])  # the old point at theta_to
    np.testing.assert_array_equal(p[k + 4:], points[after])
    np.testing.assert_allclose(t[k + 4:], times[after] + d.extra)
    assert d.extra == pytest.approx(11.2)
    # a translated path (a follower's) moves the same way
    q, u = apply_detour(points + [0, -30, 0], times, d)
    np.testing.assert_allclose(q, p + [0, -30, 0])
    np.testing.assert_array_equal(u, t)
    with pytest.raises(InputError, match='not within'):
        apply_detour(points[:3], times[:3], d)


def test_a_replan_travels_as_a_detour_and_the_spliced_path_is_clear():
    # the old path crosses a track's way; re-plan from theta 40 s to rejoin at theta 160 s
    points, times = line([100, 100, 100], [460, 100, 100], n=7, speed=SPEED)
    tracks = one([200, 47, 100], [0, 0.8, 0], 8.0)
    b = remaining_path_blocked(points, times, 0.0, tracks, L_MIN)
    assert b is not None and 40.0 < b.time < 160.0
    start, goal = (np.array([np.interp(th, times, points[:, i]) for i in range(3)])
                   for th in (40.0, 160.0))
    r = replan_path(scenario(), start, 40.0, goal, tracks, seed=(5, 0, 300), speed=SPEED)
    assert r.found
    d = decode_detour(encode_detour(to_detour(r, 160.0, seq=1)))
    p, t = apply_detour(points, times, d)
    # the margin covers the packet's rounding: the fleet's path keeps l_min
    assert remaining_path_blocked(p, t, 0.0, tracks, L_MIN) is None
    np.testing.assert_allclose(p[-1], points[-1])
    assert t[-1] == pytest.approx(times[-1] + d.extra)
