"""Small geometry the packages share: yaw-only quaternions and clearance to spheres.

Quaternions are (x, y, z, w). Vehicles here roll and pitch not at all (the paper's 4-DOF
model), so an attitude is a yaw psi about the z axis of ``map_ned`` (down): q = (0, 0,
sin(psi/2), cos(psi/2)).
"""

from __future__ import annotations

import math

import numpy as np


def quaternion_from_yaw(psi: float) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w) of a rotation by ``psi`` [rad] about z."""
    half = 0.5 * float(psi)
    return 0.0, 0.0, math.sin(half), math.cos(half)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] of a unit quaternion (the z rotation of z-y-x Euler angles)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def sphere_clearance(points, centers, radii) -> np.ndarray:
    """Distance from each of (..., 3) points to the nearest sphere surface, metres.

    +inf where there are no spheres, negative inside one. ``centers`` (K, 3), ``radii`` (K,).
    For many points and few spheres it loops over the spheres, so memory stays (...,).
    """
    points = np.asarray(points, dtype=float)
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    best = np.full(points.shape[:-1], np.inf)
    for c, r in zip(centers, radii, strict=True):
        np.minimum(best, np.linalg.norm(points - c, axis=-1) - r, out=best)
    return best
