"""Figures of merit of a flown mission, from time series alone (no ROS): the launcher's summary,
the benchmarks and the plots use these, so all report the same numbers.

Every function takes positions sampled on one step grid: ``positions`` is (V, T, 3) in map_ned
metres, vehicle 0 the leader, NaN where a vehicle has no state (it was lost); ``t`` is (T,)
seconds.
"""

from __future__ import annotations

import numpy as np

from auv_common.geometry import sphere_clearance
from auv_common.world import World


def path_length(p: np.ndarray) -> float:
    """Length flown along a (T, 3) track, metres (steps with NaN left out)."""
    p = p[np.all(np.isfinite(p), axis=1)]
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def formation_errors(positions: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(V, T) deviation of each vehicle from its slot relative to the formation's reference, m.

    The reference is the leader while it flies; once it is lost, the first surviving vehicle in
    fleet order: the formation re-forms on the survivors' slots, which the followers' paths
    (translates of the leader's) keep flying anyway. NaN for the reference itself and for
    vehicles without a state.
    """
    V, T = positions.shape[:2]
    present = np.all(np.isfinite(positions), axis=-1)                    # (V, T)
    ref = np.where(present.any(axis=0), np.argmax(present, axis=0), 0)   # (T,)
    cols = np.arange(T)
    rel = positions - positions[ref, cols][None]
    e = np.linalg.norm(rel - (offsets[:, None, :] - offsets[ref][None]), axis=-1)
    e[ref, cols] = np.nan
    return e


def _window(e: np.ndarray, t: np.ndarray, start: float, end: float) -> np.ndarray:
    sel = (t >= start) & (t <= end)
    w = e[:, sel]
    return w[np.isfinite(w)]


def formation_error_rms(positions, offsets, t, start: float, end: float = np.inf) -> float:
    """RMS formation error over vehicles and steps in [start, end] seconds."""
    if positions.shape[0] < 2:
        return 0.0
    e = _window(formation_errors(positions, offsets), t, start, end)
    return float(np.sqrt(np.mean(e ** 2))) if e.size else float('nan')


def follower_error_rms(positions, offsets, t, start: float, end: float = np.inf
                       ) -> list[float]:
    """RMS formation error [m] of each vehicle but the first over steps in [start, end] s
    (NaN for one with no finite error there): who of the fleet keeps its slot."""
    e = formation_errors(positions, offsets)[1:]
    sel = (t >= start) & (t <= end)
    out = []
    for row in e[:, sel]:
        row = row[np.isfinite(row)]
        out.append(float(np.sqrt(np.mean(row ** 2))) if row.size else float('nan'))
    return out


def formation_error_max(positions, offsets, t, start: float, end: float = np.inf) -> float:
    """Largest formation error [m] over vehicles and steps in [start, end] s.

    0 for a fleet of one; NaN if the window holds no error.
    """
    if positions.shape[0] < 2:
        return 0.0
    e = _window(formation_errors(positions, offsets), t, start, end)
    return float(e.max()) if e.size else float('nan')


def min_separation(positions: np.ndarray) -> float:
    """Smallest distance between two vehicles over the whole run, metres (inf for one)."""
    v = positions.shape[0]
    best = np.inf
    for i in range(v):
        for j in range(i + 1, v):
            d = np.linalg.norm(positions[i] - positions[j], axis=-1)
            if np.isfinite(d).any():
                best = min(best, float(np.nanmin(d)))
    return best


def min_clearance(positions: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> float:
    """Smallest distance from any flown position to any obstacle surface, metres."""
    c = sphere_clearance(positions, centers, radii)
    return float(np.nanmin(c, initial=np.inf))


def world_min_clearance(positions: np.ndarray, t: np.ndarray, world: World) -> float:
    """Smallest distance from any flown position to any obstacle surface of a world that moves.

    Parameters
    ----------
    positions
        (V, T, 3) positions [m, map_ned]; NaN where a vehicle has no state.
    t
        (T,) the time of each step [s].
    world
        The true world: each obstacle is taken where it is at each step's time, and only
        from when it is present.

    Returns
    -------
    float
        Metres, negative inside an obstacle; +inf without obstacles or positions. For a world
        of static obstacles present throughout it equals :func:`min_clearance`.
    """
    c = world.clearance(positions, t)
    return float(np.nanmin(c, initial=np.inf))


def arrival_times(positions: np.ndarray, goals: np.ndarray, t: np.ndarray,
                  tolerance: float) -> np.ndarray:
    """(V,) first time each vehicle is within ``tolerance`` m of its goal (nan if never)."""
    out = np.full(positions.shape[0], np.nan)
    for k in range(positions.shape[0]):
        with np.errstate(invalid='ignore'):
            hit = np.nonzero(np.linalg.norm(positions[k] - goals[k], axis=1) <= tolerance)[0]
        if hit.size:
            out[k] = t[hit[0]]
    return out


def rms(x: np.ndarray) -> float:
    """Root mean square of the finite values of ``x`` (any shape); NaN if there is none."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float('nan')


def thrust_step_rms(thrust: np.ndarray) -> float:
    """RMS over steps of |(dX, dY, dZ)| [N], the step-to-step change of a force command
    (``thrust`` (T, >= 3) [N, N, N, ...], its rows in step order; a step touching a NaN row,
    a step the vehicle did not fly, is left out); NaN without two rows."""
    d = np.diff(np.asarray(thrust, dtype=float)[:, :3], axis=0)
    d = d[np.isfinite(d).all(axis=1)]
    return float(np.sqrt(np.mean(np.sum(d ** 2, axis=1)))) if len(d) else float('nan')


def sync_error_rms(theta: np.ndarray) -> float:
    """RMS over steps of the pairwise spread of the path parameters theta (V, T), seconds;
    pairs where one of the two has no theta (lost) are left out."""
    v = theta.shape[0]
    if v < 2 or theta.shape[1] == 0:
        return 0.0
    d = np.concatenate([(theta[i] - theta[j]) ** 2 for i in range(v) for j in range(i + 1, v)])
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d))) if d.size else 0.0


