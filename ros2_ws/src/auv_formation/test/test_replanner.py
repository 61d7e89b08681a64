"""The re-planner's state machine: a blocked path is decided at a world-model update and flown
exactly a budget later, clear of the track; the leader's detour is repeated until every
neighbour confirms it and a follower applies it to its translate; no path means a hold until
the path clears; rogue detours are refused; the same inputs give the same bytes; with the
layers off nothing happens. And the reactive layer's override."""

import numpy as np
import pytest

from auv_common.detour import Detour, decode_detour, encode_detour
from auv_common.reference import Reference
from auv_common.replanspec import ReplanSpec
from auv_formation.config import FORMATION_PARAMETERS, replan_settings
from auv_formation.errors import ConfigError
from auv_formation.replanner import (
    Replanner,
    ReplannerConfig,
    onboard_chart,
    react,
    spliced,
    version_flags,
    version_of,
)
from auv_formation.smoothing import smooth_fleet
from auv_planner.replan import Tracks, remaining_path_blocked

L_MIN, DT, BLEND = 5.0, 0.1, 2.0
OFFSET = np.array([0.0, 20.0, 0.0])            # the follower's slot from the leader's
SPEC = ReplanSpec(replan_enabled=True, reactive_enabled=True)
B = SPEC.budget_steps(DT)


def chart(lower=(-100, -200, 0), upper=(600, 200, 100)):
    return onboard_chart(lower, upper, L_MIN, np.zeros((0, 3)), np.zeros(0))


def fleet():
    leader = (np.array([[0, 0, 10.0], [300, 0, 10.0]]), np.array([0.0, 200.0]))
    follower = (leader[0] + OFFSET, leader[1])
    curves, _ = smooth_fleet([leader, follower], np.zeros((0, 3)), np.zeros(0),
                             safety_distance=L_MIN, blend_time=BLEND)
    return {0: curves[0], 1: curves[1]}


def replanner(index, *, scenario=None, spec=SPEC, seed=7):
    cfg = ReplannerConfig(index, (1 - index,), spec, DT, seed, scenario or chart(), 1.3, BLEND,
                          0.01)
    return Replanner(cfg, fleet())


def rock(t=5.0, x=60.0, radius=6.0, y=0.0):
    """A still track on the leader's path at x [m]."""
    return Tracks(t, [[x, y, 10.0]], [[0.0, 0.0, 0.0]], [radius])


def fly(r, k0, k1, theta0, tracks=None):
    """Steps k0..k1-1 at theta advancing 1 per second; the decisions by step."""
    return {k: r.step(k, theta0 + DT * (k - k0), tracks if k == k0 else None)
            for k in range(k0, k1)}


def clearance(path, tracks, theta, t):
    """Smallest clearance [m] of the smoothed path, from theta on, to still tracks."""
    th = np.linspace(theta, path.theta_end, 4000)
    pos = path.sample(th)[0]
    d = np.linalg.norm(pos[:, None] - tracks.centers[None], axis=-1) - tracks.radii
    return float(d.min())


def test_a_blocked_path_is_decided_at_the_update_and_flown_a_budget_later_clear_of_the_track():
    r = replanner(0)
    old = r.own
    steps = fly(r, 50, 50 + B + 1, 3.0, rock())
    decided = [e for e in steps[50].events if e.what == 'decided']
    assert decided and decided[0].detour is not None and 'blocks the path' in decided[0].reason
    assert all(steps[k].paths is None and not steps[k].events for k in range(51, 50 + B))
    switch = steps[50 + B]
    assert switch.paths is not None and [e.what for e in switch.events] == ['switched']
    assert r.version == 1 and version_flags(r.version) == 0x10
    new = switch.paths[0]
    # nothing changes where the reference may be before the splice's corner blend
    d = switch.events[0].detour
    th = np.linspace(3.0, d.theta_from - BLEND, 200)
    assert np.allclose(new.sample(th)[0], old.sample(th)[0], rtol=0, atol=1e-9)
    assert d.theta_from >= 3.0 + B * DT * 1.3 + BLEND - 0.01
    # the rest is clear of the track by l_min, on the polyline and on the smoothed curve
    theta = 3.0 + DT * B
    t = 5.0 + DT * B
    assert remaining_path_blocked(new.points, new.times - theta + t, t, rock(), L_MIN) is None
    assert remaining_path_blocked(old.points, old.times - theta + t, t, rock(), L_MIN)
    assert clearance(new, rock(), theta, t) >= L_MIN
    # the follower's path moved the same way: still the translate
    assert np.allclose(switch.paths[1].points - new.points, OFFSET)
    assert np.array_equal(switch.paths[1].times, new.times)


