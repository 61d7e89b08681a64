"""One planning API for the node, the CLI and the benchmarks: ``plan(scenario, config, rng)``.

The optimiser (GWO, GA or any other registered in :mod:`auv_planner.optimizers`) minimises
the path cost (:mod:`auv_planner.cost`) of the decoded decision vector
(:mod:`auv_planner.encoding`) within a budget of population x iterations cost evaluations.
:func:`make_objective` exposes the same objective for other optimisers (MEALPY,
PyGAD, scipy), so every comparison runs on the very same cost and encoding.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from threadpoolctl import ThreadpoolController

from auv_planner.cost import CostConfig, CostMode, PathCost
from auv_planner.encoding import Encoder, Encoding, make_encoder
from auv_planner.errors import PlannerConfigError, PlannerError  # noqa: F401  (re-exported)
from auv_planner.optimizers import Algorithm, call, is_registered, registered_names, resolve
from auv_planner.polish import polish_path
from auv_planner.roadmap import planned_checks, resample, roadmap_path

# The roadmap of the seeding step (see auv_planner.roadmap): nodes per sphere (fewer above
# max_surface_nodes / K spheres), free nodes in the tube, neighbours per node, edges checked.
SEED_ROADMAPS = 2                    # independent roadmaps, each polished and seeded
ROADMAP = {'per_sphere': 8, 'max_surface_nodes': 240, 'n_free': 40, 'k': 10, 'max_edges': 1200}


# A plan must not depend on how many threads OpenBLAS runs: a threaded matrix product sums in
# another order, and with OPENBLAS_NUM_THREADS=1 instead of 2 the tiny test mission's path
# changed in its last bits and its flight ended 2 cm apart, so the same seed gave another
# recording on another machine (or beside a benchmark that had set the variable). Planning runs
# BLAS on one thread; the controller is made after numpy's and scipy's BLAS are both loaded.
_BLAS = ThreadpoolController()


@dataclass(frozen=True)
class PlannerConfig:
    """Everything that decides a plan, validated at construction.

    Attributes:
        algorithm: the registered name of the optimiser (:mod:`auv_planner.optimizers`),
            as an :class:`~auv_planner.optimizers.Algorithm` (a ``str``).
        population: candidates per iteration (wolves / individuals); the batch size handed
            to any optimiser.
        iterations: iterations (generations), counting the initial population; the budget is
            population x iterations cost evaluations for every optimiser.
        n_waypoints: I, interior waypoints between start and goal (a path has I + 2 points).
        cost_mode: :class:`~auv_planner.cost.CostMode`.
        encoding: :class:`~auv_planner.encoding.Encoding`.
        spread: line encoding, largest offset from the start-goal line / its length.
        rho: eq. 35 penalty coefficient (paper mode), 1/m.
        dive_weight: w_G, metres per radian of the largest diving angle (eq. 37).
        violation_weight: kappa, default mode, cost per metre of safety violation.
        gwo_greedy: GWO departure: per-wolf greedy selection (see :mod:`auv_planner.gwo`).
        seeding: before the search, propose a way round the spheres with a cheap random
            roadmap (:mod:`auv_planner.roadmap`), resample it to the I waypoints, polish it, and
            put it (and the straight line) into the initial population.
        polish: after the search, polish the best path with SLSQP (:mod:`auv_planner.polish`);
            kept only when its full cost is lower and it is feasible.
        polish_evaluations: the cap on the final polish's path evaluations (values and
            gradients).
        seed_polish_evaluations: the cap on the seed's polish (seeding), likewise.

    The budget stays population x iterations evaluations *in all*: the roadmap's segment
    checks (divided by the M - 1 segments of a path), the seed's polish and the final polish
    (its cap, reserved beforehand) are taken out of it, and the optimiser is handed the rest,
    rounded down to whole iterations (at least 2): population x :func:`optimiser_iterations`
    evaluations.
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
    seeding: bool = True
    polish: bool = True
    polish_evaluations: int = 20
    seed_polish_evaluations: int = 60

    def __post_init__(self):
        if not is_registered(self.algorithm):
            raise PlannerConfigError('algorithm', 'is not a registered optimizer (registered: '
                                     f'{", ".join(registered_names())})', self.algorithm)
        object.__setattr__(self, 'algorithm', Algorithm(self.algorithm))
        for name, enum in (('cost_mode', CostMode), ('encoding', Encoding)):
            value = getattr(self, name)
            if not isinstance(value, enum):
                try:
                    object.__setattr__(self, name, enum(value))
                except ValueError:
                    raise PlannerConfigError(name, f'must be one of {[e.value for e in enum]}',
                                             value) from None
        for name, lo, hi in (('population', 4, 100_000), ('iterations', 2, 1_000_000),
                             ('n_waypoints', 1, 1000), ('polish_evaluations', 1, 100_000),
                             ('seed_polish_evaluations', 1, 100_000)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) \
                    or not lo <= value <= hi:
                raise PlannerConfigError(name, f'must be an integer in [{lo}, {hi}]', value)
        if self.algorithm == 'ga' and self.population % 2:
            raise PlannerConfigError('population', 'must be even for the GA', self.population)
        for name, positive in (('spread', True), ('rho', False), ('dive_weight', False),
                               ('violation_weight', False)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value < 0 or (positive and value == 0):
                raise PlannerConfigError(
                    name, f'must be a finite number {">" if positive else ">="} 0', value)
        for name in ('gwo_greedy', 'seeding', 'polish'):
            if not isinstance(getattr(self, name), bool):
                raise PlannerConfigError(name, 'must be true or false', getattr(self, name))

    @property
    def budget(self) -> int:
        """Cost evaluations per plan."""
        return self.population * self.iterations

    @property
    def cost_config(self) -> CostConfig:
        """The cost weights of this configuration as a :class:`CostConfig`."""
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
        algorithm: the optimiser's registered name.
        seed: the integer seed, when the caller gave one.
        optimizer: the optimiser's provenance, ``name (distribution version)``.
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
    optimizer: str = ''

    def to_json(self) -> dict:
        """Plain JSON-able values; an infinite clearance (no obstacles) becomes None."""
        return {
            'algorithm': self.algorithm.value,
            'optimizer': self.optimizer,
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

    The same seed (or a generator in the same state) gives the same path, bit for bit,
    whatever the machine's core count or ``OPENBLAS_NUM_THREADS``.
    """
    with _BLAS.limit(limits=1, user_api='blas'):
        return _plan(scenario, config, rng, seed)


def _plan(scenario, config: PlannerConfig | None, rng: np.random.Generator | int | None,
          seed: int | None) -> PlanResult:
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

    M = encoder.n_points
    spent = 0                                   # evaluations outside the optimiser
    candidates: list[np.ndarray] = []           # exact paths to compare at the end
    seeds: list[np.ndarray] = []               # decision vectors put into the population
    if config.seeding:
        line = encoder.encode(_straight(encoder))
        seeds.append(line)
        for _ in range(SEED_ROADMAPS if len(cost.radii) else 0):
            rm = roadmap_path(scenario, encoder.frame, config.spread * _chord(encoder), rng,
                              **ROADMAP)
            spent += math.ceil(rm.segment_checks / (M - 1))
            if rm.path is not None:
                p = polish_path(resample(rm.path, encoder.n_interior), cost.centers, cost.radii,
                                cost.l_min, encoder.box_lower, encoder.box_upper,
                                max_evaluations=config.seed_polish_evaluations)
                spent += p.evaluations
                if p.improved:
                    candidates.append(p.waypoints)
                    seeds.append(encoder.encode(p.waypoints))
    iterations = optimiser_iterations(config, len(cost.radii))
    x0 = np.stack(seeds) if seeds else None
    optimizer = resolve(config.algorithm)
    options = {'greedy': True} if config.gwo_greedy and config.algorithm == 'gwo' else {}
    res = call(optimizer, fun, encoder.lower, encoder.upper,
               budget=config.population * iterations, population=config.population, rng=rng,
               x0=x0, **options)
    spent += res.nfev
    w = encoder.decode(res.x)
    candidates.insert(0, w)
    if config.polish and len(cost.radii):
        p = polish_path(w, cost.centers, cost.radii, cost.l_min, encoder.box_lower,
                        encoder.box_upper, max_evaluations=config.polish_evaluations)
        spent += p.evaluations
        if p.improved:
            candidates.append(p.waypoints)
    terms = cost.terms(np.stack(candidates))
    best = int(np.argmin(terms.cost))           # the optimiser's own path on ties
    w = candidates[best]
    elapsed = time.perf_counter() - t0
    return PlanResult(
        waypoints=w, feasible=bool(terms.feasible[best]), length=float(terms.length[best]),
        cost=float(terms.cost[best]), clearance=float(terms.r_min[best]),
        dive=float(terms.dive[best]), evaluations=spent, iterations=res.nit,
        history=res.history, time_s=elapsed, algorithm=config.algorithm, seed=seed,
        optimizer=optimizer.provenance)


def reserved_evaluations(config: PlannerConfig, n_obstacles: int) -> int:
    """Evaluations set aside for seeding and polishing (upper bounds, fixed by the config and
    the number of spheres, so the optimiser's iteration count does not vary with the seed)."""
    out = 0
    if n_obstacles and config.seeding:
        checks = planned_checks(n_obstacles, per_sphere=ROADMAP['per_sphere'],
                                max_surface_nodes=ROADMAP['max_surface_nodes'],
                                n_free=ROADMAP['n_free'], k=ROADMAP['k'],
                                max_edges=ROADMAP['max_edges'])
        out += SEED_ROADMAPS * (math.ceil(checks / (config.n_waypoints + 1))
                                + config.seed_polish_evaluations)
    if n_obstacles and config.polish:
        out += config.polish_evaluations
    return out


def optimiser_iterations(config: PlannerConfig, n_obstacles: int) -> int:
    """Iterations the optimiser runs: what the budget pays for after the reserve (>= 2)."""
    reserve = reserved_evaluations(config, n_obstacles)
    return max(2, config.iterations - math.ceil(reserve / config.population))


def _chord(encoder: Encoder) -> float:
    return float(np.linalg.norm(encoder.goal - encoder.start))


def _straight(encoder: Encoder) -> np.ndarray:
    """(M, 3) the straight start-goal line with the encoder's I equally spaced waypoints."""
    s = np.linspace(0.0, 1.0, encoder.n_points)[:, None]
    return encoder.start + s * (encoder.goal - encoder.start)
