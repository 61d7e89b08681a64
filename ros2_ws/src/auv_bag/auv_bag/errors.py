"""Typed errors of the bag library. Each names where (a file, a folder or a type) and the problem
on one line, so a tool prints it as is and exits; the library never lets a traceback through.

:func:`report` is how every bag tool ends on one: its line (:meth:`BagError.line`) on stderr,
and the tool's exit status.
"""

from __future__ import annotations

import sys
from pathlib import Path


class BagError(Exception):
    """A bag cannot be written, read, recovered or converted as asked."""

    def __init__(self, where: Path | str, problem: str):
        self.where = str(where)
        self.problem = ' '.join(str(problem).split())  # one line, whatever a library said
        super().__init__(f'{self.where}: {self.problem}')

    def line(self, prog: str) -> str:
        """The one line tool ``prog`` prints for it: ``<prog>: <where>: <problem>``."""
        return f'{prog}: {self}'


class BagExistsError(BagError):
    """The output folder already holds a recording and overwriting was not asked for."""

    def line(self, prog: str) -> str:
        """The one line tool ``prog`` prints for it: the folder and ``--overwrite``."""
        return self.for_option(prog)

    def for_option(self, prog: str, option: str = '--overwrite') -> str:
        """The one line a tool prints: the folder, and the option that replaces it.

        Parameters
        ----------
        prog : str
            The tool's name (``auv-record``).
        option : str
            The option as the user types it.

        Returns
        -------
        str
            ``<prog>: <folder>: already holds a recording (pass <option> to replace it)``.
        """
        return f'{prog}: {self.where}: already holds a recording (pass {option} to replace it)'


class UsageError(BagError):
    """A request that does not fit the bag: a filter that matches nothing, a time beyond its end.

    ``where`` is the option and its value as the command line spells them (``--topics /nope``),
    the problem says what the bag holds instead; a tool prints it and exits 2.
    """


class BagWriteError(BagError):
    """The file system refused a write: a folder that cannot be made, a full disk, a size limit."""


class MsgDefError(BagError):
    """A message type has no definition (in the Jazzy typestore or an installed .msg file)."""


class ServeError(Exception):
    """The live view cannot listen where asked (an address in use or not this machine's)."""

    def __init__(self, where: str, problem: str):
        self.where = where
        self.problem = ' '.join(str(problem).split())
        super().__init__(f'{where}: {self.problem}')

    def line(self, prog: str) -> str:
        """The one line tool ``prog`` prints for it: ``<prog>: cannot listen on <where>: ...``."""
        return f'{prog}: cannot listen on {self}'


def report(prog: str, exc: BagError | ServeError, status: int) -> int:
    """Print the one line tool ``prog`` ends on for ``exc`` (to stderr); return ``status``.

    Parameters
    ----------
    prog : str
        The tool's name (``auv-record``).
    exc : BagError or ServeError
        What stopped it.
    status : int
        The tool's exit status for it (2: bad input, 1: the work failed).

    Returns
    -------
    int
        ``status``, for ``main`` to return.
    """
    print(exc.line(prog), file=sys.stderr)
    return status
