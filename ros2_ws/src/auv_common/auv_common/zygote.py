"""A warm parent for a supervisor's children: import once, fork each node from there.

Every node of a mission is a Python entry point, and each used to start a fresh interpreter
that imported numpy, rclpy, the message packages and our own modules again: about 0.6-1.4 CPU
s a process, most of a short flight's cost. A zygote (the name and the idea are Android's) is
one interpreter that imports the modules of every entry point a run will start, once, then
forks a child for each: the child sets itself up as :class:`auv_common.process.Supervisor`
sets up an exec'd one (its own session, death with its parent, the scheduling policy and CPU,
stdin from /dev/null, stdout and stderr to its log, the environment asked for) and runs the
console script as ``__main__``, as the interpreter would have. Nothing rclpy starts exists
before the fork: the zygote imports rclpy but never initialises it, so no DDS participant or
thread is copied.

The supervisor talks to its zygote over a socket pair, one JSON object a line. It sends
``{"argv", "env", "cwd", "log", "sched", "cpu"}`` for each child; the zygote answers
``{"pid": n}`` once the child has set itself up, and ``{"exit": n, "code": c, "cpu_s": s}``
when a child ends (``c`` as :attr:`subprocess.Popen.returncode`: negative for a signal; ``s``
the CPU seconds it used, user and system, from ``wait4``). The zygote exits
when the supervisor closes its end or dies (it gets SIGTERM then, and its children, each
asking for SIGTERM at their parent's death, follow it: the chain of
:mod:`auv_common.process` holds).

A child is forked only when the zygote can stand for a fresh interpreter: the executable is a
script of this very interpreter (its ``#!`` line names ``sys.executable``) and the variables
an interpreter reads as it starts (``PYTHON*``, the loader's ``LD_*`` and coverage's) are the
zygote's. Anything else is exec'd as before, and ``AUV_ZYGOTE=0`` turns the zygote off.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

#: Turns the zygote off when set to ``0`` (every child is exec'd).
SWITCH = 'AUV_ZYGOTE'
#: Seconds the supervisor waits for the zygote to fork a child and hear that it is set up
#: (it is still importing at first).
START_TIMEOUT_S = 120.0
#: Called once the preloads are in, before the first fork (``module:function``): the work of a
#: process's first rclpy node that needs no rclpy context.
WARM_UP = 'auv_common.node:warm_up'
_PR_SET_NAME = 15
#: Bytes of command line each child can show as its own (the zygote starts with this many empty
#: arguments, which a child overwrites: :func:`_retitle`).
TITLE_ROOM = 8192
#: The longest a wait holds the connection before letting another thread read [s].
WAIT_SLICE_S = 0.1


def enabled(environ: Mapping[str, str]) -> bool:
    """Whether ``environ`` lets a supervisor use a zygote (:data:`SWITCH`)."""
    return environ.get(SWITCH, '1') != '0'


def interpreter_environment(environ: Mapping[str, str]) -> dict[str, str]:
    """The variables of ``environ`` an interpreter reads once, as it starts: a forked child
    must have the zygote's (BLAS reads its thread count as it loads, too)."""
    return {k: v for k, v in environ.items()
            if k.startswith(('PYTHON', 'LD_', 'COVERAGE_', 'OPENBLAS_', 'OMP_'))}


