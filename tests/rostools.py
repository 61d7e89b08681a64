"""Helpers for topic-level tests (importable: pytest.ini puts tests/ on sys.path).

The message builders fill messages field by field, independently of auv_common.convert, so a
test that feeds them to a node checks the node against the documented layout, not against the
node's own encoder.
"""

import contextlib
import os
import signal
import time
from pathlib import Path


@contextlib.contextmanager
def ros_session():
    """An isolated rclpy context on the test domain, for a fixture of any scope; yields
    (rclpy, context) and shuts the context down on leaving."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    try:
        yield rclpy, ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def spin_until(executor, predicate, timeout: float) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
    return predicate()


def reference_msg(t_ns: int, ref):
    """A fresh reference message for ``ref`` (an auv_common.reference.Reference) at t_ns."""
    from auv_common import convert

    return convert.fill_reference(convert.new_reference(), t_ns, ref)


def path_msg(points, stamps):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path

    msg = Path()
    msg.header.frame_id = 'map_ned'
    for p, t in zip(points, stamps, strict=True):
        ps = PoseStamped()
        ps.header.frame_id = 'map_ned'
        ns = int(round(t * 1e9))
        ps.header.stamp.sec, ps.header.stamp.nanosec = ns // 10**9, ns % 10**9
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = map(float, p)
        ps.pose.orientation.w = 1.0
        msg.poses.append(ps)
    return msg


def obstacles_msg():
    from visualization_msgs.msg import Marker, MarkerArray

    m = Marker(type=Marker.SPHERE, action=Marker.ADD, id=0, ns='obstacles')
    m.header.frame_id = 'map_ned'
    m.pose.position.x, m.pose.position.y, m.pose.position.z = 300.0, 300.0, 300.0
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 40.0
    return MarkerArray(markers=[m])


def odom_msg(t_ns, p):
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.frame_id = 'map_ned'
    msg.header.stamp.sec, msg.header.stamp.nanosec = t_ns // 10**9, t_ns % 10**9
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = map(float, p)
    msg.pose.pose.orientation.w = 1.0
    return msg


def start_until(argv: list[str], marker: str = '', timeout: float = 90.0, **popen):
    """Start ``argv``; return it once a line of its stderr holds ``marker`` (any line if
    empty: its signal handlers are in place by then), with the stderr lines read so far.
    The process is killed if that takes longer than ``timeout`` seconds."""
    import subprocess
    import threading

    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=popen.pop(
        'stdout', subprocess.PIPE), stderr=subprocess.PIPE, text=True, **popen)
    watchdog = threading.Timer(timeout, proc.kill)
    watchdog.start()
    lines = []
    try:
        for line in proc.stderr:
            lines.append(line)
            if marker in line:
                return proc, lines
        raise AssertionError(f'{argv[0]} ended before {marker!r}: {"".join(lines)[-2000:]}')
    finally:
        watchdog.cancel()


#: The status of a tool stopped by each signal: 128 + its number.
SIGNAL_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def stop_by_signal(proc, sig, seen: list[str], timeout: float = 120.0) -> str:
    """Send ``sig`` to ``proc`` (started by :func:`start_until`, whose stderr lines so far
    are ``seen``); assert it ends with :data:`SIGNAL_CODES` and no traceback; return its
    whole stderr."""
    proc.send_signal(sig)
    try:
        rest = proc.stderr.read()
        proc.wait(timeout=timeout)
    finally:
        proc.kill()
    err = ''.join(seen) + rest
    assert proc.returncode == SIGNAL_CODES[sig], err[-2000:]
    assert 'Traceback' not in err, err[-2000:]
    return err


def wait_until(predicate, timeout: float, what: str, proc=None) -> None:
    """Poll ``predicate`` every 20 ms until it holds; fail naming ``what`` after ``timeout``
    seconds, or at once if ``proc`` (a process the wait depends on) has exited."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert proc is None or proc.poll() is None, f'the recorder exited with {proc.returncode}'
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.02)


def bag_messages(bag: Path) -> dict[str, list[bytes]]:
    """Every message of a recording's MCAP files, serialized, by topic, in file order."""
    from collections import defaultdict

    from mcap.reader import make_reader

    got: dict[str, list[bytes]] = defaultdict(list)
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as f:
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
                got[channel.topic].append(message.data)
    return got


def step_sim(processes, ros_context, tmp_path, ns: str, params: dict, topics: dict, *,
             steps: int, force: float, until, dt_ns: int = 100_000_000,
             count: tuple[str, ...] = (), on_step=None) -> dict:
    """Drive one ``auv-sim`` in ``ns`` as the lockstep would: each ground-truth pose it
    publishes (stamp below ``steps * dt_ns``) is answered with a surge ``force`` in N and the
    next clock tick.

    ``params`` are the sim's ROS parameters; ``topics`` maps each relative topic to collect
    to ``(message type, raw)`` (raw: keep the serialized bytes); ``on_step(node, t_ns, truth)``,
    if given, runs on each new pose before the answer (to play other participants). Spins
    until ``until(got)`` holds and the last step's pose has arrived (60 s at most).

    Returns ``got``: a list per topic, ``truth`` as {stamp in ns: Odometry} (first of each
    stamp), and ``publishers``: for each name in ``count``, the number of publishers on
    ``/{ns}/{name}``.
    """
    import yaml
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from auv_common.convert import clock_msg, set_time
    from auv_common.qos import CLOCK, LOCKSTEP

    pfile = tmp_path / f'{ns}.yaml'
    pfile.write_text(yaml.safe_dump({f'/{ns}/sim': {'ros__parameters': params}}))
    rclpy, ctx = ros_context
    node = rclpy.create_node(f'sim_test_{ns}', namespace=f'/{ns}', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    got: dict = {topic: [] for topic in topics}
    got['truth'] = {}
    for topic, (kind, raw) in topics.items():
        node.create_subscription(kind, topic, got[topic].append, LOCKSTEP, raw=raw)
    thrust = node.create_publisher(WrenchStamped, 'thrust', LOCKSTEP)
    clock = node.create_publisher(Clock, '/clock', CLOCK)

    def on_truth(msg: Odometry) -> None:
        t = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        if t in got['truth']:
            return
        got['truth'][t] = msg
        if on_step is not None:
            on_step(node, t, msg)
        if t < steps * dt_ns:
            w = WrenchStamped()
            set_time(w.header.stamp, t)
            w.wrench.force.x = force
            thrust.publish(w)
            clock.publish(clock_msg(t))

    node.create_subscription(Odometry, 'ground_truth/odom', on_truth, LOCKSTEP)
    processes.start('auv-sim', '--ros-args', '-r', f'__ns:=/{ns}', '--params-file', str(pfile),
                    label=ns)
    done = spin_until(executor, lambda: until(got) and steps * dt_ns in got['truth'], 60.0)
    got['publishers'] = {name: node.count_publishers(f'/{ns}/{name}') for name in count}
    executor.shutdown()
    node.destroy_node()
    assert done, processes.log(ns)[-2000:]
    return got