def test_the_same_inputs_give_the_same_detour_bytes_and_another_seed_another():
    bodies = []
    for seed in (7, 7, 8):
        r = replanner(0, seed=seed)
        fly(r, 50, 50 + B + 1, 3.0, rock())
        bodies.append(r.last_body)
    assert bodies[0] is not None and len(bodies[0]) == 25
    assert bodies[0] == bodies[1]
    assert bodies[2] != bodies[0]


def test_the_detour_is_repeated_until_every_neighbour_confirms_and_a_follower_applies_it():
    lead, follow = replanner(0), replanner(1)
    assert lead.to_send() == []                          # nothing to tell yet
    fly(lead, 50, 50 + B + 1, 3.0, rock())
    body = lead.to_send()
    assert body == [lead.last_body]
    assert lead.to_send() == body                        # still unconfirmed: again
    # the follower hears it (with the leader's flags), applies it at its next step
    assert follow.hear(0, version_flags(lead.version), body) == []
    k = 50 + B + 1
    dec = follow.step(k, 3.0 + DT * (B + 1), None)
    assert dec.paths is not None and follow.version == 1
    assert [e.what for e in dec.events] == ['applied']
    assert np.allclose(dec.paths[1].points - lead.own.points, OFFSET)
    assert np.array_equal(dec.paths[1].times, lead.own.times)
    # the same detour again changes nothing; the follower confirms in its flags
    assert follow.hear(0, version_flags(1), body) == []
    assert follow.step(k + 1, 3.0 + DT * (B + 2), None).paths is None
    assert lead.hear(1, 0, []) == [] and lead.to_send() == body      # still version 0
    lead.hear(1, version_flags(follow.version) | 1, [])              # holding bit beside
    assert lead.to_send() == []


def test_a_follower_whose_translate_is_blocked_replans_its_own_and_keeps_the_fleets_theta():
    follow = replanner(1)
    rock_y = rock(y=OFFSET[1])                           # on the follower's path only
    steps = fly(follow, 50, 50 + B + 1, 3.0, rock_y)
    assert [e.what for e in steps[50].events] == ['decided']
    switch = steps[50 + B]
    assert switch.paths is not None and follow.version == 0     # own: not a fleet version
    own, d = switch.paths[1], switch.events[0].detour
    assert d.rejoin == pytest.approx(d.theta_to)                # rejoins on time
    assert own.times[-1] == pytest.approx(fleet()[1].times[-1])
    assert np.array_equal(switch.paths[0].points, fleet()[0].points)   # the leader's as was
    assert clearance(own, rock_y, 3.0 + DT * B, 5.0 + DT * B) >= L_MIN
    assert follow.to_send() == []                               # an own change is not told


