"""Topic level: ``auv-scene`` draws the path a vehicle flies after a re-plan, and names its
version.

The test plays the formation node of a sonar fleet of one: the start-up plan on
``/auv0/path``, odometry, then a switch to path version 2 (``/auv0/replan/events``) and the
path flown since (``/auv0/path/flown``). The whole scene drawn after them holds the flown path
in place of the plan and labels the vehicle with the version; a scene without a sonar does not
listen for either.
"""

from __future__ import annotations

import time

import pytest
from rostools import odom_msg, path_msg, spin_until
from test_bad_messages import Stand

pytestmark = pytest.mark.ros

NS = 1_000_000_000
PLAN = [[0.0, 0.0, 10.0], [200.0, 0.0, 10.0]]
FLOWN = [[0.0, 0.0, 10.0], [30.0, 12.0, 10.0], [60.0, 12.0, 10.0], [200.0, 0.0, 10.0]]


def events_msg(t_ns: int, version: int):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = t_ns // NS, t_ns % NS
    msg.status = [DiagnosticStatus(name='auv0', message='switched', values=[
        KeyValue(key='step', value='20'), KeyValue(key='version', value=str(version))])]
    return msg


def whole_scenes(scenes):
    """The whole scenes received (a DELETEALL first), oldest first."""
    return [m for m in scenes if m.markers and m.markers[0].action == 3]


def scene_process(processes, label, sonar_range):
    return processes.start('auv-scene', '--ros-args', '-p', 'vehicles:=[auv0]',
                           '-p', f'sonar_range:={sonar_range}', '-p', 'period:=0.5',
                           '-p', 'refresh:=1000.0', label=label)


def odometry(stand):
    """auv0's ground-truth odometry publisher, matched."""
    from nav_msgs.msg import Odometry

    odom = stand.pub(Odometry, '/auv0/ground_truth/odom')
    assert stand.matched(odom)
    return odom


def fly(stand, odom, from_s, until_s):
    """Odometry of auv0 every 0.5 s from ``from_s`` up to ``until_s``."""
    for i in range(round(from_s / 0.5), round(until_s / 0.5) + 1):
        odom.publish(odom_msg(i * NS // 2, (i * 0.75, 0.0, 10.0)))
        stand.until(lambda: False, 0.02)


@pytest.mark.parametrize('sonar_range', [120.0, 0.0], ids=['sonar', 'no-sonar'])
def test_the_scene_draws_the_flown_path_and_names_its_version(processes, ros_context,
                                                              sonar_range):
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Path
    from visualization_msgs.msg import MarkerArray

    stand = Stand(ros_context, f'stand_in_scene_{int(sonar_range)}', '/')
    scenes = []
    stand.sub(MarkerArray, '/scene', scenes.append, stand.qos.HISTORY)
    proc = scene_process(processes, f'scene{int(sonar_range)}', sonar_range)
    plan = stand.pub(Path, '/auv0/path', stand.qos.LATCHED)
    flown = stand.pub(Path, '/auv0/path/flown', stand.qos.LATCHED)
    events = stand.pub(DiagnosticArray, '/auv0/replan/events')
    assert stand.matched(plan)
    plan.publish(path_msg(PLAN, [0.0, 100.0]))
    odom = odometry(stand)
    fly(stand, odom, 0.0, 2.0)
    if sonar_range:
        assert stand.matched(flown) and stand.matched(events)
    else:                                  # nobody listens: nothing re-plans without a sonar
        assert not stand.until(lambda: flown.get_subscription_count() > 0, 2.0)
        assert events.get_subscription_count() == 0
    seen = len(whole_scenes(scenes))
    events.publish(events_msg(2 * NS, 2))
    flown.publish(path_msg(FLOWN, [0.0, 20.0, 40.0, 110.0]))
    assert spin_until(stand.ex, lambda: len(whole_scenes(scenes)) >= seen + (2 if sonar_range
                                                                                else 0), 10.0)
    want_labels = ['auv0 (path v2)'] if sonar_range else ['auv0']
    want_paths = [[tuple(p) for p in (FLOWN if sonar_range else PLAN)]]

    def drawn():
        last = whole_scenes(scenes)[-1]
        return ([m.text for m in last.markers if m.ns == 'labels'],
                [[(p.x, p.y, p.z) for p in m.points] for m in last.markers if m.ns == 'paths'])

    # the event and the path are two topics: on a loaded host one may reach the scene well
    # before the other, so fly on, a scene at a time, until both are drawn (or 10 wall s)
    t, deadline = 2.5, time.monotonic() + 10.0
    while drawn() != (want_labels, want_paths) and time.monotonic() < deadline:
        fly(stand, odom, t, t)
        stand.until(lambda: False, 0.1)
        t += 0.5
    assert drawn() == (want_labels, want_paths), drawn()
    assert proc.poll() is None and 'Traceback' not in processes.log(f'scene{int(sonar_range)}')
    stand.close()
