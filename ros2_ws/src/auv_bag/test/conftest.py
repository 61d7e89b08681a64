"""Sample recordings for the bag library's tests, written from messages serialised by rosbags'
typestore (so what the library writes is checked against bytes it did not make)."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from auv_bag import BagWriter, QosDurability, TopicInfo, make_qos

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
ODOM = 'nav_msgs/msg/Odometry'
ERR = 'sensor_msgs/msg/JointState'
HASH = 'RIHS01_' + '0' * 64
DT = 100_000_000  # 0.1 s steps [ns]
LOCKSTEP = make_qos(durability=QosDurability.TRANSIENT_LOCAL, depth=100)


def stamp(t_ns: int):
    return T['builtin_interfaces/msg/Time'](sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def header(t_ns: int, frame: str):
    return T['std_msgs/msg/Header'](stamp=stamp(t_ns), frame_id=frame)


def v3(x: float, y: float, z: float):
    return T['geometry_msgs/msg/Vector3'](x=x, y=y, z=z)


def twist(vx: float = 0.0, wz: float = 0.0):
    return T['geometry_msgs/msg/Twist'](linear=v3(vx, 0.0, 0.0), angular=v3(0.0, 0.0, wz))


def odom_bytes(k: int, vehicle: str = 'auv0', t_ns: int | None = None) -> bytes:
    """Odometry at step k: x = k, y = 2 k, yaw k / 100 rad (stamp k * DT unless given)."""
    msg = T[ODOM](
        header=header(k * DT if t_ns is None else t_ns, 'map_ned'),
        child_frame_id=f'{vehicle}/base_link_frd',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=float(k), y=2.0 * k, z=0.5),
                orientation=T['geometry_msgs/msg/Quaternion'](
                    x=0.0, y=0.0, z=np.sin(k / 200), w=np.cos(k / 200))),
            covariance=np.zeros(36)),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=twist(1.0, 0.01),
                                                         covariance=np.zeros(36)))
    return bytes(TS.serialize_cdr(msg, ODOM))


def error_bytes(k: int, t_ns: int | None = None) -> bytes:
    msg = T[ERR](header=header(k * 10**9 if t_ns is None else t_ns, ''),
                 name=['x', 'y', 'z', 'yaw'], position=np.array([k, -k, 0.1 * k, 0.0]),
                 velocity=np.zeros(4), effort=np.zeros(0))
    return bytes(TS.serialize_cdr(msg, ERR))


def reference_bytes(k: int, vehicle: str, t_ns: int) -> bytes:
    """A one-point MultiDOFJointTrajectory, as auv-formation publishes it."""
    typ = 'trajectory_msgs/msg/MultiDOFJointTrajectory'
    point = T['trajectory_msgs/msg/MultiDOFJointTrajectoryPoint'](
        transforms=[T['geometry_msgs/msg/Transform'](
            translation=v3(float(k), 2.0 * k, 0.5),
            rotation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0))],
        velocities=[twist(1.0)], accelerations=[twist()],
        time_from_start=T['builtin_interfaces/msg/Duration'](sec=0, nanosec=0))
    msg = T[typ](header=header(t_ns, 'map_ned'), joint_names=[vehicle], points=[point])
    return bytes(TS.serialize_cdr(msg, typ))


def wrench_bytes(k: int, vehicle: str, t_ns: int) -> bytes:
    typ = 'geometry_msgs/msg/WrenchStamped'
    msg = T[typ](header=header(t_ns, f'{vehicle}/base_link_frd'), wrench=T[
        'geometry_msgs/msg/Wrench'](force=v3(10.0 + k % 7, -1.0, 0.3), torque=v3(0, 0, 0.1)))
    return bytes(TS.serialize_cdr(msg, typ))


def clock_bytes(t_ns: int) -> bytes:
    typ = 'rosgraph_msgs/msg/Clock'
    return bytes(TS.serialize_cdr(T[typ](clock=stamp(t_ns)), typ))


MISSION_TYPES = {'odom': ODOM, 'reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
                 'thrust': 'geometry_msgs/msg/WrenchStamped', 'control/error': ERR}


def write_mission(path, seconds: float, *, vehicles=('auv0', 'auv1', 'auv2'), t0_ns=0,
                  repeat: bool = False, **kw) -> BagWriter:
    """A lockstep mission's recording: per vehicle odom, reference, thrust and control/error at
    10 Hz, plus /clock, with the graph's message sizes; flushed every 5 s of log time.

    ``repeat``: each topic's first message is written at every step (the sizes still the
    graph's), for a long recording whose tests count messages, not read them: serialising
    each message is most of what writing one costs.
    """
    w = BagWriter(path, **kw)
    ch = {(v, s): w.add_topic(TopicInfo(f'/{v}/{s}', typ, (LOCKSTEP,)))
          for v in vehicles for s, typ in MISSION_TYPES.items()}
    clock = w.add_topic(TopicInfo('/clock', 'rosgraph_msgs/msg/Clock', (LOCKSTEP,)))
    make = {'odom': lambda k, v, t: odom_bytes(k, v, t), 'reference': reference_bytes,
            'thrust': wrench_bytes, 'control/error': lambda k, v, t: error_bytes(k, t)}
    first: dict[tuple[str, str], bytes] = {}
    for k in range(int(round(seconds * 1e9 / DT))):
        t = t0_ns + k * DT
        msgs = [(clock, ('', '/clock'), None)] + [(ch[(v, s)], (v, s), v) for v in vehicles
                                                   for s in MISSION_TYPES]
        for channel, key, v in msgs:
            data = first.get(key) if repeat else None
            if data is None:
                data = clock_bytes(t) if v is None else make[key[1]](k, v, t)
                first[key] = data
            w.write(channel, t, data)
        if k % 50 == 49:
            w.flush()
    w.close()
    return w


def write_sample(path, n=50, *, flush_every=0, close=True, **kw) -> BagWriter:
    """``n`` odometry messages at k * DT and a joint state at every other one (at + 1 ns)."""
    w = BagWriter(path, **kw)
    odom = w.add_topic(TopicInfo('/auv0/odom', ODOM, (LOCKSTEP,), HASH))
    err = w.add_topic(TopicInfo('/auv0/control/error', ERR, (LOCKSTEP, make_qos()), HASH))
    for k in range(n):
        w.write(odom, k * DT, odom_bytes(k))
        if k % 2 == 0:
            w.write(err, k * DT + 1, error_bytes(k))
        if flush_every and (k + 1) % flush_every == 0:
            w.flush()
    if close:
        w.close()
    return w


@pytest.fixture
def sample():
    """``sample(path, n=50, *, flush_every=0, close=True, **writer_options) -> BagWriter``."""
    return write_sample


@pytest.fixture
def odom():
    """``odom(k) -> bytes``: the k-th sample odometry message (x = k, y = 2 k)."""
    return odom_bytes


@pytest.fixture
def joint_state():
    return error_bytes


@pytest.fixture
def mission():
    """``mission(path, seconds, *, vehicles=..., t0_ns=0, **writer_options) -> BagWriter``."""
    return write_mission