def test_no_path_holds_says_so_and_tries_again_at_the_next_update():
    # a box too narrow to pass a big sphere: no detour exists
    r = replanner(0, scenario=chart(lower=(-100, -8, 8), upper=(600, 8, 12)))
    big = rock(radius=7.0)
    steps = fly(r, 50, 50 + B + 1, 3.0, big)
    assert 'no path found' in steps[50].events[0].reason
    hold = steps[50 + B]
    assert hold.holding and [e.what for e in hold.events] == ['no-path']
    assert hold.events[0].detour is None and hold.paths is None and r.version == 0
    assert r.step(50 + B + 1, 3.0 + DT * B, None).holding        # between updates: still
    # the next update still blocked: a new decision, the hold kept meanwhile
    again = r.step(50 + B + 2, 3.0 + DT * B, big)
    assert again.holding and [e.what for e in again.events] == ['decided']
    # once the track has gone, the next update after the switch clears the hold
    k = 50 + 2 * B + 2
    assert r.step(k, 3.0 + DT * B, None).holding
    gone = Tracks(5.0, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    clear = r.step(k + 1, 3.0 + DT * B, gone)
    assert not clear.holding and [e.what for e in clear.events] == ['cleared']


def test_rogue_and_stale_detours_are_refused_or_ignored():
    follow = replanner(1)
    assert 'a body is 25 bytes' in follow.hear(0, 0, [b'\x11' * 10])[0]
    bad_version = bytes([0x21]) + encode_detour(Detour(1, 10, 20, 25, [[1, 2, 3]], [15]))[1:]
    assert 'layout version 2' in follow.hear(0, 0, [bad_version])[0]
    beyond = encode_detour(Detour(1, 300, 400, 410, [[1, 2, 3]], [350]))
    assert 'not within the path' in follow.hear(0, 0, [beyond])[0]
    stale = encode_detour(Detour(3, 10, 20, 25, [[1, 2, 3]], [15]))    # not version + 1
    assert follow.hear(0, 0, [stale]) == []
    dec = follow.step(1, -2.0, None)
    assert dec.paths is None and follow.version == 0 and not dec.events


def test_with_the_layers_off_nothing_ever_happens():
    r = replanner(0, spec=ReplanSpec())
    steps = fly(r, 50, 50 + B + 1, 3.0, rock())
    assert all(d.paths is None and not d.events and not d.holding for d in steps.values())
    assert r.to_send() == [] and r.version == 0 and version_flags(0) == 0


def test_the_version_travels_in_the_high_nibble_of_the_flags():
    assert version_of(version_flags(5) | 3) == 5
    assert version_flags(17) == version_flags(1)


def test_a_splice_keeps_the_path_before_it_and_bounds_the_new_corners():
    path = fleet()[0]
    d = decode_detour(encode_detour(Detour(1, 20.0, 60.0, 62.0, [[20, -15, 0]], [40.0])))
    new = spliced(path, d, blend_time=BLEND, min_blend=0.01, margin=1.0)
    th = np.linspace(path.theta_start, 20.0 - BLEND, 300)
    assert np.allclose(new.sample(th)[0], path.sample(th)[0], rtol=0, atol=1e-9)
    corner = new.evaluate(40.0).position
    assert np.linalg.norm(np.subtract(corner, [50.0, -15.0, 10.0])) <= 0.5 + 1e-9
    assert new.times[-1] == pytest.approx(path.times[-1] + 2.0)


def test_the_reactive_layer_steers_off_a_head_on_track_and_leaves_a_clear_one_alone():
    ref = Reference((0.0, 0.0, 10.0, 0.0), (1.5, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
    kw = dict(spec=SPEC, l_min=L_MIN, latency_s=0.2, dt=DT)
    head_on = react([0, 0, 10], ref, [1.5, 0, 0], [[20, 0, 10]], [[-1.0, 0, 0]], [2.0], **kw)
    assert head_on.active and head_on.free
    v = np.array(head_on.reference.velocity[:3])
    assert abs(v[1]) > 0.1                                    # it turned
    assert head_on.reference.pose[:3] == pytest.approx(tuple(np.array([0, 0, 10]) + v * DT))
    far = react([0, 0, 10], ref, [1.5, 0, 0], [[20, 60, 10]], [[-1.0, 0, 0]], [2.0], **kw)
    assert not far.active and far.reference is ref
    off = react([0, 0, 10], ref, [1.5, 0, 0], [[20, 0, 10]], [[-1.0, 0, 0]], [2.0],
                **{**kw, 'spec': ReplanSpec(replan_enabled=True)})
    assert not off.active


def test_bad_parameters_name_the_parameter():
    values = {k: p.default for k, p in FORMATION_PARAMETERS.items()}
    assert not replan_settings(values, DT).active
    for key, value, text in (('replan_budget', 0.25, 'whole number of steps'),
                             ('seed', -1, 'integer >= 0'),
                             ('bounds', [0.0, 0.0, 0.0, 1.0, -1.0, 1.0], 'six finite'),
                             ('reactive_headings', 2, r'integer in \[4, 360\]')):
        with pytest.raises(ConfigError, match=text) as exc:
            replan_settings({**values, 'replan_enabled': True, key: value}, DT)
        assert exc.value.key == key


def test_a_detour_travels_as_a_path_change_packet_before_the_tracks_in_an_acoustic_slot():
    from auv_common import comms
    from auv_common.detour import DETOUR
    from auv_formation import packets as pk

    body = encode_detour(Detour(1, 10.0, 20.0, 25.0, [[1.0, -2.0, 0.5]], [15.0]))
    budget = comms.frame_budget(comms.ChannelModel.ACOUSTIC)
    state = pk.Packet(0, 7, 3.0, 1.0, (1.0, 2.0, 3.0), version_flags(1))
    track = (pk.TRACK, (3, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 4.0, 200))
    filled = pk.fill_frame(state, [track, (2, DETOUR.unpack(body))], budget)
    assert filled.sent == (1,) and filled.overflow == 1 and len(filled.data) == budget == 50
    frame = pk.decode_frame(filled.data)
    assert frame.problem == '' and version_of(frame.state.flags) == 1
    ((code, fields),) = frame.packets
    assert code == 2 and DETOUR.pack(*fields) == body
