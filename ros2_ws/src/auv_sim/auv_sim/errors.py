"""Typed errors of the simulator package; entry points turn them into one-line messages."""


class SimError(Exception):
    """Base class of every error this package raises on purpose."""


class ParameterError(SimError, ValueError):
    """A vehicle, current or node parameter is missing, has the wrong unit or a bad value.

    The message names the parameter (and the file, when there is one) and the offending value.
    """

    def __init__(self, key: str, problem: str, value: object = None, *, source: str = ''):
        self.key = key
        self.problem = problem
        self.value = value
        self.source = source
        where = f'{source}: ' if source else ''
        shown = '' if value is None else f' (got {value!r})'
        super().__init__(f'{where}{key}: {problem}{shown}')
