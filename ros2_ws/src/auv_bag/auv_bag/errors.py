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
