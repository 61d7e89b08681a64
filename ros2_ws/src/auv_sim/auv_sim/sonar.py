"""A forward-looking imaging sonar: one ping of the true world from the true pose.

Frame: the sonar frame ``<ns>/sonar`` is the hull's FRD body frame at the hull origin (x
forward, y starboard, z down); a point p [m, map_ned] is at ``R^T (p - position)`` in it, R the
body-to-NED rotation. A direction has azimuth ``atan2(y, x)`` (positive to starboard) and
elevation ``atan2(z, hypot(x, y))`` (positive down); the cone is |azimuth| <= fov_h / 2 and
|elevation| <= fov_v / 2 (:class:`SonarSpec`).

What one ping holds, for spheres (the obstacles present at t, and the other vehicles of the
fleet as spheres of ``hull_radius``):

- **Seen.** A sphere of centre c (distance d from the sonar) and radius r is in view when the
  sonar is outside it, its near surface is within range (d - r <= range) and the direction of
  its centre is within the cone.
- **Returns.** The visible cap of a sphere in view (the points whose normal is within
  arccos(r / d) of the line of sight) is sampled at :data:`RETURNS_PER_SPHERE` fixed points
  (a Fibonacci spiral over the cap, so the geometry draws nothing); those within range and the
  cone are kept, each with Gaussian noise on its range (``range_noise``) and on its azimuth and
  elevation (``bearing_noise``).
- **Detections.** A sphere in view with at least one return is detected with
  ``detection_probability``. The detection's centre is the true centre's range, azimuth and
  elevation, each with the noise of one return (N(0, range_noise^2) on range, N(0,
  bearing_noise^2) on each angle: the returns of one object share the beam's error, so
  averaging them does not shrink it); its radius is the true radius plus N(0,
  range_noise^2), at least :data:`MIN_RADIUS_M`; its quality is the share of the cap's sample
  points that were within range and the cone (1: the whole cap in view).
- **False alarms.** Poisson(``false_alarm_rate``) spurious detections per ping, uniform in
  range [0, range], azimuth and elevation within the cone, radius :data:`FALSE_ALARM_RADIUS_M`,
  quality uniform in [0, 1], one return each at its centre.

Every draw has a shape fixed by the number of spheres (present or not, seen or not), in one
order: detection uniforms (K,), return noise (K, N, 3), centre noise (K, 4), the false-alarm
count, then (F, 4) uniforms; so a ping is a pure function of its inputs and the generator's
state. Pure numpy: no rclpy (the simulator node publishes what :func:`ping` returns).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from auv_common.sonarspec import SonarSpec
from auv_common.world import World, world_parameters

__all__ = ['DETECTION_FIELDS', 'FALSE_ALARM', 'FALSE_ALARM_RADIUS_M', 'HULL_RADIUS_M',
           'MIN_RADIUS_M', 'RETURN_FIELDS', 'RETURNS_PER_SPHERE', 'Ping', 'SonarSpec',
           'detections_rows', 'ping', 'rotation_from_yaw', 'sim_parameters', 'sonar_frame',
           'static_transforms']

#: Sample points per sphere's visible cap.
RETURNS_PER_SPHERE = 24
#: ``Ping.source`` of a false alarm.
FALSE_ALARM = -999999
#: Radius of a false alarm [m].
FALSE_ALARM_RADIUS_M = 1.0
#: The smallest radius a detection reports [m].
MIN_RADIUS_M = 0.1
#: A fleet vehicle as a sphere: half the hull's length (Table 2: 4.215 m), the sphere that
#: holds the hull [m].
HULL_RADIUS_M = 0.5 * 4.215
#: The sonar's frame below a vehicle's namespace.
SONAR_FRAME = 'sonar'
#: Fields of a ``/<ns>/sonar`` point (float32 each) and of a ``/<ns>/sonar/detections`` point.
RETURN_FIELDS = ('x', 'y', 'z')
DETECTION_FIELDS = ('x', 'y', 'z', 'radius', 'quality')

_GOLDEN = np.pi * (3.0 - np.sqrt(5.0))


@dataclass(frozen=True, eq=False)
class Ping:
    """What one ping saw, in the sonar frame (module docstring).

    Attributes
    ----------
    t : float
        Ping time [s].
    returns : (N, 3) ndarray
        Return points [m].
    centers : (K, 3) ndarray
        Detected sphere centres [m].
    radii : (K,) ndarray
        Detected radii [m].
    quality : (K,) ndarray
        Share of the sphere's cap in view, in [0, 1] (a false alarm's is uniform in [0, 1]).
    source : (K,) ndarray of int
        What produced each detection: the obstacle's index in the world, ``-1 - j`` for the
        fleet vehicle j of ``others``, :data:`FALSE_ALARM` for a false alarm. For benchmarks
        and tests only: never published.
    """

    t: float
    returns: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    quality: np.ndarray
    source: np.ndarray


def rotation_from_yaw(psi: float) -> np.ndarray:
    """The (3, 3) body-to-NED rotation of a vehicle at yaw ``psi`` [rad] (no roll, no pitch)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def sonar_frame(namespace: str) -> str:
    """``auv1/sonar`` for the namespace ``/auv1`` (no leading slash, as tf2 wants)."""
    ns = namespace.strip('/')
    return f'{ns}/{SONAR_FRAME}' if ns else SONAR_FRAME


