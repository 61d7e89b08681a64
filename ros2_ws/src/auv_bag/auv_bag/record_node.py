"""``auv-record``: records every topic of a ROS 2 graph, as serialized bytes, to a rosbag2 bag.

    auv-record [-o DIR] [--topics T ...] [--exclude REGEX] [--use-sim-time] [--overwrite]
               [--static-tf FILE.yaml] [--tf-from-odometry] [--custom-data KEY=VALUE ...]
               [--max-bag-duration S] [--max-bag-size BYTES] [--ros-args ...]

The graph is polled (``poll_period``, wall time), so topics that appear later are recorded too.
A topic is subscribed once it has a publisher, raw (no deserialising), with QoS adapted to its
publishers as rosbag2 does: reliable only if every publisher is, transient-local only if every
one is, keep-last ``depth``. A message's log time is its receive time on the node's clock:
simulated time with ``use_sim_time`` (so the bag replays on the sim timeline).
``custom_data`` (``--custom-data KEY=VALUE ...``, as ``ros2 bag record`` takes it) is stored in
the bag's ``metadata.yaml`` ``custom_data`` and its MCAP metadata (``auv-bag info`` prints it):
``auv-mission`` names the planner's optimiser there (``optimizer=gwo (auv_planner 0.1.0)``).

Every ``flush_period`` of wall time the chunk in progress is written and the file flushed, so a
``kill -9`` loses at most that much; ``metadata.yaml`` is refreshed every ``metadata_period``.
SIGINT/SIGTERM finish the bag (summary, statistics, metadata.yaml) and exit 130/143. A bag that
cannot be written (a folder that cannot be made, a full disk, a file-size limit) stops the
recorder with one line naming the file and the problem, and exit status 1; the bag up to the
last flush stays readable (``auv-bag recover DIR``). A bad parameter, or an output folder that
holds a recording without ``--overwrite``, exits with 2 and one line.
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import signal
import sys
import time
from enum import Enum

from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from auv_bag.discovery_node import FoundTopic, TopicSkipped, TopicWatcher
from auv_bag.errors import BagError, BagExistsError, MsgDefError, report
from auv_bag.recording import Recording, TopicFilter
from auv_bag.tf import load_static_transforms
from auv_bag.writer import BagWriter, Compression, Split
from auv_common.checks import choice, natural, non_negative, positive, strings
from auv_common.cli import ArgumentParser, pipe_safe
from auv_common.errors import ParameterError
from auv_common.lockstep import RECORDER_NODE
from auv_common.node import check_ros_arguments, run
from auv_common.params import Param, add_options, declare_parameters, option_overrides

PROG = 'auv-record'


class Executor(Enum):
    """The executor auv_common's runner spins (its ``AUV_EXECUTOR`` setting)."""

    EVENTS = 'events'
    SINGLE = 'single'


def at_least(low: int):
    """A parameter check: an integer >= ``low`` (a bool is refused)."""
    def check(name: str, value):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ParameterError(name, f'must be an integer >= {low}', value)
        return value
    return check


def regex(name: str, value: str) -> str:
    """Check a parameter is a valid regular expression; returns it."""
    try:
        re.compile(value)
    except re.error as exc:
        raise ParameterError(name, f'not a regular expression ({exc})', value) from None
    return value


def key_values(name: str, value) -> dict[str, str]:
    """Check a parameter is a list of distinct ``KEY=VALUE`` strings; returns them as a dict."""
    out: dict[str, str] = {}
    for item in strings(name, value):
        key, eq, text = item.partition('=')
        if not eq or not key.strip():
            raise ParameterError(name, 'each entry must be KEY=VALUE', item)
        if key in out:
            raise ParameterError(name, f'key {key!r} given twice', item)
        out[key] = text
    return out


def non_empty(name: str, value: str) -> str:
    """Check the ``output`` parameter names a bag folder (is not empty); returns it."""
    if not value:
        raise ParameterError(name, 'must name the bag folder', value)
    return value


