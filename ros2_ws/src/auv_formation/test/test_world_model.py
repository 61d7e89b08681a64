"""The world model: confirmation, a moving track's velocity, deletion, clutter, neighbours,
heard tracks, determinism; and track packets in frames within the budget."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_common.comms import KINDS, PACKET_BYTES, ChannelModel, frame_budget, frame_layout
from auv_formation import packets as pk
from auv_formation.config import FORMATION_PARAMETERS, world_settings
from auv_formation.errors import ConfigError
from auv_formation.world_model import (
    Track,
    TrackerParams,
    WorldModel,
    in_cone,
    track_body,
    yaw_rotation,
)

DT = 0.5                       # s between pings (2 Hz)
EYE = np.eye(3)
ORIGIN = np.zeros(3)


def body_of(points, position=ORIGIN, rotation=EYE):
    """Map points [m] in the sonar (body FRD) frame of a hull at ``position``."""
    return (np.asarray(points, float).reshape(-1, 3) - position) @ rotation


def feed(model, t, points, *, radius=5.0, position=ORIGIN, rotation=EYE, **kw):
    """One ping seeing map ``points`` (noise-free) from a hull at ``position``."""
    c = body_of(points, position, rotation)
    return model.ping(t, c, np.full(len(c), radius), np.ones(len(c)), position, rotation,
                      **kw)


def test_a_stationary_sphere_is_confirmed_after_m_of_n():
    model = WorldModel()
    target = [[60.0, 5.0, 2.0]]
    r0 = feed(model, 0.0, target)
    assert r0.born == (0,) and r0.confirmed == () and r0.assigned.tolist() == [0]
    assert not model.own()[0].confirmed
    r1 = feed(model, DT, [])                  # a miss: 1 of 2
    assert r1.confirmed == ()
    r2 = feed(model, 2 * DT, target)          # 2 of 3
    assert r2.confirmed == (0,) and r2.assigned.tolist() == [0]
    (tr,) = model.own()
    assert tr.confirmed and tr.hits == 2
    assert np.allclose(tr.center, target[0], atol=1e-6)


def test_a_tentative_track_seen_once_in_n_pings_is_dropped():
    model = WorldModel()
    feed(model, 0.0, [[60.0, 0.0, 0.0]])
    feed(model, DT, [])
    r = feed(model, 2 * DT, [])
    assert r.deleted == (0,) and len(model) == 0


def test_a_moving_sphere_s_velocity_converges():
    rng = np.random.default_rng(3)
    model = WorldModel()
    v = np.array([1.0, -0.8, 0.1])
    for i in range(40):
        t = i * DT
        p = np.array([80.0, 10.0, 0.0]) + v * t + rng.normal(0.0, 0.4, 3)
        feed(model, t, [p])
    (tr,) = model.own()
    assert tr.confirmed and tr.hits == 40
    assert np.linalg.norm(tr.velocity - v) < 0.15
    assert np.linalg.norm(tr.center - (np.array([80.0, 10.0, 0.0]) + v * 39 * DT)) < 1.0


def test_a_silent_track_is_deleted_inside_the_cone_and_after_a_time_outside():
    p = TrackerParams()
    model = WorldModel(p)
    for i in range(3):
        feed(model, i * DT, [[50.0, 0.0, 0.0]])
    assert model.own()[0].confirmed
    deleted = []
    for i in range(3, 3 + p.delete_misses):
        deleted += feed(model, i * DT, []).deleted
    assert deleted == [0] and len(model) == 0
    # outside the cone (behind the hull): no misses counted, gone after delete_after s
    model = WorldModel(p)
    for i in range(3):
        feed(model, i * DT, [[50.0, 0.0, 0.0]])
    turned = yaw_rotation(math.pi)               # the hull now faces away
    assert not in_cone(p, [[50.0, 0.0, 0.0]], ORIGIN, turned)[0]
    i, gone_at = 3, None
    while gone_at is None and i < 100:
        if feed(model, i * DT, [], rotation=turned).deleted:
            gone_at = i * DT
        i += 1
    assert gone_at is not None and gone_at - 2 * DT > p.delete_after
    assert gone_at - 2 * DT <= p.delete_after + DT


def test_clutter_at_the_default_rate_gives_few_confirmed_tracks():
    p = TrackerParams()
    rng = np.random.default_rng(11)
    model = WorldModel(p)
    confirmed = 0
    pings = 7200                                  # one hour at 2 Hz
    half_h, half_v = math.radians(65.0), math.radians(10.0)
    for i in range(pings):
        n = rng.poisson(0.05)
        r = p.sonar.range_m * rng.random(n)
        az = half_h * (2 * rng.random(n) - 1)
        el = half_v * (2 * rng.random(n) - 1)
        c = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az),
                      r * np.sin(el)], axis=1)
        res = model.ping(i * DT, c, np.ones(n), rng.random(n), ORIGIN, EYE)
        confirmed += len(res.confirmed)
    assert confirmed <= 1


def test_a_detection_at_a_neighbour_s_reported_position_is_dropped():
    model = WorldModel()
    neighbour = np.array([[40.0, 0.0, 0.0]])
    for i in range(4):
        res = feed(model, i * DT, [[40.5, 0.5, 0.0], [80.0, 20.0, 0.0]],
                   neighbours=neighbour, neighbour_ages=[0.2])
        assert res.assigned[0] == -1
    assert len(model) == 1 and np.allclose(model.own()[0].center, [80.0, 20.0, 0.0])
    # a report 2 s old widens the gate by 2.5 m/s x 2 s: 9 m off is still the neighbour,
    # 12 m off is an obstacle
    res = feed(model, 4 * DT, [[49.0, 0.0, 0.0], [28.0, 0.0, 0.0]], neighbours=neighbour,
               neighbour_ages=[2.0])
    assert res.assigned[0] == -1 and res.assigned[1] >= 0
    # a report older than neighbour_max_age places no neighbour
    res = feed(model, 5 * DT, [[40.5, 0.5, 0.0]], neighbours=neighbour, neighbour_ages=[11.0])
    assert res.assigned[0] >= 0


def test_heard_tracks_are_merged_marked_and_never_shared_again():
    model = WorldModel()
    # auv1 (index 1) reports a track at t = 1 s moving at 1 m/s in x
    model.hear(1, 1.0, [(7, 100.0, 0.0, 0.0, 1.0, 0.0, 0.0, 4.0, 200)])
    heard = [tr for tr in model.tracks(3.0) if tr.heard]
    assert len(heard) == 1 and heard[0].sender == 1 and heard[0].track_id == 7
    assert np.allclose(heard[0].center, [102.0, 0.0, 0.0])
    assert heard[0].quality == pytest.approx(200 / 255)
    assert model.shareable(3.0) == []                      # heard: never re-shared
    # an older word on the same track is ignored; a non-finite one is skipped
    model.hear(1, 0.5, [(7, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 4.0, 10)])
    model.hear(1, 2.0, [(8, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 4.0, 10)])
    assert [(tr.sender, tr.track_id) for tr in model.tracks(3.0) if tr.heard] == [(1, 7)]
    # the vehicle sees the same obstacle itself: its own confirmed track wins
    for i in range(3):
        t = 3.0 + i * DT
        feed(model, t, [[100.0 + (t - 1.0), 0.0, 0.0]], radius=4.0)
    tracks = model.tracks(4.0)
    assert [tr.heard for tr in tracks] == [False]
    assert [tr.track_id for tr in model.shareable(4.0)] == [0]
    # heard tracks are forgotten after heard_timeout
    assert model.heard(1.0 + model.params.heard_timeout + 0.1) == []


def test_same_inputs_give_the_same_tracks():
    def run():
        rng = np.random.default_rng(5)
        model = WorldModel()
        out = []
        for i in range(60):
            pts = [[70.0 + 0.5 * i * DT, -10.0, 1.0], [90.0, 30.0, -2.0]]
            pts += list(rng.uniform([0, -50, -5], [120, 50, 5], (rng.poisson(0.3), 3)))
            pts = np.asarray(pts) + rng.normal(0.0, 0.3, (len(pts), 3))
            res = feed(model, i * DT, pts)
            out.append((res.assigned.tolist(), res.born, res.confirmed, res.deleted))
        return out, [(tr.track_id, tr.center.tolist(), tr.velocity.tolist(), tr.radius)
                     for tr in model.own()]

    assert run() == run()


def test_detections_are_placed_with_the_believed_pose():
    model = WorldModel()
    pos = np.array([10.0, 20.0, 30.0])
    R = yaw_rotation(math.pi / 2)                 # facing east: body x is map y
    model.ping(0.0, [[50.0, 0.0, 0.0]], [3.0], [1.0], pos, R)
    assert np.allclose(model.own()[0].center, [10.0, 70.0, 30.0])


def test_non_finite_detections_are_dropped():
    model = WorldModel()
    res = model.ping(0.0, [[math.nan, 0.0, 0.0], [50.0, 0.0, 0.0]], [1.0, 1.0], [1.0, 1.0],
                     ORIGIN, EYE)
    assert res.assigned.tolist() == [-2, 0] and len(model) == 1


def test_a_ping_not_after_the_last_is_refused():
    model = WorldModel()
    feed(model, 1.0, [])
    with pytest.raises(ValueError, match='not after'):
        feed(model, 1.0, [])


def test_tracker_params_refuse_bad_values_by_name():
    with pytest.raises(ConfigError, match='confirm_hits'):
        TrackerParams(confirm_hits=4, confirm_window=3)
    with pytest.raises(ConfigError, match='gate'):
        TrackerParams(gate=0.0)


def test_world_settings_follow_the_sonar_parameters():
    values = {k: p.default for k, p in FORMATION_PARAMETERS.items()}
    assert world_settings(values, 0.1) is None                 # sonar_range 0: no sonar
    w = world_settings({**values, 'sonar_range': 100.0}, 0.1)
    assert w is not None and w.ping_steps == 5 and w.tracker.sonar.range_m == 100.0
    with pytest.raises(ConfigError, match='sonar_rate'):
        world_settings({**values, 'sonar_range': 100.0, 'sonar_rate': 3.0}, 0.1)
    with pytest.raises(ConfigError, match='track_confirm_hits'):
        world_settings({**values, 'sonar_range': 100.0, 'track_confirm_hits': 5}, 0.1)


# ---------------------------------------------------------------------------- frames

STATE = pk.Packet(2, 40, 12.5, 0.98, (1.0, 2.0, 3.0), 0)


def _track(i):
    return Track(i, np.array([10.0 * i, 1.0, 2.0]), np.array([0.5, -0.25, 0.0]), 3.0 + i,
                 0.5, True)


def test_a_frame_without_tracks_is_the_state_packet():
    filled = pk.fill_frame(STATE, [], 128)
    assert filled.data == pk.encode(STATE) and len(filled.data) == PACKET_BYTES
    assert filled.sent == () and filled.overflow == 0


def test_track_packets_round_trip_within_the_budget():
    bodies = [track_body(_track(i)) for i in range(5)]
    size = KINDS[pk.TRACK].size
    filled = pk.fill_frame(STATE, [(pk.TRACK, b) for b in bodies], 128)
    assert len(filled.data) <= 128
    n = (128 - PACKET_BYTES) // size
    assert filled.sent == tuple(range(n)) and filled.overflow == 5 - n
    assert filled.data[:PACKET_BYTES] == pk.encode(STATE)     # the state packet unchanged
    parts, problem = frame_layout(filled.data)
    assert problem == '' and [name for name, _ in parts] == ['state'] + ['track'] * n
    frame = pk.decode_frame(filled.data)
    assert frame.state == pk.decode(pk.encode(STATE))
    got = pk.tracks_of(frame)
    assert len(got) == n
    for b, g in zip(bodies[:n], got, strict=True):
        assert g[0] == b[0] and g[8] == b[8]
        assert np.allclose(g[1:8], b[1:8], atol=1e-5)
    # the acoustic slot at the defaults (50 bytes) has no room for one
    budget = frame_budget(ChannelModel.ACOUSTIC)
    assert budget < PACKET_BYTES + size
    tight = pk.fill_frame(STATE, [(pk.TRACK, bodies[0])], budget)
    assert tight.data == pk.encode(STATE) and tight.overflow == 1


def test_tracks_left_out_go_first_in_the_next_frame():
    model = WorldModel()
    for i in range(3):
        feed(model, i * DT, [[30.0 + 20.0 * j, 0.0, 0.0] for j in range(5)])
    offered = model.shareable(1.0)
    assert [tr.track_id for tr in offered] == [0, 1, 2, 3, 4]
    filled = pk.fill_frame(STATE, [(pk.TRACK, track_body(tr)) for tr in offered], 128)
    model.mark_sent([offered[i].track_id for i in filled.sent], 10)
    assert [tr.track_id for tr in model.shareable(1.0)][:2] == [3, 4]


def test_quality_is_sent_as_a_byte():
    tr = _track(1)
    assert track_body(tr)[8] == round(0.5 * 255)
