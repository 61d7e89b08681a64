"""Typed errors of the controller package."""

from auv_common.errors import InputError, ParameterError


class GainError(ParameterError):
    """A controller gain or setting is invalid; the message names it and its value."""


__all__ = ['GainError', 'InputError']