PARAMETERS = {
    'output': Param('', 'bag folder to write (rosbag2, MCAP storage)', non_empty),
    'topics': Param([], 'topics to record (exact names); empty: every topic', strings),
    'exclude': Param('', 'regular expression; matching topics are not recorded', regex),
    'include_hidden': Param(False, 'also record hidden topics (a name part starting with _)'),
    'depth': Param(1000, 'keep-last depth of each subscription [messages]', at_least(1)),
    'poll_period': Param(0.5, 'wall seconds between looks at the graph', positive),
    'flush_period': Param(0.5, 'wall seconds between chunk flushes (kill -9 loses that)',
                          positive),
    'metadata_period': Param(2.0, 'wall seconds between metadata.yaml refreshes', positive),
    'compression': Param('zstd', 'MCAP chunk compression: none, lz4 or zstd', choice(Compression)),
    'chunk_size': Param(1 << 20, 'bytes after which a chunk is closed anyway', at_least(1024)),
    'overwrite': Param(False, 'replace a recording already in the output folder'),
    'max_bag_duration': Param(0.0, 'split after this log-time span per file [s]; 0: never',
                              non_negative),
    'max_bag_size': Param(0, 'split after this many bytes per file; 0: never', natural),
    'static_tf': Param('', 'YAML file of static transforms for /tf_static (see auv_bag.tf)'),
    'tf_from_odometry': Param(False, 'write /tf from every nav_msgs/Odometry topic'),
    'custom_data': Param([], 'KEY=VALUE pairs stored in the bag\'s metadata (custom_data)',
                         key_values),
}


def open_recording(p: dict) -> Recording:
    """The bag of the parameters ``p`` (static transforms read first: a bad file leaves no
    empty bag behind)."""
    transforms = load_static_transforms(p['static_tf']) if p['static_tf'] else []
    split = Split(int(round(p['max_bag_duration'] * 1e9)), p['max_bag_size'])
    writer = BagWriter(p['output'], compression=p['compression'], chunk_size=p['chunk_size'],
                       overwrite=p['overwrite'], split=split, custom_data=p['custom_data'])
    return Recording(writer, static_tf=transforms, tf_from_odometry=p['tf_from_odometry'])


class Recorder(Node):
    """Subscribes to every wanted topic raw and writes its bytes to a :class:`Recording`.

    ``done`` completes (``exit_code`` 1) when the bag cannot be written; a signal ends the
    recording through ``destroy_node``, which finishes the bag.
    """

    def __init__(self, **kwargs):
        super().__init__(RECORDER_NODE, **kwargs)
        p = declare_parameters(self, PARAMETERS)
        topic_filter = TopicFilter(p['topics'], p['exclude'],
                                   include_hidden=p['include_hidden'])
        self.metadata_period = p['metadata_period']
        self.done, self.exit_code = Future(), 0
        try:
            self.recording = open_recording(p)
        except BaseException:
            super().destroy_node()
            raise
        self._last_meta = time.monotonic()
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # timers run on wall time
        self.watcher = TopicWatcher(self, topic_filter, p['depth'], self.sink,
                                    poll_period=p['poll_period'], verb='recording')
        self.create_timer(p['flush_period'], self.flush, clock=steady)
        sim = self.get_parameter('use_sim_time').value
        self.get_logger().info(f'recording to {self.recording.writer.path} '
                               f'({"sim" if sim else "system"} time)')
        self.watcher.poll()

    def sink(self, topic: FoundTopic):
        """The callback of a found topic's bytes: written at their receive time."""
        try:
            sink = self.recording.sink(topic.info)
        except MsgDefError as exc:
            raise TopicSkipped(str(exc)) from None
        except BagError as exc:
            self.fail(exc)
            raise TopicSkipped('the bag cannot be written') from None
        now, fail = self.get_clock().now, self.fail

        def on_message(data: bytes) -> None:
            try:
                sink(now().nanoseconds, data)
            except BagError as exc:
                fail(exc)

        return on_message

    def flush(self) -> None:
        """Write the chunk in progress to the file and flush it.

        ``metadata.yaml`` is rewritten too once ``metadata_period`` has passed since the last time;
        a write error stops the recorder (``fail``).
        """
        refresh = time.monotonic() - self._last_meta >= self.metadata_period
        try:
            self.recording.flush(metadata=refresh)
        except BagError as exc:
            return self.fail(exc)
        if refresh:
            self._last_meta = time.monotonic()
        return None

    def fail(self, exc: BagError) -> None:
        """The bag cannot be written: say so once, and finish with status 1."""
        if self.done.done():
            return
        writer = self.recording.writer
        print(f'{PROG}: {exc}; recording stopped after {writer.message_count} messages '
              f'(`auv-bag recover {writer.path}` keeps what was flushed)',
              file=sys.stderr, flush=True)
        self.exit_code = 1
        self.done.set_result(1)

    def drain(self) -> int:
        """Write what the subscriptions hold that the executor has not taken yet; returns how
        many messages that was.

        A recorder that lags the graph holds its backlog in its readers' queues (``depth`` per
        topic): stopped without this, it would leave that backlog out of the bag. Each topic
        is taken in its order, at most ``depth`` messages (a graph still publishing cannot keep
        it here), at the log time of now.
        """
        taken = 0
        for sub in list(self.watcher.subscriptions.values()):
            for _ in range(self.watcher.depth):
                try:
                    with sub.handle:
                        got = sub.handle.take_message(sub.msg_type, sub.raw)
                except InvalidHandle:   # destroyed already: nothing left to take
                    break
                if got is None:
                    break
                sub.callback(got[0])
                taken += 1
        return taken

    def destroy_node(self) -> None:
        """Write the backlog (``drain``), finish the bag (once) and print what was written,
        then destroy the node."""
        writer = self.recording.writer
        if not writer.closed and writer.error is None:
            self.drain()
        if not writer.closed:
            try:
                meta = self.recording.close()
            except BagError as exc:
                self.fail(exc)
            else:
                if writer.error is None:
                    files = len(meta['files'])
                    print(f'{PROG}: {meta["message_count"]} messages on {len(writer.topics)} '
                          f'topics written to {writer.path}'
                          + (f' ({files} files)' if files > 1 else ''), file=sys.stderr)
                lost = self.watcher.lost
                if lost:
                    print(f'{PROG}: {sum(lost.values())} messages lost before they reached '
                          f'the recorder, on {len(lost)} topics (most: '
                          f'{max(lost, key=lambda t: lost[t])})', file=sys.stderr)
        super().destroy_node()


