"""The one way to run nodes in this workspace: ``main = lambda args=None: run(MyNode, ...)``.

:func:`run` applies the project's DDS settings (:func:`dds_defaults`: discovery on this
machine only, the Fast DDS writer profile), initialises rclpy without its own signal handlers,
builds the nodes, spins them and returns the exit status:

* 0 when a signal (SIGINT, SIGTERM) asked it to stop, or every node finished with status 0;
* the status a node finished with (``node.exit_code``, e.g. 1 for the clock's step timeout);
* 2 with one line on stderr when a node refused a parameter (:class:`ParameterError`).

``-h``/``--help`` (before ``--ros-args``) prints each node's parameters, their defaults and
meaning (its module's ``PARAMETERS`` table), and returns 0 without starting ROS.

Signals only set a flag that the spin loop reads between slices: an exception raised inside a
signal handler can surface in the middle of rclpy's C++ code, which mangles it. A node that
can finish by itself has ``done`` (an rclpy Future); the runner removes it from the executor
when it completes and returns once every node is done. Several factories compose several
nodes into one process, on one executor, as composable nodes share a container.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence

from auv_common.dds import dds_defaults
from auv_common.errors import ParameterError
from auv_common.stop import StopFlag

#: Wall seconds the executor spins between looks at the stop flag and the nodes' ``done``.
SLICE_S = 0.2
#: Wall seconds a finishing node waits for subscribers to acknowledge what it published.
FLUSH_S = 2.0


def make_executor(context=None):
    """rclpy's EventsExecutor (twice the message rate of the single-threaded one here).

    ``AUV_EXECUTOR=single`` selects the SingleThreadedExecutor instead, for comparison.
    """
    if os.environ.get('AUV_EXECUTOR', 'events') != 'single':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def spin_nodes(executor, nodes: Sequence, stop: StopFlag, *, context=None) -> int:
    """Spin until every node is done, the stop flag is set, or rclpy shuts down.

    EventsExecutor's ``spin()`` never runs a callback in rclpy 7.1.6 (checked here), so it is
    spun in bounded slices. Returns the exit status of the nodes that finished (0 if none
    failed); a finished node is removed from the executor and destroyed.
    """
    import rclpy
    from rclpy.task import Future

    live = [n for n in nodes if not getattr(n, 'destroyed', False)]
    code = 0
    idle = Future()  # a future nobody completes: spin a whole slice when no node can finish
    while live and not stop.requested and rclpy.ok(context=context):
        done = [n for n in live if _done(n)]
        for n in done:
            code = code or int(getattr(n, 'exit_code', 0) or 0)
            executor.remove_node(n)
            flush(n)
            n.destroy_node()
            n.destroyed = True
            live.remove(n)
        if not live:
            break
        pending = next((n.done for n in live if getattr(n, 'done', None) is not None), idle)
        executor.spin_until_future_complete(pending, timeout_sec=SLICE_S)
    return code


def flush(node, timeout_s: float = FLUSH_S) -> None:
    """Wait (bounded) until every reliable subscriber acknowledged the node's last messages.

    A process that exits right after publishing otherwise takes its final messages with it:
    a planned loss lost the last 0.4 s of odometry from the recording that way.
    """
    from rclpy.duration import Duration

    for pub in list(node.publishers):
        pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))


def _done(node) -> bool:
    done = getattr(node, 'done', None)
    return done is not None and done.done()


def usage(prog: str, factories: Sequence[Callable[[], object]]) -> str:
    """The help text of a node entry point, from its nodes' ``PARAMETERS`` tables."""
    lines = [f'usage: {prog} [--ros-args -r __ns:=/NS -p NAME:=VALUE ... '
             f'--params-file FILE]', '',
             f'ROS 2 node{"s" if len(factories) > 1 else ""}. Parameters (default: meaning):']
    for factory in factories:
        table = getattr(sys.modules.get(getattr(factory, '__module__', ''), None),
                        'PARAMETERS', {})
        if len(factories) > 1:
            lines.append(f'  {getattr(factory, "__name__", factory)}:')
        for name, p in table.items():
            lines.append(f'  {name} ({p.default!r}): {p.description}')
    return '\n'.join(lines)


def _wants_help(args: Sequence[str]) -> bool:
    own = list(args)[1:]
    if '--ros-args' in own:
        own = own[:own.index('--ros-args')]
    return any(a in ('-h', '--help') for a in own)


def run(*factories: Callable[[], object], prog: str, args: Sequence[str] | None = None) -> int:
    """Build one node per factory (kwargs-free, e.g. the Node subclass), spin, return the status.

    ``args`` are the command line (``sys.argv`` when None), ``--ros-args`` included.
    """
    if _wants_help(sys.argv if args is None else ['', *args]):
        from auv_common.cli import emit

        emit(usage(prog, factories))
        return 0
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    dds_defaults()
    stop = StopFlag()
    previous = stop.install()
    rclpy.init(args=None if args is None else list(args),
               signal_handler_options=SignalHandlerOptions.NO)
    nodes: list = []
    try:
        for factory in factories:
            nodes.append(factory())
        executor = make_executor()
        for n in nodes:
            executor.add_node(n)
        return spin_nodes(executor, nodes, stop)
    except ParameterError as exc:
        print(f'{prog}: bad parameter {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
    finally:
        for n in nodes:
            if not getattr(n, 'destroyed', False):
                n.destroy_node()
        rclpy.try_shutdown()
        StopFlag.restore(previous)
