"""The one way to run nodes in this workspace: ``main = lambda args=None: run(MyNode, ...)``.

:func:`run` applies the project's DDS settings (:func:`dds_defaults`: discovery on this
machine only, the Fast DDS writer profile), initialises rclpy without its own signal handlers,
builds the nodes, spins them and returns the exit status:

* 0 when every node finished with status 0;
* the status a node finished with (``node.exit_code``, e.g. 1 for the clock's step timeout);
* 2 with one line on stderr for bad input, before the node runs: a ``--params-file`` that
  cannot be read or is no YAML mapping, a ``-p`` that is not ``NAME:=VALUE`` (checked before
  rclpy starts), a parameter a node refused (:class:`ParameterError`), or an override that
  names no parameter the nodes declare (:func:`unknown_overrides`);
* 130 when SIGINT asked it to stop, 143 for SIGTERM (128 + the signal's number).

``-h``/``--help`` (before ``--ros-args``) prints each node's parameters, their defaults and
meaning (its module's ``PARAMETERS`` table), and returns 0 without starting ROS.

Signals only set a flag that the spin loop reads between slices: an exception raised inside a
signal handler can surface in the middle of rclpy's C++ code, which mangles it. A node that
can finish by itself has ``done`` (an rclpy Future); the runner removes it from the executor
when it completes and returns once every node is done. Several factories compose several
nodes into one process, on one executor, as composable nodes share a container.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from auv_common.dds import dds_defaults
from auv_common.errors import ParameterError
from auv_common.stop import StopFlag, ignore_stops

#: Wall seconds the executor spins between looks at the stop flag and the nodes' ``done``.
SLICE_S = 0.2
#: Wall seconds a finishing node waits for subscribers to acknowledge what it published.
FLUSH_S = 2.0


#: Modules rclpy imports only when it builds its first node (parameter and type-description
#: services, the type-support loader and the IDL parser it pulls in).
FIRST_NODE_MODULES = ('rosidl_generator_py.import_type_support_impl', 'rosidl_parser.parser',
                      'rcl_interfaces.msg', 'rcl_interfaces.srv', 'service_msgs.msg',
                      'type_description_interfaces.msg', 'type_description_interfaces.srv',
                      'rclpy.parameter_service', 'rclpy.type_description_service')


def warm_up() -> None:
    """Do in this process, before any rclpy context exists, the work every process otherwise
    does for its first node and first log line (about 0.4 CPU s): import what rclpy imports
    then, load the type support of a node's own services and topics, and fill the module
    table :mod:`inspect` builds to name a log line's caller. A zygote
    (:mod:`auv_common.zygote`) calls it once, so that each child it forks starts warm."""
    import importlib
    import inspect

    for name in FIRST_NODE_MODULES:
        with contextlib.suppress(ImportError):
            importlib.import_module(name)
    from rcl_interfaces import msg, srv

    for cls in (srv.DescribeParameters, srv.GetParameters, srv.GetParameterTypes,
                srv.ListParameters, srv.SetParameters, srv.SetParametersAtomically,
                msg.Log, msg.ParameterEvent):
        type(cls).__import_type_support__()
    frame = inspect.currentframe()
    if frame is not None:
        inspect.getframeinfo(frame)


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


def ros_arguments(args: Sequence[str]) -> list[str]:
    """The arguments of every ``--ros-args`` section of ``args`` (each ends at ``--``)."""
    out: list[str] = []
    inside = False
    for a in args:
        if a == '--ros-args':
            inside = True
        elif a == '--' and inside:
            inside = False
        elif inside:
            out.append(a)
    return out


@dataclass(frozen=True)
class Override:
    """A parameter value the command line gives: ``-p NAME:=VALUE`` (``node`` None: every
    node of the process) or an entry of a ``--params-file`` (``node``: the node name or
    pattern it is filed under, fully qualified, e.g. ``/auv0/sim`` or ``/**``)."""

    name: str
    node: str | None
    source: str            # the option as the user typed it, for the message

    @property
    def wildcard(self) -> bool:
        """True when it goes to any node (``-p``, ``/**``, a pattern with ``*``)."""
        return self.node is None or '*' in self.node

    def addresses(self, fqn: str) -> bool:
        """Whether the node with fully qualified name ``fqn`` receives it."""
        if self.node is None:
            return True
        pattern = re.escape(self.node).replace(r'/\*\*', '(/.*)?').replace(r'\*', '[^/]*')
        return re.fullmatch(pattern, fqn) is not None


def _file_overrides(path: str, doc: object) -> Iterator[Override]:
    """The parameters of a params file's document: node keys (nested namespaces joined)
    down to ``ros__parameters``, nested parameter groups joined with dots."""
    def nodes(d: dict, prefix: str) -> Iterator[tuple[str, dict]]:
        for key, value in d.items():
            node = prefix + '/' + str(key).strip('/')
            if isinstance(value, dict) and 'ros__parameters' in value:
                yield node, value['ros__parameters'] or {}
            elif isinstance(value, dict):
                yield from nodes(value, node)

    def names(d: dict, prefix: str = '') -> Iterator[str]:
        for key, value in d.items():
            if isinstance(value, dict):
                yield from names(value, f'{prefix}{key}.')
            else:
                yield f'{prefix}{key}'

    if isinstance(doc, dict):
        for node, params in nodes(doc, ''):
            if isinstance(params, dict):
                for name in names(params):
                    yield Override(name, node, f'--params-file {path} ({node}: {name})')


def check_ros_arguments(args: Sequence[str]) -> tuple[str | None, list[Override]]:
    """The first problem with the ``--ros-args`` of ``args`` (one line) or None, and the
    parameter overrides they give: each ``-p`` must be ``NAME:=VALUE``, each
    ``--params-file`` a readable YAML mapping."""
    import yaml

    ros = ros_arguments(args)
    overrides: list[Override] = []
    for i, a in enumerate(ros):
        value = ros[i + 1] if i + 1 < len(ros) else None
        if a in ('-p', '--param'):
            name, sep, _ = (value or '').partition(':=')
            if value is None or not sep or not name:
                return f'{a} {value or ""}'.strip() + ': expected NAME:=VALUE', overrides
            if ':' not in name:                  # NODE:NAME:=VALUE: left to rcl
                overrides.append(Override(name, None, f'{a} {value}'))
        elif a == '--params-file':
            if value is None:
                return '--params-file: expected a FILE', overrides
            try:
                with open(value, encoding='utf-8') as f:
                    # libyaml: a large fleet's file (every formation node lists every
                    # edge) takes seconds to parse in pure Python, in every process
                    doc = yaml.load(f, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
            except OSError as exc:
                return f'--params-file {value}: cannot read it ({exc.strerror or exc})', \
                    overrides
            except (yaml.YAMLError, UnicodeDecodeError) as exc:
                first = ' '.join(str(exc).split())[:160]
                return f'--params-file {value}: not a YAML parameter file ({first})', overrides
            if not isinstance(doc, dict):
                return (f'--params-file {value}: not a YAML parameter file (no mapping of '
                        f'node names)'), overrides
            overrides.extend(_file_overrides(value, doc))
    return None, overrides


def unknown_overrides(nodes: Sequence, overrides: Sequence[Override]) -> list[Override]:
    """Overrides addressed to the nodes that name none of their declared parameters.

    One filed under a node's fully qualified name counts for that node alone; one for any
    node (``-p``, ``/**``, a pattern) is unknown when no node of the process that receives
    it declares it (a composed process's nodes declare different parameters). Parameters
    rclpy declares itself (``use_sim_time``) are declared parameters too.
    """
    out = []
    for o in overrides:
        receivers = [n for n in nodes if o.addresses(n.get_fully_qualified_name())]
        if not receivers:
            continue                             # for another process's nodes
        if o.wildcard:
            unknown = not any(n.has_parameter(o.name) for n in receivers)
        else:
            unknown = any(not n.has_parameter(o.name) for n in receivers)
        if unknown:
            out.append(o)
    return out


class HeldStderr:
    """What went to file descriptor 2 inside :func:`held_stderr`; :meth:`release` writes it
    out (once), unless :meth:`drop` was called."""

    def __init__(self, file) -> None:
        self.file = file
        self.dropped = False

    def drop(self) -> None:
        """Forget what was held: the run ends with one line of its own."""
        self.dropped = True

    def release(self) -> None:
        """Write what was held to stderr (nothing if dropped or done already)."""
        if not self.dropped:
            self.file.seek(0)
            data = self.file.read()
            with contextlib.suppress(OSError):
                os.write(2, data)
        self.dropped = True


@contextlib.contextmanager
def held_stderr() -> Iterator[HeldStderr]:
    """Hold back what anything (rcl's and the nodes' logging included) writes to stderr while
    inside, so that bad input found there ends in one line; on the way out it is written
    after all unless :meth:`HeldStderr.drop` was called (a few milliseconds late)."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:                 # no stderr at all: nothing to hold
        yield HeldStderr(None)
        return
    with tempfile.TemporaryFile() as f:
        held = HeldStderr(f)
        os.dup2(f.fileno(), 2)
        try:
            yield held
        finally:
            with contextlib.suppress(OSError, ValueError):
                sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            held.release()


def _destroy(nodes: Sequence) -> None:
    for n in nodes:
        if not getattr(n, 'destroyed', False):
            n.destroy_node()
            n.destroyed = True


def run(*factories: Callable[[], object], prog: str, args: Sequence[str] | None = None,
        process: bool | None = None) -> int:
    """Build one node per factory (kwargs-free, e.g. the Node subclass), spin, return the status.

    ``args`` are the command line (``sys.argv`` when None), ``--ros-args`` included.
    ``process`` (default: ``args is None``, a console script's own call) says the caller is the
    process's entry point, about to exit with the status: the stop handlers then give way to
    :func:`auv_common.stop.ignore_stops` rather than to the handlers before, so a stop request
    during the interpreter's exit leaves the status as it is; a caller that embeds the runner
    (a test) gets its own handlers back.
    """
    argv = list(sys.argv if args is None else ['', *args])
    if _wants_help(argv):
        from auv_common.cli import emit

        emit(usage(prog, factories))
        return 0
    problem, overrides = check_ros_arguments(argv)
    if problem:
        print(f'{prog}: {problem}', file=sys.stderr)
        return 2
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    dds_defaults()
    stop = StopFlag()
    previous = stop.install()
    try:
        with held_stderr() as held:                  # rcl logs its own line besides
            try:
                rclpy.init(args=None if args is None else list(args),
                           signal_handler_options=SignalHandlerOptions.NO)
            except RuntimeError:                     # rcl refused the --ros-args (RCLError)
                held.drop()
                raise
    except RuntimeError as exc:
        StopFlag.restore(previous)
        first = str(exc).split(', at ')[0].replace('failed to initialize rcl: ', '')
        print(f'{prog}: bad --ros-args: {" ".join(first.split())}', file=sys.stderr)
        return 2
    nodes: list = []
    refusal = ''
    try:
        # the nodes' start-up logging waits until their parameters are known to be good
        with held_stderr() as held:
            try:
                for factory in factories:
                    nodes.append(factory())
                unknown = unknown_overrides(nodes, overrides)
                if unknown:
                    refusal = f'{unknown[0].source}: no such parameter (see {prog} --help)'
            except ParameterError as exc:
                refusal = f'bad parameter {exc}'
            if refusal:
                held.drop()
                _destroy(nodes)            # what they say on the way out is held too
        if refusal:
            print(f'{prog}: {refusal}', file=sys.stderr)
            return 2
        executor = make_executor()
        for n in nodes:
            executor.add_node(n)
        code = spin_nodes(executor, nodes, stop)
        return stop.exit_code or code
    except ParameterError as exc:
        print(f'{prog}: bad parameter {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    finally:
        _destroy(nodes)
        rclpy.try_shutdown()
        StopFlag.restore(previous)
        if (args is None) if process is None else process:
            ignore_stops()
