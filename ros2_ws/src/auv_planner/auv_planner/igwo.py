"""Improved GWO with dimension learning-based hunting, I-GWO (Nadimi-Shahraki, Taghian &
Mirjalili 2021, "An improved grey wolf optimizer for solving engineering problems", Expert
Systems with Applications 166, 113917).

Each iteration t of T, on the pack X (S, N), with alpha, beta, delta the three best wolves of
the pack (the pack only ever improves, so they are also the best found so far):

* the GWO move, eqs. 43-52 with a = 2 - 2 (t - 1) / (T - 1): X_GWO,i = (1/3) sum_j
  (X_j - K_j |J_j X_j - X_i|), clipped to the box;
* the neighbourhood radius R_i = ||X_i - X_GWO,i|| and the neighbours N_i = {X_k : ||X_i -
  X_k|| <= R_i} (X_i itself among them);
* the dimension-learning move, for every coordinate d: X_DLH,i,d = X_i,d + u (X_n,d - X_r,d),
  u uniform in [0, 1], X_n a neighbour drawn from N_i and X_r a wolf drawn from the pack, both
  afresh for each (i, d); clipped to the box;
* selection: the better of X_GWO,i and X_DLH,i replaces X_i if it costs less than X_i.

Both moves are evaluated: an iteration costs 2 S evaluations, the initial pack S, so T
iterations spend S + 2 S (T - 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auv_planner.search import Objective, PackConfig, SearchResult, evaluate, leader_pulls, start


@dataclass(frozen=True)
class IGWOConfig(PackConfig):
    """Settings of :func:`igwo`: S wolves (``population``, >= 4) and T iterations
    (``iterations``, >= 1, the initial pack's evaluation included)."""


def gwo_move(leaders: np.ndarray, X: np.ndarray, a: float, r: np.ndarray) -> np.ndarray:
    """GWO's candidate of every wolf, eqs. 43-52 (unclipped): the mean of the three leaders'
    pulls (:func:`auv_planner.search.leader_pulls`, whose arguments these are, with w = 1).

    Returns
    -------
    ndarray
        (S, N) X_GWO.
    """
    return leader_pulls(leaders, X, a, r).mean(axis=0)


def dlh_move(X: np.ndarray, X_gwo: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The dimension-learning-based hunting candidate of every wolf (unclipped).

    Parameters
    ----------
    X : ndarray
        (S, N) the pack.
    X_gwo : ndarray
        (S, N) the GWO candidates, which set each wolf's neighbourhood radius.
    rng : numpy.random.Generator
        Draws the neighbour, the random wolf and u for every (i, d).

    Returns
    -------
    ndarray
        (S, N) X_DLH: X_i,d + u (X_n,d - X_r,d), n in N_i, r anywhere in the pack.
    """
    S, N = X.shape
    radius = np.linalg.norm(X - X_gwo, axis=1)                            # R_i
    dist = np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2)          # (S, S)
    near = dist <= radius[:, None]
    np.fill_diagonal(near, True)                 # X_i is its own neighbour, whatever rounding
    count = near.sum(axis=1)                                              # |N_i| >= 1
    members = np.argsort(~near, axis=1, kind='stable')   # each row: N_i's indices first
    pick = np.minimum((rng.random((S, N)) * count[:, None]).astype(np.intp),
                      count[:, None] - 1)
    n = np.take_along_axis(members, pick, axis=1)                         # (S, N) neighbours
    r = rng.integers(0, S, size=(S, N))                                   # (S, N) random wolves
    d = np.arange(N)[None, :]
    return X + rng.random((S, N)) * (X[n, d] - X[r, d])


def igwo(fun: Objective, lower, upper, config: IGWOConfig | None = None, *,
         rng: np.random.Generator, x0: np.ndarray | None = None) -> SearchResult:
    """Minimise ``fun`` over the box with I-GWO, called as every population method is
    (:mod:`auv_planner.search`; ``config`` an :class:`IGWOConfig`).

    Returns the best wolf and the best cost per iteration; ``nfev`` = S + 2 S (T - 1).
    """
    cfg = config or IGWOConfig()
    S, T = cfg.population, cfg.iterations
    lower, upper, X, f, history = start(fun, lower, upper, S, T, rng, x0)
    N = len(lower)
    history[0] = f.min()
    for t in range(1, T):
        a = 2.0 - 2.0 * (t - 1) / max(T - 1, 1)
        leaders = X[np.argsort(f, kind='stable')[:3]]
        X_gwo = np.clip(gwo_move(leaders, X, a, rng.random((2, 3, S, N))), lower, upper)
        X_dlh = np.clip(dlh_move(X, X_gwo, rng), lower, upper)
        both = evaluate(fun, np.concatenate([X_gwo, X_dlh]))
        f_gwo, f_dlh = both[:S], both[S:]
        use_dlh = f_dlh < f_gwo
        cand = np.where(use_dlh[:, None], X_dlh, X_gwo)
        f_cand = np.where(use_dlh, f_dlh, f_gwo)
        better = f_cand < f
        X = np.where(better[:, None], cand, X)
        f = np.where(better, f_cand, f)
        history[t] = f.min()
    best = int(np.argmin(f))
    return SearchResult(x=X[best].copy(), fun=float(f[best]), nfev=S + 2 * S * (T - 1), nit=T,
                        history=history)


def igwo_iterations(budget: int, population: int) -> int:
    """T that ``budget`` evaluations pay for at S = ``population``: 1 + (budget - S) // (2 S),
    at least 1."""
    return max(1, 1 + (budget - population) // (2 * population))


def igwo_optimizer(fun, lower, upper, *, budget: int, population: int,
                   rng: np.random.Generator, x0: np.ndarray | None = None) -> SearchResult:
    """:func:`igwo` under the optimiser contract (:mod:`auv_planner.optimizers`).

    S = ``population`` wolves run :func:`igwo_iterations` iterations, two evaluations per wolf
    per iteration, so I-GWO meets the budget with about half GWO's iterations.

    Returns
    -------
    SearchResult
        As :func:`igwo`.
    """
    T = igwo_iterations(budget, population)
    return igwo(fun, lower, upper, IGWOConfig(population, T), rng=rng, x0=x0)
