"""A cheap sampled roadmap that proposes *which way round the spheres* to go, to seed GWO.

GWO with a handful of waypoints settles in the way round the obstacles (the homotopy class)
that its first iterations happen to favour and rarely leaves it; in dense fields that is often
not the shortest one. A coarse roadmap finds a good class in a few milliseconds:

1. nodes: ``per_sphere`` points on each sphere's *inflated* surface (radius R + l_min +
   ``offset``, random directions; a shortest path around spheres hugs their safety surfaces),
   ``n_free`` points uniform in the line encoding's tube around the start-goal line, the start
   and the goal; nodes inside the box and clear of every sphere by l_min only;
2. edges: every node to its ``k`` nearest nodes, kept when the segment clears every sphere by
   l_min (the exact segment-sphere distance of :mod:`auv_planner.cost`);
3. the shortest start-goal path on that graph (Dijkstra, scipy), then shortcut greedily (from
   each kept node, jump to the farthest later node in sight).

The result is a polyline (P, 3) from start to goal; the planner resamples it to its I interior
waypoints and polishes it (:mod:`auv_planner.polish`) before handing it to GWO as a wolf.
Work is counted in segment checks (one segment against every sphere); a path evaluation of the
cost checks M - 1 segments, so ``segment_checks / (M - 1)`` is the equivalent in evaluations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# at module level so that the first plan of a process does not import them inside its timer
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from auv_planner.cost import CHUNK_ELEMENTS, SphereGeometry
from auv_planner.polyline import resample  # noqa: F401  (re-exported: the seeding API)

SHORTCUT_CHECKS = 128


@dataclass(frozen=True, eq=False)
class RoadmapResult:
    """Attributes:
        path: (P, 3) start..goal polyline, or None when the graph does not connect them.
        segment_checks: segments checked against every sphere (edges and shortcuts).
    """

    path: np.ndarray | None
    segment_checks: int


def nodes_per_sphere(n_obstacles: int, per_sphere: int, max_surface_nodes: int) -> int:
    """Nodes per sphere: ``per_sphere``, fewer when there are many spheres (at least 1)."""
    return max(1, min(per_sphere, max_surface_nodes // max(n_obstacles, 1)))


def planned_checks(n_obstacles: int, *, per_sphere: int, max_surface_nodes: int, n_free: int,
                   k: int, max_edges: int) -> int:
    """Upper bound of the segment checks of :func:`roadmap_path` (for budgeting beforehand):
    at most ``k`` edges per node and ``max_edges`` in all, one straight line, and the
    shortcut checks of the path (capped at ``SHORTCUT_CHECKS``).
    """
    if n_obstacles == 0:
        return 0
    n = n_obstacles * nodes_per_sphere(n_obstacles, per_sphere, max_surface_nodes) + n_free + 2
    return min(n * k, max_edges) + 1 + SHORTCUT_CHECKS


def _clear(geo: SphereGeometry, a: np.ndarray, b: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """(E, 3), (E, 3) segment ends -> (E,) every sphere cleared by l_min (reach = R + l_min)."""
    w = np.stack([a, b], axis=1)
    out = np.empty(len(a), dtype=bool)
    rows = max(1, CHUNK_ELEMENTS // max(len(reach), 1))
    r2 = reach * reach
    for s0 in range(0, len(a), rows):
        g = geo.gap2(w[s0:s0 + rows], w[s0:s0 + rows, 1:] - w[s0:s0 + rows, :1])[:, 0]
        out[s0:s0 + rows] = np.all(g >= r2, axis=1)
    return out


def roadmap_path(scenario, frame: np.ndarray, half_width: float, rng: np.random.Generator, *,
                 per_sphere: int = 8, max_surface_nodes: int = 240, n_free: int = 40,
                 k: int = 10, max_edges: int = 1200, offset: float = 2.0) -> RoadmapResult:
    """Shortest start-goal path on a random roadmap (module docstring).

    Args:
        scenario: with start, goal, box, spheres and safety distance.
        frame: (3, 3) rows e1 (start->goal), e2, e3
            (:func:`~auv_planner.encoding.perpendicular_frame`).
        half_width: half the tube's width across the line, metres (the line encoding's W).
        rng: the only randomness.
        per_sphere, max_surface_nodes: nodes per sphere, and at most this many in all
            (:func:`nodes_per_sphere`).
        n_free, k, offset: free nodes, neighbours per node, metres outside the safety surface.
        max_edges: at most this many edges are checked (the shortest ones).
    """
    start = np.asarray(scenario.start, dtype=float)
    goal = np.asarray(scenario.goal, dtype=float)
    lo = np.asarray(scenario.lower, dtype=float)
    hi = np.asarray(scenario.upper, dtype=float)
    centers = np.asarray(scenario.centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(scenario.radii, dtype=float).reshape(-1)
    l_min = float(scenario.safety_distance)
    K = len(radii)
    if K == 0:
        return RoadmapResult(np.stack([start, goal]), 0)
    geo = SphereGeometry(centers, 0.5 * (lo + hi))
    reach = radii + l_min
    # nodes on the inflated spheres
    m = nodes_per_sphere(K, per_sphere, max_surface_nodes)
    u = rng.standard_normal((K, m, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    surf = (centers[:, None] + (reach + offset)[:, None, None] * u).reshape(-1, 3)
    chord = goal - start
    s = rng.random(n_free)
    uv = rng.uniform(-half_width, half_width, (n_free, 2))
    free = start + s[:, None] * chord + uv @ frame[1:]
    nodes = np.concatenate([start[None], goal[None], surf, free])
    inside = np.all((nodes >= lo) & (nodes <= hi), axis=1)
    d2 = ((nodes[:, None] - centers[None]) ** 2).sum(-1)
    ok = inside & np.all(d2 >= reach * reach, axis=1)
    ok[:2] = True
    nodes = nodes[ok]
    n = len(nodes)
    kk = min(k, n - 1)
    sq = (nodes * nodes).sum(axis=1)
    dist = np.sqrt(np.maximum(sq[:, None] + sq[None] - 2.0 * nodes @ nodes.T, 0.0))
    np.fill_diagonal(dist, np.inf)
    nbr = np.argpartition(dist, kk - 1, axis=1)[:, :kk]
    i = np.repeat(np.arange(n), kk)
    j = nbr.ravel()
    a, b = np.minimum(i, j), np.maximum(i, j)
    pairs = np.unique(np.stack([a, b], axis=1), axis=0)
    if len(pairs) > max_edges:                                 # keep the shortest edges
        pairs = pairs[np.argsort(dist[pairs[:, 0], pairs[:, 1]], kind='stable')[:max_edges]]
    pairs = np.concatenate([pairs, [[0, 1]]])                  # the straight line itself
    good = _clear(geo, nodes[pairs[:, 0]], nodes[pairs[:, 1]], reach)
    checks = len(pairs)
    e = pairs[good]
    if len(e) == 0:
        return RoadmapResult(None, checks)
    wgt = np.linalg.norm(nodes[e[:, 1]] - nodes[e[:, 0]], axis=1)
    graph = coo_matrix((wgt + 1e-9, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    dmin, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dmin[1]):
        return RoadmapResult(None, checks)
    order = [1]
    while order[-1] != 0:
        order.append(int(pred[order[-1]]))
    pts = nodes[order[::-1]]
    # greedy shortcut: from the current node, the farthest later node in sight
    out = [pts[0]]
    cur, spent = 0, 0
    while cur < len(pts) - 1:
        later = pts[cur + 1:]
        if spent + len(later) > SHORTCUT_CHECKS:
            out.extend(later)                                   # out of shortcut budget
            break
        spent += len(later)
        vis = _clear(geo, np.repeat(pts[cur][None], len(later), axis=0), later, reach)
        checks += len(later)
        nxt = cur + 1 + int(np.flatnonzero(vis).max()) if vis.any() else cur + 1
        out.append(pts[nxt])
        cur = nxt
    return RoadmapResult(np.stack(out), checks)