def is_own_script(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a script of this interpreter (its ``#!`` line names it)."""
    try:
        with open(path, 'rb') as f:
            first = f.readline(4096)
    except OSError:
        return False
    return first.rstrip(b'\r\n') == b'#!' + os.fsencode(sys.executable)


def entry_modules(executables: Iterable[str]) -> list[str]:
    """The modules of the console-script entry points named ``executables`` (unknown names
    are left out), in order and without repeats."""
    from importlib.metadata import entry_points

    wanted = list(dict.fromkeys(executables))
    found = {ep.name: ep.module for ep in entry_points(group='console_scripts')
             if ep.name in wanted}
    return list(dict.fromkeys(found[name] for name in wanted if name in found))


# --------------------------------------------------------------------------- the supervisor's end


class ForkedProcess:
    """A child the zygote forked, with the part of :class:`subprocess.Popen` a supervisor and
    its callers use: ``pid``, ``args``, ``returncode``, :meth:`poll`, :meth:`wait`,
    :meth:`send_signal`, :meth:`terminate` and :meth:`kill`."""

    def __init__(self, zygote: Zygote, pid: int, args: Sequence[str]):
        self._zygote = zygote
        self.pid = pid
        self.args = list(args)
        self.returncode: int | None = None

    def poll(self) -> int | None:
        """The exit status, or None while it runs."""
        if self.returncode is None:
            self.returncode = self._zygote.exit_code(self.pid, timeout=0.0)
        return self.returncode

    @property
    def cpu_s(self) -> float | None:
        """The CPU seconds it used (user and system), once it has exited; None before."""
        return self._zygote.cpu_seconds(self.pid)

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the exit status; :class:`subprocess.TimeoutExpired` after ``timeout`` s."""
        if self.returncode is None:
            self.returncode = self._zygote.exit_code(self.pid, timeout=timeout)
        if self.returncode is None:
            raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        """Send ``sig`` to it, unless it is known to have exited."""
        if self.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, sig)

    def terminate(self) -> None:
        """SIGTERM."""
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        """SIGKILL."""
        self.send_signal(signal.SIGKILL)


class Zygote:
    """The supervisor's end: starts the zygote process and asks it for children.

    Parameters
    ----------
    executables : iterable of str
        Entry points whose modules the zygote imports before it forks anything.
    env : mapping of str to str
        The zygote's environment (its interpreter variables are the ones it can serve).
    log_path : pathlib.Path
        Its own output (a preload that fails to import says so there).
    sched : str
        Its scheduling policy (:data:`auv_common.process.SCHED_POLICIES`); each child sets
        the one it is asked for.
    """

    def __init__(self, executables: Iterable[str], env: Mapping[str, str], log_path: Path,
                 sched: str = 'batch'):
        ours, theirs = socket.socketpair()
        self.env = dict(env)
        self._key = interpreter_environment(self.env)
        self._lock = threading.RLock()
        self._buf = b''
        self._codes: dict[int, int] = {}
        self._cpu: dict[int, float] = {}
        self._replies: list[dict] = []
        self._closed = False
        from auv_common.process import prepare_child

        with open(log_path, 'wb') as log:
            self.proc = subprocess.Popen(
                [sys.executable, '-m', 'auv_common.zygote', str(theirs.fileno()),
                 *executables, *[''] * TITLE_ROOM],
                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=self.env,
                pass_fds=(theirs.fileno(),), preexec_fn=lambda: prepare_child(sched, None))
        theirs.close()
        self._sock = ours

    @property
    def alive(self) -> bool:
        """Whether it can still fork children."""
        return not self._closed and self.proc.poll() is None

    def serves(self, argv0: str, env: Mapping[str, str]) -> bool:
        """Whether it can start ``argv0`` under ``env`` (module docstring)."""
        return (self.alive and interpreter_environment(env) == self._key
                and is_own_script(argv0))

    def start(self, argv: Sequence[str], env: Mapping[str, str], log_path: Path,
              sched: str, cpu: int | None) -> ForkedProcess:
        """Fork ``argv`` (a script of this interpreter and its arguments), set up as an exec'd
        child would be; returns once the child has set itself up.

        Raises
        ------
        OSError
            When the zygote is gone or does not answer within :data:`START_TIMEOUT_S`.
        """
        request = {'argv': list(argv), 'env': dict(env), 'cwd': os.getcwd(),
                   'log': str(log_path), 'sched': sched, 'cpu': cpu}
        with self._lock:
            log_path.write_bytes(b'')
            self._sock.sendall(json.dumps(request).encode() + b'\n')
            deadline = time.monotonic() + START_TIMEOUT_S
            while not self._replies:
                if not self._pump(deadline - time.monotonic()):
                    raise OSError('the zygote did not start the child '
                                  f'{os.path.basename(argv[0])}: {self._why_gone()}')
            reply = self._replies.pop(0)
        if 'pid' not in reply:
            raise OSError(f'the zygote could not start {argv[0]}: {reply.get("error")}')
        return ForkedProcess(self, int(reply['pid']), argv)

    def exit_code(self, pid: int, timeout: float | None) -> int | None:
        """Child ``pid``'s exit status once it has ended, waiting up to ``timeout`` s (None:
        for ever); None while it runs. Other threads may read between slices of the wait."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            with self._lock:
                if pid in self._codes:
                    return self._codes[pid]
                if self._closed or self.proc.poll() is not None:
                    return self._orphan_code(pid)
                left = WAIT_SLICE_S if deadline is None else min(
                    WAIT_SLICE_S, deadline - time.monotonic())
                if not self._pump(max(left, 0.0)) and left <= 0:
                    return self._codes.get(pid)

    def cpu_seconds(self, pid: int) -> float | None:
        """The CPU time (user and system, every thread) child ``pid`` used, once the zygote
        reaped it and said so; None before, or for a child it did not reap."""
        with self._lock:
            if pid not in self._cpu:
                self._pump(0.0)
            return self._cpu.get(pid)

    def close(self, timeout: float = 5.0) -> None:
        """Let the zygote go (it exits when its end of the socket closes)."""
        if self._closed:
            return
        with self._lock:
            self._pump(0.0)
            self._closed = True
            self._sock.close()
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()

    # ------------------------------------------------------------------ internals

    def _pump(self, timeout: float | None) -> bool:
        """Read what the zygote sent within ``timeout`` s; False when nothing came."""
        if timeout is not None and timeout < 0:
            timeout = 0.0
        ready, _, _ = select.select([self._sock], [], [], timeout)
        if not ready:
            return False
        data = self._sock.recv(65536)
        if not data:
            self._closed = True
            return False
        self._buf += data
        while b'\n' in self._buf:
            line, self._buf = self._buf.split(b'\n', 1)
            message = json.loads(line)
            if 'exit' in message:
                self._codes[int(message['exit'])] = int(message['code'])
                if 'cpu_s' in message:
                    self._cpu[int(message['exit'])] = float(message['cpu_s'])
            else:
                self._replies.append(message)
        return True

    def _orphan_code(self, pid: int) -> int | None:
        """The status of a child whose zygote is gone: its death took the child with it
        (SIGTERM), unless it is still on its way out."""
        if pid in self._codes:
            return self._codes[pid]
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            self._codes[pid] = -signal.SIGTERM
            return self._codes[pid]
        except PermissionError:
            pass
        return None

    def _why_gone(self) -> str:
        code = self.proc.poll()
        return 'it is still importing' if code is None else f'it exited with {code}'


# --------------------------------------------------------------------------- the zygote's end


def _reap(sock: socket.socket) -> None:
    """Tell the supervisor of every child that has ended: its exit status and the CPU time
    it used."""
    while True:
        try:
            pid, status, usage = os.wait4(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        message = {'exit': pid, 'code': os.waitstatus_to_exitcode(status),
                   'cpu_s': usage.ru_utime + usage.ru_stime}
        with contextlib.suppress(OSError):
            sock.sendall(json.dumps(message).encode() + b'\n')


def _fork(request: dict, sock: socket.socket, wake: tuple[int, int]) -> dict | None:
    """Fork the child of ``request``. In the zygote: reply with its pid once it is set up, and
    return None. In the child: set it up and return the request to run."""
    ready_r, ready_w = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    zygote = os.getpid()
    gc.freeze()                         # all the zygote holds: the child's collector skips it
    pid = os.fork()
    if pid == 0:
        os.close(ready_r)
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        sock.close()
        for fd in wake:
            os.close(fd)
        _become(request, zygote)
        os.write(ready_w, b'1')
        os.close(ready_w)
        return request
    os.close(ready_w)
    set_up = os.read(ready_r, 1)            # empty: the child died setting itself up
    os.close(ready_r)
    reply = {'pid': pid} if set_up else {'error': 'the child died while setting itself up',
                                         'pid': pid}
    sock.sendall(json.dumps(reply).encode() + b'\n')
    return None


def _become(request: dict, zygote: int) -> None:
    """In a fresh child: what :class:`subprocess.Popen` and the supervisor's ``preexec_fn``
    would have done before exec, then the interpreter's own start for a script."""
    from auv_common.process import prepare_child

    prepare_child(request['sched'], request['cpu'])
    if os.getppid() != zygote:              # the zygote died before the child asked to follow
        os._exit(1)
    log = os.open(request['log'], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    os.close(null)
    os.chdir(request['cwd'])
    os.environ.clear()
    os.environ.update(request['env'])
    sys.dont_write_bytecode = bool(os.environ.get('PYTHONDONTWRITEBYTECODE'))
    script = request['argv'][0]
    sys.argv = list(request['argv'])
    sys.path[0] = os.path.dirname(os.path.abspath(script))
    _retitle([sys.executable, *sys.argv])


def _retitle(argv: Sequence[str]) -> None:
    """Show ``argv`` as this process's command line (``/proc/self/cmdline``, what ``ps`` and
    ``pgrep -f`` read) and its script's name as its own (``comm``), as after an exec: the
    zygote's argument area is overwritten in place (cut at :data:`TITLE_ROOM` bytes)."""
    import ctypes

    with contextlib.suppress(OSError, ValueError, IndexError, AttributeError):
        stat = Path('/proc/self/stat').read_text().rsplit(')', 1)[1].split()
        start, end = int(stat[45]), int(stat[46])          # fields 48 and 49: arg_start, _end
        title = b'\0'.join(os.fsencode(a) for a in argv)[:end - start - 1]
        ctypes.memmove(start, title.ljust(end - start, b'\0'), end - start)
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_NAME, os.fsencode(os.path.basename(argv[1]))[:15], 0, 0, 0)


def serve(fd: int, executables: Sequence[str]) -> dict | None:
    """The zygote's loop: preload, then fork on request until the supervisor lets go.

    Returns the request a child must run (in that child), or None when the zygote is done.
    """
    sock = socket.socket(fileno=fd)
    # No collection while the preloads come in (an import makes objects by the hundred
    # thousand, and each full collection walks them all), and none of them in a child: they
    # are frozen before each fork, so a child's collector never touches, and so never copies,
    # the pages it shares with the zygote.
    gc.disable()
    for module in entry_modules(executables):
        try:
            importlib.import_module(module)
        except Exception as exc:           # the child will meet the same error and say it
            print(f'zygote: preloading {module} failed: {exc!r}', file=sys.stderr, flush=True)
    module, function = WARM_UP.split(':')
    try:
        getattr(importlib.import_module(module), function)()
    except Exception as exc:
        print(f'zygote: {WARM_UP} failed: {exc!r}', file=sys.stderr, flush=True)
    gc.collect()
    gc.freeze()
    gc.enable()
    wake = os.pipe()
    for end in wake:
        os.set_blocking(end, False)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    signal.set_wakeup_fd(wake[1])
    buf = b''
    while True:
        ready, _, _ = select.select([sock.fileno(), wake[0]], [], [])
        if wake[0] in ready:
            with contextlib.suppress(BlockingIOError):
                os.read(wake[0], 4096)
        _reap(sock)
        if sock.fileno() not in ready:
            continue
        data = sock.recv(65536)
        if not data:
            return None
        buf += data
        while b'\n' in buf:
            line, buf = buf.split(b'\n', 1)
            child = _fork(json.loads(line), sock, wake)
            if child is not None:
                return child


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m auv_common.zygote FD ENTRY_POINT...``: serve the supervisor on socket
    ``FD``; in a child, run its script as ``__main__`` (its exit is the child's)."""
    import runpy

    args = [a for a in (sys.argv[1:] if argv is None else argv) if a]
    request = serve(int(args[0]), args[1:])
    if request is None:
        return 0
    runpy.run_path(request['argv'][0], run_name='__main__')
    return 0


if __name__ == '__main__':
    sys.exit(main())