def static_transforms(namespaces: list[str]) -> list[dict]:
    """The sonar frames as items of a static-transform file (``auv_bag.tf``): for each
    vehicle ``<ns>/base_link_frd -> <ns>/sonar``, the identity (the sonar sits at the hull
    origin, its axes the hull's)."""
    return [{'parent': f'{ns.strip("/")}/base_link_frd', 'child': sonar_frame(ns),
             'translation': [0.0, 0.0, 0.0], 'rotation': [0.0, 0.0, 0.0, 1.0]}
            for ns in namespaces]


def sim_parameters(spec: SonarSpec, world: World) -> dict:
    """The simulator node's parameters for ``spec`` on the true ``world`` (its ``sonar_*`` and
    ``world`` entries, :mod:`auv_sim.sim_node`)."""
    return {**spec.to_parameters(), 'world': world_parameters(world)}


def _spherical(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Range [m], azimuth and elevation [rad] of (..., 3) points in the sonar frame."""
    rho = np.linalg.norm(p, axis=-1)
    az = np.arctan2(p[..., 1], p[..., 0])
    el = np.arctan2(p[..., 2], np.hypot(p[..., 0], p[..., 1]))
    return rho, az, el


def _cartesian(rho: np.ndarray, az: np.ndarray, el: np.ndarray) -> np.ndarray:
    ce = np.cos(el)
    return np.stack([rho * ce * np.cos(az), rho * ce * np.sin(az), rho * np.sin(el)], axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (K, 3) arrays: numpy.cross's products and differences in its order
    (the same bits), without its axis handling, which costs more than the sums here."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _in_cone(spec: SonarSpec, az: np.ndarray, el: np.ndarray) -> np.ndarray:
    half_h, half_v = np.radians(spec.fov_deg[0]) / 2, np.radians(spec.fov_deg[1]) / 2
    return (np.abs(az) <= half_h) & (np.abs(el) <= half_v)


def _cap_points(centers: np.ndarray, radii: np.ndarray, n: int) -> np.ndarray:
    """(K, n, 3) points on each sphere's cap visible from the origin (a Fibonacci spiral)."""
    d = np.linalg.norm(centers, axis=-1)
    axis = -centers / np.where(d > 0, d, 1.0)[:, None]            # outward normal facing us
    alpha = np.arccos(np.clip(radii / np.where(d > 0, d, 1.0), -1.0, 1.0))
    i = np.arange(n) + 0.5
    theta = alpha[:, None] * np.sqrt(i / n)[None]                   # (K, n), area-uniform
    phi = (_GOLDEN * np.arange(n))[None]
    # an orthonormal pair perpendicular to each axis
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = _cross(axis, helper)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = _cross(axis, e1)
    normal = (np.cos(theta)[..., None] * axis[:, None]
              + np.sin(theta)[..., None] * (np.cos(phi)[..., None] * e1[:, None]
                                            + np.sin(phi)[..., None] * e2[:, None]))
    return centers[:, None] + radii[:, None, None] * normal


def ping(spec: SonarSpec, world: World, t: float, position_ned: ArrayLike,
         rotation_nb: ArrayLike, rng: np.random.Generator, *, others: ArrayLike | None = None,
         hull_radius: float = HULL_RADIUS_M) -> Ping:
    """One ping of ``world`` at time ``t`` from a sonar at a pose (module docstring).

    Parameters
    ----------
    spec : SonarSpec
        The sonar.
    world : World
        The true world; its obstacles present at ``t`` are seen where they are at ``t``.
    t : float
        Ping time [s].
    position_ned : (3,) array_like
        The hull origin [m, map_ned].
    rotation_nb : (3, 3) array_like
        Body-to-NED rotation of the hull.
    rng : numpy.random.Generator
        The sonar's own stream; every draw comes from it.
    others : (M, 3) array_like, optional
        True positions of the other vehicles of the fleet [m, map_ned].
    hull_radius : float
        Radius of the sphere a vehicle is seen as [m].

    Returns
    -------
    Ping
        Returns and detections in the sonar frame, detections in the world's order, the other
        vehicles after the obstacles, false alarms last.
    """
    p = np.asarray(position_ned, dtype=float).reshape(3)
    r_nb = np.asarray(rotation_nb, dtype=float).reshape(3, 3)
    centers = world.centers_at(float(t))[0]                         # (M, 3), present or not
    radii, present = world.radii, world.present(float(t))[0]
    source = np.arange(len(world))
    if others is not None:
        fleet = np.asarray(others, dtype=float).reshape(-1, 3)
        centers = np.concatenate([centers, fleet])
        radii = np.concatenate([radii, np.full(len(fleet), float(hull_radius))])
        present = np.concatenate([present, np.isfinite(fleet).all(axis=1)])
        source = np.concatenate([source, -1 - np.arange(len(fleet))])
    k_all, n = len(radii), RETURNS_PER_SPHERE
    # every draw first, shapes fixed by the number of spheres (module docstring)
    u_detect = rng.random(k_all)
    noise = rng.standard_normal((k_all, n, 3))
    c_noise = rng.standard_normal((k_all, 4))
    n_false = int(rng.poisson(spec.false_alarm_rate))
    u_false = rng.random((n_false, 4))

    sigma_b = np.radians(spec.bearing_noise_deg)
    c_b = np.nan_to_num((centers - p) @ r_nb, nan=np.inf)          # (K, 3) sonar frame
    with np.errstate(invalid='ignore'):                            # inf - inf: unseen anyway
        d, az, el = _spherical(c_b)
        seen = present & (d > radii) & (d - radii <= spec.range_m) & _in_cone(spec, az, el)
    seen &= np.isfinite(d)
    # only the spheres in view are sampled; the draws above keep their shapes regardless
    cap = _cap_points(c_b[seen], radii[seen], n)                     # (S, n, 3)
    rho, raz, rel = _spherical(cap)
    hit = np.zeros((k_all, n), bool)
    hit[seen] = (rho <= spec.range_m) & _in_cone(spec, raz, rel)
    noisy = np.zeros((k_all, n, 3))
    ns = noise[seen]
    noisy[seen] = _cartesian(rho + spec.range_noise_m * ns[..., 0],
                             raz + sigma_b * ns[..., 1], rel + sigma_b * ns[..., 2])
    hits = hit.sum(axis=1)
    detected = seen & (hits > 0) & (u_detect < spec.detection_probability)
    cn = c_noise[detected]
    fitted = _cartesian(d[detected] + spec.range_noise_m * cn[:, 0],
                        az[detected] + sigma_b * cn[:, 1], el[detected] + sigma_b * cn[:, 2])
    fitted_r = np.maximum(radii[detected] + spec.range_noise_m * cn[:, 3], MIN_RADIUS_M)

    half_h, half_v = np.radians(spec.fov_deg[0]) / 2, np.radians(spec.fov_deg[1]) / 2
    false_c = _cartesian(spec.range_m * u_false[:, 0], half_h * (2 * u_false[:, 1] - 1),
                         half_v * (2 * u_false[:, 2] - 1))
    return Ping(
        t=float(t),
        returns=np.concatenate([noisy[hit], false_c]).reshape(-1, 3),
        centers=np.concatenate([fitted, false_c]).reshape(-1, 3),
        radii=np.concatenate([fitted_r, np.full(n_false, FALSE_ALARM_RADIUS_M)]),
        quality=np.concatenate([hits[detected] / n, u_false[:, 3]]),
        source=np.concatenate([source[detected], np.full(n_false, FALSE_ALARM)]).astype(int))


def detections_rows(result: Ping) -> np.ndarray:
    """(K, 5) float32 rows ``x, y, z, radius, quality`` of a ping's detections
    (:data:`DETECTION_FIELDS`), as ``/<ns>/sonar/detections`` carries them."""
    return np.column_stack([result.centers, result.radii, result.quality]).astype(np.float32)