#: Parameters that are also options (``--flush-period`` sets ``flush_period``), with metavars.
OPTIONS = {'topics': 'T', 'exclude': 'REGEX', 'overwrite': None, 'include_hidden': None,
           'compression': None, 'flush_period': 'S', 'static_tf': 'FILE',
           'tf_from_odometry': None, 'max_bag_duration': 'S', 'max_bag_size': 'BYTES',
           'custom_data': 'KEY=VALUE'}


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The ``auv-record`` options in ``argv`` (program name first; ROS arguments are dropped)."""
    ap = ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    ap.add_argument('-o', '--output', help='bag folder (default bags/rec-<date>-<time>)')
    ap.add_argument('--use-sim-time', action='store_true', help='log times from /clock')
    add_options(ap, PARAMETERS, OPTIONS,
                choices={'compression': [c.value for c in Compression]})
    ap.add_argument('--executor', choices=[e.value for e in Executor], help='default events')
    return ap.parse_args(remove_ros_args(argv)[1:])


def overrides(opts: argparse.Namespace, argv: list[str]) -> list[Parameter]:
    """Parameters for what the command line gave (so ``--ros-args -p name:=value`` still
    works for the rest)."""
    out = option_overrides(opts, OPTIONS, use_sim_time=opts.use_sim_time)
    if opts.output or '--ros-args' not in argv:
        default = os.path.join('bags', datetime.datetime.now().strftime('rec-%Y%m%d-%H%M%S'))
        out.append(Parameter('output', value=opts.output or default))
    return out


@pipe_safe  # --help into a closed pipe ends quietly
def main(args=None) -> int:
    """Record until a signal or a write error.

    Exit status 130 (SIGINT) or 143 (SIGTERM) once the bag is finished, 1 if it cannot be
    written, 2 for a bad parameter or an output folder in use without ``--overwrite``.
    """
    argv = list(sys.argv if args is None else [PROG, *args])
    problem, _ = check_ros_arguments(argv)   # before rclpy reads them (a missing params file)
    if problem:
        print(f'{PROG}: {problem}', file=sys.stderr)
        return 2
    opts = parse_args(argv)
    # a file-size limit (ulimit -f) must fail the write (EFBIG), not kill the recorder
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    if opts.executor:
        os.environ['AUV_EXECUTOR'] = Executor(opts.executor).value
    params = overrides(opts, argv)
    nodes: list[Recorder] = []

    def recorder() -> Recorder:
        nodes.append(Recorder(parameter_overrides=params))
        return nodes[-1]

    try:
        code = run(recorder, prog=PROG, args=argv, process=args is None)
    except BagError as exc:       # an output in use is bad input; a failed write, a failure
        return report(PROG, exc, 2 if isinstance(exc, BagExistsError) else 1)
    # a bag that could not be written or finished is a failure, whatever ended the recording
    return 1 if any(n.exit_code for n in nodes) else code


if __name__ == '__main__':
    sys.exit(main())
