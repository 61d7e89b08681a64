"""Topic level: three formation nodes and the acoustic channel as real processes, the test
playing the vehicles.

The test publishes /obstacles and every /<ns>/path (latched), then runs the lockstep: it sends
odom(t_k), waits for every reference(t_k), and moves each stand-in vehicle exactly along its
reference (position + velocity * dt), except where a case says otherwise. The consensus
settings are the launcher's for this channel (a 3 s TDMA cycle): beta 0.29, max_lead 5.1 s,
age_limit 18 s.

* a slow vehicle (held by the test) makes the others wait, within a few acoustic cycles;
* the same with dropout 1 (the ablation): nobody hears it, nobody waits, the formation breaks;
* a hold on the leader (its own formation node stops it) stops the followers in their slots.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rostools import obstacles_msg, odom_msg, path_msg, spin_until

pytestmark = pytest.mark.ros

NAMES = ['auv0', 'auv1', 'auv2']
OFFSETS = np.array([[0.0, 0.0, 0.0], [-10.0, 10.0, 0.0], [-10.0, -10.0, 0.0]])
LEADER = np.array([[0.0, 0.0, 20.0], [120.0, 0.0, 20.0]])
SPEED = 1.5
DT = 0.1
DT_NS = 100_000_000
BLEND = 3.0
CYCLE = 3.0                       # s: three 1.0 s slots
GAINS = ['-p', 'beta:=0.294', '-p', 'max_lead:=5.1', '-p', 'age_limit:=18.0']
STALL = (200, 800)                # steps the test holds auv2 where it is (20 s to 80 s)


def fly(processes, ros_context, steps, *, dropout=0.0, holds=None, stall=None):
    """Run the lockstep for ``steps``: per step and vehicle, theta, the reference position, the
    reference speed and the (stand-in) vehicle's position."""
    rclpy, ctx = ros_context
    from nav_msgs.msg import Odometry, Path
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from visualization_msgs.msg import MarkerArray

    common = ['-p', f'vehicles:=[{",".join(NAMES)}]', '-p', 'dt:=0.1', '-p', 'range:=500.0',
              '-p', 'model:=acoustic']
    processes.start('auv-comms', '--ros-args', *common, '-p', f'dropout:={dropout}',
                    '-p', 'seed:=4', label='comms')
    for n in NAMES:
        extra = ['-p', f'holds:={holds}'] if holds and n == 'auv0' else []
        processes.start('auv-formation', '--ros-args', '-r', f'__ns:=/{n}', *common, *GAINS,
                        '-p', f'blend_time:={BLEND}', *extra, label=f'formation_{n}')

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    lockstep = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node = rclpy.create_node('stand_in_vehicles', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    refs = {n: {} for n in NAMES}

    def on_ref(n, msg):
        refs[n][msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = msg

    keep = [node.create_publisher(MarkerArray, '/obstacles', latched)]
    stamps = np.array([0.0, np.linalg.norm(LEADER[1] - LEADER[0]) / SPEED])
    for i, n in enumerate(NAMES):
        pub = node.create_publisher(Path, f'/{n}/path', latched)
        pub.publish(path_msg(LEADER + OFFSETS[i], stamps))
        keep.append(pub)
        node.create_subscription(MultiDOFJointTrajectory, f'/{n}/reference',
                                 lambda m, n=n: on_ref(n, m), lockstep)
    keep[0].publish(obstacles_msg())
    odom = {n: node.create_publisher(Odometry, f'/{n}/odom', lockstep) for n in NAMES}
    # the simulators' part: the truth, which the channel's physics reads (the same state)
    truth = {n: node.create_publisher(Odometry, f'/{n}/ground_truth/odom', lockstep)
             for n in NAMES}

    pos = {n: LEADER[0] + OFFSETS[i] for i, n in enumerate(NAMES)}
    theta = np.zeros((steps, len(NAMES)))
    where = np.zeros((steps, len(NAMES), 3))
    speed = np.zeros((steps, len(NAMES)))
    vehicle = np.zeros((steps, len(NAMES), 3))
    for k in range(steps):
        t_ns = k * DT_NS
        for n in NAMES:
            truth[n].publish(odom_msg(t_ns, pos[n]))
            odom[n].publish(odom_msg(t_ns, pos[n]))
        ok = spin_until(ex, lambda t_ns=t_ns: all(t_ns in refs[n] for n in NAMES), 20.0)
        assert ok, f'no reference at step {k}: ' + ' | '.join(
            processes.log(f'formation_{n}')[-400:] for n in NAMES)
        for i, n in enumerate(NAMES):
            vehicle[k, i] = pos[n]
            point = refs[n].pop(t_ns).points[0]
            p, v = point.transforms[0].translation, point.velocities[0].linear
            theta[k, i] = point.time_from_start.sec + point.time_from_start.nanosec * 1e-9
            where[k, i] = (p.x, p.y, p.z)
            speed[k, i] = math.hypot(v.x, v.y, v.z)
            if n == 'auv2' and stall and stall[0] <= k < stall[1]:
                continue                       # held where it is: a slow vehicle
            pos[n] = np.array([p.x + v.x * DT, p.y + v.y * DT, p.z + v.z * DT])
    node.destroy_node()
    return theta, where, speed, vehicle


def formation_error(where):
    """Per step, the largest distance of a follower from its slot off the leader [m]."""
    return np.max(np.linalg.norm(where[:, 1:] - where[:, :1] - OFFSETS[1:], axis=2), axis=1)


def test_the_others_wait_for_a_slow_vehicle_within_a_few_cycles(processes, ros_context):
    # 75 s after the stall: auv2 is back in its slot for good from about 142 s (within 0.5 m)
    steps = 1550
    theta, where, _, vehicle = fly(processes, ros_context, steps, stall=STALL)
    rate = np.diff(theta, axis=0) / DT
    # theta never runs backwards, never faster than theta_dot_max (1.3)
    assert np.all(rate >= -1e-9) and np.all(rate <= 1.3 + 1e-6)
    # before the stall the fleet keeps its slots
    assert np.all(formation_error(vehicle[:STALL[0]]) < 0.5)
    # the held vehicle's reference stops near it: lag_stop (4 m) plus a 0.3 m/s^2 stop
    gap = np.linalg.norm(where[STALL[0]:STALL[1], 2] - vehicle[STALL[0]:STALL[1], 2], axis=1)
    assert gap.max() < 4.0 + SPEED**2 / (2 * 0.3) + 0.5, gap.max()
    # the others slow down within three cycles of the stall and stop (braking at decel_max,
    # 0.08 m/s^2: 14 m from 1.5 m/s) ...
    k3 = STALL[0] + int(3 * CYCLE / DT)
    assert np.all(rate[k3, :2] < 0.9), rate[k3]
    assert np.all(rate[STALL[1] - 200:STALL[1], :2] < 1e-6)
    # ... so the formation holds around the held vehicle, and closes up once it goes on
    during = formation_error(vehicle[STALL[0]:STALL[1]])
    assert during.max() < 5.1 * SPEED + 1.5**2 / (2 * 0.08) + 2.0, during.max()
    assert np.all(formation_error(vehicle[-20:]) < 0.5), formation_error(vehicle[-20:]).max()
    # (the ablation below shows it is the channel that holds it: it breaks without)
    WITH_COMMS['stall max'] = during.max()


WITH_COMMS: dict[str, float] = {}


def test_without_communication_nobody_waits_and_the_formation_breaks(processes, ros_context):
    """The ablation of the case above: dropout 1 delivers nothing."""
    steps = STALL[1]
    theta, _, _, vehicle = fly(processes, ros_context, steps, dropout=1.0, stall=STALL)
    rate = np.diff(theta, axis=0) / DT
    # the leader and auv1 never hear of the stall: they run at the plan's pace throughout
    assert np.allclose(rate[:, :2], 1.0, atol=1e-6)
    # so the held vehicle falls its whole stall behind: 60 s at 1.5 m/s
    error = formation_error(vehicle[STALL[0]:])
    assert error.max() > 0.9 * (STALL[1] - STALL[0]) * DT * SPEED, error.max()
    if 'stall max' in WITH_COMMS:      # four times what it is with the channel
        assert error.max() > 4 * WITH_COMMS['stall max'], (error.max(), WITH_COMMS)


def test_a_hold_on_the_leader_stops_the_followers_in_their_slots(processes, ros_context):
    hold_at, hold_for = 20.0, 45.0
    steps = int((hold_at + hold_for + 15.0) / DT)
    theta, _, speed, vehicle = fly(processes, ros_context, steps,
                                   holds=f'[{hold_at},{hold_for}]')
    k0, k1 = int(hold_at / DT), int((hold_at + hold_for) / DT)
    rate = np.diff(theta, axis=0) / DT
    # the leader stops its own progress for the hold, braking at accel_max (0.05 m/s^2) ...
    stopped = k0 + int(SPEED / 0.05 / DT) + 5
    assert np.all(rate[stopped:k1 - 1, 0] < 0.01)
    # ... the followers hear it and stop too, within a few cycles of the leader
    assert np.all(speed[stopped + int(3 * CYCLE / DT):k1, 1:] < 0.05), speed[
        stopped + int(3 * CYCLE / DT):k1, 1:].max()
    # in their slots: the formation error stays well inside the 10 m spacing throughout
    assert np.all(formation_error(vehicle) < 3.0), formation_error(vehicle).max()
    # and all go on after it, speeding up at accel_max
    assert np.all(rate[-20:] > 0.25) and np.all(np.diff(rate[-20:], axis=0) > 0)
