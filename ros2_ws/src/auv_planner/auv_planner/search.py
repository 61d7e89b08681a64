"""What the optimisers share: the objective's contract, the result object, input checks.

An objective maps an (S, N) population to (S,) costs in one call; it is minimised over the box
``lower <= x <= upper`` (each (N,)).

Every population method of this package (gwo, ga, pso_gwo, igwo) is called the same way,
``method(fun, lower, upper, config=None, *, rng, x0=None) -> SearchResult``:

- ``fun``: the objective, (S, N) -> (S,) costs;
- ``lower``, ``upper``: (N,) bounds of the box, in decision units;
- ``config``: the method's settings dataclass, with population S and iterations T (defaults if
  None);
- ``rng``: a ``numpy.random.Generator``, the only source of randomness;
- ``x0``: optional (k, N) candidates that replace the first k members of the random initial
  population (clipped to the box).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

Objective = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class SearchResult:
    """The outcome of one optimiser run.

    Attributes:
        x: (N,) best decision vector found.
        fun: its cost.
        nfev: objective evaluations (rows evaluated), = population x iterations.
        nit: iterations (generations), counting the initial population as the first.
        history: (nit,) best cost found up to and including each iteration.
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    history: np.ndarray


def check_problem(lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """The box bounds as two (N,) float arrays.

    Raises ValueError unless they are finite, of the same shape and ``lower <= upper``.
    """
    lower = np.asarray(lower, dtype=float).reshape(-1)
    upper = np.asarray(upper, dtype=float).reshape(-1)
    if lower.shape != upper.shape or not np.all(np.isfinite(lower)) \
            or not np.all(np.isfinite(upper)) or np.any(lower > upper):
        raise ValueError('bounds: lower and upper must be finite (N,) arrays with lower <= upper')
    return lower, upper


def evaluate(fun: Objective, X: np.ndarray) -> np.ndarray:
    """The (S,) costs of population ``X`` (S, N) under ``fun``, NaN replaced by +inf.

    Raises ValueError if ``fun`` does not return one cost per row.
    """
    f = np.asarray(fun(X), dtype=float).reshape(-1)
    if f.shape != (len(X),):
        raise ValueError(f'objective returned shape {f.shape} for a population of {len(X)}')
    # NaN would poison every comparison; treat it as the worst possible cost.
    return np.where(np.isnan(f), np.inf, f)


def positive_int(name: str, value, minimum: int = 1) -> None:
    """Raise ValueError naming ``name`` unless ``value`` is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f'{name}: must be an integer >= {minimum} (got {value!r})')


@dataclass(frozen=True)
class PackConfig:
    """The settings every population method has (a method's config adds its own).

    Attributes
    ----------
    population : int
        S, members of the pack (>= 4).
    iterations : int
        T, including the evaluation of the initial pack (>= ``MIN_ITERATIONS``).
    """

    population: int = 40
    iterations: int = 75
    MIN_ITERATIONS: ClassVar[int] = 1

    def __post_init__(self):
        positive_int('population', self.population, 4)
        positive_int('iterations', self.iterations, self.MIN_ITERATIONS)


def leader_pulls(leaders: np.ndarray, X: np.ndarray, a: float, r: np.ndarray,
                 w: float = 1.0) -> np.ndarray:
    """Each leader's pull on every member, X_j - K_j |J_j X_j - w X| (eqs. 43-48).

    Parameters
    ----------
    leaders : ndarray
        (3, N) alpha, beta, delta.
    X : ndarray
        (S, N) the pack.
    a : float
        GWO's control parameter (eq. 45), in [0, 2].
    r : ndarray
        (2, 3, S, N) uniform draws in [0, 1]: r[0] for K_j = 2 a r - a, r[1] for J_j = 2 r.
    w : float
        The weight on the member's own position (1 in GWO; the inertia weight in PSO-GWO).

    Returns
    -------
    ndarray
        (3, S, N), one candidate per leader and member.
    """
    K = 2.0 * a * r[0] - a
    J = 2.0 * r[1]
    Lj = leaders[:, None, :]
    return Lj - K * np.abs(J * Lj - w * X)


def initial_pack(lower: np.ndarray, upper: np.ndarray, S: int, rng: np.random.Generator,
                 x0: np.ndarray | None = None) -> np.ndarray:
    """(S, N) candidates drawn uniformly in the box, the first k replaced by the (k, N) ``x0``
    (clipped to the box; rows beyond S ignored): the start of every population method."""
    X = lower + rng.random((S, len(lower))) * (upper - lower)
    if x0 is not None:
        x0 = np.clip(np.atleast_2d(np.asarray(x0, dtype=float))[:S], lower, upper)
        X[:len(x0)] = x0
    return X


def start(fun: Objective, lower, upper, population: int, iterations: int,
          rng: np.random.Generator, x0: np.ndarray | None = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The opening of a population method: the checked box, the (S, N) initial pack of
    :func:`initial_pack` and its (S,) costs, and an empty (T,) history to fill.

    Returns
    -------
    tuple
        ``(lower, upper, X, f, history)``.
    """
    lower, upper = check_problem(lower, upper)
    X = initial_pack(lower, upper, population, rng, x0)
    return lower, upper, X, evaluate(fun, X), np.empty(iterations)


def leaders_of(X: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (3, N) three best rows of ``X`` (costs ``f``; the first on ties) and their costs, as
    copies: GWO's first alpha, beta and delta."""
    order = np.argsort(f, kind='stable')[:3]
    return X[order].copy(), f[order].copy()


def best_three(leaders: np.ndarray, leader_f: np.ndarray, X: np.ndarray, f: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The three best of the (3, N) ``leaders`` and the new pack ``X`` (costs ``leader_f``,
    ``f``), leaders first on ties: GWO's alpha, beta and delta and their costs."""
    pool_x = np.concatenate([leaders, X])
    pool_f = np.concatenate([leader_f, f])
    order = np.argsort(pool_f, kind='stable')[:3]
    return pool_x[order], pool_f[order]
