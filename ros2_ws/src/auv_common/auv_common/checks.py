"""Checks of one value each, for parameters and configuration dataclasses alike.

Each takes the key (for the message) and the value, returns the value in its checked type, and
raises ``error`` (a :class:`ParameterError` by default, or a package's subclass of it) naming
both. :func:`require` checks several fields of a frozen dataclass in one call.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from enum import Enum
from typing import Any

from auv_common.errors import ParameterError

Check = Callable[[str, Any], Any]


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def positive(name: str, value, error: type[ParameterError] = ParameterError) -> float:
    """A finite number > 0, returned as a float; raises ``error`` naming ``name`` otherwise."""
    if not (_number(value) and value > 0):
        raise error(name, 'must be a positive number', value)
    return float(value)


def non_negative(name: str, value, error: type[ParameterError] = ParameterError) -> float:
    """A finite number >= 0, returned as a float; raises ``error`` naming ``name`` otherwise."""
    if not (_number(value) and value >= 0):
        raise error(name, 'must be a number >= 0', value)
    return float(value)


def finite(name: str, value, error: type[ParameterError] = ParameterError) -> float:
    """A finite number (not a bool) as a float; raises ``error`` naming ``name`` otherwise."""
    if not _number(value):
        raise error(name, 'must be a finite number', value)
    return float(value)


_positive, _non_negative = positive, non_negative


def require(obj: object, *, positive: Iterable[str] = (), non_negative: Iterable[str] = (),
            error: type[ParameterError] = ParameterError) -> None:
    """Check named fields of ``obj``: each of ``positive`` > 0, each of ``non_negative`` >= 0."""
    for key in positive:
        _positive(key, getattr(obj, key), error)
    for key in non_negative:
        _non_negative(key, getattr(obj, key), error)


def natural(name: str, value) -> int:
    """An integer >= 0 (seeds, counts)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ParameterError(name, 'must be an integer >= 0', value)
    return value


def vector(n: int) -> Check:
    """A check for a list of ``n`` finite numbers, returned as a tuple of floats."""
    def check(name: str, value) -> tuple[float, ...]:
        try:
            out = tuple(float(v) for v in value)
        except (TypeError, ValueError):
            raise ParameterError(name, f'must be {n} numbers', value) from None
        if len(out) != n or not all(math.isfinite(v) for v in out):
            raise ParameterError(name, f'must be {n} finite numbers', list(value))
        return out
    return check


def name_list(name: str, value) -> tuple[str, ...]:
    """A non-empty list of unique ROS name tokens (vehicle names = namespaces)."""
    if not isinstance(value, list | tuple) or not value:
        raise ParameterError(name, 'must list at least one name', value)
    for v in value:
        if not isinstance(v, str) or not v.strip('/').isidentifier():
            raise ParameterError(name, 'names must be valid ROS names (letters, digits, _)', v)
    out = tuple(v.strip('/') for v in value)
    if len(set(out)) != len(out):
        raise ParameterError(name, 'has a repeated name', list(value))
    return out


def choice(enum: type[Enum]) -> Check:
    """A check that turns a string into a member of ``enum`` (by value)."""
    def check(name: str, value) -> Enum:
        try:
            return enum(value)
        except ValueError:
            raise ParameterError(name, f'must be one of {[m.value for m in enum]}',
                                 value) from None
    return check


def one_of(*allowed: str) -> Check:
    """A check that accepts only the strings ``allowed``."""
    def check(name: str, value) -> str:
        if value not in allowed:
            raise ParameterError(name, f'must be one of {list(allowed)}', value)
        return value
    return check


def strings(name: str, value) -> tuple[str, ...]:
    """A sequence of strings, returned as a tuple; raises ParameterError otherwise."""
    if not all(isinstance(v, str) for v in value):
        raise ParameterError(name, 'must be a list of strings', value)
    return tuple(value)


def all_of(*checks: Check) -> Check:
    """A check that applies ``checks`` in order, each to the value the one before returned."""
    def check(name: str, value):
        for c in checks:
            value = c(name, value)
        return value
    return check
