"""C2 reference trajectories from time-stamped polylines, blended locally at each corner.

A planner path is a polyline P_0..P_n whose vertices carry nominal times t_0 < ... < t_n (the pose
stamps of ``/<ns>/path``). As a function of nominal time theta it is the piecewise-linear

    p_lin(theta) = P_0 + sum_i dv_i ramp(theta - t_i),   ramp(x) = max(x, 0),

with dv_i = v_i - v_{i-1} the velocity jump at vertex i (v_{-1} = v_n = 0: the vehicle is at rest
before the start and after the goal). Each ramp is replaced by its convolution with a triangular
kernel of half-width h_i, a piecewise cubic R_h that equals the ramp for |x| >= h:

    x in [-h, 0]:  R_h = (x + h)^3 / (6 h^2)
    x in [0, h]:   R_h = x + (h - x)^3 / (6 h^2)

so p(theta) = P_0 + sum_i dv_i R_{h_i}(theta - t_i) is C2 (R_h'' is the continuous triangle),
its jerk is bounded (|R_h'''| = 1/h^2), it coincides with the polyline outside the corner windows
|theta - t_i| < h_i, and it deviates from the vertex by at most |dv_i| h_i / 6. The construction
is linear and translation invariant: translating every vertex translates the curve, so a follower
path that is the leader path plus an offset, with the leader's stamps and blend widths, gives the
leader's reference plus the offset, exactly.

The start and end vertices are blended with the fixed half-width ``blend_time`` (their blends stay
on the first and last segment): the reference leaves P_0 at rest at theta = t_0 - blend_time and
comes to rest at P_n at theta = t_n + blend_time. Interior half-widths start at ``blend_time``,
are limited to the adjacent segment durations, and shrink (by a factor 0.7 per round) where the
dense-sampled curve comes closer than the safety distance l_min to an obstacle than the polyline
does. :func:`smooth_fleet` does this jointly: interior corners with the same stamp on different
vehicles share one half-width (the smallest any of them needs), which keeps offset legs exact
translates.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from auv_common.geometry import sphere_clearance
from auv_formation.errors import PathError

SHRINK = 0.7


@dataclass(frozen=True)
class PathSample:
    """Reference at one theta: position and its first three theta-derivatives (3-tuples)."""

    position: tuple[float, float, float]
    d1: tuple[float, float, float]      # dp/dtheta, m/s
    d2: tuple[float, float, float]      # d2p/dtheta2, m/s^2
    d3: tuple[float, float, float]      # d3p/dtheta3, m/s^3


class SmoothPath:
    """The blended curve of one polyline; evaluate at a nominal time theta (seconds).

    Attributes:
        times: (m,) vertex times t_i, s.   points: (m, 3) vertices, m.
        half_widths: (m,) blend half-widths h_i, s.   dv: (m, 3) velocity jumps, m/s.
        theta_start, theta_end: where the reference leaves P_0 / comes to rest at P_n, s.
    """

    def __init__(self, points, times, half_widths):
        points = np.array(points, dtype=float).reshape(-1, 3)
        times = np.array(times, dtype=float).reshape(-1)
        h = np.array(half_widths, dtype=float).reshape(-1)
        if not (len(points) == len(times) == len(h)) or len(points) == 0:
            raise PathError(f'points, times and half_widths differ in length or are empty '
                            f'({len(points)}, {len(times)}, {len(h)})')
        if not (np.all(np.isfinite(points)) and np.all(np.isfinite(times))
                and np.all(np.isfinite(h))):
            raise PathError('path has non-finite coordinates, times or half-widths')
        if np.any(np.diff(times) <= 0):
            i = int(np.argmax(np.diff(times) <= 0))
            raise PathError(f'path times must increase: t[{i}]={times[i]} >= '
                            f't[{i + 1}]={times[i + 1]}')
        if np.any(h <= 0):
            raise PathError(f'blend half-widths must be positive (got min {h.min()})')
        v = np.diff(points, axis=0) / np.diff(times)[:, None]
        v_ext = np.vstack([np.zeros((1, 3)), v, np.zeros((1, 3))])
        self.points, self.times, self.half_widths = points, times, h
        self.velocities = v
        self.dv = np.diff(v_ext, axis=0)
        for a in (self.points, self.times, self.half_widths, self.velocities, self.dv):
            a.setflags(write=False)
        self.theta_start = float(times[0] - h[0])
        self.theta_end = float(times[-1] + h[-1])
        # Plain-float copies: the per-step scalar evaluation must not touch numpy.
        self._t = times.tolist()
        self._h = h.tolist()
        self._P = [tuple(p) for p in points.tolist()]
        self._v = [tuple(x) for x in v.tolist()]
        self._dv = [tuple(x) for x in self.dv.tolist()]
        self._hmax = float(h.max())

    @property
    def length(self) -> float:
        """Length of the polyline, metres."""
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())

    def evaluate(self, theta: float) -> PathSample:
        """Position and derivatives at ``theta`` (plain floats; about 10 us)."""
        t = self._t
        j = bisect.bisect_right(t, theta) - 1
        if j < 0:
            p = list(self._P[0])
            d1 = [0.0, 0.0, 0.0]
        elif j >= len(t) - 1:
            p = list(self._P[-1])
            d1 = [0.0, 0.0, 0.0]
        else:
            P, v, s = self._P[j], self._v[j], theta - t[j]
            p = [P[0] + v[0] * s, P[1] + v[1] * s, P[2] + v[2] * s]
            d1 = list(v)
        d2 = [0.0, 0.0, 0.0]
        d3 = [0.0, 0.0, 0.0]
        lo = bisect.bisect_left(t, theta - self._hmax)
        hi = bisect.bisect_right(t, theta + self._hmax)
        for i in range(lo, hi):
            h = self._h[i]
            x = theta - t[i]
            if x <= -h or x >= h:
                continue
            c0, c1, c2, c3 = _blend(x, h)
            dv = self._dv[i]
            for a in range(3):
                p[a] += dv[a] * c0
                d1[a] += dv[a] * c1
                d2[a] += dv[a] * c2
                d3[a] += dv[a] * c3
        return PathSample((p[0], p[1], p[2]), (d1[0], d1[1], d1[2]), (d2[0], d2[1], d2[2]),
                          (d3[0], d3[1], d3[2]))

    def sample(self, thetas) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised: position, d1, d2 at (k,) thetas, each (k, 3)."""
        th = np.asarray(thetas, dtype=float).reshape(-1)
        pos = np.stack([np.interp(th, self.times, self.points[:, a]) for a in range(3)], axis=1)
        v_ext = np.vstack([np.zeros((1, 3)), self.velocities, np.zeros((1, 3))])
        j = np.searchsorted(self.times, th, side='right')
        d1 = v_ext[j].copy()
        d2 = np.zeros_like(pos)
        for i in range(len(self.times)):
            h = self.half_widths[i]
            x = th - self.times[i]
            m = np.abs(x) < h
            if not np.any(m):
                continue
            xm = x[m]
            before = xm < 0
            u = np.where(before, xm + h, h - xm)
            c0 = u ** 3 / (6 * h * h)
            c1 = np.where(before, u * u / (2 * h * h), -u * u / (2 * h * h))
            c2 = u / (h * h)
            dv = self.dv[i]
            pos[m] += c0[:, None] * dv
            d1[m] += c1[:, None] * dv
            d2[m] += c2[:, None] * dv
        return pos, d1, d2

    def translated(self, offset) -> SmoothPath:
        """The same curve shifted by ``offset`` (3,), metres."""
        return SmoothPath(self.points + np.asarray(offset, dtype=float), self.times,
                          self.half_widths)


