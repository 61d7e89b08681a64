"""Grey Wolf Optimizer (paper section 5.2, eqs. 41-52; Mirjalili et al. 2014, the paper's [12]).

Each iteration t of T, with the population S (S, N) and the three best solutions found so far,
alpha, beta, delta (S_A, S_B, S_D):

* a = 2 - 2 t / (T - 1) falls linearly from 2 to 0 (eq. 45; the paper calls it gamma) over the
  T - 1 position updates;
* for each leader j, fresh uniform r1, r2 in [0, 1]^(S, N): K_j = 2 a r1 - a (eq. 43),
  J_j = 2 r2 (eq. 44), L_j = |J_j S_j - S| (eqs. 49-51), S_j' = S_j - K_j L_j (eqs. 46-48);
* S(t+1) = (S_A' + S_B' + S_D') / 3 (eq. 52), clipped to the bounds (eq. 39).

Departures from the paper's text, each deliberate:

* eqs. 46-48 print ``S_1 = |S_A - K_1 L_A|``. The absolute value is not in Mirjalili's GWO, and
  it would fold every candidate into the positive orthant of the decision space (with our line
  encoding, only paths on one side of the line). We follow the original: no absolute value.
* alpha, beta and delta are the three best evaluations seen so far (the union of the
  current pack and the previous leaders), as the original implementation keeps them across
  iterations; the paper is silent.
* ``greedy`` (off by default, a switchable departure): a wolf whose new position costs more than
  its old one goes back to the old one (elitist per-wolf selection).

Every operation is on the whole (S, N) population: one objective call per iteration.
Evaluations = S x T (the initial pack counts as iteration 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auv_planner.search import (
    Objective,
    SearchResult,
    best_three,
    evaluate,
    leaders_of,
    positive_int,
    start,
)


@dataclass(frozen=True)
class GWOConfig:
    """Attributes:
        population: S, wolves (>= 4: three leaders and at least one omega).
        iterations: T, including the evaluation of the initial pack (>= 2).
        greedy: keep a wolf's old position when the new one is worse (departure, default off).
    """

    population: int = 40
    iterations: int = 150
    greedy: bool = False

    def __post_init__(self):
        positive_int('population', self.population, 4)
        positive_int('iterations', self.iterations, 2)
        if not isinstance(self.greedy, bool):
            raise ValueError(f'greedy: must be true or false (got {self.greedy!r})')


def gwo(fun: Objective, lower, upper, config: GWOConfig | None = None, *,
        rng: np.random.Generator, x0: np.ndarray | None = None) -> SearchResult:
    """Minimise ``fun`` over the box with GWO, called as every population method is
    (:mod:`auv_planner.search`; ``config`` a :class:`GWOConfig`).

    Returns the alpha found and the best cost per iteration; ``nfev`` = S T.
    """
    cfg = config or GWOConfig()
    S, T = cfg.population, cfg.iterations
    lower, upper, X, f, history = start(fun, lower, upper, S, T, rng, x0)
    N = len(lower)
    leaders, leader_f = leaders_of(X, f)
    history[0] = leader_f[0]
    for t in range(1, T):
        a = 2.0 - 2.0 * (t - 1) / (T - 1)                              # eq. 45
        r = rng.random((2, 3, S, N))
        K = 2.0 * a * r[0] - a                                         # eq. 43
        J = 2.0 * r[1]                                                 # eq. 44
        Lj = leaders[:, None, :]                                       # (3, 1, N)
        dist = np.abs(J * Lj - X)                                      # eqs. 49-51
        Xn = (Lj - K * dist).mean(axis=0)                              # eqs. 46-48, 52
        np.clip(Xn, lower, upper, out=Xn)
        fn = evaluate(fun, Xn)
        if cfg.greedy:
            better = fn < f
            X = np.where(better[:, None], Xn, X)
            f = np.where(better, fn, f)
        else:
            X, f = Xn, fn
        # leaders: the three best of the previous leaders and the new pack
        leaders, leader_f = best_three(leaders, leader_f, Xn, fn)
        history[t] = leader_f[0]
    return SearchResult(x=leaders[0].copy(), fun=float(leader_f[0]), nfev=S * T, nit=T,
                        history=history)
