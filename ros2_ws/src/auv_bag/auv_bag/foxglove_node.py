"""``auv-foxglove``: the live view. Serves a ROS 2 graph's topics to the Foxglove app over the
Foxglove WebSocket protocol (Foxglove SDK), bytes as published.

    auv-foxglove [--port N] [--address A] [--topics T ...] [--exclude REGEX] [--use-sim-time]
                 [--static-tf FILE.yaml] [--tf-from-odometry] [--max-rate HZ] [--ros-args ...]

The server listens on 127.0.0.1 (``address``; another address only if you pass one), port 8765
(``port``; 0: any free port, the log line says which). Topics are found as the recorder finds
them (:mod:`auv_bag.discovery_node`: polled, raw subscriptions with QoS adapted to the
publishers); each becomes a channel named by the topic, ``cdr`` encoded, with its ``ros2msg``
schema (:func:`auv_bag.message_definition`, the text the recorder writes). Frames as the
recorder writes them (:mod:`auv_bag.tf`): ``static_tf`` advertises ``/tf_static`` with the
file's transforms, ``tf_from_odometry`` a ``/tf`` transform per relayed nav_msgs/Odometry.

A message's log time is its receive time on the node's clock (``/clock`` time with
``use_sim_time``, and the server then tells clients the time). Each topic is thinned to
``max_rate`` messages per wall second (:mod:`auv_bag.relay`: a token bucket, so slower topics
pass whole); a client that subscribes late first gets the newest ``depth`` messages of each
transient-local topic and the static transforms. Every ``stats_period`` wall seconds one log
line gives the rates; at exit one line the totals and the CPU time used. A bad parameter exits
with 2; an address that cannot be bound with 1 and one line.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from collections.abc import Callable
from functools import partial

import foxglove
from foxglove import Capability, Channel, Schema
from foxglove.websocket import ChannelView, Client, ServerListener
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from auv_bag.discovery_node import FoundTopic, RawCallback, TopicSkipped, TopicWatcher
from auv_bag.errors import MsgDefError, ServeError, report
from auv_bag.msgdefs import message_definition
from auv_bag.record_node import regex
from auv_bag.recording import TopicFilter
from auv_bag.relay import Counts, Outlet
from auv_bag.tf import (
    ODOMETRY_TYPE,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    TF_TYPE,
    BeliefFrames,
    load_static_transforms,
    odometry_tf,
    tf_message,
)
from auv_common.checks import natural, non_negative, positive, strings
from auv_common.cli import ArgumentParser, pipe_safe
from auv_common.errors import ParameterError
from auv_common.frames import is_truth_topic
from auv_common.node import check_ros_arguments, run
from auv_common.params import Param, add_options, declare_parameters, option_overrides

PROG = 'auv-foxglove'
SUBPROTOCOL = 'foxglove.sdk.v1'


def port_number(name: str, value: int) -> int:
    """Check the ``port`` parameter: an integer 0-65535 (0: any free port); returns it."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 65535:
        raise ParameterError(name, 'must be a TCP port, 0-65535 (0: any free port)', value)
    return value


def at_least_one(name: str, value):
    """Check a number parameter is >= 1 (a bool is refused); returns it."""
    if isinstance(value, bool) or not isinstance(value, int | float) or value < 1:
        raise ParameterError(name, 'must be a number >= 1', value)
    return value


def address(name: str, value: str) -> str:
    """Check the ``address`` parameter is not blank; returns it without surrounding spaces."""
    if not value.strip():
        raise ParameterError(name, 'must name an address to listen on', value)
    return value.strip()


PARAMETERS = {
    'address': Param('127.0.0.1', 'address to listen on (loopback unless you pass another)',
                     address),
    'port': Param(8765, 'TCP port to listen on; 0: any free port', port_number),
    'topics': Param([], 'topics to serve (exact names); empty: every topic', strings),
    'exclude': Param('', 'regular expression; matching topics are not served', regex),
    'include_hidden': Param(False, 'also serve hidden topics (a name part starting with _)'),
    'depth': Param(10, 'keep-last depth of each subscription, and messages of a latched topic '
                   'a late client gets [messages]', at_least_one),
    'max_rate': Param(30.0, 'messages per wall second per topic sent to the view; 0: all',
                      non_negative),
    'burst': Param(10.0, 'messages of a topic that may pass at once before max_rate applies',
                   at_least_one),
    'poll_period': Param(0.5, 'wall seconds between looks at the graph', positive),
    'stats_period': Param(5.0, 'wall seconds between log lines of the relay rates; 0: never',
                          non_negative),
    'static_tf': Param('', 'YAML file of static transforms for /tf_static (see auv_bag.tf)'),
    'tf_from_odometry': Param(False, 'send /tf from every nav_msgs/Odometry topic'),
    'backlog': Param(1024, 'messages buffered per client before the oldest is dropped',
                     natural),
}


