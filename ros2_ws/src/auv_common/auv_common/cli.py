"""What every command-line tool of the workspace does the same way: stdout read by a pipe.

A tool's output often goes to a reader that stops early (``auv-mission --json | head -c 300``,
``auv-bag info BAG | head``). Its next write then fails with BrokenPipeError: at a ``print`` in
the middle of the work, or in the interpreter's own flush of stdout at exit (buffered output,
argparse's ``--help``), which prints "Exception ignored ... BrokenPipeError" and exits 120.

``@pipe_safe`` on a console script's ``main`` is the one path every tool's stdout goes through.
While ``main`` runs, ``sys.stdout`` is a :class:`PipeSafeStdout`: at the first broken pipe it
points file descriptor 1 at /dev/null, so nothing later (the exit-time flush included) can fail
again, and drops the rest of the output. ``main`` goes on with its work and the process exits
with its usual status; nothing reaches stderr. ``emit(text)`` prints one result and tells a
producer whether anyone still reads (False: stop producing); it is safe without the decorator.

``native_output_to_stderr()`` keeps stdout for results while a library written in C or C++
runs: Fast DDS prints its errors (a broken profiles file, say) on the process's stdout, where
they would land in the middle of ``auv-mission --json``.

:class:`ArgumentParser` is argparse's with the workspace's bad-input convention: a value it
refuses (``--seed abc``, an unknown choice or option) is one line on stderr, ``PROG: argument
--seed: invalid int value: 'abc'``, and exit status 2, without the usage block.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import ParamSpec, TextIO, TypeVar, cast

P = ParamSpec('P')
R = TypeVar('R')


def _point_at_devnull(stream: TextIO) -> None:
    """Make ``stream``'s file descriptor /dev/null (a stream with none is left as it is)."""
    try:
        fd = stream.fileno()
    except (OSError, ValueError):  # io.UnsupportedOperation is both
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


class PipeSafeStdout:
    """A text stream over ``stream`` that ends quietly when its reader goes away.

    Writes and flushes that meet a broken pipe point the descriptor at /dev/null and report
    success; everything else (``encoding``, ``isatty``, ``fileno``, ...) is ``stream``'s.
    """

    def __init__(self, stream: TextIO):
        self.stream = stream
        self.reader_gone = False

    def _gone(self) -> None:
        self.reader_gone = True
        _point_at_devnull(self.stream)

    def write(self, text: str) -> int:
        """Write ``text`` unless the reader is gone; returns its length in characters anyway."""
        if not self.reader_gone:
            try:
                return self.stream.write(text)
            except BrokenPipeError:
                self._gone()
        return len(text)

    def writelines(self, lines: Iterable[str]) -> None:
        """Write each of ``lines`` as it is (no newlines are added)."""
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        """Flush the stream; a broken pipe here points it at /dev/null instead of raising."""
        try:
            self.stream.flush()  # after a broken pipe, what was left in the buffer: to devnull
        except BrokenPipeError:
            self._gone()

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


def pipe_safe(main: Callable[P, R]) -> Callable[P, R]:
    """``main`` with its stdout broken-pipe safe (see the module docstring); for console
    scripts. ``sys.stdout`` is restored when ``main`` returns or raises (SystemExit too)."""

    @functools.wraps(main)
    def run(*args: P.args, **kwargs: P.kwargs) -> R:
        outer = sys.stdout
        safe = PipeSafeStdout(outer)
        sys.stdout = cast(TextIO, safe)
        try:
            return main(*args, **kwargs)
        finally:
            # argparse's --help and buffered prints are still in the buffer: flush them here,
            # where a broken pipe is caught, not in the interpreter's exit
            safe.flush()
            sys.stdout = outer

    return run


@contextlib.contextmanager
def native_output_to_stderr() -> Iterator[None]:
    """While inside, file descriptor 1 is stderr's: what anything writes to stdout, native
    libraries included, goes to stderr. Python's pending output is flushed first, and stdout
    is itself again on the way out, whatever happened inside."""
    if sys.stdout is not None:
        sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:              # no stdout at all: nothing to keep clean
        yield
        return
    try:
        os.dup2(2, 1)
    except OSError:              # no stderr (2>&-): leave stdout as it is
        os.close(saved)
        yield
        return
    try:
        yield
    finally:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            sys.stdout.flush()   # what was printed inside belongs with the rest of stderr
        os.dup2(saved, 1)
        os.close(saved)


def emit(text: str) -> bool:
    """Print ``text`` and flush; False (and nothing on stderr) if stdout's reader is gone."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        _point_at_devnull(sys.stdout)
        return False
    return not getattr(sys.stdout, 'reader_gone', False)


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose errors are one line (``PROG: MESSAGE``) and exit status 2."""

    def error(self, message: str):  # noqa: D102 - argparse's, documented there
        self.exit(2, f'{self.prog}: {" ".join(message.split())}\n')
