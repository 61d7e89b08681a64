"""In-lockstep re-planning: is the rest of a path blocked, a warm re-plan, a detour packet.

A path is (N, 3) points [m, map_ned] with (N,) nominal times [s] (theta, strictly
increasing): the vehicle passes point i at time i's, moving on a straight line at constant
speed between two points. A track (:class:`Tracks`) is a sphere moving at constant velocity,
c(t) = c + v (t - t_tracks). Between two points of a path both the vehicle and the track move
linearly in time, so their relative position is linear there too, q(s) = q0 + s (q1 - q0)
for s in [0, 1], and the segment's closest approach and first entry into a sphere of radius
R are exact in closed form: no sampling, whatever l_min, and one numpy pass over
(segments x tracks). A point of a path is *blocked* by a track when the centre distance is
below R = l_min + radius, i.e. the clearance to its surface is below l_min.

:func:`remaining_path_blocked` finds the first blocked moment of what is left of a path;
:func:`replan_path` plans a new path from the reference's position at the switch step to a
goal, around the chart's static spheres (the cost of :mod:`auv_planner.cost`) and the tracks
in space and time, with any registered optimiser (GWO by default) on a small budget, seeded
from ``(mission seed, vehicle, step)``; :class:`Detour` is the path-change packet that tells
the fleet, and :func:`apply_detour` splices it into a path.

The space-time cost of a candidate (S, M, 3) population extends the default mode of
:mod:`auv_planner.cost`: each candidate's nominal times are ``start_time`` plus its arc
length over the nominal speed, V_d = sum over segments and tracks of max(0, R - d_min) [m]
grades how deep the candidate cuts into a track's predicted sphere, and the cost is
``L + w_G G`` when both V (the static spheres) and V_d are 0, ``B + L + w_G G +
kappa (V + V_d)`` otherwise (B bounds every feasible cost, so any feasible candidate wins).
Two optional terms serve a formation: ``translates`` (a leader's followers fly its detour
translated by their offsets) add each translate's V and V_d, and a candidate is feasible only
when every translate is; an ``anchor`` (a follower's slot on the fleet's path, sampled at
equal fractions of the re-plan's time) adds ``keep_weight`` times the candidate's mean
distance from it, the candidate flown at a constant speed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, replace
from enum import Enum
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from threadpoolctl import ThreadpoolController

from auv_common.detour import (  # noqa: F401  (re-exported: the planner's detour API)
    CS,
    DETOUR,
    DETOUR_VERSION,
    DM,
    VIA_SLOTS,
    Detour,
    apply_detour,
    decode_detour,
    encode_detour,
    path_arrays,
)
from auv_planner.cost import CostConfig, PathCost
from auv_planner.encoding import Encoding, make_encoder
from auv_planner.errors import PlannerConfigError
from auv_planner.optimizers import Algorithm, call, is_registered, registered_names, resolve
from auv_planner.polyline import resample, resample_batch

# A re-plan's bytes must not depend on the BLAS thread count (the cost's matrix products sum
# in another order on more threads), for the reason auv_planner.planner gives.
_BLAS = ThreadpoolController()
#: Mixed into every re-plan's seed sequence, so its stream differs from any other stream
#: drawn from the same (mission seed, vehicle, step).
SEED_TAG = 0x5E9A_11ED


# --------------------------------------------------------------------------- tracks


@dataclass(frozen=True, eq=False)
class Tracks:
    """Spheres moving at constant velocity, as a world model holds them at one time.

    Attributes
    ----------
    time : float
        The time the centres hold [s] (the same clock as the paths' nominal times).
    centers : (M, 3) ndarray
        Centres at ``time`` [m, map_ned].
    velocities : (M, 3) ndarray
        Velocities [m/s, map_ned].
    radii : (M,) ndarray
        Radii [m], > 0.

    Raises
    ------
    ValueError
        On misshapen arrays, a non-finite value or a radius <= 0.
    """

    time: float
    centers: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray

    def __post_init__(self) -> None:
        c = np.array(self.centers, dtype=float).reshape(-1, 3)
        v = np.array(self.velocities, dtype=float).reshape(-1, 3)
        r = np.array(self.radii, dtype=float).reshape(-1)
        if v.shape != c.shape or r.shape != (len(c),):
            raise ValueError(f'tracks: centers {c.shape}, velocities {v.shape} and radii '
                             f'{r.shape} must be (M, 3), (M, 3) and (M,)')
        if not (math.isfinite(self.time) and np.isfinite(c).all() and np.isfinite(v).all()
                and np.isfinite(r).all() and np.all(r > 0)):
            raise ValueError('tracks: time, centres and velocities must be finite and radii '
                             'positive')
        for name, a in (('centers', c), ('velocities', v), ('radii', r)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, 'time', float(self.time))

    def __len__(self) -> int:
        """M, the number of tracks."""
        return len(self.radii)

    @classmethod
    def of(cls, time_s: float, tracks: Iterable) -> Tracks:
        """Tracks from objects with ``center``, ``velocity`` and ``radius`` (the world model's
        ``Track``), all holding at ``time_s`` [s]."""
        tracks = list(tracks)
        return cls(time_s, np.array([t.center for t in tracks], dtype=float).reshape(-1, 3),
                   np.array([t.velocity for t in tracks], dtype=float).reshape(-1, 3),
                   np.array([t.radius for t in tracks], dtype=float))

    def centers_at(self, t: np.ndarray) -> np.ndarray:
        """(..., M, 3) centres [m] at each of the (...) times ``t`` [s]."""
        dt = np.asarray(t, dtype=float)[..., None, None] - self.time
        return self.centers + dt * self.velocities


def _first_entry(q0: np.ndarray, q1: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """The first s in [0, 1] with |q0 + s (q1 - q0)| < reach, NaN if none; (..., M)."""
    dq = q1 - q0
    A = np.einsum('...d,...d->...', dq, dq)
    B = 2.0 * np.einsum('...d,...d->...', q0, dq)
    C = np.einsum('...d,...d->...', q0, q0) - reach * reach
    disc = B * B - 4.0 * A * C
    with np.errstate(invalid='ignore', divide='ignore'):
        s = (-B - np.sqrt(disc)) / (2.0 * A)
    s = np.where((A > 0) & (disc > 0) & (s >= 0.0) & (s <= 1.0), s, np.nan)
    return np.where(C < 0, 0.0, s)


def _min_distance(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """min over s in [0, 1] of |q0 + s (q1 - q0)|, (...)."""
    dq = q1 - q0
    A = np.einsum('...d,...d->...', dq, dq)
    s = np.clip(np.divide(-np.einsum('...d,...d->...', q0, dq), A,
                          out=np.zeros_like(A), where=A > 0), 0.0, 1.0)
    return np.linalg.norm(q0 + s[..., None] * dq, axis=-1)


class Blocked(NamedTuple):
    """The first moment a path is blocked.

    Attributes
    ----------
    time : float
        When the vehicle first comes within l_min of the track's surface [s].
    segment : int
        The index of the path point that starts the segment it happens on (points[segment]
        to points[segment + 1]).
    track : int
        Which track (its row in :class:`Tracks`).
    """

    time: float
    segment: int
    track: int


def remaining_path_blocked(points: ArrayLike, times: ArrayLike, t_now: float, tracks: Tracks,
                           l_min: float, horizon: float | None = None) -> Blocked | None:
    """The first moment the rest of a path comes within ``l_min`` of a track's surface.

    Parameters
    ----------
    points : (N, 3) array_like
        The path [m, map_ned].
    times : (N,) array_like
        When the vehicle passes each point [s], strictly increasing: the nominal times, on the
        clock of ``t_now`` and the tracks (shifted by the caller when theta trails it).
    t_now : float
        Now [s]: the path before it is flown and not checked.
    tracks : Tracks
        The tracks, each predicted at constant velocity to the time the vehicle passes.
    l_min : float
        Safety distance [m].
    horizon : float, optional
        Check only up to ``t_now + horizon`` [s]; None: to the end of the path.

    Returns
    -------
    Blocked or None
        The earliest (time, segment, track) at which the clearance falls below ``l_min``
        (exact: see the module docstring); ties go to the lower segment, then track. None
        when the rest of the path is clear, or nothing of it is left.
    """
    p, t = path_arrays(points, times)
    end = math.inf if horizon is None else t_now + horizon
    keep = np.flatnonzero((t[1:] > t_now) & (t[:-1] < end))
    if not len(tracks) or not len(keep):
        return None
    ta = np.maximum(t[keep], t_now)
    tb = np.minimum(t[keep + 1], end)
    span = t[keep + 1] - t[keep]

    def at(tt: np.ndarray) -> np.ndarray:
        s = ((tt - t[keep]) / span)[:, None]
        return p[keep] + s * (p[keep + 1] - p[keep])

    q0 = at(ta)[:, None] - tracks.centers_at(ta)                  # (K, M, 3)
    q1 = at(tb)[:, None] - tracks.centers_at(tb)
    s = _first_entry(q0, q1, tracks.radii + l_min)                # (K, M)
    when = np.where(np.isnan(s), np.inf, ta[:, None] + s * (tb - ta)[:, None])
    if not np.isfinite(when).any():
        return None
    k, m = np.unravel_index(int(np.argmin(when)), when.shape)     # row-major: lower k first
    return Blocked(float(when[k, m]), int(keep[k]), int(m))


# --------------------------------------------------------------------------- the re-plan


@dataclass(frozen=True)
class ReplanConfig:
    """The search of one re-plan.

    Attributes
    ----------
    algorithm : str
        A registered optimiser (:mod:`auv_planner.optimizers`).
    population, iterations : int
        The budget is ``population x iterations`` cost evaluations.
    n_waypoints : int
        Interior waypoints of the new path (at most :data:`VIA_SLOTS` for it to travel as one
        :class:`Detour`).
    spread : float
        Largest offset of a waypoint from the start-goal line / its length (line encoding).
    dive_weight : float
        w_G, metres of cost per radian of the largest diving angle.
    violation_weight : float
        kappa, metres of cost per metre of violation (static and tracks).
    margin : float
        Clearance planned beyond l_min from every sphere [m], >= 0. A detour is validated
        again at l_min, so this is the hysteresis between the two: room for the detour
        packet's 0.1 m rounding, the new corners' blends (``blend_margin`` / 2) and the
        tracks' prediction error (the constant-velocity fit of a still obstacle moves its
        predicted centre by metres a minute ahead), so that a detour is not declared blocked
        again at the next ping.
    blend_margin : float
        Twice the most a new corner's blend departs from the planned corner [m], >= 0
        (:func:`auv_formation.replanner.spliced`).
    keep_weight : float
        Metres of cost per metre of a candidate's mean distance from the path it should stay
        near (``anchor`` of :func:`replan_path`: a follower's slot on the fleet's path), >= 0.
    """

    algorithm: str = 'gwo'
    population: int = 20
    iterations: int = 15
    n_waypoints: int = 2
    spread: float = 0.75
    dive_weight: float = 1.0
    violation_weight: float = 10.0
    margin: float = 3.0
    blend_margin: float = 1.0
    keep_weight: float = 5.0

    def __post_init__(self) -> None:
        if not is_registered(self.algorithm):
            raise PlannerConfigError('algorithm', 'is not a registered optimizer (registered: '
                                     f'{", ".join(registered_names())})', self.algorithm)
        for name, lo, hi in (('population', 4, 10_000), ('iterations', 2, 10_000),
                             ('n_waypoints', 1, 100)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise PlannerConfigError(name, f'must be an integer in [{lo}, {hi}]', value)
        if self.algorithm == 'ga' and self.population % 2:
            raise PlannerConfigError('population', 'must be even for the GA', self.population)
        for name, positive in (('spread', True), ('dive_weight', False),
                               ('violation_weight', False), ('margin', False),
                               ('blend_margin', False), ('keep_weight', False)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value < 0 or (positive and value == 0):
                raise PlannerConfigError(
                    name, f'must be a finite number {">" if positive else ">="} 0', value)


class SpaceTimeCost:
    """The cost of a re-plan's candidates (module docstring): static spheres and tracks.

    Parameters
    ----------
    scenario : Scenario
        Bounds, the chart's static spheres and ``safety_distance``, the clearance a feasible
        candidate keeps from every sphere [m].
    tracks : Tracks
        The moving spheres.
    start_time : float
        Nominal time of every candidate's first point [s].
    speed : float
        Nominal speed [m/s]: a candidate's nominal times are its arc length over it.
    config : ReplanConfig
        The weights.
    translates : (F, 3) array_like, optional
        Offsets [m] of other vehicles that fly each candidate translated by them (a leader's
        followers): a candidate is feasible only when every translate is too, and their
        violations add to its cost.
    anchor : (Q, 3) array_like, optional
        Where the vehicle should be at Q equal fractions of the re-plan's time (its slot):
        ``config.keep_weight`` times a candidate's mean distance from it, the candidate flown
        at a constant speed, adds to the cost.
    """

    def __init__(self, scenario, tracks: Tracks, start_time: float, speed: float,
                 config: ReplanConfig, translates: ArrayLike | None = None,
                 anchor: ArrayLike | None = None):
        self.static = PathCost(scenario, CostConfig(dive_weight=config.dive_weight,
                                                    violation_weight=config.violation_weight))
        self.tracks = tracks
        self.start_time = float(start_time)
        self.speed = float(speed)
        self.reach = tracks.radii + self.static.l_min
        self.shifts = np.zeros((1, 3)) if translates is None else np.vstack(
            [np.zeros((1, 3)), np.asarray(translates, dtype=float).reshape(-1, 3)])
        self.anchor = None if anchor is None else np.asarray(anchor, dtype=float).reshape(-1, 3)
        self.keep_weight = config.keep_weight

    def deviation(self, w: np.ndarray) -> np.ndarray:
        """(S,) mean distance [m] of (S, M, 3) waypoints, sampled at the anchor's equal
        fractions of their arc length, from the anchor (0 without one)."""
        if self.anchor is None:
            return np.zeros(len(w))
        at = resample_batch(w, len(self.anchor))
        return np.linalg.norm(at - self.anchor, axis=-1).mean(axis=1)

    def times(self, w: np.ndarray) -> np.ndarray:
        """(S, M) nominal times [s] of (S, M, 3) waypoints [m]."""
        seg = np.linalg.norm(np.diff(w, axis=-2), axis=-1)
        out = np.zeros(w.shape[:-1])
        np.cumsum(seg, axis=-1, out=out[..., 1:])
        return self.start_time + out / self.speed

    def track_terms(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S,) smallest clearance to a track's surface [m] (+inf without tracks) and (S,)
        V_d [m] of (S, M, 3) waypoints."""
        S = len(w)
        if not len(self.tracks):
            return np.full(S, np.inf), np.zeros(S)
        t = self.times(w)
        q = w[:, :, None, :] - self.tracks.centers_at(t)              # (S, M, K, 3)
        d = _min_distance(q[:, :-1], q[:, 1:])                         # (S, M-1, K)
        gap = d - self.reach
        return ((gap + self.static.l_min).min(axis=(1, 2)),
                np.maximum(-gap, 0.0).sum(axis=(1, 2)))

    def __call__(self, w: np.ndarray) -> np.ndarray:
        """(S,) costs of (S, M, 3) waypoints."""
        return self.evaluate(w)[0]

    def evaluate(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(S,) costs, (S,) feasibility and (S,) smallest clearance [m] to any surface, static
        or track, of (S, M, 3) waypoints (and of their translates: the smallest of all)."""
        terms = self.static.terms(w)
        clear_d, v_d = self.track_terms(w)
        feasible = terms.feasible & (v_d == 0.0)
        violation, r_min = terms.violation + v_d, np.minimum(terms.r_min, clear_d)
        for shift in self.shifts[1:]:           # translation keeps lengths, so nominal times
            moved = w + shift
            t_o = self.static.terms(moved)
            c_o, v_o = self.track_terms(moved)
            feasible &= t_o.feasible & (v_o == 0.0)
            violation = violation + t_o.violation + v_o
            r_min = np.minimum(r_min, np.minimum(t_o.r_min, c_o))
        cfg = self.static.config
        base = terms.length + cfg.dive_weight * terms.dive
        if self.anchor is not None:
            base = base + self.keep_weight * self.deviation(w)
        penalty = self.static.feasible_bound(w.shape[1]) + cfg.violation_weight * violation
        return np.where(feasible, base, base + penalty), feasible, r_min


class ReplanStatus(Enum):
    """Whether a re-plan found a path clear of every sphere (else the caller holds)."""

    FOUND = 'found'
    NOT_FOUND = 'not-found'


@dataclass(frozen=True, eq=False)
class Replan:
    """The outcome of :func:`replan_path`.

    Attributes
    ----------
    status : ReplanStatus
        FOUND when the path keeps ``l_min`` plus the config's ``margin`` from every static
        sphere and every predicted track.
    points : (M, 3) ndarray
        The best path found, start to goal [m] (when NOT_FOUND: the least bad, for a log).
    times : (M,) ndarray
        Its nominal times [s], from ``start_time``.
    clearance : float
        Its smallest distance to any surface [m] (+inf with nothing around).
    cost : float
        Its cost (module docstring).
    evaluations : int
        Cost evaluations spent.
    cpu_s : float
        CPU time of the re-plan [s].
    """

    status: ReplanStatus
    points: np.ndarray
    times: np.ndarray
    clearance: float
    cost: float
    evaluations: int
    cpu_s: float

    @property
    def found(self) -> bool:
        """True when :attr:`status` is FOUND."""
        return self.status is ReplanStatus.FOUND


def replan_rng(seed: tuple[int, int, int]) -> np.random.Generator:
    """The generator of a re-plan: ``SeedSequence([SEED_TAG, mission seed, vehicle, step])``.

    Raises
    ------
    ValueError
        Unless ``seed`` is three integers >= 0.
    """
    if (not isinstance(seed, tuple | list) or len(seed) != 3
            or not all(isinstance(s, int | np.integer) and not isinstance(s, bool) and s >= 0
                       for s in seed)):
        raise ValueError(f'seed: must be (mission seed, vehicle, step), integers >= 0 '
                         f'(got {seed!r})')
    return np.random.default_rng(np.random.SeedSequence([SEED_TAG, *map(int, seed)]))


def replan_path(scenario, start: ArrayLike, start_time: float, goal: ArrayLike,
                tracks: Tracks, *, seed: tuple[int, int, int], speed: float,
                warm: ArrayLike | None = None, config: ReplanConfig | None = None,
                translates: ArrayLike | None = None, anchor: ArrayLike | None = None
                ) -> Replan:
    """Plan from ``start`` at ``start_time`` to ``goal`` around the chart and the tracks.

    Parameters
    ----------
    scenario : Scenario
        The chart: bounds, static spheres and ``safety_distance`` (its start and goal are
        not used).
    start : (3,) array_like
        The reference's position at the switch step [m].
    start_time : float
        Its nominal time [s]; the new path's times continue from it.
    goal : (3,) array_like
        Where the new path ends [m]: a point of the old path to rejoin, or the goal.
    tracks : Tracks
        The moving spheres, predicted at constant velocity to each candidate's nominal times.
    seed : tuple of 3 int
        ``(mission seed, vehicle index, decision step)``: the only randomness
        (:func:`replan_rng`).
    speed : float
        Nominal speed [m/s].
    warm : (P, 3) array_like, optional
        The old path from ``start`` to ``goal``, resampled into the first population.
    config : ReplanConfig, optional
        The search (defaults if None).
    translates : (F, 3) array_like, optional
        Offsets [m] of vehicles that will fly the new path translated by them (a leader's
        followers, :class:`SpaceTimeCost`): FOUND then means every translate clears too, and
        :attr:`Replan.clearance` is the smallest over them all.
    anchor : (Q, 3) array_like, optional
        Where the vehicle should be at Q equal fractions of the new path's time, start to
        goal (a follower's slot on the fleet's path): the cost adds
        ``config.keep_weight`` times a candidate's mean distance from it
        (:class:`SpaceTimeCost`).

    Returns
    -------
    Replan
        FOUND or NOT_FOUND, the path and its nominal times. The same inputs give the same
        bytes, whatever the BLAS thread count.
    """
    config = config or ReplanConfig()
    rng = replan_rng(seed)
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f'speed: must be a positive number of m/s (got {speed!r})')
    c0 = time.process_time()
    with _BLAS.limit(limits=1, user_api='blas'):
        sc = replace(scenario, start=np.asarray(start, dtype=float).reshape(3),
                     goal=np.asarray(goal, dtype=float).reshape(3),
                     safety_distance=scenario.safety_distance + config.margin)
        encoder = make_encoder(sc, config.n_waypoints, Encoding.LINE, spread=config.spread)
        cost = SpaceTimeCost(sc, tracks, start_time, speed, config, translates, anchor)

        def fun(x: np.ndarray) -> np.ndarray:
            return cost(encoder.decode(x))

        seeds = [np.zeros(encoder.dim)]                   # the straight line
        if warm is not None:
            seeds.append(encoder.encode(resample(np.asarray(warm, dtype=float).reshape(-1, 3),
                                                 config.n_waypoints)))
        res = call(resolve(Algorithm(config.algorithm)), fun, encoder.lower, encoder.upper,
                   budget=config.population * config.iterations,
                   population=config.population, rng=rng, x0=np.stack(seeds))
        w = encoder.decode(res.x)[None]
        value, feasible, clearance = cost.evaluate(w)
        times = cost.times(w)[0]
    return Replan(ReplanStatus.FOUND if feasible[0] else ReplanStatus.NOT_FOUND, w[0], times,
                  float(clearance[0]), float(value[0]), res.nfev, time.process_time() - c0)


# --------------------------------------------------------------------------- the detour packet


def to_detour(plan: Replan, theta_to: float, seq: int) -> Detour:
    """The detour a re-plan is, when it starts on the old path at its ``times[0]`` and ends on
    the old path's point at ``theta_to`` [s].

    Raises
    ------
    InputError
        When the plan has more than :data:`VIA_SLOTS` interior points, or its times do not
        make a detour.
    """
    return Detour(seq, float(plan.times[0]), theta_to, float(plan.times[-1]),
                  plan.points[1:-1] - plan.points[0], plan.times[1:-1])