def _blend(x: float, h: float) -> tuple[float, float, float, float]:
    """R_h(x) - ramp(x) and its derivatives, for |x| < h (the corner correction)."""
    hh = h * h
    if x < 0.0:
        u = x + h
        return u * u * u / (6.0 * hh), u * u / (2.0 * hh), u / hh, 1.0 / hh
    w = h - x
    return w * w * w / (6.0 * hh), -w * w / (2.0 * hh), w / hh, -1.0 / hh


def clean_polyline(points, times) -> tuple[np.ndarray, np.ndarray]:
    """Drop repeated (point, time) pairs; refuse time going backwards or jumps in no time.

    Returns (m, 3) points and (m,) times. A repeated point with a later time is kept: the vehicle
    waits there (a segment of zero velocity).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    times = np.asarray(times, dtype=float).reshape(-1)
    if len(points) != len(times) or len(points) == 0:
        raise PathError(f'a path needs matching, non-empty points and stamps '
                        f'({len(points)} points, {len(times)} stamps)')
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(times))):
        raise PathError('path has non-finite coordinates or stamps')
    keep = [0]
    for i in range(1, len(points)):
        dt = times[i] - times[keep[-1]]
        ds = float(np.linalg.norm(points[i] - points[keep[-1]]))
        if dt < 0 or (dt == 0 and ds > 1e-9):
            raise PathError(f'path stamps must increase along the path: pose {i} at '
                            f't={times[i]:.9g} s after t={times[keep[-1]]:.9g} s')
        if dt > 0:
            keep.append(i)
    return points[keep], times[keep]


@dataclass(frozen=True)
class SmoothReport:
    """Outcome of :func:`smooth_fleet`, per vehicle."""

    min_clearance: tuple[float, ...]           # smoothed curve, sampled, metres (inf: none)
    polyline_clearance: tuple[float, ...]      # the input polylines, sampled, metres
    min_half_width: tuple[float, ...]          # smallest interior blend half-width, s
    rounds: int


def smooth_fleet(paths: Sequence[tuple[np.ndarray, np.ndarray]], centers, radii, *,
                 safety_distance: float, blend_time: float, min_blend: float = 0.01,
                 spacing: float = 0.25, max_rounds: int = 40
                 ) -> tuple[list[SmoothPath], SmoothReport]:
    """Blend every vehicle's (points (m, 3), times (m,)) polyline; see the module docstring.

    Interior corners at the same stamp (to the nanosecond) on several paths share one half-width.
    A corner whose window brings the curve below ``safety_distance`` from an obstacle (and below
    the polyline's own clearance there) shrinks, down to ``min_blend`` seconds. ``spacing`` (m)
    is the sampling step of the clearance check.
    """
    if not blend_time > 0 or not min_blend > 0 or min_blend > blend_time:
        raise PathError(f'need 0 < min_blend <= blend_time (got {min_blend}, {blend_time})')
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    cleaned = [clean_polyline(p, t) for p, t in paths]
    widths = []
    groups: dict[int, list[tuple[int, int]]] = {}
    for k, (_pts, ts) in enumerate(cleaned):
        m = len(ts)
        h = np.full(m, float(blend_time))
        for i in range(1, m - 1):
            h[i] = min(blend_time, ts[i] - ts[i - 1], ts[i + 1] - ts[i])
            groups.setdefault(int(round(ts[i] * 1e9)), []).append((k, i))
        widths.append(h)
    _share(widths, groups)

    grids = []
    for pts, ts in cleaned:
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        speed = float(np.max(seg / np.diff(ts))) if len(ts) > 1 else 0.0
        n = 2 + int(np.ceil((ts[-1] - ts[0] + 2 * blend_time) * max(speed, 1e-9) / spacing))
        n = min(n, 200_000)
        grids.append(np.linspace(ts[0] - blend_time, ts[-1] + blend_time, n))
    lin_clear = [sphere_clearance(np.stack([np.interp(g, ts, pts[:, a]) for a in range(3)],
                                           axis=1), centers, radii)
                 for g, (pts, ts) in zip(grids, cleaned, strict=True)]

    rounds = 0
    while True:
        curves = [SmoothPath(pts, ts, h) for (pts, ts), h in zip(cleaned, widths, strict=True)]
        shrink: set[tuple[int, int]] = set()
        for k, (curve, g) in enumerate(zip(curves, grids, strict=True)):
            c = sphere_clearance(curve.sample(g)[0], centers, radii)
            bad = g[(c < safety_distance) & (c < lin_clear[k] - 1e-9)]
            if len(bad) == 0:
                continue
            ts, h = curve.times, widths[k]
            for i in range(1, len(ts) - 1):
                if h[i] > min_blend and np.any(np.abs(bad - ts[i]) < h[i]):
                    shrink.add((k, i))
        if not shrink or rounds >= max_rounds:
            break
        rounds += 1
        for k, i in shrink:
            widths[k][i] = max(min_blend, widths[k][i] * SHRINK)
        _share(widths, groups)

    report = SmoothReport(
        tuple(float(sphere_clearance(c.sample(g)[0], centers, radii).min())
              for c, g in zip(curves, grids, strict=True)),
        tuple(float(lc.min()) for lc in lin_clear),
        tuple(float(h[1:-1].min()) if len(h) > 2 else float(blend_time) for h in widths),
        rounds)
    return curves, report


def _share(widths: list[np.ndarray], groups: dict[int, list[tuple[int, int]]]) -> None:
    for members in groups.values():
        if len(members) > 1:
            h = min(widths[k][i] for k, i in members)
            for k, i in members:
                widths[k][i] = h
