"""The arithmetic of ``auv-bench peers``, with no optional dependency (numpy and the planner only).

* :class:`AgentCost` and :class:`BatchFitness` adapt the planner's vectorised objective
  ((S, N) -> (S,)) to libraries that evaluate one candidate at a time (MEALPY, PyGAD without
  batching) or that maximise a fitness (PyGAD), counting every row they evaluate.
* :func:`compare` turns run times and best costs of two optimisers into the speed-up and cost
  ratio the benchmark reports; :func:`length_gap` does the same for path lengths against OMPL.
* :func:`random_scenario` is the seeded generator of random obstacle fields, in the paper's box
  and with its start and goal.
* :func:`loglog_slope` is the fitted growth rate of plan time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from auv_planner.scenario import Scenario, parse_scenario

# The paper's box, start and goal (section 6.1, and the shipped paper-*.yaml scenarios).
PAPER_BOX = ((0.0, 0.0, 0.0), (500.0, 500.0, 500.0))
PAPER_START = (50.0, 100.0, 150.0)
PAPER_GOAL = (300.0, 250.0, 350.0)
PAPER_SAFETY = 5.0


# --------------------------------------------------------------------------- objective adapters


class _Counted:
    """An adapter around the vectorised objective that counts the candidates it evaluates.

    Attributes:
        fun: the vectorised objective, (S, N) -> (S,).
        nfev: candidates evaluated so far.
    """

    def __init__(self, fun: Callable[[np.ndarray], np.ndarray]):
        self.fun = fun
        self.nfev = 0


class AgentCost(_Counted):
    """One candidate at a time: ``cost(x)`` for an (N,) vector -> float, as MEALPY calls it."""

    def __call__(self, x) -> float:
        """The cost of one candidate ``x`` (N,), counted."""
        self.nfev += 1
        return float(self.fun(np.asarray(x, dtype=float).reshape(1, -1))[0])


class BatchFitness(_Counted):
    """PyGAD's fitness: the negated cost (PyGAD maximises), of one candidate or of a batch.

    Called as ``fitness(ga_instance, solution, index)``; ``solution`` is (N,) (returns a float)
    or (B, N) with PyGAD's ``fitness_batch_size`` (returns a (B,) array).
    """

    def __call__(self, _ga, solution, _index):
        """The negated cost of ``solution``: a float for (N,), a (B,) array for (B, N); counted."""
        x = np.asarray(solution, dtype=float)
        if x.ndim == 1:
            self.nfev += 1
            return -float(self.fun(x[None])[0])
        self.nfev += len(x)
        return -np.asarray(self.fun(x), dtype=float)


# --------------------------------------------------------------------------- ratios


def geomean(values: Iterable[float]) -> float:
    """Geometric mean of positive numbers (the mean of ratios that does not favour either side);
    NaN for an empty sequence or when any value is not a positive finite number.
    """
    v = np.asarray(list(values), dtype=float)
    if v.size == 0 or not np.all(np.isfinite(v)) or np.any(v <= 0):
        return math.nan
    return float(np.exp(np.mean(np.log(v))))


@dataclass(frozen=True)
class Comparison:
    """Ours against a peer on one problem, over the same seeds.

    Attributes:
        our_time, peer_time: median wall time of one run, seconds.
        our_cost, peer_cost: median best cost (same cost function).
        speedup: peer_time / our_time (> 1: we are faster).
        cost_ratio: our_cost / peer_cost (< 1: our paths are cheaper).
        runs: seeds per side.
    """

    our_time: float
    peer_time: float
    our_cost: float
    peer_cost: float
    speedup: float
    cost_ratio: float
    runs: int

    def to_json(self) -> dict:
        """The comparison as a JSON-able dict, one key per field."""
        return {k: (float(v) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


def compare(our_times, our_costs, peer_times, peer_costs) -> Comparison:
    """Medians of each side and the two ratios; the sequences are one value per seed."""
    lists = [np.asarray(a, dtype=float).reshape(-1)
             for a in (our_times, our_costs, peer_times, peer_costs)]
    n = len(lists[0])
    if n == 0 or any(len(a) != n for a in lists):
        raise ValueError(f'compare: need the same number (> 0) of runs on each side, '
                         f'got {[len(a) for a in lists]}')
    ot, oc, pt, pc = (float(np.median(a)) for a in lists)
    return Comparison(our_time=ot, peer_time=pt, our_cost=oc, peer_cost=pc,
                      speedup=pt / ot if ot > 0 else math.inf,
                      cost_ratio=oc / pc if pc != 0 else math.nan, runs=n)


def length_gap(our_lengths, our_feasible, reference_lengths) -> dict:
    """Our median length over the reference's best: ``ompl_gap`` of one scenario.

    Args:
        our_lengths: (R,) lengths of our paths, metres.
        our_feasible: (R,) whether each path keeps the safety distance; the median is over
            feasible paths only (an infeasible path's length means nothing).
        reference_lengths: lengths of the reference planner's solutions (one per seed; NaN for a
            seed that found none), metres.

    Returns:
        ``{'gap', 'our_median', 'reference_best', 'feasible_fraction'}``; ``gap`` is None when
        either side has no feasible path.
    """
    lengths = np.asarray(our_lengths, dtype=float).reshape(-1)
    feasible = np.asarray(our_feasible, dtype=bool).reshape(-1)
    if lengths.shape != feasible.shape:
        raise ValueError('length_gap: our_lengths and our_feasible differ in length')
    ref = np.asarray(reference_lengths, dtype=float).reshape(-1)
    ref = ref[np.isfinite(ref)]
    ours = float(np.median(lengths[feasible])) if feasible.any() else math.nan
    best = float(ref.min()) if ref.size else math.nan
    ok = math.isfinite(ours) and math.isfinite(best) and best > 0
    return {'gap': ours / best if ok else None,
            'our_median': ours if math.isfinite(ours) else None,
            'reference_best': best if math.isfinite(best) else None,
            'feasible_fraction': float(feasible.mean()) if feasible.size else 0.0}


# --------------------------------------------------------------------------- growth rate


def loglog_slope(x, y) -> float:
    """Least-squares slope of log y against log x: the exponent p of y ~ c x^p.

    Points with x <= 0 or y <= 0 are left out (log undefined); NaN with fewer than two left.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if x.shape != y.shape:
        raise ValueError('loglog_slope: x and y differ in length')
    keep = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if np.unique(x[keep]).size < 2:
        return math.nan
    return float(np.polyfit(np.log(x[keep]), np.log(y[keep]), 1)[0])


