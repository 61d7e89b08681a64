"""The one type of a node's parameter table, and how a value takes its default's type.

    SPEC = {'dt': Param(0.1, 'lockstep period [s]', positive), ...}

Pure (no rclpy): core modules build their tables from it (the formation node's and the
channel's in :mod:`auv_formation.config`), nodes declare them with
:func:`auv_common.params.declare_parameters`, and an in-process twin of the graph reads their
defaults with :func:`defaults`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from auv_common.checks import Check
from auv_common.errors import ParameterError


@dataclass(frozen=True)
class Param:
    """A parameter's default (which fixes its type), what it means, and an optional check.

    Attributes
    ----------
    default : object
        The value when none is given: a bool, int, float, str or a list (of numbers or of
        strings); its type is the parameter's type (see :func:`coerce`).
    description : str
        What the parameter means, with its unit; ``--help`` prints it.
    check : Check or None
        Called as ``check(name, value)`` once the value has the default's type; returns the
        value to use or raises :class:`~auv_common.errors.ParameterError`.
    """

    default: object
    description: str
    check: Check | None = None


#: A parameter table: parameter name -> :class:`Param`.
Spec = Mapping[str, Param]


def defaults(spec: Spec) -> dict[str, Any]:
    """Every parameter's default in ``spec``, by name (what a node declares with no value)."""
    return {name: p.default for name, p in spec.items()}


def coerce(name: str, value: Any, default: object) -> Any:
    """``value`` as the type of ``default`` (an int is a float; '-p x:=[]' arrives as None).

    Parameters
    ----------
    name : str
        The parameter's name, for the error.
    value : Any
        The value given (from ROS, a params file or a mapping).
    default : object
        The parameter's default, whose type the value must have.

    Returns
    -------
    Any
        ``value`` converted: a float for a float default, a list for a list default, the
        default itself for None (the empty list for a list default).

    Raises
    ------
    ParameterError
        When ``value`` is not of that type (a bool is never a number).
    """
    if value is None:
        value = [] if isinstance(default, list | tuple) else default
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, float):
        ok = number
        value = float(value) if ok else value
    elif isinstance(default, int):
        ok = number and isinstance(value, int)
    elif isinstance(default, str):
        ok = isinstance(value, str)
    else:  # a list: of numbers or of strings, like the default's first item (if any)
        ok = isinstance(value, list | tuple)
        if ok:
            value = list(value)
    if not ok:
        raise ParameterError(name, f'must be of type {type(default).__name__}', value)
    return value
