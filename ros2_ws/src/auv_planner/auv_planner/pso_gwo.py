"""Hybrid PSO-GWO (Singh & Singh 2017, "Hybrid Algorithm of Particle Swarm Optimization and Grey
Wolf Optimizer for Improving Convergence Performance", Journal of Applied Mathematics 2017,
2030489): GWO's three leader-guided positions steer a particle swarm's velocity.

Each iteration t of T, on the pack X (S, N) with velocities V (S, N, zero at the start) and the
three best positions found so far (alpha, beta, delta: X_A, X_B, X_D):

* a = 2 - 2 (t - 1) / (T - 1) as GWO's eq. 45; an inertia w = 0.5 + r / 2, r uniform in [0, 1]
  once per iteration;
* for each leader j, fresh uniform r1, r2 in [0, 1]^(S, N): K_j = 2 a r1 - a, J_j = 2 r2 (eqs.
  43-44), and the distance with inertia L_j = |J_j X_j - w X| (eqs. 49-51 with w X for X),
  X_j' = X_j - K_j L_j (eqs. 46-48);
* V <- w (V + c1 q1 (X_A' - X) + c2 q2 (X_B' - X) + c3 q3 (X_D' - X)), q uniform in
  [0, 1]^(S, N) each, c1 = c2 = c3 = 0.5;
* X <- X + V, clipped to the box (the velocity of a clipped coordinate is kept).

Evaluations = S x T, the initial pack counting as iteration 0, as :func:`auv_planner.gwo.gwo`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from auv_planner import search


@dataclass(frozen=True)
class PSOGWOConfig(search.PackConfig):
    """Settings of :func:`pso_gwo`.

    Attributes
    ----------
    population, iterations : int
        S particles (>= 4) and T iterations (>= 2), the initial pack's evaluation included.
    c : float
        c1 = c2 = c3, the pull towards each leader-guided position (the paper's 0.5).
    """

    iterations: int = 150
    c: float = 0.5
    MIN_ITERATIONS: ClassVar[int] = 2

    def __post_init__(self):
        super().__post_init__()
        if isinstance(self.c, bool) or not isinstance(self.c, int | float) or not self.c > 0:
            raise ValueError(f'c: must be a number above 0 (got {self.c!r})')


def guided_positions(leaders: np.ndarray, X: np.ndarray, a: float, w: float,
                     r: np.ndarray) -> np.ndarray:
    """The leader-guided positions X_j' = X_j - K_j |J_j X_j - w X| of every particle: the
    leaders' pulls of :func:`auv_planner.search.leader_pulls` (the same arguments), with w the
    inertia weight.

    Returns
    -------
    ndarray
        (3, S, N): X_A', X_B', X_D' for every particle.
    """
    return search.leader_pulls(leaders, X, a, r, w)


def velocity(V: np.ndarray, X: np.ndarray, guided: np.ndarray, w: float, c: float,
             q: np.ndarray) -> np.ndarray:
    """The new velocity w (V + sum_j c q_j (X_j' - X)).

    Parameters
    ----------
    V, X : ndarray
        (S, N) velocities and positions.
    guided : ndarray
        (3, S, N) the leader-guided positions (:func:`guided_positions`).
    w, c : float
        Inertia and pull.
    q : ndarray
        (3, S, N) uniform draws in [0, 1].

    Returns
    -------
    ndarray
        (S, N) velocities, decision units per iteration.
    """
    return w * (V + (c * q * (guided - X)).sum(axis=0))


def pso_gwo(fun: search.Objective, lower, upper, config: PSOGWOConfig | None = None, *,
            rng: np.random.Generator, x0: np.ndarray | None = None) -> search.SearchResult:
    """Minimise ``fun`` over the box with the hybrid PSO-GWO, called as every population method
    is (:mod:`auv_planner.search`; ``config`` a :class:`PSOGWOConfig`, ``x0`` replacing the
    first particles).

    Returns the best position found (alpha) and the best cost per iteration; ``nfev`` = S T.
    """
    cfg = config or PSOGWOConfig()
    S, T = cfg.population, cfg.iterations
    lower, upper, X, f, history = search.start(fun, lower, upper, S, T, rng, x0)
    N = len(lower)
    V = np.zeros((S, N))
    leaders, leader_f = search.leaders_of(X, f)
    history[0] = leader_f[0]
    for t in range(1, T):
        a = 2.0 - 2.0 * (t - 1) / (T - 1)
        w = 0.5 + 0.5 * rng.random()
        guided = guided_positions(leaders, X, a, w, rng.random((2, 3, S, N)))
        V = velocity(V, X, guided, w, cfg.c, rng.random((3, S, N)))
        X = np.clip(X + V, lower, upper)
        f = search.evaluate(fun, X)
        leaders, leader_f = search.best_three(leaders, leader_f, X, f)
        history[t] = leader_f[0]
    return search.SearchResult(x=leaders[0].copy(), fun=float(leader_f[0]), nfev=S * T,
                               nit=T, history=history)


def pso_gwo_optimizer(fun, lower, upper, *, budget: int, population: int,
                      rng: np.random.Generator, x0: np.ndarray | None = None
                      ) -> search.SearchResult:
    """:func:`pso_gwo` under the optimiser contract (:mod:`auv_planner.optimizers`).

    S = ``population`` particles run T = ``budget // population`` iterations.

    Returns
    -------
    SearchResult
        As :func:`pso_gwo`.
    """
    T = max(2, budget // population)
    return pso_gwo(fun, lower, upper, PSOGWOConfig(population, T), rng=rng, x0=x0)