class Listener(ServerListener):
    """The server's callbacks: a new subscriber gets the channel's backlog."""

    def __init__(self, on_subscribe: Callable[[Client, ChannelView], None]):
        self.subscribed = on_subscribe

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        """A client subscribed to ``channel``: pass both to the ``on_subscribe`` callback."""
        self.subscribed(client, channel)


class Bridge(Node):
    """The WebSocket server and one raw subscription per topic (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('foxglove', **kwargs)
        p = declare_parameters(self, PARAMETERS)
        topic_filter = TopicFilter(p['topics'], p['exclude'], include_hidden=p['include_hidden'])
        try:
            transforms = load_static_transforms(p['static_tf']) if p['static_tf'] else []
        except ParameterError:
            super().destroy_node()
            raise
        self.depth, self.max_rate, self.burst = p['depth'], p['max_rate'], p['burst']
        self.sim = bool(self.get_parameter('use_sim_time').value)
        self.fox = foxglove.Context()  # not `context`: Node has one
        self.outlets: dict[str, tuple[str, Channel, Outlet]] = {}  # topic -> type, ...
        self.by_channel: dict[int, Outlet] = {}
        self.tf_from_odometry = p['tf_from_odometry']
        self.stopped = False
        self._now, self._t0, self._cpu0 = self.get_clock().now, time.monotonic(), cpu_seconds()
        where = f'{p["address"]}:{p["port"]}'
        try:
            self.server = foxglove.start_server(
                name=PROG, host=p['address'], port=p['port'], context=self.fox,
                server_listener=Listener(self.send_backlog),
                message_backlog_size=p['backlog'] or None,
                capabilities=[Capability.Time] if self.sim else None)
        except RuntimeError as exc:
            super().destroy_node()
            raise ServeError(where, str(exc).removeprefix('FoxgloveError: ')) from None
        if transforms:
            static = tf_message(transforms, self._now().nanoseconds)
            self.outlet(TF_STATIC_TOPIC, TF_TYPE, latched=True,
                        pinned=[(self._now().nanoseconds, static)])
        if self.tf_from_odometry:
            self.outlet(TF_TOPIC, TF_TYPE, latched=False)
        self.watcher = TopicWatcher(self, topic_filter, self.depth, self.relay,
                                    poll_period=p['poll_period'], verb='serving')
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if p['stats_period'] > 0:
            self._last = (time.monotonic(), Counts())
            self.create_timer(p['stats_period'], self.log_rates, clock=steady)
        if self.sim:
            self.create_timer(0.1, self.broadcast_time, clock=steady)
        self.get_logger().info(f'serving ws://{p["address"]}:{self.server.port} '
                               f'(subprotocol {SUBPROTOCOL}; {"sim" if self.sim else "system"} '
                               f'time; at most {self.max_rate:g} msg/s per topic)')
        self.watcher.poll()

    # ----------------------------------------------------------------- channels

    def outlet(self, topic: str, msgtype: str, *, latched: bool,
               pinned: list[tuple[int, bytes]] | None = None) -> Outlet:
        """The channel of ``topic`` (made now, its schema from the Jazzy typestore)."""
        schema = Schema(name=msgtype, encoding='ros2msg',
                        data=message_definition(msgtype).encode())
        channel = Channel(topic, schema=schema, message_encoding='cdr', context=self.fox)
        out = Outlet(lambda data, t: channel.log(data, log_time=t), channel.has_sinks,
                     max_rate=self.max_rate, burst=self.burst,
                     keep=self.depth if latched else 0, pinned=pinned or ())
        self.outlets[topic] = (msgtype, channel, out)
        self.by_channel[channel.id()] = out
        return out

    def relay(self, topic: FoundTopic) -> RawCallback:
        """The callback of a found topic's bytes (``TopicWatcher``'s ``found``)."""
        info = topic.info
        if info.name in self.outlets:  # /tf or /tf_static the graph publishes too: share it
            msgtype, _, out = self.outlets[info.name]
            if msgtype != info.type:
                raise TopicSkipped(f'type {info.type}, but the view sends {msgtype} on it')
        else:
            try:
                out = self.outlet(info.name, info.type, latched=topic.latched)
            except MsgDefError as exc:
                raise TopicSkipped(str(exc)) from None
        now, clock = time.monotonic, self._now
        if not (self.tf_from_odometry and info.type == ODOMETRY_TYPE):
            def plain(data: bytes) -> None:
                out.offer(clock().nanoseconds, data, now())

            return plain
        tf = self.outlets[TF_TOPIC][2]
        frames = (partial(odometry_tf, truth=True) if is_truth_topic(info.name)
                  else BeliefFrames())

        def with_tf(data: bytes) -> None:
            t = clock().nanoseconds
            if out.offer(t, data, now()):
                tf.send(t, frames(data))

        return with_tf

    def send_backlog(self, client: Client, channel: ChannelView) -> None:
        """A client subscribed: send it the channel's backlog first (server thread; the SDK
        sinks a message to one client by its id)."""
        out = self.by_channel.get(channel.id)
        if out is None:
            return
        ch = self.outlets[channel.topic][1]
        for t, data in out.backlog():
            ch.log(data, log_time=t, sink_id=client.id)

    # ----------------------------------------------------------------- reports

    def totals(self) -> Counts:
        """The counts of every channel, summed."""
        out = Counts()
        for _, _, o in self.outlets.values():
            out = out.add(o.counts)
        return out

    def log_rates(self) -> None:
        """Log rates since the last call [msg/s, wall time]: heard, relayed, thinned, unwatched."""
        t, before = time.monotonic(), self._last[1]
        now = self.totals()
        dt = max(t - self._last[0], 1e-9)
        self._last = (t, now)
        self.get_logger().info(
            f'{len(self.outlets)} channels: heard {(now.received - before.received) / dt:.0f} '
            f'msg/s, relayed {(now.relayed - before.relayed) / dt:.0f}, thinned '
            f'{(now.thinned - before.thinned) / dt:.0f}, unwatched '
            f'{(now.unwatched - before.unwatched) / dt:.0f}')

    def broadcast_time(self) -> None:
        """Send the clients the node's clock time [ns] (with ``use_sim_time``)."""
        self.server.broadcast_time(self._now().nanoseconds)

    def summary(self) -> str:
        """The exit line: totals, the three most thinned topics, wall time and CPU time [s]."""
        c, wall = self.totals(), time.monotonic() - self._t0
        cpu = cpu_seconds() - self._cpu0
        thinned = sorted(((o.counts.thinned, t) for t, (_, _, o) in self.outlets.items()
                          if o.counts.thinned), reverse=True)[:3]
        most = ', '.join(f'{t} {n}' for n, t in thinned)
        return (f'{PROG}: {c.received} messages heard on {len(self.outlets)} channels in '
                f'{wall:.1f} s: {c.relayed} relayed, {c.thinned} thinned'
                + (f' (most: {most})' if most else '') +
                f', {c.unwatched} unwatched, {c.replayed} replayed to late subscribers; '
                f'CPU {cpu:.1f} s ({100 * cpu / max(wall, 1e-9):.0f} % of a core)')

    def destroy_node(self) -> None:
        """Stop the server and print the summary to stderr (once), then destroy the node."""
        if getattr(self, 'server', None) is not None and not self.stopped:
            self.server.stop()
            self.stopped = True
            print(self.summary(), file=sys.stderr, flush=True)
        super().destroy_node()