#: How long after the last follower joins its formation slot the formation error starts to
#: count [s]: the SMC needs a few seconds to settle on the junction of approach leg and
#: formation (the launcher's summary and the formation figure count from the same time).
SETTLE_S = 20.0


def join_time(paths: dict, leader: str, name: str, offset: np.ndarray) -> float:
    """Nominal time [s] from which ``name``'s path is the leader's path translated by ``offset``.

    Parameters
    ----------
    paths
        Vehicle name -> ((M, 3) waypoints [m, map_ned], (M,) nominal times [s]: the pose
        stamps of its ``nav_msgs/Path``).
    leader
        The leader's name.
    name
        The vehicle asked about.
    offset
        (3,) its desired offset from the leader [m].

    Returns
    -------
    float
        The stamp of the earliest waypoint from which every waypoint lies on the translate at
        its own stamp (1e-6 m); 0 for the leader or a vehicle without a path, inf if the path
        does not end on the translate (it never joins).
    """
    if name == leader or leader not in paths or name not in paths:
        return 0.0
    lp, lt = paths[leader]
    fp, ft = paths[name]
    on_leader = np.stack([np.interp(ft, lt, lp[:, d]) for d in range(3)], axis=1) + offset
    ok = np.linalg.norm(fp - on_leader, axis=1) < 1e-6
    if not ok[-1]:
        return float('inf')
    first = len(ok) - int(np.argmin(ok[::-1])) if not ok.all() else 0
    return float(ft[first])


def formed_at(paths: dict, names, offsets, settle: float = SETTLE_S) -> float:
    """Time [s] from which the fleet counts as formed: the last :func:`join_time` + ``settle``.

    Parameters
    ----------
    paths
        Vehicle name -> (waypoints, nominal times), as for :func:`join_time`.
    names
        The vehicles in fleet order, the leader first.
    offsets
        (V, 3) their desired offsets from the leader [m].
    settle
        Seconds added for the controller to settle (:data:`SETTLE_S`).

    Returns
    -------
    float
        0 without vehicles; inf if one never joins.
    """
    names = list(names)
    if not names:
        return 0.0
    joins = [join_time(paths, names[0], n, np.asarray(offsets[k], dtype=float))
             for k, n in enumerate(names)]
    return max(joins) + settle
