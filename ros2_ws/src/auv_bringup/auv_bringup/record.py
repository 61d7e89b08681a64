"""``auv-record``: records every topic of the graph, as serialized bytes, to a rosbag2/MCAP bag.

    auv-record [--output DIR] [--topics T ...] [--exclude REGEX] [--use-sim-time] [--overwrite]
               [--ros-args ...]

The graph is polled (``poll_period``, wall time) so topics that appear later are recorded too. A
topic is subscribed once it has a publisher, with ``raw=True`` (no deserialising) and QoS adapted
to its publishers as rosbag2 does: reliable only if every publisher is, transient-local only if
every publisher is, keep-last ``depth``. The log time of a message is its receive time on the
node's clock: simulated time with ``use_sim_time`` (so the bag replays on the sim timeline).

Every ``flush_period`` of wall time the chunk in progress is written and the file flushed, so a
``kill -9`` loses at most that much; ``metadata.yaml`` is refreshed every ``metadata_period``.
SIGINT/SIGTERM finish the bag (summary, statistics, metadata.yaml) and exit 0.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import os
import re
import sys
import time
from dataclasses import dataclass

from auv_bringup.bag import BagError, BagWriter, Compression, MsgDefError, Qos, TopicInfo

NODE_NAME = 'recorder'


class ConfigError(ValueError):
    def __init__(self, name: str, value, why: str):
        super().__init__(f'parameter {name}={value!r}: {why}')


@dataclass(frozen=True)
class RecorderConfig:
    """Recorder settings (parameters of the ``recorder`` node). Periods in wall seconds."""

    output: str = ''
    topics: tuple[str, ...] = ()  # exact names; empty: every topic
    exclude: str = ''  # regular expression searched in topic names; empty: none
    include_hidden: bool = False
    depth: int = 1000
    poll_period: float = 0.5
    flush_period: float = 0.5
    metadata_period: float = 2.0
    compression: str = 'zstd'
    chunk_size: int = 1 << 20
    overwrite: bool = False
    executor: str = 'events'

    def __post_init__(self):
        if not self.output:
            raise ConfigError('output', self.output, 'must name the bag folder')
        try:
            re.compile(self.exclude)
        except re.error as exc:
            why = f'not a regular expression ({exc})'
            raise ConfigError('exclude', self.exclude, why) from None
        for name in ('poll_period', 'flush_period', 'metadata_period'):
            if not getattr(self, name) > 0:
                raise ConfigError(name, getattr(self, name), 'must be > 0 s')
        if self.depth < 1:
            raise ConfigError('depth', self.depth, 'must be >= 1')
        if self.chunk_size < 1024:
            raise ConfigError('chunk_size', self.chunk_size, 'must be >= 1024 bytes')
        if self.compression.upper() not in Compression.__members__:
            raise ConfigError('compression', self.compression, 'expected none, lz4 or zstd')
        if self.executor not in ('events', 'single'):
            raise ConfigError('executor', self.executor, 'expected events or single')


def default_output() -> str:
    return os.path.join('bags', datetime.datetime.now().strftime('rec-%Y%m%d-%H%M%S'))


def message_class(msgtype: str):
    """``pkg/msg/Type`` -> the generated Python class (no rosidl_runtime_py on this machine)."""
    pkg, kind, name = msgtype.split('/')
    if kind != 'msg':
        raise ImportError(f'{msgtype}: only messages can be recorded')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def offered_qos(info) -> Qos:
    """rclpy TopicEndpointInfo -> the bag's QoS profile (as rosbag2 stores it)."""
    q = info.qos_profile
    return Qos(reliability=q.reliability.name.lower(), durability=q.durability.name.lower(),
               history=q.history.name.lower(), depth=int(q.depth),
               deadline_ns=q.deadline.nanoseconds, lifespan_ns=q.lifespan.nanoseconds,
               liveliness=q.liveliness.name.lower(),
               liveliness_lease_duration_ns=q.liveliness_lease_duration.nanoseconds,
               avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


def adapted_qos(profiles, depth: int):
    """Subscription QoS compatible with every publisher (rosbag2's adaptation rule)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = bool(profiles) and all(p.reliability == 'reliable' for p in profiles)
    latched = bool(profiles) and all(p.durability == 'transient_local' for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _is_hidden(topic: str) -> bool:
    return any(part.startswith('_') for part in topic.split('/'))


def make_recorder_class():
    """The node class (built lazily so ``--help`` and config errors need no rclpy import)."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.clock import Clock, ClockType
    from rclpy.exceptions import ParameterUninitializedException
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    class Recorder(Node):
        """Subscribes to every (selected) topic raw and appends the bytes to a BagWriter."""

        def __init__(self, **kwargs):
            super().__init__(NODE_NAME, **kwargs)
            d = RecorderConfig.__dataclass_fields__
            defaults = {name: f.default for name, f in d.items()}
            descr = {
                'output': 'bag folder to write (rosbag2, MCAP storage)',
                'topics': 'topics to record (exact names); empty: every topic',
                'exclude': 'regular expression; matching topics are not recorded',
                'include_hidden': 'also record hidden topics (a name part starting with _)',
                'depth': 'keep-last depth of each subscription (messages)',
                'poll_period': 'wall seconds between looks at the graph for new topics',
                'flush_period': 'wall seconds between chunk flushes (bounds kill -9 loss)',
                'metadata_period': 'wall seconds between metadata.yaml refreshes',
                'compression': 'MCAP chunk compression: none, lz4 or zstd',
                'chunk_size': 'bytes after which a chunk is closed anyway',
                'overwrite': 'replace a recording already in the output folder',
                'executor': 'executor main() spins: events (faster) or single',
            }
            values = {}
            for name, default in defaults.items():
                if name == 'topics':
                    # a bare [] would be typed BYTE_ARRAY: declare the type instead
                    self.declare_parameter(name, Parameter.Type.STRING_ARRAY,
                                           ParameterDescriptor(description=descr[name]))
                    try:
                        values[name] = tuple(self.get_parameter(name).value or ())
                    except ParameterUninitializedException:
                        values[name] = ()
                else:
                    self.declare_parameter(name, default,
                                           ParameterDescriptor(description=descr[name]))
                    values[name] = self.get_parameter(name).value
            self.config = RecorderConfig(**values)
            cfg = self.config
            self.writer = BagWriter(cfg.output, compression=Compression[cfg.compression.upper()],
                                    chunk_size=cfg.chunk_size, overwrite=cfg.overwrite)
            self._write = self.writer.write
            self._exclude = re.compile(cfg.exclude) if cfg.exclude else None
            self._wanted = set(cfg.topics)
            self._subs: dict[str, object] = {}
            self._skipped: set[str] = set()
            self._clock = self.get_clock()
            self.sim_time = bool(self.get_parameter('use_sim_time').value)
            steady = Clock(clock_type=ClockType.STEADY_TIME)  # timers must run on wall time
            self._last_meta = time.monotonic()
            self.create_timer(cfg.poll_period, self.poll_graph, clock=steady)
            self.create_timer(cfg.flush_period, self.flush, clock=steady)
            self.poll_graph()
            self.get_logger().info(f'recording to {self.writer.path} '
                                   f'({"sim" if self.sim_time else "system"} time)')

        def wanted(self, topic: str) -> bool:
            if self._wanted and topic not in self._wanted:
                return False
            if self._exclude is not None and self._exclude.search(topic):
                return False
            return self.config.include_hidden or bool(self._wanted) or not _is_hidden(topic)

        def poll_graph(self) -> None:
            for topic, types in self.get_topic_names_and_types():
                if topic in self._subs or topic in self._skipped or not self.wanted(topic):
                    continue
                self.subscribe(topic, types)

        def subscribe(self, topic: str, types: list[str]) -> bool:
            if len(types) != 1:
                self._skip(topic, f'has {len(types)} types {types}')
                return False
            msgtype = types[0]
            infos = [i for i in self.get_publishers_info_by_topic(topic)
                     if i.topic_type == msgtype]
            if not infos:
                return False  # no publisher yet: its QoS decides ours, so wait
            try:
                cls = message_class(msgtype)
            except (ImportError, AttributeError, ValueError) as exc:
                self._skip(topic, f'type {msgtype} cannot be imported ({exc})')
                return False
            profiles = tuple(offered_qos(i) for i in infos)
            info = TopicInfo(topic, msgtype, profiles, str(infos[0].topic_type_hash))
            try:
                cid = self.writer.add_topic(info)
            except MsgDefError as exc:
                self._skip(topic, str(exc))
                return False
            now = self._clock.now
            write = self._write

            def on_message(data: bytes, cid=cid) -> None:
                write(cid, now().nanoseconds, data)

            self._subs[topic] = self.create_subscription(
                cls, topic, on_message, adapted_qos(profiles, self.config.depth), raw=True)
            self.get_logger().info(f'recording {topic} [{msgtype}]')
            return True

        def _skip(self, topic: str, why: str) -> None:
            self._skipped.add(topic)
            self.get_logger().warning(f'not recording {topic}: {why}')

        def flush(self) -> None:
            t = time.monotonic()
            refresh = t - self._last_meta >= self.config.metadata_period
            self.writer.flush(metadata=refresh)
            if refresh:
                self._last_meta = t

        def close(self):
            """Finish the bag; returns its BagMetadata. Safe to call twice."""
            return self.writer.close()

    return Recorder


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    from rclpy.utilities import remove_ros_args

    ap = argparse.ArgumentParser(prog='auv-record', description=__doc__.split('\n')[0])
    ap.add_argument('-o', '--output', help='bag folder (default bags/rec-<date>-<time>)')
    ap.add_argument('--topics', nargs='+', default=[], metavar='T', help='record only these')
    ap.add_argument('--exclude', metavar='REGEX', help='do not record matching topics')
    ap.add_argument('--use-sim-time', action='store_true', help='log times from /clock')
    ap.add_argument('--overwrite', action='store_true', help='replace a recording in --output')
    ap.add_argument('--include-hidden', action='store_true', help='also hidden topics')
    ap.add_argument('--compression', choices=['none', 'lz4', 'zstd'], help='default zstd')
    ap.add_argument('--flush-period', type=float, metavar='S',
                    help='wall seconds between chunk flushes (default 0.5)')
    ap.add_argument('--executor', choices=['events', 'single'], help='default events')
    return ap.parse_args(remove_ros_args(argv)[1:]), argv


def main(args=None):
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    argv = list(sys.argv if args is None else ['auv-record', *args])
    opts, _ = parse_args(argv)
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.parameter import Parameter

    # only what was given on the command line, so --ros-args -p name:=value still works
    given = {'exclude': opts.exclude, 'compression': opts.compression,
             'flush_period': opts.flush_period, 'executor': opts.executor,
             'topics': list(opts.topics) or None,
             'overwrite': opts.overwrite or None, 'include_hidden': opts.include_hidden or None,
             'use_sim_time': opts.use_sim_time or None}
    overrides = [Parameter(k, value=v) for k, v in given.items() if v is not None]
    if opts.output or '--ros-args' not in argv:
        overrides.append(Parameter('output', value=opts.output or default_output()))
    rclpy.init(args=argv)
    node = None
    try:
        try:
            node = make_recorder_class()(parameter_overrides=overrides)
        except (ConfigError, BagError) as exc:
            print(f'auv-record: {exc}', file=sys.stderr)
            sys.exit(2)
        if node.config.executor == 'events':
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            # spin_once in a loop: EventsExecutor.spin() of rclpy 7.1.6 hung here (no timer
            # fired, signals ignored) while spin_once behaves
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.2)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
    finally:
        if node is not None:
            meta = node.close()
            print(f'auv-record: {meta.message_count} messages on {len(meta.topics)} topics '
                  f'written to {node.writer.path}', file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
