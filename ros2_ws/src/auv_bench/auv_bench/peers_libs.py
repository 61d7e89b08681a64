"""Adapters to the peer libraries of ``auv-bench peers``: MEALPY, PyGAD and OMPL.

Each library is imported only inside the function that uses it, so this module (and the
harness) imports with none of them installed; :func:`available` says which are there. Every
adapter runs the peer on *our* objective (:func:`auv_planner.planner.make_objective`: the same
cost and encoding our optimisers see) or, for OMPL, on the same obstacles and safety distance.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import math
import time
from dataclasses import dataclass

import numpy as np

from auv_bench.peers_harness import AgentCost, BatchFitness

PEERS = {'mealpy': 'mealpy', 'pygad': 'pygad', 'ompl': 'ompl'}


def available() -> dict[str, str | None]:
    """{library: installed version or None}."""
    out: dict[str, str | None] = {}
    for name, dist in PEERS.items():
        try:
            out[name] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


@dataclass(frozen=True, eq=False)
class PeerRun:
    """One optimiser run.

    Attributes:
        time_s: wall time of the solve, seconds.
        cost: best cost found (our cost function).
        nfev: candidates the peer evaluated.
        x: (N,) best decision vector.
    """

    time_s: float
    cost: float
    nfev: int
    x: np.ndarray


# --------------------------------------------------------------------------- MEALPY


def run_mealpy_gwo(objective, population: int, iterations: int, seed: int) -> PeerRun:
    """MEALPY's OriginalGWO on our objective, one agent per call.

    ``iterations`` counts the initial pack, as ours does: MEALPY evaluates ``pop_size`` agents
    first and ``pop_size`` per epoch, so ``epoch = iterations - 1`` gives the same budget
    (MEALPY adds one probe call when it checks the problem).
    """
    from mealpy import GWO, FloatVar

    cost = AgentCost(objective.fun)
    problem = {'obj_func': cost, 'minmax': 'min', 'log_to': None,
               'bounds': FloatVar(lb=np.asarray(objective.lower).tolist(),
                                  ub=np.asarray(objective.upper).tolist())}
    t0 = time.perf_counter()
    model = GWO.OriginalGWO(epoch=iterations - 1, pop_size=population)
    best = model.solve(problem, seed=int(seed))
    elapsed = time.perf_counter() - t0
    return PeerRun(elapsed, float(best.target.fitness), cost.nfev,
                   np.asarray(best.solution, dtype=float))


# --------------------------------------------------------------------------- PyGAD


def run_pygad(objective, population: int, iterations: int, seed: int, *,
              batch: bool = True) -> PeerRun:
    """``pygad.GA`` set up as close to our GA (:mod:`auv_planner.ga`) as PyGAD allows.

    Tournament of 3, SBX crossover (eta 15) with probability 0.9, per-gene mutation probability
    1/N (PyGAD's polynomial mutation: it has no Gaussian one with a decaying step), 2 elites,
    genes bounded by the objective's box. ``iterations`` counts the initial population, so
    PyGAD runs ``iterations - 1`` generations. ``batch``: hand PyGAD's fitness a whole
    population at a time (``fitness_batch_size``), its fastest setting; otherwise one solution
    per call, its default.
    """
    import pygad

    lower, upper = np.asarray(objective.lower), np.asarray(objective.upper)
    n = len(lower)
    fitness = BatchFitness(objective.fun)
    t0 = time.perf_counter()
    ga = pygad.GA(
        num_generations=iterations - 1, num_parents_mating=population,
        fitness_func=fitness, fitness_batch_size=population if batch else None,
        sol_per_pop=population, num_genes=n,
        gene_space=[{'low': float(lo), 'high': float(hi)}
                    for lo, hi in zip(lower, upper, strict=True)],
        parent_selection_type='tournament', K_tournament=3,
        crossover_type='sbx', sbx_crossover_eta=15.0, crossover_probability=0.9,
        mutation_type='polynomial', mutation_probability=1.0 / n,
        keep_elitism=2, random_seed=int(seed), suppress_warnings=True)
    ga.run()
    x, fit, _ = ga.best_solution(pop_fitness=ga.last_generation_fitness)
    elapsed = time.perf_counter() - t0
    return PeerRun(elapsed, -float(fit), fitness.nfev, np.asarray(x, dtype=float))


# --------------------------------------------------------------------------- OMPL

OMPL_PLANNERS = {'bitstar': 'BITstar', 'rrtstar': 'RRTstar', 'informedrrtstar': 'InformedRRTstar'}
_OMPL_SEEDED = False


@dataclass(frozen=True, eq=False)
class OmplRun:
    """One OMPL solve.

    Attributes:
        solved: an exact solution was found.
        length: length of the simplified path, metres (NaN when not solved).
        raw_length: length before simplification, metres.
        waypoints: (M, 3) simplified path, metres.
        time_s: planning + simplification wall time, seconds.
    """

    solved: bool
    length: float
    raw_length: float
    waypoints: np.ndarray
    time_s: float


def ompl_reference(scenario, *, seconds: float, seed: int, resolution_m: float = 0.5,
                   planner: str = 'bitstar', simplify_s: float = 1.0) -> OmplRun:
    """Shortest path OMPL finds in ``seconds`` (then shortcut and simplified) for a scenario.

    The state space is the scenario's box; a state is valid when its distance to every sphere
    surface is at least the safety distance (the same rule as our cost's feasibility); motions
    are checked every ``resolution_m`` metres. The objective is path length.

    OMPL seeds its generators once per process (``RNG.setSeed`` works only before the first
    draw), with the first ``seed`` it is given; the runs after it continue that stream. A
    time-limited run is not bit-reproducible anyway.
    """
    global _OMPL_SEEDED
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)
    if not _OMPL_SEEDED:
        ou.RNG.setSeed(int(seed) + 1)        # OMPL refuses seed 0
        _OMPL_SEEDED = True
    if planner not in OMPL_PLANNERS:
        raise ValueError(f'planner: must be one of {sorted(OMPL_PLANNERS)} (got {planner!r})')
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, float(scenario.lower[i]))
        bounds.setHigh(i, float(scenario.upper[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    centers = np.asarray(scenario.centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(scenario.radii, dtype=float).reshape(-1) + float(scenario.safety_distance)
    lower, upper = np.asarray(scenario.lower), np.asarray(scenario.upper)

    if len(radii):
        def valid(state) -> bool:
            p = np.array((state[0], state[1], state[2]))
            d = centers - p
            return bool(np.all(np.einsum('ij,ij->i', d, d) >= radii * radii))
    else:
        def valid(state) -> bool:
            return True

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(resolution_m / si.getMaximumExtent())
    start, goal = si.allocState(), si.allocState()
    for i in range(3):
        start[i] = float(scenario.start[i])
        goal[i] = float(scenario.goal[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, OMPL_PLANNERS[planner])(si))
    t0 = time.perf_counter()
    status = ss.solve(float(seconds))
    solved = ss.haveExactSolutionPath() and str(status) == 'Exact solution'
    if not solved:
        return OmplRun(False, math.nan, math.nan, np.empty((0, 3)), time.perf_counter() - t0)
    raw = float(ss.getSolutionPath().length())
    ss.simplifySolution(float(simplify_s))
    path = ss.getSolutionPath()
    w = np.array([[path.getState(i)[j] for j in range(3)] for i in range(path.getStateCount())])
    elapsed = time.perf_counter() - t0
    if np.any(w < lower - 1e-9) or np.any(w > upper + 1e-9):
        raise RuntimeError('OMPL returned a path outside the box')
    return OmplRun(True, float(path.length()), raw, w, elapsed)
