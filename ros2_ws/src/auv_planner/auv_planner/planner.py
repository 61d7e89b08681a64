"""One planning API for the node, the CLI and the benchmarks: ``plan(scenario, config, rng)``.

The optimiser (GWO or GA) minimises the path cost (:mod:`auv_planner.cost`) of the decoded
decision vector (:mod:`auv_planner.encoding`) within a budget of population x iterations cost
evaluations. :func:`make_objective` exposes the same objective for other optimisers (MEALPY,
PyGAD, scipy), so every comparison runs on the very same cost and encoding.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from enum import Enum
from typing import NamedTuple

import numpy as np

from auv_planner.cost import CostConfig, CostMode, PathCost
from auv_planner.encoding import Encoder, Encoding, make_encoder
from auv_planner.errors import PlannerError
from auv_planner.ga import GAConfig, ga
from auv_planner.gwo import GWOConfig, gwo


class PlannerConfigError(PlannerError, ValueError):
    """A planner setting is out of range; the message names the setting and the value."""

    def __init__(self, key: str, problem: str, value: object):
        self.key, self.problem, self.value = key, problem, value
        super().__init__(f'{key}: {problem} (got {value!r})')


class Algorithm(Enum):
    GWO = 'gwo'
    GA = 'ga'


@dataclass(frozen=True)
class PlannerConfig:
    """Everything that decides a plan, validated at construction.

    Attributes:
        algorithm: :class:`Algorithm`.
        population: candidates per iteration (wolves / individuals).
        iterations: iterations (generations), counting the initial population; the budget is
            population x iterations cost evaluations for both algorithms.
        n_waypoints: I, interior waypoints between start and goal (a path has I + 2 points).
        cost_mode: :class:`~auv_planner.cost.CostMode`.
        encoding: :class:`~auv_planner.encoding.Encoding`.
        spread: line encoding, largest offset from the start-goal line / its length.
        rho: eq. 35 penalty coefficient (paper mode), 1/m.
        dive_weight: w_G, metres per radian of the largest diving angle (eq. 37).
        violation_weight: kappa, default mode, cost per metre of safety violation.
        gwo_greedy: GWO departure: per-wolf greedy selection (see :mod:`auv_planner.gwo`).
    """

    algorithm: Algorithm = Algorithm.GWO
    population: int = 100
    iterations: int = 50
    n_waypoints: int = 4
    cost_mode: CostMode = CostMode.DEFAULT
    encoding: Encoding = Encoding.LINE
    spread: float = 0.5
    rho: float = 1.0
    dive_weight: float = 1.0
    violation_weight: float = 10.0
    gwo_greedy: bool = False

    def __post_init__(self):
        for name, enum in (('algorithm', Algorithm), ('cost_mode', CostMode),
                           ('encoding', Encoding)):
            value = getattr(self, name)
            if not isinstance(value, enum):
                try:
                    object.__setattr__(self, name, enum(value))
                except ValueError:
                    raise PlannerConfigError(name, f'must be one of {[e.value for e in enum]}',
                                             value) from None
        for name, lo, hi in (('population', 4, 100_000), ('iterations', 2, 1_000_000),
                             ('n_waypoints', 1, 1000)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) \
                    or not lo <= value <= hi:
                raise PlannerConfigError(name, f'must be an integer in [{lo}, {hi}]', value)
        if self.algorithm is Algorithm.GA and self.population % 2:
            raise PlannerConfigError('population', 'must be even for the GA', self.population)
        for name, positive in (('spread', True), ('rho', False), ('dive_weight', False),
                               ('violation_weight', False)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value < 0 or (positive and value == 0):
                raise PlannerConfigError(
                    name, f'must be a finite number {">" if positive else ">="} 0', value)
        if not isinstance(self.gwo_greedy, bool):
            raise PlannerConfigError('gwo_greedy', 'must be true or false', self.gwo_greedy)

    @property
    def budget(self) -> int:
        """Cost evaluations per plan."""
        return self.population * self.iterations

    @property
    def cost_config(self) -> CostConfig:
        return CostConfig(mode=self.cost_mode, rho=self.rho, dive_weight=self.dive_weight,
                          violation_weight=self.violation_weight)

    @classmethod
    def from_mapping(cls, values: dict) -> PlannerConfig:
        """Build from plain values (ROS parameters, YAML, CLI); unknown keys are errors."""
        names = {f.name for f in fields(cls)}
        for key in values:
            if key not in names:
                raise PlannerConfigError(key, f'unknown setting (known: {sorted(names)})',
                                         values[key])
        return cls(**values)


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A planned path and how it was found.

    Attributes:
        waypoints: (M, 3) from start to goal inclusive, metres, map_ned.
        feasible: clearance >= the safety distance l_min.
        length: L, eq. 33, metres.
        cost: the optimised cost (eq. 38 or the default mode's).
        clearance: smallest distance from any segment to any obstacle surface, metres
            (+inf without obstacles).
        dive: largest diving angle G, eq. 37, radians.
        evaluations: cost evaluations spent.
        iterations: iterations (generations) run.
        history: (iterations,) best cost found up to each iteration.
        time_s: wall time of the search, seconds.
        algorithm: :class:`Algorithm`.
        seed: the integer seed, when the caller gave one.
    """

    waypoints: np.ndarray
    feasible: bool
    length: float
    cost: float
    clearance: float
    dive: float
    evaluations: int
    iterations: int
    history: np.ndarray
    time_s: float
    algorithm: Algorithm
    seed: int | None = None

    def to_json(self) -> dict:
        """Plain JSON-able values; an infinite clearance (no obstacles) becomes None."""
        return {
            'algorithm': self.algorithm.value,
            'seed': self.seed,
            'feasible': bool(self.feasible),
            'length': float(self.length),
            'cost': float(self.cost),
            'clearance': float(self.clearance) if math.isfinite(self.clearance) else None,
            'time_s': float(self.time_s),
            'evaluations': int(self.evaluations),
            'waypoints': np.asarray(self.waypoints, dtype=float).tolist(),
        }


