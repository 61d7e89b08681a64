"""Path cost of the paper, eqs. 33-38, vectorised over a population of paths.

A population of paths is a waypoint array ``w`` of shape (S, M, 3), metres in ``map_ned``
(x, y horizontal, z depth positive down), start ``w[:, 0]`` and goal ``w[:, -1]`` included, so a
path has M - 1 segments. Every function here takes the whole population and returns one value
per path (S,), in one numpy pass: no Python loop over paths, segments or obstacles.

Terms (the paper's names):

* L, eqs. 33-34: the sum of the segment lengths, metres.
* r(P_i, P_i+1): the distance from a segment to the nearest obstacle *surface* (centre distance
  minus radius; negative inside a sphere), metres; r_min, eq. 36, is its minimum over the path.
* C, eq. 35: the collision term, from r_min and the safety distance l_min.
* G, eq. 37: the largest diving angle of the path. The diving angle of a segment is the angle
  between it and the horizontal plane, ``atan2(|dz|, hypot(dx, dy))`` in [0, pi/2] radians: the
  same value for diving (dz > 0, z is depth) and climbing. The paper's Fig. 3 (after its ref. 10)
  shows this angle without a sign; we take the magnitude because both cost energy.

Two modes (:class:`CostMode`):

``paper``, eq. 38 as printed: ``PC = mu L + (1 - mu) C + G`` with ``mu = 1`` when
``r_min > l_min`` and 0 otherwise, so a feasible path costs ``L + G`` and an infeasible one
``exp(rho (l_min - r_min)) + G``. This is ill posed: a path that grazes an obstacle
(``r_min`` just below ``l_min``) costs about ``1 + G``, far below the ``L + G`` of any feasible
path, so its minimum is an infeasible path. Every term is non-negative, so eq. 38 cannot produce
the negative costs of the paper's Table 1 either.

``default``, well posed, the same three terms: a feasible path (``r_min >= l_min``) costs
``L + w_G G`` (C = 0). An infeasible one costs ``B + L + w_G G + kappa V``, where
``B = (M - 1) |box diagonal| + w_G pi / 2`` bounds the cost of any feasible path that stays in
the box, so every infeasible path costs more than every feasible one, and
``V = sum_{segments i, obstacles k} max(0, l_min - r_ik)`` (metres) grades the violation, so an
optimiser in the infeasible region still climbs out of it (a penalty on r_min alone would see
only the worst segment).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

EXP_CAP = 700.0  # exp() overflows float64 just above 709


class CostMode(Enum):
    """Which cost to minimise: eq. 38 as printed (``paper``) or the well-posed ``default``."""
    PAPER = 'paper'
    DEFAULT = 'default'


@dataclass(frozen=True)
class CostConfig:
    """Weights of the cost.

    Attributes:
        mode: :class:`CostMode`.
        rho: penalty coefficient of eq. 35 (paper mode), 1/m.
        dive_weight: w_G, metres per radian of the largest diving angle (eq. 37). The paper adds
            G unweighted; with G in radians that is w_G = 1.
        violation_weight: kappa, metres of cost per metre of safety violation (default mode).
    """

    mode: CostMode = CostMode.DEFAULT
    rho: float = 1.0
    dive_weight: float = 1.0
    violation_weight: float = 10.0

    def __post_init__(self):
        if not isinstance(self.mode, CostMode):
            raise ValueError(f'mode: must be a CostMode (got {self.mode!r})')
        for name in ('rho', 'dive_weight', 'violation_weight'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v < 0:
                raise ValueError(f'{name}: must be a finite number >= 0 (got {v!r})')


@dataclass(frozen=True)
class CostTerms:
    """Every term of the cost for a population, each (S,).

    Attributes:
        length: L, eqs. 33-34, metres.
        r_min: eq. 36, metres (+inf without obstacles).
        collision: C as used by the mode (eq. 35 in paper mode), cost units.
        dive: G, eq. 37, radians.
        violation: V, metres (0 when feasible).
        feasible: r_min >= l_min.
        cost: the total, eq. 38 (paper) or the default's.
    """

    length: np.ndarray
    r_min: np.ndarray
    collision: np.ndarray
    dive: np.ndarray
    violation: np.ndarray
    feasible: np.ndarray
    cost: np.ndarray


# --------------------------------------------------------------------------- geometry


def segment_lengths(w: np.ndarray) -> np.ndarray:
    """(S, M, 3) waypoints -> (S, M-1) segment lengths, eq. 34, metres."""
    d = np.diff(w, axis=-2)
    return np.sqrt(np.einsum('...i,...i->...', d, d))


def path_length(w: np.ndarray) -> np.ndarray:
    """(S, M, 3) -> (S,) path length L, eq. 33, metres."""
    return segment_lengths(w).sum(axis=-1)


def diving_angles(w: np.ndarray) -> np.ndarray:
    """(S, M, 3) -> (S, M-1) angle of each segment to the horizontal plane, radians in [0, pi/2].

    Zero for a zero-length segment.
    """
    d = np.diff(w, axis=-2)
    return np.arctan2(np.abs(d[..., 2]), np.hypot(d[..., 0], d[..., 1]))


def max_diving_angle(w: np.ndarray) -> np.ndarray:
    """(S, M, 3) -> (S,) G of eq. 37, radians."""
    return diving_angles(w).max(axis=-1)


def segment_sphere_distances(w: np.ndarray, centers: np.ndarray,
                             radii: np.ndarray) -> np.ndarray:
    """Distance from every segment to every sphere surface, r(P_i, P_i+1) of eq. 36 per sphere.

    Args:
        w: (S, M, 3) waypoints, metres.
        centers: (K, 3) sphere centres, metres.
        radii: (K,) radii, metres.

    Returns:
        (S, M-1, K) distances, metres: the Euclidean distance from the sphere centre to the
        closest point of the closed segment, minus the radius (negative inside). The closest
        point is the projection of the centre clamped to the segment, so it is an endpoint when
        the projection falls outside it; a zero-length segment is its point.
    """
    w = np.asarray(w, dtype=float)
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    shape = w.shape
    w = w.reshape(-1, shape[-2], 3)
    geo = SphereGeometry(centers, centers.mean(axis=0) if len(centers) else np.zeros(3))
    gap = np.sqrt(geo.gap2(w, np.diff(w, axis=1)))
    return (gap - np.asarray(radii, dtype=float)).reshape(*shape[:-2], shape[-2] - 1, -1)


# Rows of the population per chunk are chosen so that one (rows, M-1, K) float64 temporary
# holds at most this many numbers (256 kB): a few of them stay in a core's L2 cache, so the cost
# per obstacle does not step up with K (it did, by ~40 %, above ~150 spheres without chunks).
CHUNK_ELEMENTS = 32_768


class SphereGeometry:
    """The obstacle side of the segment-sphere distance, precomputed once per scenario.

    For a segment from p with direction d (q = p + d) and a centre c, the squared distance
    from c to the closed segment is ``min(|p - c|^2 - t' (c - p).d, |q - c|^2)`` with
    ``t' = clip((c - p).d / |d|^2, 0, 1)`` restricted to ``(c - p).d >= 0``: the perpendicular
    distance when the projection falls inside, the distance to p when it falls before p, and
    the distance to q when it falls beyond q (there the first term overestimates, and the min
    picks q). Both ``|w - c|^2`` (every waypoint, every centre) and ``(c - p).d`` come from one
    matrix product each, on coordinates shifted to ``origin`` (the box centre) to keep the
    expansions' rounding small.
    """

    def __init__(self, centers: np.ndarray, origin: np.ndarray):
        self.origin = np.asarray(origin, dtype=float)
        c = np.asarray(centers, dtype=float).reshape(-1, 3) - self.origin
        K = len(c)
        # [w, |w|^2, 1] @ B2 = |w - c|^2 and [d, -p.d] @ B1 = c.d - p.d = (c - p).d
        self.b_dist = np.vstack([-2.0 * c.T, np.ones((1, K)), (c * c).sum(axis=1)[None]])
        self.b_proj = np.vstack([c.T, np.ones((1, K))])
        self.K = K

    def gap2(self, w: np.ndarray, d: np.ndarray) -> np.ndarray:
        """(S, M, 3) waypoints and their (S, M-1, 3) segments -> (S, M-1, K) squared distances
        from each centre to each closed segment, m^2.
        """
        S, M = w.shape[:2]
        p = w - self.origin
        a = np.empty((S, M, 5))
        a[..., :3] = p
        a[..., 3] = np.einsum('...i,...i->...', p, p)
        a[..., 4] = 1.0
        dist2 = (a.reshape(-1, 5) @ self.b_dist).reshape(S, M, self.K)     # |w - c|^2
        b = np.empty((S, M - 1, 4))
        b[..., :3] = d
        b[..., 3] = -np.einsum('...i,...i->...', p[:, :-1], d)
        cd = (b.reshape(-1, 4) @ self.b_proj).reshape(S, M - 1, self.K)   # (c - p).d
        dd = np.einsum('...i,...i->...', d, d)[..., None]
        inv = np.divide(1.0, dd, out=np.zeros_like(dd), where=dd > 0)
        np.maximum(cd, 0.0, out=cd)
        t = cd * inv
        np.minimum(t, 1.0, out=t)
        t *= cd                                                   # t' (c - p).d
        gap2 = np.subtract(dist2[:, :-1], t, out=t)
        np.minimum(gap2, dist2[:, 1:], out=gap2)
        return np.maximum(gap2, 0.0, out=gap2)                    # rounding can dip below 0

    def clearance_terms(self, w: np.ndarray, d: np.ndarray, radii: np.ndarray,
                        l_min: float) -> tuple[np.ndarray, np.ndarray]:
        """(S,) r_min (eq. 36) and (S,) violation V = sum_ik max(0, l_min - r_ik), in chunks of
        rows so the temporaries stay in cache.
        """
        S, M = w.shape[:2]
        reach = radii + l_min
        r_min, violation = np.empty(S), np.empty(S)
        rows = max(1, CHUNK_ELEMENTS // max((M - 1) * self.K, 1))
        for s0 in range(0, S, rows):
            s1 = min(S, s0 + rows)
            g = self.gap2(w[s0:s1], d[s0:s1])
            np.sqrt(g, out=g)
            g -= reach                                           # r - l_min
            r_min[s0:s1] = g.min(axis=(1, 2))
            np.minimum(g, 0.0, out=g)
            violation[s0:s1] = g.sum(axis=(1, 2))
        r_min += l_min
        np.negative(violation, out=violation)
        return r_min, violation


def clearance(w: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(S, M, 3) -> (S,) r_min of eq. 36: smallest segment-to-surface distance, metres.

    +inf when there are no obstacles.
    """
    w = np.asarray(w, dtype=float)
    if len(radii) == 0:
        return np.full(w.shape[:-2], np.inf)
    return segment_sphere_distances(w, centers, radii).min(axis=(-2, -1))


# --------------------------------------------------------------------------- the cost


class PathCost:
    """The cost of eq. 38 (or the default's) for one scenario; call it on (S, M, 3) waypoints.

    ``cost(w)`` returns (S,) costs; ``cost.terms(w)`` returns every term (:class:`CostTerms`).
    """

    def __init__(self, scenario, config: CostConfig | None = None):
        self.config = config or CostConfig()
        self.centers = np.asarray(scenario.centers, dtype=float).reshape(-1, 3)
        self.radii = np.asarray(scenario.radii, dtype=float).reshape(-1)
        self.l_min = float(scenario.safety_distance)
        self.diagonal = float(np.linalg.norm(np.subtract(scenario.upper, scenario.lower)))
        centre = 0.5 * (np.asarray(scenario.lower, float) + np.asarray(scenario.upper, float))
        self._geometry = SphereGeometry(self.centers, centre)

    def feasible_bound(self, n_points: int) -> float:
        """B: no path of ``n_points`` waypoints inside the box costs more than this when feasible.

        Each segment is at most the box diagonal, and G <= pi/2.
        """
        return (n_points - 1) * self.diagonal + self.config.dive_weight * math.pi / 2

    def __call__(self, w: np.ndarray) -> np.ndarray:
        """(S,) total costs of (S, M, 3) waypoints [m]; see :meth:`terms`."""
        return self.terms(w).cost

    def terms(self, w: np.ndarray) -> CostTerms:
        """Every term of the cost for a population of paths.

        Parameters
        ----------
        w : array_like, shape (S, M, 3)
            Waypoints in map_ned [m], start and goal included, M >= 2.

        Returns
        -------
        CostTerms
            Each term as an (S,) array.

        Raises
        ------
        ValueError
            If ``w`` is not of shape (S, M>=2, 3).
        """
        w = np.asarray(w, dtype=float)
        if w.ndim != 3 or w.shape[-1] != 3 or w.shape[1] < 2:
            raise ValueError(f'waypoints must have shape (S, M>=2, 3), got {w.shape}')
        cfg = self.config
        S, M = w.shape[:2]
        d = np.diff(w, axis=1)                                          # (S, M-1, 3)
        length = np.sqrt(np.einsum('...i,...i->...', d, d)).sum(axis=1)
        dive = np.arctan2(np.abs(d[..., 2]), np.hypot(d[..., 0], d[..., 1])).max(axis=1)
        if len(self.radii):
            r_min, violation = self._geometry.clearance_terms(w, d, self.radii, self.l_min)
        else:
            r_min, violation = np.full(S, np.inf), np.zeros(S)
        feasible = r_min >= self.l_min
        if cfg.mode is CostMode.PAPER:
            clear = r_min > self.l_min                                  # mu = 1, eq. 38
            expo = np.minimum(cfg.rho * (self.l_min - r_min), EXP_CAP)
            with np.errstate(invalid='ignore', over='ignore'):
                collision = np.where(clear, self.l_min - r_min, np.exp(expo))  # eq. 35
            mu = clear.astype(float)
            cost = mu * length + (1 - mu) * np.where(clear, 0.0, collision) + dive
            violation = np.where(clear, 0.0, np.maximum(self.l_min - r_min, 0.0))
        else:
            collision = np.where(feasible, 0.0,
                                 self.feasible_bound(M) + cfg.violation_weight * violation)
            cost = length + cfg.dive_weight * dive + collision
        return CostTerms(length=length, r_min=r_min, collision=collision, dive=dive,
                         violation=violation, feasible=feasible, cost=cost)
