"""Typed errors of the formation package; entry points turn them into one-line messages."""


class FormationError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(FormationError, ValueError):
    """A configuration value (ROS parameter or mission key) is invalid.

    The message names the parameter and the offending value.
    """

    def __init__(self, key: str, problem: str, value: object = None):
        self.key = key
        self.problem = problem
        self.value = value
        shown = '' if value is None else f' (got {_short(value)})'
        super().__init__(f'{key}: {problem}{shown}')


class PathError(FormationError, ValueError):
    """A path cannot be turned into a reference (too short, non-increasing stamps, ...)."""


def _short(value: object, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + '...'
