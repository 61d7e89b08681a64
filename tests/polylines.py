"""Obstacle-avoiding test polylines for the shipped missions, in the planner's convention."""

from __future__ import annotations

import numpy as np


def segment_clearance(a, b, centers, radii, spacing=0.2):
    """Smallest clearance along segment a-b, and the index of the obstacle that sets it."""
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1)
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    d = np.linalg.norm(pts[:, None, :] - centers[None], axis=-1) - radii
    i = np.unravel_index(np.argmin(d), d.shape)
    return float(d[i]), int(i[1])


def detour(a, b, centers, radii, l_min, margin=0.5, depth=0):
    """A polyline a..b clear of every sphere by >= l_min: split a blocked segment at the point
    of the blocking sphere nearest to it, pushed out to radius + l_min + margin (so the corners
    sit close to the obstacles: the hard case for blending)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(radii) == 0:
        return [a, b]
    c_min, i = segment_clearance(a, b, centers, radii)
    if c_min >= l_min or depth > 14:
        return [a, b]
    c, r = centers[i], radii[i]
    ab = b - a
    s = np.clip(np.dot(c - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    q = a + s * ab
    n = q - c
    if np.linalg.norm(n) < 1e-6:
        n = np.cross(ab, [0.0, 0.0, 1.0])
    n /= np.linalg.norm(n)
    w = c + n * (r + l_min + margin)
    left = detour(a, w, centers, radii, l_min, margin, depth + 1)
    right = detour(w, b, centers, radii, l_min, margin, depth + 1)
    return left[:-1] + right


def stamped(points, speed, t0=0.0):
    points = np.asarray(points, float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return points, t0 + s / speed


def mission_polylines(mission):
    """Per vehicle (points, stamps) in the planner's convention (README: paths)."""
    sc = mission.scenario
    centers, radii, l_min = sc.centers, sc.radii, sc.safety_distance
    speed = mission.formation.speed
    goal = np.array(mission.goal)
    # The leader keeps l_min + the largest offset, so every translated copy keeps l_min.
    spread = max(np.linalg.norm(v.offset) for v in mission.vehicles)
    lead_pts, lead_t = stamped(detour(mission.vehicles[0].start, goal, centers, radii,
                                      l_min + spread), speed)
    out = [(lead_pts, lead_t)]
    for v in mission.vehicles[1:]:
        off, start = np.array(v.offset), np.array(v.start)
        if np.linalg.norm(start - (lead_pts[0] + off)) < 1e-9:
            out.append((lead_pts + off, lead_t.copy()))
            continue
        for j in range(1, len(lead_t)):     # rendezvous at the first reachable leader vertex
            leg = np.array(detour(start, lead_pts[j] + off, centers, radii, l_min))
            length = np.linalg.norm(np.diff(leg, axis=0), axis=1).sum()
            if length / lead_t[j] <= 1.2 * speed:
                pts, t = stamped(leg, length / lead_t[j])
                out.append((np.vstack([pts, lead_pts[j + 1:] + off]),
                            np.concatenate([t, lead_t[j + 1:]])))
                break
        else:
            raise AssertionError(f'no rendezvous for {v.name}')
    return out
