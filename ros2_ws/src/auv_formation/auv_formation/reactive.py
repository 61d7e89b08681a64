"""Local avoidance of close, fast encounters: closest approach and a velocity-obstacle choice.

For the vehicle at x [m, map_ned] with velocity v [m/s] and a track (an obstacle of the world
model) with centre c, velocity v_o and radius r, the relative position p = c - x and the
track's velocity relative to the vehicle u = v_o - v give the centre distance
|p + u t| at time t from now, so

    t_ca = max(0, -p.u / |u|^2)          (0 when u = 0: the distance never changes)
    d_ca = |p + u t_ca|                  the miss distance, centre to vehicle [m]

The layer acts (:func:`needs_reaction`) when a track's d_ca is below R0 = l_min + r and it
comes within R0 sooner than a threshold, the time a re-plan needs to reach the fleet plus the
time to manoeuvre (:meth:`auv_common.replanspec.ReplanSpec.reaction_time`): the encounter is
too close for the re-planner. That time, the time to contact, is
t_ca - sqrt(R0^2 - d_ca^2) / |u| (0 within R0): for a track met head-on it is close to t_ca,
for one that closes slowly (overtaking the vehicle) it comes far earlier, while there is still
time to turn.

It then picks a velocity (:func:`avoid`) by velocity obstacles. A candidate velocity v_c is
in track k's collision cone when the relative motion brings the two within
R = l_min + r + margin before the horizon T: with w = v_c - v_o the distance is |p - w t|,
smallest at t* = clip(p.w / |w|^2, 0, T), and v_c collides when d* = |p - w t*| < R. The
candidates are the reference velocity, a stop, and ``speeds`` x ``headings`` velocities in the
horizontal plane (speeds equally spaced in (0, max_speed], headings equally spaced from the
reference's, the reference's depth rate kept): the vehicle turns in the horizontal plane, where
its sway and yaw authority lie, and its depth keeps what the planner chose. The choice is the
candidate with the least total violation sum_k max(0, R_k - d*_k) (0: outside every cone),
then the one closest to the reference velocity, then the first: the same inputs always give
the same velocity.

Velocity obstacles rather than the paper's potentials (:mod:`auv_formation.potential`): those
act on theta, the progress along a fixed path, so they can slow a vehicle down or speed it up
but never take it off its path, and a repulsive field from a sphere met head-on pushes
straight back, a local minimum with no clearance bound. A velocity obstacle is exact for a
sphere at constant velocity, and a free candidate guarantees R over the horizon as long as
the prediction holds. Pure numpy: no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from auv_common.checks import require
from auv_common.replanspec import ReplanSpec
from auv_formation.errors import ConfigError


def _tracks(centers: ArrayLike, velocities: ArrayLike,
            radii: ArrayLike | None = None) -> tuple[np.ndarray, ...]:
    c = np.asarray(centers, dtype=float).reshape(-1, 3)
    v = np.asarray(velocities, dtype=float).reshape(-1, 3)
    if v.shape != c.shape:
        raise ValueError(f'velocities: must be (M, 3) like centers {c.shape} (got {v.shape})')
    if radii is None:
        return c, v
    r = np.asarray(radii, dtype=float).reshape(-1)
    if r.shape != (len(c),):
        raise ValueError(f'radii: must be ({len(c)},) (got {r.shape})')
    return c, v, r


def closest_approach(position: ArrayLike, velocity: ArrayLike, centers: ArrayLike,
                     velocities: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Time to closest approach and miss distance of each track (module docstring).

    Parameters
    ----------
    position, velocity : (3,) array_like
        The vehicle's position [m, map_ned] and the velocity it keeps [m/s].
    centers, velocities : (M, 3) array_like
        Each track's centre now [m] and constant velocity [m/s].

    Returns
    -------
    t_ca : (M,) ndarray
        Time from now to the closest approach [s], >= 0 (0 for a track that diverges or
        keeps its distance).
    d_ca : (M,) ndarray
        Centre-to-vehicle distance then [m].
    """
    c, v = _tracks(centers, velocities)
    p = c - np.asarray(position, dtype=float).reshape(3)
    u = v - np.asarray(velocity, dtype=float).reshape(3)
    uu = np.einsum('md,md->m', u, u)
    pu = np.einsum('md,md->m', p, u)
    t_ca = np.maximum(-np.divide(pu, uu, out=np.zeros_like(pu), where=uu > 0), 0.0)
    d_ca = np.linalg.norm(p + u * t_ca[:, None], axis=1)
    return t_ca, d_ca


