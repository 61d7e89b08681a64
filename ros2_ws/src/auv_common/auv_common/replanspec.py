"""When a vehicle re-plans and reacts: the mission's ``replan:`` and ``reactive:`` blocks.

The blocks (every key optional; without a block its defaults hold)::

    replan:
      enabled: true           # default: true when the mission has a sonar: block
      budget: 2.0             # s of simulated time from the decision to the new path being
                              # flown (a whole number of steps)
      horizon: 60.0           # s of the remaining path checked against the tracks
    reactive:
      enabled: true           # default: true when the mission has a sonar: block
      manoeuvre_time: 8.0     # s the vehicle needs to leave a collision course
      margin: 1.0             # m kept beyond l_min + the track's radius
      max_speed: 2.0          # m/s, the fastest velocity the avoidance asks for
      horizon: 30.0           # s: a collision predicted later does not constrain the choice
      headings: 36            # candidate headings per turn (10 deg apart)
      speeds: 4               # candidate speeds in (0, max_speed]

``replan`` is the in-lockstep re-planner (``auv_planner.replan``): the leader checks the rest
of its path against the tracks of its world model and, when a track blocks it within
``horizon``, plans a detour that the fleet flies ``budget`` s after the decision. ``reactive``
is the local avoidance layer (``auv_formation.reactive``) for encounters too close for that:
it acts when a track's time to closest approach falls below :meth:`ReplanSpec.reaction_time`
(the budget, the channel's latency and ``manoeuvre_time``). The default manoeuvre time is
what the vehicle of ``auv_sim``'s vehicle.yaml needs to swing about 45 degrees at 1.5 m/s in
the 15 m radius turn its sway thrust allows (0.1 rad/s); the default top speed stays below
its 2.38 m/s surge top speed.

The spec lives in the shared layer because the mission schema validates it and the planner
and formation nodes both read it, and none may import another. It travels to the nodes as
flat ROS parameters (:meth:`ReplanSpec.to_parameters`: ``replan_budget``,
``reactive_margin``, ...). No rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from auv_common.errors import ParameterError

#: Mission key of each field (``block.key``), in the blocks' order.
KEYS = {'replan_enabled': 'replan.enabled', 'budget_s': 'replan.budget',
        'horizon_s': 'replan.horizon',
        'reactive_enabled': 'reactive.enabled', 'manoeuvre_s': 'reactive.manoeuvre_time',
        'margin_m': 'reactive.margin', 'max_speed': 'reactive.max_speed',
        'reactive_horizon_s': 'reactive.horizon', 'headings': 'reactive.headings',
        'speeds': 'reactive.speeds'}
#: The two blocks, each the prefix of its ROS parameters (``replan_budget``, ...).
BLOCKS = ('replan', 'reactive')


def _number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class ReplanSpec:
    """Re-planning and reactive avoidance of a mission (module docstring); every field checked.

    Attributes
    ----------
    replan_enabled : bool
        Whether the leader re-plans around its world model's tracks.
    budget_s : float
        Simulated time from the decision to the new path being flown [s], > 0 (a whole
        number of steps: :meth:`budget_steps`).
    horizon_s : float
        How far ahead along the remaining path the tracks are checked [s], > 0.
    reactive_enabled : bool
        Whether each vehicle runs the local avoidance layer.
    manoeuvre_s : float
        Time a vehicle needs to leave a collision course [s], >= 0.
    margin_m : float
        Clearance kept beyond the safety distance and the track's radius [m], >= 0.
    max_speed : float
        The fastest velocity the avoidance commands [m/s], > 0.
    reactive_horizon_s : float
        A collision predicted later than this does not constrain the avoidance [s], > 0.
    headings : int
        Candidate headings per turn, in [4, 360].
    speeds : int
        Candidate speeds, equally spaced in (0, max_speed], in [1, 16].

    Raises
    ------
    ParameterError
        Naming the mission key (``replan.budget``, ``reactive.margin``, ...) and the value, at
        construction.
    """

    replan_enabled: bool = False
    budget_s: float = 2.0
    horizon_s: float = 60.0
    reactive_enabled: bool = False
    manoeuvre_s: float = 8.0
    margin_m: float = 1.0
    max_speed: float = 2.0
    reactive_horizon_s: float = 30.0
    headings: int = 36
    speeds: int = 4

    def __post_init__(self) -> None:
        def bad(name: str, problem: str) -> ParameterError:
            return ParameterError(KEYS[name], problem, getattr(self, name))

        for name in ('replan_enabled', 'reactive_enabled'):
            if not isinstance(getattr(self, name), bool):
                raise bad(name, 'must be true or false')
        for name, unit in (('budget_s', 'seconds'), ('horizon_s', 'seconds'),
                           ('max_speed', 'metres per second'),
                           ('reactive_horizon_s', 'seconds')):
            if not (_number(getattr(self, name)) and getattr(self, name) > 0):
                raise bad(name, f'must be a positive number of {unit}')
        for name in ('manoeuvre_s', 'margin_m'):
            if not (_number(getattr(self, name)) and getattr(self, name) >= 0):
                raise bad(name, 'must be a number >= 0')
        for name, lo, hi in (('headings', 4, 360), ('speeds', 1, 16)):
            value = getattr(self, name)
            if not (_integer(value) and lo <= value <= hi):
                raise bad(name, f'must be an integer in [{lo}, {hi}]')
        for f in fields(self):
            if f.type == 'float':
                object.__setattr__(self, f.name, float(getattr(self, f.name)))

    @classmethod
    def from_mission(cls, replan_raw: object, reactive_raw: object, dt: float,
                     has_sonar: bool) -> ReplanSpec:
        """The spec of a mission's ``replan:`` and ``reactive:`` blocks.

        Parameters
        ----------
        replan_raw, reactive_raw : mapping or None
            The blocks as in the file (keys as in the module docstring); None for a block
            that is absent or empty (every default).
        dt : float
            The mission's step [s]: the budget must be a whole number of steps.
        has_sonar : bool
            Whether the mission has a ``sonar:`` block: the default of both ``enabled``.

        Returns
        -------
        ReplanSpec
            The checked spec.

        Raises
        ------
        ParameterError
            For a block that is not a mapping, an unknown key, or a bad value: one line naming
            ``replan.<key>`` or ``reactive.<key>`` and the value.
        """
        given: dict[str, Any] = {'replan_enabled': bool(has_sonar),
                                 'reactive_enabled': bool(has_sonar)}
        for block, raw in zip(BLOCKS, (replan_raw, reactive_raw), strict=True):
            if raw is None:
                continue
            if not isinstance(raw, Mapping):
                raise ParameterError(block, f'must be a mapping of the {block} settings', raw)
            names = {key.partition('.')[2]: name for name, key in KEYS.items()
                     if key.startswith(block + '.')}
            for key, value in raw.items():
                if key not in names:
                    raise ParameterError(f'{block}.{key}', f'unknown key (known: '
                                         f'{", ".join(names)})')
                given[names[key]] = value
        spec = cls(**given)
        spec.budget_steps(dt)
        return spec

    def budget_steps(self, dt: float, key: str = 'replan.budget') -> int:
        """Steps of ``dt`` [s] in the budget, ``round(budget / dt)``.

        Raises
        ------
        ParameterError
            Naming ``key`` when the budget is not a whole number (>= 1) of steps.
        """
        steps = self.budget_s / dt if dt > 0 else math.inf
        if not math.isfinite(steps) or round(steps) < 1 or abs(steps - round(steps)) > 1e-9:
            raise ParameterError(key, f'must be a whole number of steps of {dt:g} s',
                                 self.budget_s)
        return round(steps)

    def reaction_time(self, latency_s: float) -> float:
        """Time to closest approach [s] below which the avoidance layer acts.

        Parameters
        ----------
        latency_s : float
            The channel's latency [s], from a sending step to its verdict.

        Returns
        -------
        float
            ``budget + latency + manoeuvre_time`` [s]: a closer encounter is one a re-plan
            cannot reach the fleet in time to avoid.
        """
        return self.budget_s + float(latency_s) + self.manoeuvre_s

    def to_parameters(self) -> dict[str, Any]:
        """The nodes' ROS parameters of this spec (``replan_enabled``, ``replan_budget``,
        ``reactive_margin``, ...): the mission key with ``_`` for ``.``."""
        return {KEYS[f.name].replace('.', '_'): getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> ReplanSpec:
        """The spec a node's parameters give (:meth:`to_parameters`); an absent parameter takes
        its default, so a node given none neither re-plans nor reacts.

        Raises
        ------
        ParameterError
            Naming the parameter (``replan_budget``, ...) and the value.
        """
        names = {key.replace('.', '_'): name for name, key in KEYS.items()}
        given = {names[k]: v for k, v in values.items() if k in names}
        try:
            return cls(**given)
        except ParameterError as exc:      # name the parameter, not the mission key
            raise ParameterError(exc.key.replace('.', '_'), exc.problem, exc.value) from None
