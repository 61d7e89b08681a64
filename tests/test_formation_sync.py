"""Topic level: formation nodes and the channel as real processes, the test playing the vehicles.

The test publishes /obstacles and every /<ns>/path (latched), then runs the lockstep: it sends
odom(t_k), waits for every reference(t_k), and moves each stand-in vehicle exactly along its
reference (position + velocity * dt), except one vehicle held at its start for a while.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rostools import obstacles_msg, odom_msg, path_msg, spin_until

pytestmark = pytest.mark.ros

NAMES = ['auv0', 'auv1', 'auv2']
OFFSETS = np.array([[0.0, 0.0, 0.0], [-10.0, 10.0, 0.0], [-10.0, -10.0, 0.0]])
LEADER = np.array([[0.0, 0.0, 20.0], [40.0, 0.0, 20.0], [40.0, 30.0, 25.0], [60.0, 30.0, 25.0]])
SPEED = 2.0
DT = 0.1
DT_NS = 100_000_000
BLEND = 3.0
MAX_LEAD = 4.0
STALL = 150                      # steps auv2 is held at its start




def leader_stamps():
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(LEADER, axis=0), axis=1))])
    return s / SPEED


def test_formation_nodes_wait_for_a_slow_vehicle_then_synchronise(processes, ros_context):
    rclpy, ctx = ros_context
    from nav_msgs.msg import Odometry, Path
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from visualization_msgs.msg import MarkerArray

    common = ['-p', f'vehicles:=[{",".join(NAMES)}]', '-p', 'dt:=0.1', '-p', 'range:=500.0']
    processes.start('auv-comms', '--ros-args', *common, '-p', 'dropout:=0.3', '-p', 'seed:=4',
                    '-p', 'delay:=0.2', label='comms')
    for n in NAMES:
        processes.start('auv-formation', '--ros-args', '-r', f'__ns:=/{n}', *common,
                        '-p', f'blend_time:={BLEND}', '-p', f'max_lead:={MAX_LEAD}',
                        label=f'formation_{n}')

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    lockstep = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node = rclpy.create_node('stand_in_vehicles', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    refs = {n: {} for n in NAMES}
    thetas = {n: {} for n in NAMES}

    def on_ref(n, msg):
        refs[n][msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = msg

    def on_tx(n, msg):
        thetas[n][int(round(msg.data[1] * 1e9))] = msg.data[2]

    keep = [node.create_publisher(MarkerArray, '/obstacles', latched)]
    stamps = leader_stamps()
    for i, n in enumerate(NAMES):
        pub = node.create_publisher(Path, f'/{n}/path', latched)
        pub.publish(path_msg(LEADER + OFFSETS[i], stamps))
        keep.append(pub)
        node.create_subscription(MultiDOFJointTrajectory, f'/{n}/reference',
                                 lambda m, n=n: on_ref(n, m), lockstep)
        node.create_subscription(Float64MultiArray, f'/{n}/comms/tx',
                                 lambda m, n=n: on_tx(n, m), lockstep)
    keep[0].publish(obstacles_msg())
    odom = {n: node.create_publisher(Odometry, f'/{n}/odom', lockstep) for n in NAMES}

    pos = {n: LEADER[0] + OFFSETS[i] for i, n in enumerate(NAMES)}
    t_end = stamps[-1] + BLEND
    steps = int((t_end + BLEND + STALL * DT + 12.0) / DT)
    for k in range(steps):
        t_ns = k * DT_NS
        for n in NAMES:
            odom[n].publish(odom_msg(t_ns, pos[n]))
        ok = spin_until(ex, lambda t_ns=t_ns: all(t_ns in refs[n] for n in NAMES), 20.0)
        assert ok, f'no reference at step {k}: ' + ' | '.join(
            processes.log(f'formation_{n}')[-400:] for n in NAMES)
        for n in NAMES:
            point = refs[n][t_ns].points[0]
            p = point.transforms[0].translation
            v = point.velocities[0].linear
            if n == 'auv2' and k < STALL:
                continue                       # held at its start: a slow vehicle
            pos[n] = np.array([p.x + v.x * DT, p.y + v.y * DT, p.z + v.z * DT])
    spin_until(ex, lambda: all((steps - 1) * DT_NS in thetas[n] for n in NAMES), 5.0)
    node.destroy_node()

    # Lockstep contract: one reference per odom stamp, answering it.
    for n in NAMES:
        assert sorted(refs[n]) == [k * DT_NS for k in range(steps)]
        msg = refs[n][0]
        assert msg.header.frame_id == 'map_ned' and len(msg.points) == 1
        assert len(msg.points[0].transforms) == 1
    th = np.array([[thetas[n][k * DT_NS] for n in NAMES] for k in range(steps)])
    # The group waits for the stalled vehicle: nobody runs more than max_lead (+ the age of
    # the last report heard, under 30 % loss) ahead of it.
    stall = th[:STALL + 10]
    assert np.all(stall[:, :2] <= stall[:, 2:3] + MAX_LEAD + 2.0), np.max(stall[:, :2]
                                                                         - stall[:, 2:3])
    # The held vehicle's reference never ran more than lag_stop (10 m) ahead of it, and the
    # others waited: they are far behind the virtual leader (theta_start + t) at its release.
    start2 = LEADER[0] + OFFSETS[2]
    for k in range(STALL):
        p = refs['auv2'][k * DT_NS].points[0].transforms[0].translation
        assert np.linalg.norm(np.array([p.x, p.y, p.z]) - start2) <= 10.0 + 1e-6
    assert np.all(th[STALL, :2] < -BLEND + STALL * DT - 2.0), th[STALL]
    # theta never runs backwards and never faster than theta_dot_max (1.5)
    assert np.all(np.diff(th, axis=0) >= -1e-12)
    assert np.all(np.diff(th, axis=0) <= 1.5 * DT + 1e-9)
    # ... then they synchronise: within 0.05 s of each other before the end of the path.
    k_sync = STALL + int(25.0 / DT)
    spread = th.max(axis=1) - th.min(axis=1)
    assert spread[0] == 0.0
    assert np.all(spread[k_sync:] < 0.05), spread[k_sync:].max()
    # Synchronised references put the followers at their offsets from the leader.
    def ref_pos(n, k):
        p = refs[n][k * DT_NS].points[0].transforms[0].translation
        return np.array([p.x, p.y, p.z])

    for k in range(k_sync, steps, 10):
        for i in (1, 2):
            err = np.linalg.norm(ref_pos(NAMES[i], k) - ref_pos('auv0', k) - OFFSETS[i])
            assert err < 0.1, (k, i, err)
    # The mission ends: every reference rests at its goal slot (station keeping).
    for i, n in enumerate(NAMES):
        last = refs[n][(steps - 1) * DT_NS].points[0]
        goal = LEADER[-1] + OFFSETS[i]
        assert np.allclose(ref_pos(n, steps - 1), goal, atol=1e-9)
        assert math.hypot(last.velocities[0].linear.x, last.velocities[0].linear.y) == 0.0
    # Yaw follows the path heading: the last leg is along +x.
    q = refs['auv0'][(steps - 1) * DT_NS].points[0].transforms[0].rotation
    assert abs(2 * math.atan2(q.z, q.w)) < 1e-6