def time_to_contact(position: ArrayLike, velocity: ArrayLike, centers: ArrayLike,
                    velocities: ArrayLike, reach: ArrayLike) -> np.ndarray:
    """When each track first comes within ``reach`` of the vehicle, keeping their velocities.

    Parameters
    ----------
    position, velocity, centers, velocities
        As :func:`closest_approach`.
    reach : (M,) array_like
        The centre distance that counts as contact [m].

    Returns
    -------
    (M,) ndarray
        Time from now [s]: 0 for a track already within reach, +inf for one that never
        comes within it; ``t_ca - sqrt(reach^2 - d_ca^2) / |u|`` otherwise.
    """
    c, v, R = _tracks(centers, velocities, reach)
    p = c - np.asarray(position, dtype=float).reshape(3)
    u = v - np.asarray(velocity, dtype=float).reshape(3)
    t_ca, d_ca = closest_approach(position, velocity, c, v)
    speed = np.linalg.norm(u, axis=1)
    inside = np.einsum('md,md->m', p, p) < R * R
    half = np.sqrt(np.maximum(R * R - d_ca * d_ca, 0.0))
    t = t_ca - np.divide(half, speed, out=np.zeros_like(half), where=speed > 0)
    return np.where(inside, 0.0, np.where(d_ca < R, np.maximum(t, 0.0), np.inf))


def needs_reaction(position: ArrayLike, velocity: ArrayLike, centers: ArrayLike,
                   velocities: ArrayLike, radii: ArrayLike, l_min: float, threshold: float,
                   *, margin: float = 0.0) -> np.ndarray:
    """Which tracks are an encounter too close for the re-planner.

    A track is when its miss distance is below R0 = ``l_min + radius + margin`` and it comes
    within R0 sooner than ``threshold``. The time is that of contact
    (:func:`time_to_contact`), not of closest approach: a track that closes slowly (one
    overtaking the vehicle) reaches R0 long before its closest approach, too late to turn.

    Parameters
    ----------
    position, velocity : (3,) array_like
        The vehicle's position [m] and a velocity [m/s]: the reference velocity asks whether
        following the reference meets a track, the vehicle's own whether its motion does.
    centers, velocities : (M, 3) array_like
        Tracks' centres [m] and velocities [m/s].
    radii : (M,) array_like
        Tracks' radii [m].
    l_min : float
        Safety distance [m].
    threshold : float
        Time below which the layer acts [s]
        (:meth:`~auv_common.replanspec.ReplanSpec.reaction_time`).
    margin : float
        Clearance beyond ``l_min + radius`` that also counts as too close [m].

    Returns
    -------
    (M,) ndarray of bool
        Per track: ``d_ca < R0`` and time to contact with R0 < ``threshold``.
    """
    _, _, r = _tracks(centers, velocities, radii)
    return time_to_contact(position, velocity, centers, velocities,
                           l_min + r + margin) < threshold


