"""Figures of merit of a flown mission, from time series alone (no ROS): used by the launcher's
summary, the benchmarks and the plots, so all three report the same numbers.

Every function takes positions sampled on one common step grid: ``positions`` is (V, T, 3) in
map_ned metres, vehicle 0 the leader, ``t`` is (T,) seconds.
"""

from __future__ import annotations

import numpy as np

from auv_common.geometry import sphere_clearance


def path_length(p: np.ndarray) -> float:
    """Length flown along a (T, 3) track, metres."""
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def formation_errors(positions: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(V-1, T) deviation of each follower's position relative to the leader from its offset, m."""
    rel = positions[1:] - positions[:1]
    return np.linalg.norm(rel - offsets[1:, None, :], axis=-1)


def formation_error_rms(positions: np.ndarray, offsets: np.ndarray, t: np.ndarray,
                        formed_at: float) -> float:
    """RMS formation error over followers and over steps at or after ``formed_at`` seconds."""
    if positions.shape[0] < 2:
        return 0.0
    e = formation_errors(positions, offsets)[:, t >= formed_at]
    return float(np.sqrt(np.mean(e ** 2))) if e.size else float('nan')


def min_separation(positions: np.ndarray) -> float:
    """Smallest distance between two vehicles over the whole run, metres (inf for one)."""
    v = positions.shape[0]
    best = np.inf
    for i in range(v):
        for j in range(i + 1, v):
            best = min(best, float(np.linalg.norm(positions[i] - positions[j], axis=-1).min()))
    return best


def min_clearance(positions: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> float:
    """Smallest distance from any flown position to any obstacle surface, metres."""
    return float(np.min(sphere_clearance(positions, centers, radii), initial=np.inf))


def arrival_times(positions: np.ndarray, goals: np.ndarray, t: np.ndarray,
                  tolerance: float) -> np.ndarray:
    """(V,) first time each vehicle is within ``tolerance`` m of its goal (nan if never)."""
    out = np.full(positions.shape[0], np.nan)
    for k in range(positions.shape[0]):
        hit = np.nonzero(np.linalg.norm(positions[k] - goals[k], axis=1) <= tolerance)[0]
        if hit.size:
            out[k] = t[hit[0]]
    return out


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float('nan')


def sync_error_rms(theta: np.ndarray) -> float:
    """RMS over steps of the pairwise spread of the path parameters theta (V, T), seconds."""
    v = theta.shape[0]
    if v < 2 or theta.shape[1] == 0:
        return 0.0
    d = [(theta[i] - theta[j]) ** 2 for i in range(v) for j in range(i + 1, v)]
    return float(np.sqrt(np.mean(d)))
