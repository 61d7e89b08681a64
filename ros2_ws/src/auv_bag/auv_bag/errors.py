"""Typed errors of the bag library. Each names where (a file, a folder or a type) and the problem
on one line, so a tool prints it as is and exits; the library never lets a traceback through."""

from __future__ import annotations

from pathlib import Path


class BagError(Exception):
    """A bag cannot be written, read, recovered or converted as asked."""

    def __init__(self, where: Path | str, problem: str):
        self.where = str(where)
        self.problem = ' '.join(str(problem).split())  # one line, whatever a library said
        super().__init__(f'{self.where}: {self.problem}')


class BagExistsError(BagError):
    """The output folder already holds a recording and overwriting was not asked for."""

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
