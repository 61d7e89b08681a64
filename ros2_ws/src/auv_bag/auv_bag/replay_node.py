"""``auv-replay``: plays a rosbag2 recording back onto the graph, bytes as recorded.

    auv-replay BAG [--rate R] [--topics T ...] [--start-offset S] [--playback-duration S]
               [--remap FROM:=TO ...] [--loop] [--no-clock] [--delay S]
               [--wait-for-subscribers] [--clock-period S]

Every recorded topic (or those named) gets a publisher with the recorded QoS: reliable only if
every recorded publisher was, transient-local only if every one was (so a late subscriber still
gets latched messages). Depth: the recorded keep-last depth, else 100 for transient-local
topics and 1000 for volatile ones. Messages go out raw at their log times scaled by ``1/rate``
(``auv_bag.playback``), from ``--start-offset`` seconds into the bag for
``--playback-duration`` seconds, as ``ros2 bag play`` does; ``--remap`` renames topics (rcl
remapping rules). A split bag plays file after file.

``/clock`` follows the recording's timeline (a recorded ``/clock`` is then not republished;
with ``--no-clock`` it is, as recorded). The player runs on wall time; it plays in a worker
thread, so the executor keeps serving the node, and exits 0 when it has played, 130 on
SIGINT, 143 on SIGTERM. Exit status 2 with one line: a bag that is missing, damaged or not a
bag (the file and the problem); ``--start-offset`` beyond the bag's last message, or
``--topics`` matching none of its topics (the option, the value, and the bag's duration or
topics).
"""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import dataclass

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg

from auv_bag.discovery_node import message_class, ros_qos
from auv_bag.errors import BagError, UsageError, report
from auv_bag.playback import Playback, Window
from auv_bag.qos import all_latched, all_reliable, replay_depth
from auv_bag.reader import BagInfo, bag_info, read_messages
from auv_common import convert, qos
from auv_common.cli import ArgumentParser, pipe_safe
from auv_common.node import run

PROG = 'auv-replay'
CLOCK_TOPIC = '/clock'


@dataclass(frozen=True)
class PlayOptions:
    """What to play and how, as the ``auv-replay`` command line gives it."""
    bag: str
    rate: float = 1.0
    topics: tuple[str, ...] = ()
    start_offset: float = 0.0  # [s] into the bag
    duration: float | None = None  # [s] of log time; None: to the end
    remap: tuple[str, ...] = ()  # FROM:=TO
    loop: bool = False
    clock: bool = True
    clock_period: float = 0.05  # wall seconds between /clock ticks during gaps
    delay: float = 0.5  # wall seconds between creating publishers and the first message
    wait_for_subscribers: bool = False
    wait_timeout: float = 20.0


