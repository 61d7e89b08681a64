"""Paths for a whole fleet: the leader's optimised path, and each follower's path to its slot.

The paper plans "for multiple AUVs in formation" without saying how followers get their paths.
We build them so that, once formed, the fleet flies the leader's path rigidly translated:

- the leader's path is planned from its start to the goal;
- a follower whose start is its slot at the leader's start (same source) flies the leader's path
  translated by its offset, when that translate keeps the safety distance; otherwise it gets a
  path of its own to its goal slot;
- a follower with its own source flies an *approach leg*, planned by the same optimiser, from
  its start to a rendezvous point R on the translated leader path, then the translate from R on.
  R is the point of the translate nearest to the follower's start (with a small preference for
  meeting earlier), among those the follower can reach by the time the leader passes the
  matching point at no more than ``max_speed_ratio`` times the nominal speed. A follower ahead
  of the leader thus idles towards the leader's path and waits; one behind it catches up.

Every leg is planned with ``margin`` metres added to l_min, room for the formation layer's corner
smoothing and for tracking error, and the leader's with the largest offset added as well, so that
every translate of its path keeps l_min + margin too. Where a start or goal sits closer to an
obstacle than that, the inflation shrinks to what it allows.

Every path carries a timing law: the *nominal time* at each waypoint, seconds from the mission
start. A segment takes its length over the nominal speed, or its depth change over
``max_vertical_speed`` when that is longer: the vehicle dives and climbs with its heave force
only (no pitch in this model), so a steep segment is flown slower rather than behind its
reference. A translated stretch shares the leader's times; an approach leg is timed the same
way, stretched so that it ends at R when the leader passes the matching point. The formation
layer synchronises the vehicles on this nominal time (θ of eq. 40).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from auv_planner.cost import clearance
from auv_planner.errors import PlannerError, ScenarioError
from auv_planner.mission import Mission
from auv_planner.planner import PlanResult
from auv_planner.scenario import Scenario

#: ``plan_leg(scenario_with_start_and_goal, rng) -> result`` with ``.waypoints (M, 3)`` and
#: ``.feasible``: the single-vehicle planner, injected so this module stays optimiser-agnostic.
PlanLeg = Callable[[Scenario, np.random.Generator], 'PlanResult']


class FleetPlanError(PlannerError):
    """No collision-free path could be found for one of the vehicles."""


@dataclass(frozen=True, eq=False)
class VehiclePath:
    """One vehicle's planned path with its timing law.

    Attributes:
        name: vehicle (namespace) name.
        points: (M, 3) waypoints in map_ned, metres, from the start to the goal slot.
        times: (M,) nominal time at each waypoint, seconds, non-decreasing, times[0] = 0.
        join_index: index of the first waypoint of the translated leader path (0 for the leader
            and same-source followers), or -1 when the vehicle flies a path of its own.
    """

    name: str
    points: np.ndarray
    times: np.ndarray
    join_index: int

    @property
    def length(self) -> float:
        """Total length of the polyline, metres."""
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())

    @property
    def join_time(self) -> float:
        """Nominal time from which the vehicle is in formation (inf if it never joins)."""
        return float(self.times[self.join_index]) if self.join_index >= 0 else float('inf')


@dataclass(frozen=True, eq=False)
class FleetPlan:
    """Every vehicle's path, leader first, and the wall time the fleet planner took.

    Attributes
    ----------
    paths : tuple of VehiclePath
        One per vehicle, in the mission's vehicle order.
    time_s : float
        Wall-clock seconds spent planning all of them.
    """
    paths: tuple[VehiclePath, ...]
    time_s: float

    def by_name(self, name: str) -> VehiclePath:
        """The path of vehicle ``name``; StopIteration if the plan has none."""
        return next(p for p in self.paths if p.name == name)


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """(M,) cumulative arc length of a (M, 3) polyline, metres, starting at 0."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def timing(points: np.ndarray, speed: float, max_vertical_speed: float) -> np.ndarray:
    """(M,) nominal times of a (M, 3) polyline: each segment at ``speed`` m/s, slower where
    its depth rate would pass ``max_vertical_speed`` m/s; times[0] = 0."""
    d = np.diff(points, axis=0)
    dt = np.maximum(np.linalg.norm(d, axis=1) / speed, np.abs(d[:, 2]) / max_vertical_speed)
    return np.concatenate([[0.0], np.cumsum(dt)])


