"""Typed errors of the bag library (writer, reader, recovery, message definitions)."""


class BagError(Exception):
    """A bag cannot be written, read or recovered as asked."""


class MsgDefError(BagError):
    """A message type has no definition to put in an MCAP schema."""


class BagExistsError(BagError):
    """The output folder already holds a recording and overwriting was not asked for."""
