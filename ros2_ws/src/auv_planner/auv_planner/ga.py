"""Real-coded genetic algorithm: the paper's baseline (section 6.1), on the same cost and encoding.

One generation, on a population P of S candidates (S, N) with costs f:

* selection: S parents by tournament, each the best of ``tournament`` candidates drawn
  uniformly with replacement;
* crossover: consecutive parents pair up and, with probability ``crossover_rate``, exchange
  genes by simulated binary crossover (SBX, Deb & Agrawal 1995, distribution index ``eta``),
  gene by gene with probability 1/2; the children are clipped to the bounds;
* mutation: each gene, with probability ``mutation_rate`` (default 1/N), gets Gaussian noise of
  standard deviation ``sigma x (upper - lower)``, sigma falling linearly from ``sigma_start``
  to ``sigma_end`` over the run; clipped to the bounds;
* elitism: the ``elite`` best of P replace the ``elite`` worst children.

Every generation evaluates S children, so evaluations = S x T (the initial population counts as
generation 0), the same budget as :func:`auv_planner.gwo.gwo` with the same S and T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv_planner.search import Objective, SearchResult, check_problem, evaluate, positive_int


@dataclass(frozen=True)
class GAConfig:
    """Attributes:
        population: S (even, >= 4).
        iterations: T generations including the initial population (>= 2).
        tournament: tournament size (>= 2).
        crossover_rate: probability that a pair of parents crosses over.
        eta: SBX distribution index (larger: children closer to their parents).
        mutation_rate: per-gene mutation probability; None means 1/N.
        sigma_start, sigma_end: mutation step, fraction of each gene's range.
        elite: candidates carried over unchanged (>= 1, < S).
    """

    population: int = 40
    iterations: int = 150
    tournament: int = 3
    crossover_rate: float = 0.9
    eta: float = 15.0
    mutation_rate: float | None = None
    sigma_start: float = 0.1
    sigma_end: float = 0.005
    elite: int = 2

    def __post_init__(self):
        positive_int('population', self.population, 4)
        if self.population % 2:
            raise ValueError(f'population: must be even for pairing (got {self.population})')
        positive_int('iterations', self.iterations, 2)
        positive_int('tournament', self.tournament, 2)
        positive_int('elite', self.elite, 1)
        if self.elite >= self.population:
            raise ValueError(f'elite: must be below population (got {self.elite})')
        for name in ('crossover_rate', 'mutation_rate', 'sigma_start', 'sigma_end', 'eta'):
            v = getattr(self, name)
            if v is None and name == 'mutation_rate':
                continue
            hi = math.inf if name == 'eta' else 1.0
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= hi:
                raise ValueError(f'{name}: must be a number in [0, {hi:g}] (got {v!r})')


def _sbx(p1: np.ndarray, p2: np.ndarray, eta: float, rng: np.random.Generator):
    """Simulated binary crossover of (P, N) parent pairs -> two (P, N) children."""
    u = rng.random(p1.shape)
    beta = np.where(u <= 0.5, (2 * u) ** (1 / (eta + 1)),
                    (1 / (2 * (1 - u) + 1e-300)) ** (1 / (eta + 1)))
    mean, half = 0.5 * (p1 + p2), 0.5 * beta * (p2 - p1)
    return mean - half, mean + half


def ga(fun: Objective, lower, upper, config: GAConfig | None = None, *,
       rng: np.random.Generator, x0: np.ndarray | None = None) -> SearchResult:
    """Minimise ``fun`` over the box with the GA; arguments as :func:`auv_planner.gwo.gwo`."""
    cfg = config or GAConfig()
    lower, upper = check_problem(lower, upper)
    S, T, N = cfg.population, cfg.iterations, len(lower)
    span = upper - lower
    pm = 1.0 / N if cfg.mutation_rate is None else cfg.mutation_rate
    P = lower + rng.random((S, N)) * span
    if x0 is not None:
        x0 = np.clip(np.atleast_2d(np.asarray(x0, dtype=float))[:S], lower, upper)
        P[:len(x0)] = x0
    f = evaluate(fun, P)
    best = int(np.argmin(f))
    best_x, best_f = P[best].copy(), float(f[best])
    history = np.empty(T)
    history[0] = best_f
    half = S // 2
    for t in range(1, T):
        # tournament selection: the best (lowest cost) of `tournament` random draws
        entrants = rng.integers(0, S, size=(S, cfg.tournament))
        winners = entrants[np.arange(S), np.argmin(f[entrants], axis=1)]
        parents = P[winners]
        p1, p2 = parents[:half], parents[half:]
        c1, c2 = _sbx(p1, p2, cfg.eta, rng)
        swap = rng.random((half, N)) < 0.5              # gene-wise, as in SBX's usual form
        c1, c2 = np.where(swap, c2, c1), np.where(swap, c1, c2)
        cross = (rng.random(half) < cfg.crossover_rate)[:, None]
        children = np.concatenate([np.where(cross, c1, p1), np.where(cross, c2, p2)])
        sigma = cfg.sigma_start + (cfg.sigma_end - cfg.sigma_start) * (t - 1) / max(T - 2, 1)
        mutate = rng.random((S, N)) < pm
        children += mutate * rng.standard_normal((S, N)) * (sigma * span)
        np.clip(children, lower, upper, out=children)
        fc = evaluate(fun, children)
        # elitism: the best parents replace the worst children
        elite = np.argsort(f, kind='stable')[:cfg.elite]
        worst = np.argsort(fc, kind='stable')[S - cfg.elite:]
        children[worst], fc[worst] = P[elite], f[elite]
        P, f = children, fc
        i = int(np.argmin(f))
        if f[i] < best_f:
            best_x, best_f = P[i].copy(), float(f[i])
        history[t] = best_f
    return SearchResult(x=best_x, fun=best_f, nfev=S * T, nit=T, history=history)