class Player(Node):
    """Publishers for a bag's topics, and a worker thread that plays it (``done`` when over;
    ``exit_code`` 2 if the bag turned out damaged while playing)."""

    def __init__(self, options: PlayOptions, info: BagInfo | None = None, **kwargs):
        remaps = [a for rule in options.remap for a in ('-r', rule)]
        super().__init__('player', cli_args=['--ros-args', *remaps] if remaps else None,
                         **kwargs)
        self.options = options
        self.info = info or bag_info(options.bag)
        self.window = Window.of(self.info.start_ns, options.start_offset, options.duration)
        self.pubs = {}
        for t in self.info.topics:
            if (options.topics and t.name not in options.topics) or \
                    (t.name == CLOCK_TOPIC and options.clock):
                continue  # /clock: we publish our own on the recording's timeline
            try:
                cls = message_class(t.type)
            except (ImportError, AttributeError, ValueError) as exc:
                self.get_logger().warning(f'not replaying {t.name}: {t.type} ({exc})')
                continue
            self.pubs[t.name] = self.create_publisher(cls, t.name, ros_qos(
                all_reliable(t.qos, default=True), all_latched(t.qos), replay_depth(t.qos)))
        self.clock_pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, qos.CLOCK) \
            if options.clock else None
        w = self.window
        end = self.info.end_ns if w.end_ns is None else min(w.end_ns, self.info.end_ns)
        self.get_logger().info(
            f'replaying {options.bag}: {len(self.pubs)} topic(s), '
            f'{max(0, end - w.start_ns) / 1e9:.1f} s of recording at {options.rate:g}x'
            f'{", looped" if options.loop else ""}')
        self.done, self.exit_code = Future(), 0
        self._stop, self._finished = threading.Event(), threading.Event()
        self.playback = Playback(
            lambda: read_messages(options.bag, topics=list(self.pubs), info=self.info,
                                  start_ns=self.window.start_ns, end_ns=self.window.end_ns),
            t0_ns=self.window.start_ns, rate=options.rate, clock_period=options.clock_period,
            publish=lambda topic, data: self.pubs[topic].publish(data),
            publish_clock=self.publish_clock if self.clock_pub else None, stop=self._stop)
        # the worker only sets an Event; a timer on the executor completes ``done``
        self.create_timer(0.05, self._check_finished,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._worker = threading.Thread(target=self._play, name='player', daemon=True)
        self._worker.start()

    def publish_clock(self, t_ns: int) -> None:
        """Publish ``/clock`` at recording time ``t_ns`` [ns]."""
        assert self.clock_pub is not None
        self.clock_pub.publish(convert.clock_msg(t_ns))

    def _wait_for_subscribers(self) -> None:
        for _ in range(int(self.options.wait_timeout / 0.05)):
            if all(p.get_subscription_count() > 0 for p in self.pubs.values()) or \
                    self._stop.wait(0.05):
                return
        self.get_logger().warning('not every topic has a subscriber; playing anyway')

    def _play(self) -> None:
        try:
            if self.options.wait_for_subscribers:
                self._wait_for_subscribers()
            self._stop.wait(self.options.delay)
            while not self._stop.is_set():
                self.playback.play()
                if not self.options.loop:
                    break
            for p in self.pubs.values():
                if p.qos_profile.reliability == ReliabilityPolicy.RELIABLE and \
                        not self._stop.is_set():
                    p.wait_for_all_acked(Duration(seconds=5))
        except BagError as exc:
            print(f'{PROG}: {exc}', file=sys.stderr, flush=True)
            self.exit_code = 2
        finally:  # whatever happened, the node finishes (a bug's traceback is printed)
            self._finished.set()

    def _check_finished(self) -> None:
        if self._finished.is_set() and not self.done.done():
            if not self.exit_code:
                print(f'{PROG}: {self.playback.sent} messages on {len(self.pubs)} topics from '
                      f'{self.options.bag}', file=sys.stderr)
            self.done.set_result(self.exit_code)

    def destroy_node(self) -> None:
        """Stop the worker (waiting up to 10 s for it to end), then destroy the node."""
        self._stop.set()
        self._worker.join(10.0)
        super().destroy_node()


def seconds(low: float, *, strict: bool):
    """An argparse type: a float > ``low`` if ``strict``, else >= ``low``."""
    def parse(text: str) -> float:
        value = float(text)
        if not (value > low if strict else value >= low):
            raise argparse.ArgumentTypeError(f'must be {">" if strict else ">="} {low}')
        return value
    return parse


def remap_rule(text: str) -> str:
    """An argparse type: one remapping rule ``FROM:=TO``, neither side empty."""
    if text.count(':=') != 1 or text.startswith(':=') or text.endswith(':='):
        raise argparse.ArgumentTypeError(f'expected FROM:=TO, got {text!r}')
    return text


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(the player's own arguments, what rclpy gets: the program and ``--ros-args ...``).
    rcl must not see ``--remap`` rules: it takes a bare ``FROM:=TO`` for a (deprecated)
    process-wide remapping."""
    i = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    return argv[1:i], [argv[0], *argv[i:]]


def parse_args(args: list[str]) -> PlayOptions:
    """The PlayOptions of the player's own arguments (program name excluded)."""
    ap = ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    ap.add_argument('bag', help='rosbag2 folder (or one .mcap file)')
    ap.add_argument('--rate', type=seconds(0, strict=True), default=1.0,
                    help='playback speed factor (default 1)')
    ap.add_argument('--topics', nargs='+', default=[], metavar='T', help='replay only these')
    ap.add_argument('--start-offset', type=seconds(0, strict=False), default=0.0, metavar='S',
                    help='start S seconds into the bag')
    ap.add_argument('--playback-duration', type=seconds(0, strict=True), metavar='S',
                    help='play S seconds of the recording (default: to the end)')
    ap.add_argument('--remap', nargs='+', type=remap_rule, default=[], metavar='FROM:=TO',
                    help='publish topic FROM as TO')
    ap.add_argument('--loop', action='store_true', help='play again and again')
    ap.add_argument('--no-clock', action='store_true',
                    help='do not publish /clock (a recorded /clock is then replayed as is)')
    ap.add_argument('--clock-period', type=seconds(0, strict=True), default=0.05, metavar='S',
                    help='wall seconds between /clock ticks in gaps (default 0.05)')
    ap.add_argument('--delay', type=seconds(0, strict=False), default=0.5, metavar='S',
                    help='wall seconds to wait before the first message (default 0.5)')
    ap.add_argument('--wait-for-subscribers', action='store_true',
                    help='first wait (up to 20 s) until every topic has a subscriber')
    o = ap.parse_args(args)
    return PlayOptions(o.bag, o.rate, tuple(o.topics), o.start_offset, o.playback_duration,
                       tuple(o.remap), o.loop, not o.no_clock, o.clock_period, o.delay,
                       o.wait_for_subscribers)


def check_request(options: PlayOptions, info: BagInfo) -> None:
    """UsageError when the options would play nothing of the bag ``info`` describes.

    Parameters
    ----------
    options : PlayOptions
        The command line.
    info : BagInfo
        The bag.

    Raises
    ------
    UsageError
        ``--topics`` names none of the bag's topics, or ``--start-offset`` lies beyond its
        last message (an offset equal to the duration plays the last log time).
    """
    names = sorted(t.name for t in info.topics)
    if options.topics and not set(options.topics) & set(names):
        shown = ', '.join(names[:8]) + (f', ... ({len(names)} in all)' if len(names) > 8 else '')
        raise UsageError(f'--topics {" ".join(options.topics)}',
                         f'matches no topic of {info.path} (it holds {shown or "no topic"})')
    if options.start_offset > 0 and \
            Window.of(info.start_ns, options.start_offset).start_ns > info.end_ns:
        raise UsageError(f'--start-offset {options.start_offset:g}',
                         f'beyond the end of {info.path} (it lasts '
                         f'{info.duration_ns / 1e9:.3f} s, {info.message_count} messages)')


@pipe_safe  # --help into a closed pipe ends quietly
def main(args=None) -> int:
    """Play the bag; exit status 0, 2 if it is missing or damaged or the options play nothing of
    it, 130 on SIGINT, 143 on SIGTERM."""
    own, ros_args = split_ros_args(list(sys.argv if args is None else [PROG, *args]))
    options = parse_args(own)
    try:
        info = bag_info(options.bag)
        check_request(options, info)
        return run(lambda: Player(options, info), prog=PROG, args=ros_args,
                   process=args is None)
    except BagError as exc:
        return report(PROG, exc, 2)


if __name__ == '__main__':
    sys.exit(main())