@dataclass(frozen=True)
class AvoidParams:
    """Tuning of :func:`avoid` (module docstring for where each acts).

    Attributes
    ----------
    margin : float
        Clearance kept beyond ``l_min`` and the track's radius [m], >= 0.
    max_speed : float
        The fastest candidate speed [m/s], > 0.
    horizon : float
        A collision predicted later than this does not constrain [s], > 0.
    headings : int
        Candidate headings per turn, >= 4.
    speeds : int
        Candidate speeds in (0, max_speed], >= 1.
    """

    margin: float = 1.0
    max_speed: float = 2.0
    horizon: float = 30.0
    headings: int = 36
    speeds: int = 4

    def __post_init__(self) -> None:
        require(self, positive=('max_speed', 'horizon'), non_negative=('margin',),
                error=ConfigError)
        for name, lo in (('headings', 4), ('speeds', 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < lo:
                raise ConfigError(name, f'must be an integer >= {lo}', value)

    @classmethod
    def from_spec(cls, spec: ReplanSpec) -> AvoidParams:
        """The avoidance tuning of a mission's ``reactive:`` block."""
        return cls(spec.margin_m, spec.max_speed, spec.reactive_horizon_s, spec.headings,
                   spec.speeds)


@dataclass(frozen=True, eq=False)
class Avoidance:
    """The velocity :func:`avoid` chose.

    Attributes
    ----------
    velocity : (3,) ndarray
        The commanded velocity [m/s, map_ned].
    free : bool
        True when it lies outside every collision cone over the horizon.
    violation : float
        Its total violation sum_k max(0, R_k - d*_k) [m] (0 when free).
    candidate : int
        Its index among the candidates (0: the reference velocity, 1: a stop).
    """

    velocity: np.ndarray
    free: bool
    violation: float
    candidate: int


def candidates(reference_velocity: ArrayLike, params: AvoidParams) -> np.ndarray:
    """The candidate velocities of :func:`avoid` [m/s], (2 + speeds x headings, 3).

    Row 0 is the reference velocity, row 1 a full stop; then, for each speed (slowest first),
    the headings from the reference's (north when it has no horizontal part) in steps of
    2 pi / ``headings``, each with the reference's depth rate clipped to ``max_speed``.
    """
    ref = np.asarray(reference_velocity, dtype=float).reshape(3)
    heading = float(np.arctan2(ref[1], ref[0])) if np.hypot(ref[0], ref[1]) > 0 else 0.0
    az = heading + 2.0 * np.pi * np.arange(params.headings) / params.headings
    s = params.max_speed * np.arange(1, params.speeds + 1) / params.speeds
    ring = np.empty((params.speeds, params.headings, 3))
    ring[..., 0] = s[:, None] * np.cos(az)
    ring[..., 1] = s[:, None] * np.sin(az)
    ring[..., 2] = np.clip(ref[2], -params.max_speed, params.max_speed)
    return np.concatenate([ref[None], np.zeros((1, 3)), ring.reshape(-1, 3)])


def cone_violation(position: ArrayLike, velocities_c: np.ndarray, centers: ArrayLike,
                   velocities: ArrayLike, reach: ArrayLike, horizon: float) -> np.ndarray:
    """How deep each candidate velocity lies in each track's collision cone.

    Parameters
    ----------
    position : (3,) array_like
        The vehicle's position [m].
    velocities_c : (C, 3) ndarray
        Candidate velocities [m/s].
    centers, velocities : (M, 3) array_like
        Tracks' centres [m] and velocities [m/s].
    reach : (M,) array_like
        R_k, the distance to keep from each centre [m].
    horizon : float
        T [s].

    Returns
    -------
    (C, M) ndarray
        max(0, R_k - d*_k) [m]: 0 outside the cone.
    """
    c, v = _tracks(centers, velocities)
    p = c - np.asarray(position, dtype=float).reshape(3)              # (M, 3)
    w = velocities_c[:, None, :] - v[None]                             # (C, M, 3)
    ww = np.einsum('cmd,cmd->cm', w, w)
    pw = np.einsum('md,cmd->cm', p, w)
    t = np.clip(np.divide(pw, ww, out=np.zeros_like(pw), where=ww > 0), 0.0, horizon)
    d = np.linalg.norm(p[None] - w * t[..., None], axis=-1)
    return np.maximum(np.asarray(reach, dtype=float)[None] - d, 0.0)


def avoid(position: ArrayLike, reference_velocity: ArrayLike, centers: ArrayLike,
          velocities: ArrayLike, radii: ArrayLike, l_min: float,
          params: AvoidParams | None = None) -> Avoidance:
    """A velocity close to the reference's outside every track's collision cone.

    Parameters
    ----------
    position : (3,) array_like
        The vehicle's position [m, map_ned].
    reference_velocity : (3,) array_like
        The velocity its reference asks for [m/s].
    centers, velocities : (M, 3) array_like
        Tracks' centres now [m] and constant velocities [m/s].
    radii : (M,) array_like
        Tracks' radii [m].
    l_min : float
        Safety distance [m].
    params : AvoidParams, optional
        Tuning (defaults if None).

    Returns
    -------
    Avoidance
        The least-violating candidate (module docstring), the closest to the reference
        among those, the first on ties.
    """
    params = params or AvoidParams()
    _, _, r = _tracks(centers, velocities, radii)
    cand = candidates(reference_velocity, params)
    if not len(r):
        return Avoidance(cand[0].copy(), True, 0.0, 0)
    viol = cone_violation(position, cand, centers, velocities, l_min + r + params.margin,
                          params.horizon).sum(axis=1)
    dv = cand - cand[0]
    dv2 = np.einsum('cd,cd->c', dv, dv)
    # within a micrometre counts as the same violation, so the closest to the reference wins
    best = int(np.argmin(np.where(viol <= viol.min() + 1e-6, dv2, np.inf)))
    return Avoidance(cand[best].copy(), bool(viol[best] == 0.0), float(viol[best]), best)
