"""A short local polish of a path: SLSQP on its interior waypoints, with analytic gradients.

Given a path ``w`` (M, 3) from start to goal, minimise its length L (eq. 33) over the interior
waypoints, subject to every segment keeping ``l_min + margin`` from every *nearby* sphere
surface (eq. 36's r(P_i, P_i+1) >= l_min) and to the box of eq. 39. This finds the bottom of
the valley the optimiser's best path lies in (a homotopy class: the way round the spheres does
not change) in a few tens of gradient steps, where GWO's last iterations only shuffle the
leaders. The result is accepted by the caller only when its full cost (every sphere, the diving
term) is lower and it is feasible, so the polish can never make a plan worse.

Gradients (envelope theorem): ``dL/dP_i = u_{i-1} - u_i`` with ``u_i`` the unit vector of
segment i; for a segment p -> q = p + d and a sphere c, at the closest point ``x = p + t d``,
``dr/dp = (1 - t) n`` and ``dr/dq = t n`` with ``n = (x - c) / |x - c|``.

Constraints are per (segment, sphere) pair: a pair is constrained when that segment of the input
path passes within ``near`` metres of that sphere's safety surface, and a box face only for the
waypoints within ``near`` of it (SLSQP's least-squares subproblem has one row per constraint
and per finite bound, and costs about rows x variables^2 per iteration: with every segment
against every nearby sphere and every bound it grew like I^3 and made the plan time superlinear
in the number of waypoints). The others cannot become active in a local polish that moves the
path less than that; the result is checked against every pair and the whole box, and if some
other pair or face has come into play it is constrained too and SLSQP starts again with what is
left of the budget. The constraint Jacobian is filled one pair (six non-zeros) at a time.

Every call of the objective or the constraints at a point is one path evaluation, and so is
every gradient (objective and constraint Jacobian together): :attr:`PolishResult.evaluations`
counts them, and the polish stops (keeping the best feasible point seen) once
``max_evaluations`` is spent.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np

# at module level, not in the call: importing scipy.optimize takes ~0.2 s, which the first plan
# of a process would otherwise pay inside its timer
from scipy.optimize import minimize

from auv_planner.cost import segment_sphere_distances


@dataclass(frozen=True, eq=False)
class PolishResult:
    """Attributes:
        waypoints: (M, 3) the polished path (the input path when nothing better was found).
        length: its length, metres.
        improved: a feasible (w.r.t. the nearby spheres) shorter path was found.
        evaluations: path evaluations spent (values and gradients).
    """

    waypoints: np.ndarray
    length: float
    improved: bool
    evaluations: int


class _Budget(Exception):
    pass


class _Pairs:
    """The constrained (segment, sphere) pairs: SLSQP's inequality g(x) >= 0 and its Jacobian.

    ``g`` = distance from each pair's segment to the sphere's surface minus ``need``; the
    Jacobian has six non-zeros a row (the segment's two end points; the fixed start and goal
    fall away), so it costs O(pairs x variables) to fill.
    """

    def __init__(self, problem: _Problem, mask: np.ndarray, centers, radii, need: float):
        self.problem = problem
        self.seg, sph = np.nonzero(mask)
        self.c, self.R = centers[sph], radii[sph]
        self.need = need
        self.rows = np.arange(len(self.seg))
        self._key: bytes | None = None
        self._value: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.seg)

    def closest(self, x):
        """Per pair: t, the vector centre -> closest point of the segment, its length."""
        p = self.problem.full(x)
        a, d = p[self.seg], p[self.seg + 1] - p[self.seg]
        dd = np.maximum((d * d).sum(axis=1), 1e-12)
        t = np.clip(((self.c - a) * d).sum(axis=1) / dd, 0.0, 1.0)
        gap = a + t[:, None] * d - self.c
        return t, gap, np.sqrt((gap * gap).sum(axis=1))

    def values(self, x) -> np.ndarray:
        key = x.tobytes()
        if self._key != key:                         # SLSQP asks f and g at the same x
            _, _, r = self.closest(x)
            self._key, self._value = key, r - self.R - self.need
        assert self._value is not None
        return self._value

    def jacobian(self, x) -> np.ndarray:
        t, gap, r = self.closest(x)
        n = gap / np.maximum(r, 1e-12)[:, None]
        M = self.problem.M
        J = np.zeros((len(t), M, 3))
        J[self.rows, self.seg] = (1 - t)[:, None] * n
        J[self.rows, self.seg + 1] = t[:, None] * n
        return self.problem.scale * J[:, 1:-1].reshape(len(t), -1)


class _Problem:
    """The path's interior waypoints as SLSQP's variables, scaled, and what it minimises.

    SLSQP starts from an identity Hessian; the length's Hessian is ~1/segment length per
    metre^2, so the variables are offsets from the input path in units of sqrt(mean segment
    length) metres: a well scaled problem takes a few dozen steps instead of crawling. Every
    call of the objective or the constraints is one path evaluation, and so is every gradient;
    past ``max_evaluations`` the next call raises :class:`_Budget`.
    """

    def __init__(self, w: np.ndarray, lower, upper, max_evaluations: int, margin: float):
        self.M = len(w)
        self.start, self.goal = w[0].copy(), w[-1].copy()
        self.lower, self.upper = lower, upper
        self.x_ref = np.clip(w[1:-1], lower, upper).ravel()
        self.scale = math.sqrt(max(float(np.linalg.norm(np.diff(w, axis=0), axis=1).mean()),
                                   1e-6))
        self.max_evaluations = max_evaluations
        self.margin = margin
        self.count = 0
        self.pairs: _Pairs | None = None
        self.best_x: np.ndarray | None = None
        self.best_L = np.inf

    def full(self, x) -> np.ndarray:
        out = np.empty((self.M, 3))
        out[0], out[-1] = self.start, self.goal
        out[1:-1] = (self.x_ref + self.scale * x).reshape(-1, 3)
        return out

    def spend(self) -> None:
        self.count += 1
        if self.count > self.max_evaluations:
            raise _Budget

    def length(self, x) -> float:
        """L of the path at x; the shortest feasible point seen is kept as the best."""
        self.spend()
        d = np.diff(self.full(x), axis=0)
        L = float(np.sqrt((d * d).sum(axis=1)).sum())
        pairs = self.pairs
        if self.best_L > L and (pairs is None or len(pairs) == 0
                                or pairs.values(x).min() >= -self.margin):
            self.best_x, self.best_L = x.copy(), L
        return L

    def length_grad(self, x) -> np.ndarray:
        self.spend()
        d = np.diff(self.full(x), axis=0)
        u = d / np.maximum(np.sqrt((d * d).sum(axis=1)), 1e-12)[:, None]
        return self.scale * (u[:-1] - u[1:]).ravel()

    def bounds(self, faces_lo: np.ndarray, faces_hi: np.ndarray) -> list[tuple[float, float]]:
        """Only the faces the path comes near are handed to SLSQP (each finite bound is a row
        of its least-squares subproblem); the others are left open."""
        n = self.M - 2
        lo = np.where(faces_lo, np.tile(self.lower, (n, 1)), -np.inf).ravel()
        hi = np.where(faces_hi, np.tile(self.upper, (n, 1)), np.inf).ravel()
        return list(zip((lo - self.x_ref) / self.scale, (hi - self.x_ref) / self.scale,
                        strict=True))

    def minimise(self, bounds, pairs: _Pairs) -> None:
        """One SLSQP run from the input path; the budget cap keeps the best point seen."""
        self.pairs = pairs
        constraints = []
        if len(pairs):
            constraints.append({'type': 'ineq', 'fun': pairs.values, 'jac': pairs.jacobian})
        with contextlib.suppress(_Budget):
            minimize(self.length, np.zeros_like(self.x_ref), jac=self.length_grad,
                     method='SLSQP', bounds=bounds, constraints=constraints,
                     options={'maxiter': max(1, self.max_evaluations // 2), 'ftol': 1e-7})


def polish_path(w: np.ndarray, centers: np.ndarray, radii: np.ndarray, l_min: float,
                lower: np.ndarray, upper: np.ndarray, *, max_evaluations: int = 100,
                margin: float = 1e-3, near: float = 60.0) -> PolishResult:
    """Shortest path near ``w`` keeping ``l_min + margin`` from the nearby spheres.

    Args:
        w: (M, 3) start..goal, metres; M >= 3.
        centers, radii: (K, 3), (K,) spheres, metres.
        l_min: safety distance, metres.
        lower, upper: (3,) box of eq. 39.
        max_evaluations: cap on path evaluations (values + gradients).
        margin: extra clearance asked of SLSQP, metres: its iterates run along the constraint
            boundary, a hair outside it; a point counts (as the best so far) when it keeps
            l_min itself, so iterates within ``margin`` of the asked clearance count.
        near: a (segment, sphere) pair is constrained when the input segment is within this
            of the sphere's safety surface, a box bound when the waypoint is within this of it.
    """
    w = np.asarray(w, dtype=float)
    M = len(w)
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    problem = _Problem(w, lower, upper, max_evaluations, margin)
    # the pairs and faces near the input path (a local polish moves it less than ``near``);
    # the exact re-check below adds any other that the result comes too close to
    if len(radii):
        mask = segment_sphere_distances(w[None], centers, radii)[0] < l_min + near
    else:
        mask = np.zeros((M - 1, 0), dtype=bool)
    inner = w[1:-1]
    faces_lo, faces_hi = inner - lower < near, upper - inner < near   # (M-2, 3)
    result = None
    for _ in range(3):
        problem.minimise(problem.bounds(faces_lo, faces_hi),
                         _Pairs(problem, mask, centers, radii, l_min + margin))
        if problem.best_x is None:
            break
        wb = problem.full(problem.best_x)
        inner = wb[1:-1]
        out_lo, out_hi = inner < lower, inner > upper
        if len(radii):
            r_all = segment_sphere_distances(wb[None], centers, radii)[0]
            too_close = r_all < l_min
        else:
            r_all, too_close = None, np.zeros((M - 1, 0), dtype=bool)
        if not (too_close.any() or out_lo.any() or out_hi.any()):
            result = wb
            break
        # an unconstrained pair or face came into play: constrain it too, start again with
        # what is left of the budget
        if r_all is not None:
            mask |= r_all < l_min + near
        faces_lo |= inner - lower < near
        faces_hi |= upper - inner < near
        problem.best_x, problem.best_L = None, np.inf
        if problem.count >= max_evaluations:
            break
    spent = min(problem.count, max_evaluations)
    if result is None:
        return PolishResult(w, float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()), False,
                            spent)
    return PolishResult(result, float(problem.best_L), True, spent)
