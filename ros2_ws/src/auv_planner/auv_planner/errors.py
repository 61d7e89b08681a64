"""Typed errors of the planner package; command-line tools turn them into one-line messages."""

from auv_common.errors import ParameterError


class PlannerError(Exception):
    """Base class of every error this package raises on purpose."""


class ScenarioError(PlannerError, ParameterError):
    """A scenario or mission file is unreadable or breaks the contract.

    The message names the file, the key (dotted path) and the offending value.
    """


class PlannerConfigError(PlannerError, ParameterError):
    """A planner setting is out of range; the message names the setting and the value."""
