"""Typed errors of the controller package."""


class ControlError(Exception):
    """Base class of every error this package raises on purpose."""


class GainError(ControlError, ValueError):
    """A controller gain or setting is invalid; the message names it and its value."""

    def __init__(self, key: str, problem: str, value: object = None):
        self.key = key
        self.value = value
        shown = '' if value is None else f' (got {value!r})'
        super().__init__(f'{key}: {problem}{shown}')


class InputError(ControlError, ValueError):
    """The state or the reference handed to the control law is unusable (e.g. not finite)."""
