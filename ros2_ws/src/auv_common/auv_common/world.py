"""The obstacles of a mission's world: spheres, static or moving, charted or not, at any time.

An obstacle is a sphere of radius r [m] whose centre p(t) [m, map_ned] follows one motion:

- static: p(t) = c;
- constant velocity v [m/s] from t = 0: p(t) = c for t <= 0, c + v t after;
- a piecewise-linear track of points (t_i, p_i), t_0 < t_1 < ...: p(t) = p_0 before t_0,
  interpolated between breakpoints, p_last after the last.

All three are held as one closed form: breakpoints (times, points) interpolated and clamped,
plus a drift velocity applied after the last breakpoint (zero except for a constant velocity,
whose single breakpoint is (0, c)), so no motion ends at an arbitrary horizon. Between two
breakpoints the centre moves on a straight line, which makes the closest approach of a fixed
point and the extent of a motion exact from the breakpoints alone.

An obstacle is present from ``appear_at`` on (t >= appear_at; None: always). ``known`` says
whether the fleet is told of it before the start, with its whole motion and its appearance:
by default a static obstacle present from the start is known (the chart of a survey) and any
other is not. :meth:`World.chart` is what the fleet is told, :meth:`World.static_pair` the
static part of the chart a planner of frozen worlds takes, and the queries on a
:class:`World` itself measure the truth. No rclpy: every package may import this module.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike


def _frozen(a: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    out = np.array(a, dtype=float).reshape(shape)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False, init=False)
class Obstacle:
    """One spherical obstacle and its motion (module docstring).

    Parameters
    ----------
    radius : float
        Sphere radius [m], > 0.
    center : (3,) array_like, optional
        Centre [m, map_ned] of a static obstacle, or at t <= 0 of one with ``velocity``.
    track : sequence of (t, (3,) position), optional
        Breakpoints of a piecewise-linear track: times [s] strictly increasing, positions
        [m, map_ned]; at least two. Exactly one of ``center`` and ``track`` is given.
    velocity : (3,) array_like, optional
        Constant velocity [m/s, map_ned] from t = 0; only beside ``center``.
    appear_at : float, optional
        First time [s] the obstacle is present; None: present at every time.
    known : bool, optional
        Whether the fleet's chart holds it; None: True for a static obstacle without
        ``appear_at``, False otherwise.

    Attributes
    ----------
    times : (P,) ndarray
        Breakpoint times [s].
    points : (P, 3) ndarray
        Centre at each breakpoint [m].
    drift : (3,) ndarray
        Velocity after the last breakpoint [m/s] (zero unless built from ``velocity``).

    Raises
    ------
    ValueError
        On a radius <= 0, both or neither of ``center`` and ``track``, ``velocity`` beside
        ``track``, fewer than two track points, times that do not increase, or a non-finite
        value.
    """

    radius: float
    times: np.ndarray
    points: np.ndarray
    drift: np.ndarray
    appear_at: float | None
    known: bool

    def __init__(self, radius: float, *, center: ArrayLike | None = None,
                 track=None, velocity: ArrayLike | None = None,
                 appear_at: float | None = None, known: bool | None = None) -> None:
        if not np.isfinite(radius) or radius <= 0:
            raise ValueError(f'radius: must be positive and finite (got {radius!r})')
        if (center is None) == (track is None):
            raise ValueError('exactly one of center and track is required')
        if track is not None:
            if velocity is not None:
                raise ValueError('velocity does not apply beside track')
            if len(track) < 2:
                raise ValueError(f'track: needs at least 2 points (got {len(track)})')
            times = _frozen([t for t, _ in track], (-1,))
            points = _frozen([p for _, p in track], (-1, 3))
            if np.any(np.diff(times) <= 0):
                raise ValueError(f'track: times must increase (got {times.tolist()})')
            drift = _frozen(np.zeros(3), (3,))
        else:
            assert center is not None            # exactly one of the two, checked above
            times = _frozen([0.0], (1,))
            points = _frozen(center, (1, 3))
            drift = _frozen(np.zeros(3) if velocity is None else velocity, (3,))
        if not (np.isfinite(times).all() and np.isfinite(points).all()
                and np.isfinite(drift).all()):
            raise ValueError('center, track and velocity must be finite')
        if appear_at is not None and not np.isfinite(appear_at):
            raise ValueError(f'appear_at: must be finite (got {appear_at!r})')
        set_ = object.__setattr__     # frozen: the fields are set once, here
        set_(self, 'radius', float(radius))
        set_(self, 'times', times)
        set_(self, 'points', points)
        set_(self, 'drift', drift)
        set_(self, 'appear_at', None if appear_at is None else float(appear_at))
        if known is None:
            known = not self.moving and appear_at is None
        set_(self, 'known', bool(known))

    @property
    def moving(self) -> bool:
        """True if the centre ever changes (a drift, or track points that differ)."""
        return bool(np.any(self.drift != 0) or np.any(self.points != self.points[0]))

    @property
    def charted_static(self) -> bool:
        """True for a known, static obstacle present from the start: a frozen world's sphere."""
        return self.known and not self.moving and self.appear_at is None

    @property
    def max_speed(self) -> float:
        """The largest speed of the centre over the whole motion [m/s]."""
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1) / np.diff(self.times)
        return float(max(np.max(seg, initial=0.0), np.linalg.norm(self.drift)))

    def center_at(self, t: ArrayLike) -> np.ndarray:
        """Centre at each of (T,) times ``t`` [s] (a scalar counts as (1,)), as (T, 3) [m]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if len(self.times) == 1:           # a centre, not a track: what interp would give
            out = np.repeat(self.points, len(t), axis=0)
        else:
            out = np.stack([np.interp(t, self.times, self.points[:, d]) for d in range(3)],
                           axis=-1)
        if self.drift.any():
            out += np.maximum(t - self.times[-1], 0.0)[:, None] * self.drift
        return out

    def present(self, t: ArrayLike) -> np.ndarray:
        """(T,) bool: whether the obstacle exists at each of times ``t`` [s]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.ones(t.shape, bool) if self.appear_at is None else t >= self.appear_at

    def motion(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """The vertices of the centre's path while present within [t0, t1] s.

        Returns
        -------
        times : (S,) ndarray
            ``max(t0, appear_at)``, every breakpoint strictly inside, ``t1`` [s]; empty if the
            obstacle is absent throughout.
        points : (S, 3) ndarray
            The centre at those times [m]; it moves on a straight line between two of them.
        """
        start = t0 if self.appear_at is None else max(t0, self.appear_at)
        if start > t1:
            return np.empty(0), np.empty((0, 3))
        inner = self.times[(self.times > start) & (self.times < t1)]
        times = np.concatenate([[start], inner, [t1]])
        return times, self.center_at(times)


@dataclass(frozen=True, eq=False)
class World:
    """The obstacles of a mission in the file's order: the truth, or a chart of it.

    Attributes
    ----------
    obstacles : tuple of Obstacle
        The M obstacles; M may be 0.
    """

    obstacles: tuple[Obstacle, ...] = field(default_factory=tuple)

    def __len__(self) -> int:
        """M, the number of obstacles."""
        return len(self.obstacles)

    @cached_property
    def radii(self) -> np.ndarray:
        """(M,) radii [m] (read-only)."""
        return _frozen([o.radius for o in self.obstacles], (len(self.obstacles),))

    @cached_property
    def _appear(self) -> np.ndarray:
        """(M,) appearance times [s], -inf for an obstacle there from the start."""
        return np.array([-np.inf if o.appear_at is None else o.appear_at
                         for o in self.obstacles], dtype=float)

    @cached_property
    def _still(self) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """The obstacles whose centre never moves (a mask, their (S, 3) centres) and the
        indices of the others: a sonar asks for every centre at every ping."""
        still = np.array([len(o.times) == 1 and not o.drift.any() for o in self.obstacles],
                         dtype=bool)
        centres = np.array([o.points[0] for o, s in zip(self.obstacles, still, strict=True)
                            if s], dtype=float).reshape(-1, 3)
        return still, centres, [i for i, s in enumerate(still) if not s]

    def centers_at(self, t: ArrayLike) -> np.ndarray:
        """(T, M, 3) centre [m] of every obstacle at each of (T,) times ``t`` [s], present or
        not (a scalar ``t`` counts as (1,))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if not self.obstacles:
            return np.empty((len(t), 0, 3))
        still, centres, moving = self._still
        out = np.empty((len(t), len(self.obstacles), 3))
        out[:, still] = centres
        for i in moving:
            out[:, i] = self.obstacles[i].center_at(t)
        return out

    def present(self, t: ArrayLike) -> np.ndarray:
        """(T, M) bool: which obstacles exist at each of (T,) times ``t`` [s]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return t[:, None] >= self._appear[None, :]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The obstacles present at time ``t`` [s] as a frozen world's pair.

        Returns
        -------
        centers : (M', 3) ndarray
            Their centres at ``t`` [m], in the world's order.
        radii : (M',) ndarray
            Their radii [m].
        """
        here = self.present(float(t))[0]
        return self.centers_at(float(t))[0][here], self.radii[here]

    def chart(self) -> World:
        """The world as the fleet is told it: the known obstacles, each with its whole motion."""
        return World(tuple(o for o in self.obstacles if o.known))

    def static_pair(self) -> tuple[np.ndarray, np.ndarray]:
        """The known static obstacles present from the start, what a planner of frozen worlds
        plans around.

        Returns
        -------
        centers : (K, 3) ndarray
            Their centres [m], in the world's order.
        radii : (K,) ndarray
            Their radii [m].
        """
        chart = [o for o in self.obstacles if o.charted_static]
        return (np.array([o.points[0] for o in chart], dtype=float).reshape(-1, 3),
                np.array([o.radius for o in chart], dtype=float))

    def clearance(self, positions: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Distance from positions to each obstacle's surface at the positions' times [m].

        Parameters
        ----------
        positions : (..., T, 3) array_like
            Positions [m, map_ned], e.g. (V, T, 3) for V vehicles; NaN where there is none.
        t : (T,) array_like
            The time of each column [s].

        Returns
        -------
        (..., T, M) ndarray
            Negative inside an obstacle, +inf where the obstacle is absent at that time, NaN
            where the position is. One obstacle at a time, so memory stays (..., T) per
            obstacle on top of the result.
        """
        positions = np.asarray(positions, dtype=float)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty(positions.shape[:-1] + (len(self),))
        for m, o in enumerate(self.obstacles):
            gap = np.linalg.norm(positions - o.center_at(t), axis=-1) - o.radius
            out[..., m] = np.where(o.present(t) | np.isnan(gap), gap, np.inf)
        return out

    def closest_approach(self, points: ArrayLike, t0: float, t1: float
                         ) -> tuple[np.ndarray, np.ndarray]:
        """How close each obstacle comes to fixed points while present within [t0, t1] s.

        Exact for these motions: the centre moves on straight segments between the vertices of
        :meth:`Obstacle.motion`, and the distance to each segment is minimised in closed form.

        Parameters
        ----------
        points : (N, 3) array_like
            Fixed positions [m, map_ned] (goal slots, say).

        Returns
        -------
        gaps : (N, M) ndarray
            Smallest distance [m] from each point to each obstacle's surface (negative:
            inside); +inf for an obstacle absent throughout.
        times : (N, M) ndarray
            When that distance is reached [s] (the first such time on a segment); NaN where
            the gap is +inf.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        gaps = np.full((len(points), len(self)), np.inf)
        when = np.full((len(points), len(self)), np.nan)
        for m, o in enumerate(self.obstacles):
            ts, ps = o.motion(t0, t1)
            if not len(ts):
                continue
            a, b = ps[:-1], ps[1:]                                   # (S, 3) segment ends
            ab = b - a
            den = np.einsum('sd,sd->s', ab, ab)
            rel = points[:, None, :] - a[None]                       # (N, S, 3)
            u = np.einsum('nsd,sd->ns', rel, ab) / np.where(den > 0, den, 1.0)
            u = np.clip(np.where(den > 0, u, 0.0), 0.0, 1.0)         # (N, S)
            d = np.linalg.norm(rel - u[..., None] * ab[None], axis=-1)
            s = np.argmin(d, axis=1)
            rows = np.arange(len(points))
            gaps[:, m] = d[rows, s] - o.radius
            when[:, m] = ts[s] + u[rows, s] * (ts[s + 1] - ts[s])
        return gaps, when

    def nearest(self, positions: ArrayLike, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The nearest obstacle surface to each position at its time, over the true world.

        Parameters
        ----------
        positions : (..., T, 3) array_like
            Positions [m, map_ned]; NaN where there is none.
        t : (T,) array_like
            The time of each column [s].

        Returns
        -------
        gaps : (..., T) ndarray
            Distance to the nearest surface present then [m] (negative inside); +inf without
            one present, NaN where the position is.
        index : (..., T) ndarray of int
            Which obstacle (its place in the world) is nearest; -1 where ``gaps`` is not
            finite.
        """
        c = self.clearance(positions, t)
        if not len(self):
            return np.full(c.shape[:-1], np.inf), np.full(c.shape[:-1], -1)
        gaps = c.min(axis=-1)          # NaN positions give NaN, as they should
        index = np.where(np.isfinite(gaps), np.argmin(np.where(np.isnan(c), np.inf, c),
                                                      axis=-1), -1)
        return gaps, index


def world_parameters(world: World) -> list[float]:
    """``world`` as one flat list of numbers, for a ROS parameter (:func:`world_from_parameters`).

    The list is ``[M, record_0, ..., record_{M-1}]``, each record ``[radius, has_appear_at,
    appear_at, known, drift_x, drift_y, drift_z, P, t_0, x_0, y_0, z_0, ..., t_{P-1}, ...]``
    (m, s, m/s); ``[0.0]`` is the empty world (a ROS list parameter cannot be empty and typed).
    Floats round-trip exactly through YAML, so the simulator holds the very world parsed.
    """
    out: list[float] = [float(len(world))]
    for o in world.obstacles:
        out += [o.radius, float(o.appear_at is not None),
                0.0 if o.appear_at is None else o.appear_at, float(o.known),
                *o.drift.tolist(), float(len(o.times))]
        for t, p in zip(o.times.tolist(), o.points.tolist(), strict=True):
            out += [t, *p]
    return out


def world_from_parameters(values: ArrayLike) -> World:
    """The world a :func:`world_parameters` list encodes.

    Raises
    ------
    ValueError
        On a list that is cut short, too long, or holds a bad obstacle (its message).
    """
    v = [float(x) for x in np.asarray(values, dtype=float).reshape(-1)]
    if not v:
        return World()
    at, obstacles = 1, []
    try:
        for _ in range(int(v[0])):
            radius, has_at, appear, known = v[at:at + 4]
            drift = v[at + 4:at + 7]
            n = int(v[at + 7])
            rows = np.array(v[at + 8:at + 8 + 4 * n]).reshape(n, 4)
            at += 8 + 4 * n
            when = appear if has_at else None
            if n == 1:
                o = Obstacle(radius, center=rows[0, 1:], velocity=drift if any(drift) else None,
                             appear_at=when, known=bool(known))
            else:
                o = Obstacle(radius, track=[(r[0], r[1:]) for r in rows], appear_at=when,
                             known=bool(known))
            obstacles.append(o)
    except ValueError as exc:
        if 'unpack' in str(exc) or 'reshape' in str(exc):
            raise ValueError(f'cut short after {len(obstacles)} obstacles') from None
        raise
    if at != len(v):
        raise ValueError(f'{len(v) - at} numbers beyond its {len(obstacles)} obstacles')
    return World(tuple(obstacles))
