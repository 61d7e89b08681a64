"""Start, watch and stop child processes: the role ``ros2 launch`` plays elsewhere.

The one process launcher of the workspace: the mission launcher, the benchmarks and the
topic-level tests all start entry points through :class:`Supervisor`. Each child runs in its
own process group (so a signal reaches everything it spawned) and asks the kernel to send it
SIGTERM if the supervisor dies (``PR_SET_PDEATHSIG``), so no child outlives us, whether we
exit, crash or are killed with SIGKILL. Output goes to one log file per child.

Children run under the kernel's ``SCHED_BATCH`` policy unless asked otherwise
(``sched='normal'``). A lockstep graph is throughput work: every node waits for data, never
for the wall clock, so nothing gains from a woken process preempting the one on the core.
Under the normal policy each delivery between processes can do that (a recorded 10-vehicle
run took 562 context switches a step, 210 of them preemptions), and a publisher fanning a
message out to its readers can be interrupted by each reader it wakes; under batch, 188 and
23.
``SCHED_BATCH`` keeps the same fair share of the CPU and the same nice levels, and needs no
privilege; the README gives what it measured. A child can also be pinned to one CPU
(``start(..., cpu=N)``; the launcher pins each vehicle's process,
:meth:`auv_bringup.graph.Graph.vehicle_cpus`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, MutableMapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from auv_common import zygote
from auv_common.dds import dds_environment

_PR_SET_PDEATHSIG = 1

#: BLAS threads of our processes unless the caller's environment says otherwise: numpy and
#: scipy each bring an OpenBLAS that starts a thread per core as it loads, and those threads
#: spin for their first work; our matrices (6x6 dynamics, a 15-state filter, a population of
#: paths against tens of spheres) are far below the size OpenBLAS would split.
BLAS_THREADS = '1'


def blas_default(environ: MutableMapping[str, str] | None = None) -> None:
    """Set ``OPENBLAS_NUM_THREADS`` to :data:`BLAS_THREADS` in ``environ`` (this process's
    when None) unless it is set. For this process: call before numpy or scipy loads (an entry
    point's first statement); this module imports neither."""
    (os.environ if environ is None else environ).setdefault('OPENBLAS_NUM_THREADS', BLAS_THREADS)

#: Scheduling policies a supervisor can give its children (``sched``), by name.
SCHED_POLICIES = ('batch', 'normal')


class SupervisorError(RuntimeError):
    """An entry point cannot be found or started."""


def _die_with_parent() -> None:
    os.setsid()
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass  # not Linux: the process group still lets stop() reach every child


def prepare_child(sched: str, cpu: int | None) -> None:
    """In a new child, before it runs anything: its own session and process group, SIGTERM at
    its parent's death, scheduling policy ``sched`` and CPU ``cpu`` (None: any)."""
    _die_with_parent()
    set_policy(sched)
    if cpu is not None:
        with contextlib.suppress(AttributeError, OSError, ValueError, OverflowError):
            os.sched_setaffinity(0, {cpu})      # not Linux, or not a CPU of ours: it floats


def cpus_of(pid: int = 0) -> set[int]:
    """The CPUs process ``pid`` may run on; empty where the platform does not say or the
    process is gone."""
    try:
        return os.sched_getaffinity(pid)
    except (AttributeError, OSError):
        return set()


def usable_cpus() -> list[int]:
    """The CPUs this process may run on (its affinity, which cgroups and taskset narrow), in
    order; on a platform that does not say, none."""
    return sorted(cpus_of(0))


def _policy(sched: str) -> int | None:
    """The kernel's number for policy ``sched``; None where the platform has none."""
    name = {'batch': 'SCHED_BATCH', 'normal': 'SCHED_OTHER'}[sched]
    return getattr(os, name, None)


def set_policy(sched: str, pid: int = 0) -> bool:
    """Put process ``pid`` (0: this one) under policy ``sched`` (:data:`SCHED_POLICIES`);
    False where the platform cannot (not Linux), which changes nothing else."""
    policy = _policy(sched)
    if policy is None:
        return False
    try:
        os.sched_setscheduler(pid, policy, os.sched_param(0))
    except OSError:
        return False
    return True


def policy_of(pid: int = 0) -> str | None:
    """The name of process ``pid``'s policy in :data:`SCHED_POLICIES`, or None (another one,
    or a platform without policies)."""
    try:
        current = os.sched_getscheduler(pid)
    except (AttributeError, OSError):
        return None
    return next((s for s in SCHED_POLICIES if _policy(s) == current), None)


def descendants(pid: int) -> list[int]:
    """Live processes below ``pid`` (children, theirs, ...), parents before children, from
    ``/proc``: a launcher's nodes are children of its zygote (:mod:`auv_common.zygote`)."""
    parents = {}
    for entry in os.scandir('/proc'):
        if entry.name.isdigit():
            try:
                stat = Path(entry.path, 'stat').read_text()
                parents[int(entry.name)] = int(stat.rsplit(')', 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    out, frontier = [], {pid}
    while frontier:
        below = sorted(c for c, p in parents.items() if p in frontier)
        out += below
        frontier = set(below)
    return out


def find_executable(name: str) -> str:
    """An entry point next to this interpreter (the venv) first, then on PATH."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if not found:
        raise SupervisorError(f'executable {name!r} not found (is the workspace installed?)')
    return found


@dataclass
class Child:
    """A child process a :class:`Supervisor` started: its label, command line, log file and handle.

    ``stop_order`` ranks it for :meth:`Supervisor.stop` (lower stops first); ``expected_exit``
    is set once someone asked it to stop, so its exit does not count as a death.
    """
    label: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen | zygote.ForkedProcess
    stop_order: int = 0  # lower stops first; a recorder stops last, so it hears everything
    expected_exit: bool = False

    @property
    def pid(self) -> int:
        """The process id (also the id of its process group)."""
        return self.proc.pid

    @property
    def returncode(self) -> int | None:
        """The exit status, or None while it runs (negative: killed by that signal)."""
        return self.proc.poll()

    @property
    def cpu_s(self) -> float | None:
        """The CPU seconds (user and system) it used, once it has exited, when the zygote
        forked it (its ``wait4``); None while it runs, and for an exec'd child."""
        return getattr(self.proc, 'cpu_s', None)

    def tail(self, lines: int = 5) -> str:
        """The last ``lines`` lines of its log, or an empty string if the log cannot be read."""
        try:
            text = self.log_path.read_text(errors='replace').strip().splitlines()
        except OSError:
            return ''
        return '\n'.join(text[-lines:])

    def log(self) -> str:
        """Its whole log so far (undecodable bytes replaced)."""
        return self.log_path.read_text(errors='replace')


@dataclass
class Supervisor:
    """Children started from entry points, with logs in ``log_dir``, ``env`` added to ours,
    under scheduling policy ``sched`` (module docstring). ``shared_zygote``: a zygote the caller
    keeps for several supervisors (a test session's); children are forked from it where it
    serves them, and :meth:`stop` leaves it running."""

    log_dir: Path
    env: Mapping[str, str] = field(default_factory=dict)
    children: list[Child] = field(default_factory=list)
    sched: str = 'batch'
    shared_zygote: zygote.Zygote | None = None
    _zygote: zygote.Zygote | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self._check_sched()

    def _check_sched(self) -> None:
        if self.sched not in SCHED_POLICIES:
            raise SupervisorError(f'sched: {self.sched!r} is not one of '
                                  f'{", ".join(SCHED_POLICIES)}')

    def warm(self, executables: Sequence[str]) -> None:
        """Start a zygote (:mod:`auv_common.zygote`) that imports the modules of the entry
        points ``executables`` once; the children started after it are forked from it where
        it can stand for a fresh interpreter. Returns at once (it imports while the caller
        goes on); does nothing when ``AUV_ZYGOTE=0`` or a zygote already runs."""
        environ = self.environment()
        if self._zygote is not None or not zygote.enabled(environ):
            return
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._zygote = zygote.Zygote(executables, environ, self.log_dir / 'zygote.log',
                                     self.sched)

    @property
    def zygote_pid(self) -> int | None:
        """The process id of the zygote :meth:`warm` started, or None when there is none."""
        return None if self._zygote is None else self._zygote.proc.pid

    def environment(self, env: Mapping[str, str] | None = None) -> dict[str, str]:
        """The environment a child started with ``env`` gets: ours, then :attr:`env`, then
        ``env``, with the project's DDS settings and, unless set, :data:`BLAS_THREADS`."""
        environ = {**os.environ, **self.env, **(env or {})}
        environ.update(dds_environment(environ))     # every child: loopback, our profile
        blas_default(environ)
        return environ

    def start(self, label: str, executable: str, args: Sequence[str] = (), *,
              stop_order: int = 0, env: Mapping[str, str] | None = None,
              cpu: int | None = None) -> Child:
        """Start ``executable`` (an entry point) with ``args``; ``cpu``: pin it to that CPU
        (one it may not use is ignored: it runs where the kernel puts it). Forked from the
        zygote when :meth:`warm` started one (or :attr:`shared_zygote` is one) that serves it,
        unless the child's environment says ``AUV_ZYGOTE=0``; else exec'd."""
        self._check_sched()                        # it may have changed since construction
        self.log_dir.mkdir(parents=True, exist_ok=True)
        argv = [find_executable(executable), *args]
        log_path = self.log_dir / f'{label.strip("/").replace("/", "_")}.log'
        environ = self.environment(env)
        proc: subprocess.Popen | zygote.ForkedProcess
        warm = self._zygote or self.shared_zygote
        if warm is not None and zygote.enabled(environ) and warm.serves(argv[0], environ):
            proc = warm.start(argv, environ, log_path, self.sched, cpu)
        else:
            with open(log_path, 'wb') as log:
                proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log,
                                        stderr=subprocess.STDOUT, env=environ,
                                        preexec_fn=partial(prepare_child, self.sched, cpu))
        child = Child(label, argv, log_path, proc, stop_order)
        self.children.append(child)
        return child

    def child(self, label: str) -> Child:
        """The first child started with ``label``; StopIteration if there is none."""
        return next(c for c in self.children if c.label == label)

    def dead(self) -> list[Child]:
        """Children that exited although nobody asked them to."""
        return [c for c in self.children if c.returncode is not None and not c.expected_exit]

    def stop_child(self, child: Child) -> None:
        """Ask one child to stop (SIGINT to its group) without waiting; its exit is expected.
        :meth:`stop` still makes sure it is gone."""
        child.expected_exit = True
        _signal(child, signal.SIGINT)

    def stop(self, *, grace: float = 10.0) -> None:
        """SIGINT to each group in stop order, waiting for each tier; SIGKILL what is left."""
        for tier in sorted({c.stop_order for c in self.children}):
            group = [c for c in self.children if c.stop_order == tier]
            for c in group:
                if c.returncode is None:  # one that died before stays a death
                    c.expected_exit = True
                _signal(c, signal.SIGINT)
            deadline = time.monotonic() + grace
            for c in group:
                try:
                    c.proc.wait(max(0.05, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    _signal(c, signal.SIGKILL)
                    c.proc.wait()
        for c in self.children:  # anything the children left behind in their groups
            _signal(c, signal.SIGKILL)
        if self._zygote is not None:
            self._zygote.close()
            self._zygote = None


def _signal(child: Child, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(child.proc.pid, sig)