class Objective(NamedTuple):
    """The optimisation problem of a plan, for any optimiser.

    Attributes:
        fun: (S, N) decision vectors -> (S,) costs.
        lower, upper: (N,) bounds of the decision vector.
        decode: (S, N) -> (S, M, 3) waypoints (or (N,) -> (M, 3)).
    """

    fun: object
    lower: np.ndarray
    upper: np.ndarray
    decode: object


def build_problem(scenario, config: PlannerConfig) -> tuple[Encoder, PathCost]:
    """The encoder and the cost of a scenario under a config."""
    encoder = make_encoder(scenario, config.n_waypoints, config.encoding, spread=config.spread)
    return encoder, PathCost(scenario, config.cost_config)


def make_objective(scenario, config: PlannerConfig | None = None) -> Objective:
    """``(fun, lower, upper, decode)`` of the plan problem: the same cost and encoding that
    :func:`plan` optimises.
    """
    config = config or PlannerConfig()
    encoder, cost = build_problem(scenario, config)

    def fun(x: np.ndarray) -> np.ndarray:
        return cost(encoder.decode(np.atleast_2d(x)))

    return Objective(fun, encoder.lower, encoder.upper, encoder.decode)


def plan(scenario, config: PlannerConfig | None = None,
         rng: np.random.Generator | int | None = None, *, seed: int | None = None) -> PlanResult:
    """Plan one path from ``scenario.start`` to ``scenario.goal``.

    Args:
        scenario: a validated :class:`~auv_planner.scenario.Scenario`.
        config: :class:`PlannerConfig` (defaults if None).
        rng: a ``numpy.random.Generator``, or an integer seed (recorded in the result).
        seed: the seed ``rng`` was made from, if the caller wants it recorded; when ``rng`` is
            None, the generator is ``default_rng(seed)``.

    The same seed (or a generator in the same state) gives the same path.
    """
    config = config or PlannerConfig()
    if rng is None or isinstance(rng, int | np.integer):
        if rng is not None:
            seed = int(rng)
        rng = np.random.default_rng(seed)
    elif not isinstance(rng, np.random.Generator):
        raise TypeError(f'rng must be a numpy.random.Generator or an int, got {type(rng)}')
    t0 = time.perf_counter()
    encoder, cost = build_problem(scenario, config)

    def fun(x: np.ndarray) -> np.ndarray:
        return cost(encoder.decode(x))

    if config.algorithm is Algorithm.GWO:
        res = gwo(fun, encoder.lower, encoder.upper,
                  GWOConfig(config.population, config.iterations, config.gwo_greedy), rng=rng)
    else:
        res = ga(fun, encoder.lower, encoder.upper,
                 GAConfig(config.population, config.iterations), rng=rng)
    w = encoder.decode(res.x)
    terms = cost.terms(w[None])
    elapsed = time.perf_counter() - t0
    return PlanResult(
        waypoints=w, feasible=bool(terms.feasible[0]), length=float(terms.length[0]),
        cost=float(terms.cost[0]), clearance=float(terms.r_min[0]), dive=float(terms.dive[0]),
        evaluations=res.nfev, iterations=res.nit, history=res.history, time_s=elapsed,
        algorithm=config.algorithm, seed=seed)
