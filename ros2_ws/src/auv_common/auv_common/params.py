"""Node parameters declared from one table, typed by their defaults and validated once.

The table's type, :class:`~auv_common.paramspec.Param`, is pure (core modules build tables
from it); this module declares and reads a table on a node.

    SPEC = {'dt': Param(0.1, 'lockstep period [s]', positive), ...}
    values = declare_parameters(node, SPEC)

A value of the wrong type, or one its check refuses, raises :class:`ParameterError` naming the
parameter and the value; :func:`auv_common.node.run` prints it as one line and exits with 2.
Every parameter is declared with ``dynamic_typing`` so ``[0, 0, 5, 0]`` and ``[0.0, 0.0, 5.0,
0.0]`` both reach the check, which then decides.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor

from auv_common.checks import (  # noqa: F401 - the checks a parameter table names
    Check,
    all_of,
    choice,
    finite,
    name_list,
    natural,
    non_negative,
    one_of,
    positive,
    strings,
    vector,
)
from auv_common.paramspec import Param, Spec, coerce, defaults  # noqa: F401 - the table type


def declare_parameters(node, spec: Spec) -> dict[str, Any]:
    """Declare every parameter of ``spec`` on ``node``; return the checked values by name."""
    out = {}
    for name, p in spec.items():
        descriptor = ParameterDescriptor(description=p.description, dynamic_typing=True)
        value = node.declare_parameter(name, p.default, descriptor).value
        value = coerce(name, value, p.default)
        out[name] = p.check(name, value) if p.check else value
    return out


def read_parameters(node, spec: Spec) -> dict[str, Any]:
    """The current values of parameters declared from ``spec`` (after a set_parameters),
    coerced and checked like :func:`declare_parameters` does."""
    out = {}
    for name, p in spec.items():
        value = coerce(name, node.get_parameter(name).value, p.default)
        out[name] = p.check(name, value) if p.check else value
    return out


def with_sim_time(kwargs: dict, *, value: bool = True, force: bool = False) -> dict:
    """Node kwargs with ``use_sim_time`` = ``value`` unless the caller set it (or ``force``).

    Vehicle nodes run on /clock by default; the clock itself never does (``force``).
    """
    from rclpy.parameter import Parameter

    overrides = [p for p in kwargs.get('parameter_overrides') or []
                 if not (force and p.name == 'use_sim_time')]
    if not any(p.name == 'use_sim_time' for p in overrides):
        overrides.append(Parameter('use_sim_time', Parameter.Type.BOOL, value))
    return {**kwargs, 'parameter_overrides': overrides}


def add_options(parser, spec: Spec, options: Mapping[str, str | None],
                choices: Mapping[str, Sequence[str]] | None = None) -> None:
    """Command-line options for some parameters of ``spec`` (``--max-rate`` sets
    ``max_rate``): ``options`` maps each name to its metavar (None for a flag); a bool is a
    flag, a list takes several values, ``choices`` names the allowed strings of some."""
    for name, metavar in options.items():
        p, flag = spec[name], '--' + name.replace('_', '-')
        if isinstance(p.default, bool):
            parser.add_argument(flag, action='store_true', default=None, help=p.description)
        elif isinstance(p.default, list):
            parser.add_argument(flag, nargs='+', metavar=metavar, help=p.description)
        elif choices and name in choices:
            parser.add_argument(flag, choices=list(choices[name]), help=p.description)
        else:
            parser.add_argument(flag, type=type(p.default), metavar=metavar,
                                help=p.description)


def option_overrides(opts, options: Mapping[str, object], *, use_sim_time: bool = False):
    """rclpy Parameters for the options the command line gave (so ``--ros-args -p`` still
    sets the rest); ``use_sim_time`` too when asked."""
    from rclpy.parameter import Parameter

    given = {name: getattr(opts, name) for name in options}
    given['use_sim_time'] = use_sim_time or None
    return [Parameter(k, value=v) for k, v in given.items() if v is not None]
