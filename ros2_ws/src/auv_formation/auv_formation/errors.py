"""Typed errors of the formation package; entry points turn them into one-line messages."""

from auv_common.errors import ParameterError


class FormationError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(FormationError, ParameterError):
    """A configuration value (ROS parameter) is invalid; the message names it and its value."""


class PathError(FormationError, ValueError):
    """A path cannot be turned into a reference (too short, non-increasing stamps, ...)."""