# --------------------------------------------------------------------------- random scenarios


def _perpendicular(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e1 = axis / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(e1[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e2 = np.cross(e1, helper)
    e2 /= np.linalg.norm(e2)
    return e2, np.cross(e1, e2)


def random_scenario(n_obstacles: int, rng: np.random.Generator | int, *,
                    radius: tuple[float, float] = (15.0, 35.0), corridor: float = 0.15,
                    block_line: bool = True, endpoint_margin: float = 10.0,
                    name: str | None = None,
                    max_tries: int = 100_000) -> Scenario:
    """A random sphere field in the paper's box, between the paper's start and goal.

    Centres are drawn where they matter: at a uniform fraction in [0.1, 0.9] of the start-goal
    line, displaced uniformly over a disc of radius ``corridor x |goal - start|`` perpendicular
    to it; radii uniform in ``radius`` metres. With ``block_line`` the first sphere is centred
    on the line, so the straight path is never feasible (K >= 1). A sphere that would come within
    ``safety_distance + endpoint_margin`` of the start or goal, or leave the box, is drawn
    again, so the scenario always passes the scenario contract (it is built through
    :func:`~auv_planner.scenario.parse_scenario`). Spheres may overlap one another.

    Args:
        n_obstacles: K >= 0.
        rng: a Generator or an integer seed; the same seed gives the same scenario.
        radius: (low, high) radius range, metres, 0 < low <= high.
        corridor: disc radius as a fraction of the start-goal distance.
        endpoint_margin: extra clearance of start and goal beyond the safety distance, metres.
        name: scenario name (default ``random-K``).
    """
    if isinstance(n_obstacles, bool) or not isinstance(n_obstacles, int | np.integer) \
            or n_obstacles < 0:
        raise ValueError(f'n_obstacles: must be an integer >= 0 (got {n_obstacles!r})')
    lo_r, hi_r = (float(v) for v in radius)
    if not 0 < lo_r <= hi_r:
        raise ValueError(f'radius: must be 0 < low <= high (got {radius!r})')
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    lower, upper = (np.array(b) for b in PAPER_BOX)
    start, goal = np.array(PAPER_START), np.array(PAPER_GOAL)
    chord = goal - start
    e2, e3 = _perpendicular(chord)
    disc = corridor * float(np.linalg.norm(chord))
    keep_out = PAPER_SAFETY + endpoint_margin
    obstacles: list[dict] = []
    tries = 0
    while len(obstacles) < n_obstacles:
        tries += 1
        if tries > max_tries:
            raise RuntimeError(f'random_scenario: could not place {n_obstacles} spheres')
        s = rng.uniform(0.1, 0.9)
        rho, phi = disc * math.sqrt(rng.random()), rng.uniform(0.0, 2 * math.pi)
        if block_line and not obstacles:
            rho = 0.0
        c = start + s * chord + rho * (math.cos(phi) * e2 + math.sin(phi) * e3)
        r = rng.uniform(lo_r, hi_r)
        if np.any(c - r < lower) or np.any(c + r > upper):
            continue
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) - r < keep_out:
            continue
        obstacles.append({'center': [float(v) for v in c], 'radius': float(r)})
    return parse_scenario({
        'name': name or f'random-{n_obstacles}',
        'bounds': {'min': list(PAPER_BOX[0]), 'max': list(PAPER_BOX[1])},
        'safety_distance': PAPER_SAFETY,
        'obstacles': obstacles,
        'start': list(PAPER_START),
        'goal': list(PAPER_GOAL),
    })
