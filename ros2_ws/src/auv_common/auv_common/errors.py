"""Typed errors every package shares; entry points turn them into one-line messages."""

from __future__ import annotations


class ParameterError(ValueError):
    """A node parameter or a configuration value is unusable.

    The message names the key and the offending value (and the file, when there is one), so an
    entry point can print it as one line and exit with status 2.
    """

    def __init__(self, key: str, problem: str, value: object = None, *, source: str = ''):
        self.key = key
        self.problem = problem
        self.value = value
        self.source = source
        where = f'{source}: ' if source else ''
        shown = '' if value is None else f' (got {short_repr(value)})'
        super().__init__(f'{where}{key}: {problem}{shown}')


def short_repr(value: object, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters, for one-line messages."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + '...'


class InputError(ValueError):
    """A message or a value handed to a core at run time is malformed or not finite."""
