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
    from scipy.optimize import minimize

    w = np.asarray(w, dtype=float)
    M = len(w)
    start, goal = w[0].copy(), w[-1].copy()
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    # the (segment, sphere) pairs and the box faces that are constrained: those near the input
    # path (a local polish moves it less than ``near``); the exact re-check below adds any
    # other that the result comes too close to, and starts again
    if len(radii):
        pairs = segment_sphere_distances(w[None], centers, radii)[0] < l_min + near
    else:
        pairs = np.zeros((M - 1, 0), dtype=bool)
    inner = w[1:-1]
    faces_lo = inner - lower < near                                      # (M-2, 3)
    faces_hi = upper - inner < near
    need = l_min + margin
    count = [0]
    best = {'x': None, 'L': np.inf}
    con = {}

    x_ref = np.clip(inner, lower, upper).ravel()
    # SLSQP starts from an identity Hessian; the length's Hessian is ~1/segment length per
    # metre^2, so search in units of sqrt(mean segment length) metres: a well scaled problem
    # takes a few dozen steps instead of crawling.
    scale = math.sqrt(max(float(np.linalg.norm(np.diff(w, axis=0), axis=1).mean()), 1e-6))

    def set_pairs():
        seg, sph = np.nonzero(pairs)
        con['seg'], con['c'], con['R'] = seg, centers[sph], radii[sph]
        con['rows'] = np.arange(len(seg))
        con['key'], con['value'] = None, None

    def full(z):
        out = np.empty((M, 3))
        out[0], out[-1] = start, goal
        out[1:-1] = (x_ref + scale * z).reshape(-1, 3)
        return out

    def spend():
        count[0] += 1
        if count[0] > max_evaluations:
            raise _Budget

    def length(x):
        spend()
        d = np.diff(full(x), axis=0)
        L = float(np.sqrt((d * d).sum(axis=1)).sum())
        if best['L'] > L and (len(con['seg']) == 0 or margin_values(x).min() >= -margin):
            best['x'], best['L'] = x.copy(), L
        return L

    def length_grad(x):
        spend()
        d = np.diff(full(x), axis=0)
        u = d / np.maximum(np.sqrt((d * d).sum(axis=1)), 1e-12)[:, None]
        return scale * (u[:-1] - u[1:]).ravel()

    def closest(x):
        """Per constrained pair: t, the vector centre -> closest point, its length."""
        p = full(x)
        seg = con['seg']
        a, d = p[seg], p[seg + 1] - p[seg]
        c = con['c']
        dd = np.maximum((d * d).sum(axis=1), 1e-12)
        t = np.clip(((c - a) * d).sum(axis=1) / dd, 0.0, 1.0)
        gap = a + t[:, None] * d - c
        return t, gap, np.sqrt((gap * gap).sum(axis=1))

    def margin_values(x):
        key = x.tobytes()
        if con['key'] != key:                         # SLSQP asks f and g at the same x
            _, _, r = closest(x)
            con['key'], con['value'] = key, r - con['R'] - need
        return con['value']

    def margin_jac(x):
        # one row per pair, six non-zeros: the segment's two end points (the start and the
        # goal are fixed, so their columns fall away); O(pairs x variables) to fill
        t, gap, r = closest(x)
        n = gap / np.maximum(r, 1e-12)[:, None]
        J = np.zeros((len(t), M, 3))
        rows, seg = con['rows'], con['seg']
        J[rows, seg] = (1 - t)[:, None] * n
        J[rows, seg + 1] = t[:, None] * n
        return scale * J[:, 1:-1].reshape(len(t), -1)

    def bounds():
        # only the faces the path comes near are handed to SLSQP (each finite bound is a row
        # of its least-squares subproblem); the others are left open
        lo = np.where(faces_lo, np.tile(lower, (M - 2, 1)), -np.inf).ravel()
        hi = np.where(faces_hi, np.tile(upper, (M - 2, 1)), np.inf).ravel()
        return list(zip((lo - x_ref) / scale, (hi - x_ref) / scale, strict=True))

    set_pairs()
    result = None
    for _ in range(3):
        constraints = []
        if len(con['seg']):
            constraints.append({'type': 'ineq', 'fun': margin_values, 'jac': margin_jac})
        with contextlib.suppress(_Budget):            # the cap: keep the best point seen
            minimize(length, np.zeros_like(x_ref), jac=length_grad, method='SLSQP',
                     bounds=bounds(), constraints=constraints,
                     options={'maxiter': max(1, max_evaluations // 2), 'ftol': 1e-7})
        if best['x'] is None:
            break
        wb = full(best['x'])
        # the unconstrained pairs and faces may have come into play: check them all, and if
        # any is now too close (or crossed), constrain it too and start again with what is
        # left of the budget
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
        if r_all is not None:
            pairs |= r_all < l_min + near
        faces_lo |= inner - lower < near
        faces_hi |= upper - inner < near
        set_pairs()
        best['x'], best['L'] = None, np.inf
        if count[0] >= max_evaluations:
            break
    spent = min(count[0], max_evaluations)
    if result is None:
        return PolishResult(w, float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()), False,
                            spent)
    return PolishResult(result, float(best['L']), True, spent)
