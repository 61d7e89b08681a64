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

Spheres count as nearby when some segment of the input path passes within ``near`` metres of
their safety surface; the others cannot become active in a local polish that moves the path
less than that (the caller's exact re-check covers the rest). Every call of the objective or
the constraints at a point is one path evaluation, and so is every gradient (objective and
constraint Jacobian together): :attr:`PolishResult.evaluations` counts them, and the polish
stops (keeping the best feasible point seen) once ``max_evaluations`` is spent.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np

from auv_planner.cost import _SphereGeometry, segment_sphere_distances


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
                margin: float = 1e-3, near: float = 20.0) -> PolishResult:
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
        near: spheres whose safety surface is within this of the input path are constrained.
    """
    from scipy.optimize import minimize

    w = np.asarray(w, dtype=float)
    M = len(w)
    start, goal = w[0].copy(), w[-1].copy()
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    if len(radii):
        r0 = segment_sphere_distances(w[None], centers, radii)[0]        # (M-1, K)
        keep = r0.min(axis=0) < l_min + near
    else:
        keep = np.zeros(0, dtype=bool)
    c, R = centers[keep], radii[keep]
    need = l_min + margin
    origin = 0.5 * (np.asarray(lower, float) + np.asarray(upper, float))
    geo = _SphereGeometry(c, origin)
    cache = {'key': None, 'value': None}
    count = [0]
    best = {'x': None, 'L': np.inf}

    x_ref = np.clip(w[1:-1], lower, upper).ravel()
    # SLSQP starts from an identity Hessian; the length's Hessian is ~1/segment length per
    # metre^2, so search in units of sqrt(mean segment length) metres: a well scaled problem
    # takes a few dozen steps instead of crawling.
    scale = math.sqrt(max(float(np.linalg.norm(np.diff(w, axis=0), axis=1).mean()), 1e-6))

    def full(z):
        out = np.empty((M, 3))
        out[0], out[-1] = start, goal
        out[1:-1] = (x_ref + scale * z).reshape(-1, 3)
        return out

    def spend():
        count[0] += 1
        if count[0] > max_evaluations:
            raise _Budget

    def seg_geometry(x):
        p = full(x)
        d = np.diff(p, axis=0)
        return p, d

    def length(x):
        spend()
        _, d = seg_geometry(x)
        L = float(np.sqrt((d * d).sum(axis=1)).sum())
        if best['L'] > L and (len(R) == 0 or margin_values(x).min() >= -margin):
            best['x'], best['L'] = x.copy(), L
        return L

    def length_grad(x):
        spend()
        _, d = seg_geometry(x)
        u = d / np.maximum(np.sqrt((d * d).sum(axis=1)), 1e-12)[:, None]
        return scale * (u[:-1] - u[1:]).ravel()

    def margin_values(x):
        key = x.tobytes()
        if cache['key'] != key:                       # SLSQP asks f and g at the same x
            p = full(x)[None]
            r = np.sqrt(geo.gap2(p, np.diff(p, axis=1)))[0] - R
            cache['key'], cache['value'] = key, (r - need).ravel()
        return cache['value']

    def margin_jac(x):
        p, d = seg_geometry(x)
        dd = np.maximum((d * d).sum(axis=1), 1e-12)[:, None]
        t = np.clip(((c[None] - p[:-1, None]) * d[:, None]).sum(-1) / dd, 0.0, 1.0)
        gap = p[:-1, None] + t[..., None] * d[:, None] - c[None]            # (M-1, K, 3)
        n = gap / np.maximum(np.linalg.norm(gap, axis=-1, keepdims=True), 1e-12)
        J = np.zeros((M - 1, len(R), M, 3))
        i = np.arange(M - 1)
        J[i, :, i] = (1 - t)[..., None] * n
        J[i, :, i + 1] = t[..., None] * n
        return scale * J[:, :, 1:-1].reshape((M - 1) * len(R), -1)

    lo_z = (np.tile(lower, M - 2) - x_ref) / scale
    hi_z = (np.tile(upper, M - 2) - x_ref) / scale
    bounds = list(zip(lo_z, hi_z, strict=True))
    result = None
    for _ in range(3):
        constraints = []
        if len(R):
            constraints.append({'type': 'ineq', 'fun': margin_values, 'jac': margin_jac})
        with contextlib.suppress(_Budget):            # the cap: keep the best point seen
            minimize(length, np.zeros_like(x_ref), jac=length_grad, method='SLSQP',
                     bounds=bounds, constraints=constraints,
                     options={'maxiter': max(1, max_evaluations // 2), 'ftol': 1e-7})
        if best['x'] is None:
            break
        wb = full(best['x'])
        if len(radii) == 0:
            result = wb
            break
        # the unconstrained spheres may have come into play: check them all, and if any is
        # now too close, constrain it too and start again with what is left of the budget
        r_all = segment_sphere_distances(wb[None], centers, radii)[0].min(axis=0)
        if r_all.min() >= l_min:
            result = wb
            break
        keep |= r_all < l_min + near
        c, R = centers[keep], radii[keep]
        geo = _SphereGeometry(c, origin)
        cache['key'] = None
        best['x'], best['L'] = None, np.inf
        if count[0] >= max_evaluations:
            break
    spent = min(count[0], max_evaluations)
    if result is None:
        return PolishResult(w, float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()), False,
                            spent)
    return PolishResult(result, float(best['L']), True, spent)