def cpu_seconds() -> float:
    """User plus system CPU time this process has used [s]."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


#: Parameters that are also options (``--max-rate`` sets ``max_rate``), with metavars.
OPTIONS = {'address': 'A', 'port': 'N', 'topics': 'T', 'exclude': 'REGEX', 'max_rate': 'HZ',
           'static_tf': 'FILE', 'tf_from_odometry': None, 'include_hidden': None}


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The ``auv-foxglove`` options in ``argv`` (program name first; ROS arguments are dropped)."""
    ap = ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    ap.add_argument('--use-sim-time', action='store_true', help='log times from /clock')
    add_options(ap, PARAMETERS, OPTIONS)
    return ap.parse_args(remove_ros_args(argv)[1:])


def overrides(opts: argparse.Namespace) -> list[Parameter]:
    """Parameters for what the command line gave (``--ros-args -p`` still sets the rest)."""
    return option_overrides(opts, OPTIONS, use_sim_time=opts.use_sim_time)


@pipe_safe  # --help into a closed pipe ends quietly
def main(args=None) -> int:
    """Serve the graph until a signal: exit status 130 (SIGINT) or 143 (SIGTERM); 2 on a bad
    parameter, 1 if the address cannot be bound."""
    argv = list(sys.argv if args is None else [PROG, *args])
    problem, _ = check_ros_arguments(argv)   # before rclpy reads them (a missing params file)
    if problem:
        print(f'{PROG}: {problem}', file=sys.stderr)
        return 2
    params = overrides(parse_args(argv))
    try:   # a lambda, not a partial: --help finds PARAMETERS by the factory's module
        return run(lambda: Bridge(parameter_overrides=params), prog=PROG, args=argv,
                   process=args is None)
    except ServeError as exc:
        return report(PROG, exc, 1)


if __name__ == '__main__':
    sys.exit(main())