def polyline_clearance(points: np.ndarray, scenario: Scenario) -> float:
    """Smallest distance from any segment of a (M, 3) polyline to any obstacle surface, metres."""
    return float(clearance(np.asarray(points)[None], scenario.centers, scenario.radii)[0])


def inflated(scenario: Scenario, extra: float, *points) -> Scenario:
    """``scenario`` with l_min raised by up to ``extra`` m, as far as ``points`` stay clear."""
    if scenario.n_obstacles == 0 or extra <= 0:
        return scenario
    room = min(float(scenario.clearance(np.asarray(p, dtype=float))) for p in points)
    extra = min(extra, room - scenario.safety_distance - 1e-6)
    return replace(scenario, safety_distance=scenario.safety_distance + max(extra, 0.0))


def _in_bounds(points: np.ndarray, scenario: Scenario) -> bool:
    return bool(np.all(points >= scenario.lower) and np.all(points <= scenario.upper))


def _usable(points: np.ndarray, scenario: Scenario) -> bool:
    return (_in_bounds(points, scenario)
            and polyline_clearance(points, scenario) >= scenario.safety_distance)


def _leg(plan_leg: PlanLeg, scenario: Scenario, start, goal, rng, what: str) -> np.ndarray:
    try:
        sc = scenario.with_endpoints(start, goal)
    except ScenarioError as exc:
        raise FleetPlanError(f'{what}: {exc}') from None
    result = plan_leg(sc, rng)
    if not result.feasible:
        raise FleetPlanError(f'{what}: no collision-free path found')
    return np.asarray(result.waypoints, dtype=float)


def _point_at(points: np.ndarray, s: np.ndarray, u: float) -> tuple[np.ndarray, int]:
    """Point at arc length u of a polyline with arc lengths s, and the segment index it is on."""
    i = int(np.clip(np.searchsorted(s, u, side='right') - 1, 0, len(s) - 2))
    f = (u - s[i]) / max(s[i + 1] - s[i], 1e-12)
    return points[i] + f * (points[i + 1] - points[i]), i


def plan_fleet(mission: Mission, plan_leg: PlanLeg, rng: np.random.Generator, *,
               margin: float = 3.0, max_speed_ratio: float = 1.2,
               max_vertical_speed: float = 0.8, candidate_step: float = 10.0,
               max_legs: int = 8) -> FleetPlan:
    """Plan every vehicle's path of ``mission`` (module docstring); raise FleetPlanError if stuck.

    Args:
        plan_leg: the single-vehicle planner (see :data:`PlanLeg`).
        rng: the one generator every leg draws from, in fleet order (reproducible for a seed).
        margin: metres added to l_min for every leg (module docstring).
        max_speed_ratio: how much faster than nominal a follower may fly its approach leg.
        candidate_step: spacing of candidate rendezvous points along the leader path, metres.
        max_vertical_speed: fastest nominal dive or climb, m/s (below the 1.09 m/s the vehicle's
            800 N of heave thrust reach, leaving room to correct errors).
        max_legs: how many rendezvous candidates to try per follower before giving up on one.
    """
    t0 = time.perf_counter()
    l_min = mission.scenario.safety_distance
    speed = mission.formation.speed
    leader = mission.vehicles[0]
    spread = max(float(np.linalg.norm(v.offset)) for v in mission.vehicles)
    # Try the full inflation first; a field too tight for it gets less rather than no path.
    lpts = None
    for extra in (margin + spread, margin, 0.0):
        lsc = inflated(mission.scenario, extra, leader.start, mission.goal)
        try:
            lpts = _leg(plan_leg, lsc, leader.start, mission.goal, rng, f'{leader.name} (leader)')
            break
        except FleetPlanError:
            if extra == 0.0:
                raise
    sc = inflated(mission.scenario, margin, *[v.start for v in mission.vehicles],
                  *[mission.goal_of(k) for k in range(len(mission.vehicles))])
    assert lpts is not None                   # the last attempt raises when it fails
    ls = arc_lengths(lpts)
    ltimes = timing(lpts, speed, max_vertical_speed)
    paths = [VehiclePath(leader.name, lpts, ltimes, 0)]

    for k, veh in enumerate(mission.vehicles[1:], start=1):
        offset = np.array(veh.offset)
        start = np.array(veh.start)
        shifted = lpts + offset
        translate_ok = _usable(shifted, sc)
        if np.linalg.norm(start - shifted[0]) < 1.0 and translate_ok:
            pts = shifted.copy()
            pts[0] = start
            paths.append(VehiclePath(veh.name, pts, ltimes.copy(), 0))
            continue
        joined = _join(veh.name, start, shifted, ls, ltimes, sc, plan_leg, rng, speed,
                       max_speed_ratio, max_vertical_speed, candidate_step,
                       max_legs) if translate_ok else None
        if joined is None:
            # No usable rendezvous: a path of its own, timed to arrive with the leader.
            own_sc = sc if sc.safety_distance > l_min else mission.scenario
            own = _leg(plan_leg, own_sc, start, mission.goal_of(k), rng, f'{veh.name} (own path)')
            s = timing(own, speed, max_vertical_speed)
            fastest = timing(own, max_speed_ratio * speed, max_vertical_speed)[-1]
            duration = max(ltimes[-1], fastest)
            joined = VehiclePath(veh.name, own, s / max(s[-1], 1e-9) * duration, -1)
        paths.append(joined)
    return FleetPlan(tuple(paths), time.perf_counter() - t0)


def _join(name, start, shifted, ls, ltimes, sc, plan_leg, rng, speed, max_speed_ratio,
          max_vertical_speed, candidate_step, max_legs) -> VehiclePath | None:
    """Approach leg to the translated leader path, then the translate (module docstring)."""
    # Candidates along the translate; never the very end, so the fleet flies some of it formed.
    us = np.arange(candidate_step, ls[-1] - candidate_step, candidate_step)
    pts_u = np.array([_point_at(shifted, ls, u)[0] for u in us]).reshape(-1, 3)
    direct = np.linalg.norm(pts_u - start, axis=1)
    t_u = np.interp(us, ls, ltimes)  # when the leader passes each candidate's matching point
    reachable = ((direct <= max_speed_ratio * speed * t_u)
                 & (np.abs(pts_u[:, 2] - start[2]) <= max_vertical_speed * t_u))
    clear = sc.clearance(pts_u) >= sc.safety_distance if sc.n_obstacles else np.ones_like(us, bool)
    # Nearest reachable point of the translate, meeting a little earlier where it costs little.
    order = [i for i in np.argsort(direct + 0.25 * us) if reachable[i] and clear[i]]
    for i in order[:max_legs]:
        u = us[i]
        R, seg = _point_at(shifted, ls, u)
        try:
            approach = _leg(plan_leg, sc, start, R, rng, f'{name} (approach)')
        except FleetPlanError:
            continue
        t_join = float(t_u[i])
        if timing(approach, max_speed_ratio * speed, max_vertical_speed)[-1] > t_join:
            continue  # not reachable in time even at the fastest allowed pace
        sa = timing(approach, speed, max_vertical_speed)
        tail = seg + 1
        if np.linalg.norm(shifted[tail] - R) < 1e-6:
            tail += 1  # R is a vertex already
        rest = np.vstack([R, shifted[tail:]])
        rest_times = np.concatenate([[t_join], ltimes[tail:]])
        pts = np.vstack([approach[:-1], rest])
        times = np.concatenate([sa[:-1] / max(sa[-1], 1e-9) * t_join, rest_times])
        return VehiclePath(name, pts, times, len(approach) - 1)
    return None
