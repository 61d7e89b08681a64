"""Re-planning in the lockstep: one vehicle's state machine, from its world model to its path.

The formation node (and an in-process twin) calls :class:`Replanner` at every step; every
decision depends on the step, the world model's tracks and what was received, never on wall
time, so the same seed gives the same bytes. Per vehicle, with ``B = budget / dt`` steps:

1. **Validate** (at each world-model update, step k): the rest of the own path, its nominal
   times mapped to the clock by ``t = t_k + (theta - theta_k)``, is checked against the
   confirmed tracks (:func:`auv_planner.replan.remaining_path_blocked`, space-time, within
   ``horizon``). Blocked: the vehicle decides to re-plan at k.
2. **Re-plan** (at k, aboard): from the path's point at ``theta_from = theta_k + B dt
   theta_dot_max + blend_time`` (rounded to the packet's 0.01 s), which the reference cannot
   reach, corner blend included, before step k + B; to the path's point at ``theta_to`` (past
   the blocking track by its reach, or the goal); seeded ``(seed, vehicle, k)``. The
   leader plans for the fleet: a candidate counts as clear only when its translates by the
   other paths' offsets at ``theta_from`` (where the followers will fly its detour) clear
   too, so a follower does not find its translate blocked and leave its slot; only when no
   such detour is found does it plan for itself alone.
3. **Switch** (at k + B): the leader numbers its detour ``seq = version + 1`` (mod 16),
   encodes it, and it and every node apply the *decoded* detour to every path they hold (own
   and neighbours'): before ``theta_from`` nothing changes, after ``theta_to`` every time is
   shifted by the detour's ``extra``, so one theta still means one formation slot on every
   path. A follower's own re-plan changes its own path only, with its via times rescaled so
   that it rejoins at ``theta_to`` (``extra`` 0): its theta stays the fleet's; it is planned
   to stay near the follower's slot on the fleet's path (``keep_weight`` of
   :class:`auv_planner.replan.ReplanConfig`), so the formation bends rather than breaks.
4. **No path** (the planner found none): the vehicle holds from k + B (station keeping,
   reported in its state packet), says so, and validates again at the next update: the path
   clear, it goes on; still blocked, it re-plans.
5. **Tell** (the leader's detours): a vehicle carries the version it flies (the seq of the
   last leader detour applied, 0 before any) in the high nibble of its state packet's flags,
   and repeats its last detour in every frame until each neighbour reports that version; a
   follower applies a detour numbered one past its version from any neighbour, whoever
   relayed it, and drops the own re-plans it was flying (the fleet's path wins; it validates
   again at its next update).

The reactive layer (:func:`react`) runs at every step on the reference the consensus
produced. Pure: numpy and the planner's pure modules, no rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auv_common.detour import DETOUR, Detour, apply_detour, decode_detour, encode_detour
from auv_common.errors import InputError
from auv_common.reference import Reference
from auv_common.replanspec import ReplanSpec
from auv_formation import packets as pk
from auv_formation.packets import PATH_CHANGE
from auv_formation.ranging import NAVIGATION
from auv_formation.reactive import AvoidParams, avoid, needs_reaction
from auv_formation.smoothing import SmoothPath
from auv_formation.world_model import track_body
from auv_planner.replan import ReplanConfig, Tracks, remaining_path_blocked, replan_path
from auv_planner.scenario import Scenario

#: Samples of a follower's slot over a re-plan's stretch that its own detour keeps near.
KEEP_SAMPLES = 12
#: Flags of the state packet: the high nibble carries the path version (0: never re-planned).
VERSION_SHIFT = 4
VERSION_MASK = 0x0F


def version_of(flags: int) -> int:
    """The path version a state packet's ``flags`` carry (its high nibble)."""
    return (int(flags) >> VERSION_SHIFT) & VERSION_MASK


def version_flags(version: int) -> int:
    """The flag bits of path ``version`` (0 for version 0: the bytes of a fleet that never
    re-planned stay as they were)."""
    return (int(version) & VERSION_MASK) << VERSION_SHIFT


@dataclass(frozen=True)
class ReplannerConfig:
    """What one vehicle's re-planner needs to know, fixed for the run.

    Attributes
    ----------
    index : int
        The vehicle's fleet index (0: the leader, whose detours the fleet flies).
    neighbours : tuple of int
        Fleet indices it hears and tells.
    spec : ReplanSpec
        The mission's ``replan:`` and ``reactive:`` settings.
    dt : float
        Lockstep step [s].
    seed : int
        The mission seed, >= 0: every re-plan draws from (seed, index, decision step).
    scenario : Scenario
        The chart the re-plans avoid besides the tracks: bounds, static spheres [m] and
        ``safety_distance`` (l_min, m).
    theta_dot_max : float
        The consensus's bound on d theta / dt.
    blend_time, min_blend : float
        Largest and smallest corner blend half-width [s] of the smoothed path.
    latency_s : float
        The channel's latency [s] (:meth:`ReplanSpec.reaction_time`).
    search : ReplanConfig
        The onboard planner's search.
    """

    index: int
    neighbours: tuple[int, ...]
    spec: ReplanSpec
    dt: float
    seed: int
    scenario: Any
    theta_dot_max: float
    blend_time: float
    min_blend: float
    latency_s: float = 0.0
    search: ReplanConfig = field(default_factory=ReplanConfig)

    @property
    def budget_steps(self) -> int:
        """B, steps from a decision to its switch."""
        return self.spec.budget_steps(self.dt)

    @property
    def l_min(self) -> float:
        """The safety distance [m]."""
        return float(self.scenario.safety_distance)


@dataclass(frozen=True)
class Event:
    """One entry of ``replan/events``.

    Attributes
    ----------
    step : int
        The lockstep step it happened at.
    what : str
        ``decided``, ``switched``, ``no-path``, ``cleared``, ``applied``, ``dropped``,
        ``react`` or ``hand-back``.
    reason : str
        Why, in words (the blocking track and when, the planner's outcome, ...).
    version : int
        The path version flown after it.
    detour : Detour or None
        The detour concerned, if any.
    cpu_s : float
        CPU time of a re-plan [s] (0 otherwise): for the summary, never a recorded topic.
    """

    step: int
    what: str
    reason: str
    version: int
    detour: Detour | None = None
    cpu_s: float = 0.0


@dataclass(frozen=True, eq=False)
class Pending:
    """A re-plan decided at ``decided`` whose outcome is flown from ``switch``."""

    decided: int
    switch: int
    found: bool
    detour: Detour | None
    reason: str
    cpu_s: float


@dataclass(frozen=True, eq=False)
class StepDecision:
    """What :meth:`Replanner.step` decided at one step.

    Attributes
    ----------
    paths : dict of int to SmoothPath, or None
        The new paths (own and neighbours') when they changed at this step, else None.
    holding : bool
        Whether the vehicle holds at this step (no path found).
    events : list of Event
        What happened.
    """

    paths: dict[int, SmoothPath] | None
    holding: bool
    events: list[Event]


def spliced(path: SmoothPath, detour: Detour, *, blend_time: float, min_blend: float,
            margin: float) -> SmoothPath:
    """``path`` with ``detour`` spliced in (:func:`auv_common.detour.apply_detour`).

    The old vertices keep their blend half-widths (their velocity jumps are unchanged: the
    splice cuts their segments on the same lines), so the curve before ``theta_from`` less the
    new corner's half-width is exactly as before. A new vertex gets the smallest of
    ``blend_time``, its two segments' durations and ``3 margin / |dv|`` (its blend then
    departs from the corner by at most margin / 2 [m]), at least ``min_blend`` [s].

    Raises
    ------
    InputError
        When the detour's stretch is not within the path.
    """
    t = path.times
    before, after = t < detour.theta_from, t > detour.theta_to
    points, times = apply_detour(path.points, path.times, detour)
    n_new = len(times) - int(before.sum()) - int(after.sum())
    lo = int(before.sum())
    v = np.diff(points, axis=0) / np.diff(times)[:, None]
    v_ext = np.vstack([np.zeros((1, 3)), v, np.zeros((1, 3))])
    dv = np.linalg.norm(np.diff(v_ext, axis=0), axis=1)
    seg = np.diff(times)
    widths = np.concatenate([path.half_widths[before], np.zeros(n_new),
                             path.half_widths[after]])
    for i in range(lo, lo + n_new):
        h = blend_time
        if i > 0:
            h = min(h, seg[i - 1])
        if i < len(seg):
            h = min(h, seg[i])
        if dv[i] > 0:
            h = min(h, 3.0 * margin / dv[i])
        widths[i] = max(h, min_blend)
    return SmoothPath(points, times, widths)


def onboard_chart(lower, upper, l_min: float, centers, radii) -> Scenario:
    """The chart the onboard planner avoids: the box ``lower``..``upper`` [m], the static
    spheres ``centers`` (K, 3) and ``radii`` (K,) [m] and the safety distance ``l_min`` [m]."""
    return Scenario('onboard', np.asarray(lower, dtype=float).reshape(3),
                    np.asarray(upper, dtype=float).reshape(3), float(l_min),
                    np.asarray(centers, dtype=float).reshape(-1, 3),
                    np.asarray(radii, dtype=float).reshape(-1))


#: How far the onboard planner's box reaches past the paths without the mission's bounds [m].
BOUNDS_MARGIN = 200.0


def replanner_config(settings, replan, centers, radii, path_points,
                     latency_s: float) -> ReplannerConfig:
    """The re-planner of a formation node or of its twin.

    Parameters
    ----------
    settings : auv_formation.config.FormationSettings
        The node's formation settings.
    replan : auv_formation.config.ReplanSettings
        Its re-planning settings (bounds None: the paths' box grown by
        :data:`BOUNDS_MARGIN`, no higher than the surface).
    centers, radii : array_like
        The chart's static spheres, (K, 3) and (K,) [m].
    path_points : sequence of numpy.ndarray
        Every path's (N, 3) points [m], for the box without bounds.
    latency_s : float
        The channel's latency [s].

    Returns
    -------
    ReplannerConfig
    """
    s = settings
    if replan.bounds is not None:
        lower, upper = np.array(replan.bounds[:3]), np.array(replan.bounds[3:])
    else:
        pts = np.concatenate(list(path_points))
        lower = pts.min(axis=0) - BOUNDS_MARGIN
        lower[2] = min(0.0, float(pts[:, 2].min()))
        upper = pts.max(axis=0) + BOUNDS_MARGIN
    return ReplannerConfig(s.index, s.neighbours, replan.spec, s.dt, replan.seed,
                           onboard_chart(lower, upper, s.safety_distance, centers, radii),
                           s.consensus.theta_dot_max, s.blend_time, s.min_blend, latency_s)


def onboard_frame(k: int, t: float, state: pk.Packet, budget: int, *, model=None,
                  replanner: Replanner | None = None, navigation=None) -> tuple[bytes, int]:
    """The frame a formation node (or its twin) sends at step k, time ``t`` [s].

    The state packet, then the detour still to be confirmed, the navigation packet body
    ``navigation`` (sigma x, y, z [m]; None: none) and the world model's confirmed own tracks
    that fit within ``budget`` bytes (those sent are marked so on ``model``). Returns the
    frame and how many offered packets wait for a later one.
    """
    first = ([(PATH_CHANGE, DETOUR.unpack(b)) for b in replanner.to_send()]
             if replanner is not None else [])
    if navigation is not None:
        first.append((NAVIGATION, tuple(navigation)))
    offered = model.shareable(t) if model is not None else []
    if not first and not offered:
        return pk.encode(state), 0
    filled = pk.fill_frame(state, first + [(pk.TRACK, track_body(tr)) for tr in offered],
                           budget)
    n = len(first)
    if model is not None:
        model.mark_sent([offered[i - n].track_id for i in filled.sent if i >= n], k)
    return filled.data, filled.overflow


def path_tracks(t: float, tracks: Iterable) -> Tracks:
    """The confirmed tracks of a world model at ``t`` [s] as :class:`Tracks`."""
    return Tracks.of(t, [tr for tr in tracks if tr.confirmed])


class Replanner:
    """One vehicle's re-planning state (module docstring).

    Parameters
    ----------
    config : ReplannerConfig
        The fixed settings.
    paths : dict of int to SmoothPath
        The smoothed paths it holds at the start: its own and its neighbours'.
    """

    def __init__(self, config: ReplannerConfig, paths: Mapping[int, SmoothPath]):
        self.config = config
        self.fleet: dict[int, SmoothPath] = dict(paths)      # translates + leader's detours
        self.own: SmoothPath = self.fleet[config.index]       # + own re-plans (followers)
        self.version = 0
        self.pending: Pending | None = None
        self.holding = False
        self.last_body: bytes | None = None                  # the detour last applied
        self.heard_versions: dict[int, int] = {n: 0 for n in config.neighbours}
        self._inbox: dict[int, Detour] = {}                  # seq -> detour received

    @property
    def leader(self) -> bool:
        """True for the fleet's leader (index 0), whose detours the fleet flies."""
        return self.config.index == 0

    def paths(self) -> dict[int, SmoothPath]:
        """The paths to fly and to place the neighbours on: the own path, the others'."""
        out = dict(self.fleet)
        out[self.config.index] = self.own
        return out

    # ----------------------------------------------------------------- the channel

    def hear(self, sender: int, flags: int, bodies: Iterable[bytes]) -> list[str]:
        """Take a neighbour's state flags and the path-change bodies of its frame.

        Returns
        -------
        list of str
            Why each body that is not a detour of this fleet was dropped (empty when all were
            usable): not a detour (:func:`auv_common.detour.decode_detour`), or one whose
            stretch is not within the path.
        """
        if sender in self.heard_versions:
            self.heard_versions[sender] = version_of(flags)
        problems = []
        for body in bodies:
            problem = self.problem(body)
            if problem:
                problems.append(problem)
                continue
            d = decode_detour(body)
            if d.seq == (self.version + 1) & VERSION_MASK:
                self._inbox[d.seq] = d
        return problems

    def problem(self, body: bytes) -> str:
        """Why a path-change body is not a detour of this fleet's path ('' when it is): not a
        detour (:func:`auv_common.detour.decode_detour`), or one whose stretch is not within
        the path."""
        try:
            d = decode_detour(body)
        except InputError as exc:
            return str(exc)
        base = self.fleet[self.config.index]
        if not (base.times[0] <= d.theta_from and d.theta_to <= base.times[-1]):
            return (f'detour {d.seq}: stretch {d.theta_from:g}..{d.theta_to:g} s not within '
                    f'the path')
        return ''

    def to_send(self) -> list[bytes]:
        """The path-change bodies for this step's frame: the last detour applied, while a
        neighbour still reports another version."""
        if self.last_body is None:
            return []
        if all(v == self.version for v in self.heard_versions.values()):
            return []
        return [self.last_body]

    # ----------------------------------------------------------------- the step

    def step(self, k: int, theta: float, tracks: Tracks | None) -> StepDecision:
        """Step ``k`` at ``theta`` [s] (before the consensus advances it), with the world
        model's confirmed tracks when this is a world-model update (None otherwise).

        Returns
        -------
        StepDecision
            New paths when they changed, the hold, the events.
        """
        events: list[Event] = []
        changed = False
        d = self._inbox.pop((self.version + 1) & VERSION_MASK, None)
        self._inbox.clear()
        if d is not None and not self.leader:
            changed = self._apply_fleet(d)
            late = theta + self.config.blend_time > d.theta_from
            events.append(Event(k, 'applied', 'late: the reference is already near the '
                                'splice' if late else 'received', self.version, d))
            if self.pending is not None:
                self.pending = None                     # the fleet's path wins
            self.holding = False
        p = self.pending
        if p is not None and k >= p.switch:
            self.pending = None
            if p.found and p.detour is not None and self._switch(p.detour):
                changed = True
                flown = decode_detour(self.last_body) if self.leader and self.last_body \
                    else p.detour
                events.append(Event(k, 'switched', p.reason, self.version, flown, p.cpu_s))
                self.holding = False
            else:
                self.holding = True
                events.append(Event(k, 'no-path', p.reason + ': holding, trying again at the '
                                    'next update', self.version, None, p.cpu_s))
        if tracks is not None and self.pending is None and self.config.spec.replan_enabled:
            events += self._validate(k, theta, tracks)
        return StepDecision(self.paths() if changed else None, self.holding, events)

    def _validate(self, k: int, theta: float, tracks: Tracks) -> list[Event]:
        cfg = self.config
        t = k * cfg.dt
        own = self.own
        clock = own.times - theta + t
        if clock[-1] <= t:
            return []
        b = remaining_path_blocked(own.points, clock, t, tracks, cfg.l_min,
                                   horizon=cfg.spec.horizon_s)
        if b is None:
            if self.holding:
                self.holding = False
                return [Event(k, 'cleared', 'the path is clear again', self.version)]
            return []
        block_theta = b.time - t + theta
        why = (f'track {b.track} blocks the path at t={b.time:.2f} s '
               f'(theta {block_theta:.2f} s)')
        return [self._decide(k, theta, tracks, b.track, block_theta, why)]

    def _decide(self, k: int, theta: float, tracks: Tracks, track: int, block_theta: float,
                why: str) -> Event:
        cfg = self.config
        B = cfg.budget_steps
        own = self.own
        t_end = float(own.times[-1])
        theta_from = round((theta + B * cfg.dt * cfg.theta_dot_max + cfg.blend_time) * 100.0
                           ) / 100.0
        speed = max(float(np.linalg.norm(own.evaluate(theta_from).d1)), 0.1)
        reach = float(tracks.radii[track]) + cfg.l_min + cfg.search.margin
        theta_to = min(round((block_theta + 2.0 * reach / speed + cfg.blend_time) * 100.0)
                       / 100.0, t_end)
        found, detour, reason, cpu = False, None, why, 0.0
        if theta_from < max(0.0, float(own.times[0])) or theta_to - theta_from < 0.02:
            reason = why + '; no room for a detour before the goal'
        else:
            start = np.asarray(own.evaluate(theta_from).position)
            goal = np.asarray(own.evaluate(theta_to).position)
            offset = k * cfg.dt - theta                 # path time -> clock
            warm_t = np.linspace(theta_from, theta_to, 8)
            warm = np.array([own.evaluate(x).position for x in warm_t])
            seed = (cfg.seed, cfg.index, k)
            shifts = self._translates(theta_from) if self.leader else None
            # a follower's own detour stays near its slot on the fleet's path
            slot = None if self.leader else np.array(
                [self.fleet[cfg.index].evaluate(x).position
                 for x in np.linspace(theta_from, theta_to, KEEP_SAMPLES)])
            plan = replan_path(cfg.scenario, start, theta_from + offset, goal, tracks,
                               seed=seed, speed=speed, warm=warm, config=cfg.search,
                               translates=shifts, anchor=slot)
            cpu = plan.cpu_s
            if not plan.found and shifts is not None:   # none the fleet can fly: the leader's
                plan = replan_path(cfg.scenario, start, theta_from + offset, goal, tracks,
                                   seed=seed, speed=speed, warm=warm, config=cfg.search)
                cpu += plan.cpu_s                        # own (a blocked follower re-plans)
            times = plan.times - offset
            if plan.found:
                if not self.leader:                     # rejoin on time: theta stays the fleet's
                    scale = (theta_to - theta_from) / (times[-1] - theta_from)
                    times = theta_from + (times - theta_from) * scale
                try:
                    draft = Detour(0, theta_from, theta_to, float(times[-1]),
                                   plan.points[1:-1] - plan.points[0], times[1:-1])
                    detour = decode_detour(encode_detour(draft))
                    found = True
                    reason = why + f'; a detour clears by {plan.clearance:.2f} m'
                except InputError as exc:
                    reason = why + f'; the detour does not fit the packet ({exc})'
            else:
                reason = why + f'; no path found (clearance {plan.clearance:.2f} m)'
        self.pending = Pending(k, k + B, found, detour, reason, cpu)
        return Event(k, 'decided', reason, self.version, detour, cpu)

    def _translates(self, theta: float) -> np.ndarray | None:
        """(F, 3) offsets [m] at ``theta`` of the other paths held from the own: where the
        vehicles that fly a leader's detour translated fly it (None: no other path)."""
        here = np.asarray(self.own.evaluate(theta).position)
        out = [np.asarray(p.evaluate(theta).position) - here
               for i, p in sorted(self.fleet.items()) if i != self.config.index]
        return np.array(out) if out else None

    def _switch(self, detour: Detour) -> bool:
        if self.leader:
            seq = (self.version + 1) & VERSION_MASK
            numbered = Detour(seq, detour.theta_from, detour.theta_to, detour.rejoin,
                              detour.offsets, detour.via_times)
            return self._apply_fleet(decode_detour(encode_detour(numbered)))
        try:
            self.own = self._splice(self.own, detour)
        except InputError:
            return False
        return True

    def _apply_fleet(self, detour: Detour) -> bool:
        """Apply a leader's detour to every path held; the own re-plans are dropped."""
        try:
            fleet = {i: self._splice(p, detour) for i, p in self.fleet.items()}
        except InputError:
            return False
        self.fleet = fleet
        self.own = fleet[self.config.index]
        self.version = detour.seq
        self.last_body = encode_detour(detour)
        return True

    def _splice(self, path: SmoothPath, detour: Detour) -> SmoothPath:
        cfg = self.config
        return spliced(path, detour, blend_time=cfg.blend_time, min_blend=cfg.min_blend,
                       margin=cfg.search.blend_margin)


# --------------------------------------------------------------------------- reactive layer


@dataclass(frozen=True, eq=False)
class Reaction:
    """The reactive layer's word on one step.

    Attributes
    ----------
    active : bool
        Whether it overrides the reference at this step.
    reference : Reference
        The reference to publish (the consensus's own when not active).
    free : bool
        The chosen velocity is outside every collision cone (True when not active).
    """

    active: bool
    reference: Reference
    free: bool


def react(position, reference: Reference, tangent, centers, velocities, radii, *,
          spec: ReplanSpec, l_min: float, latency_s: float, dt: float) -> Reaction:
    """Steer clear of a close, fast encounter, or leave the reference as it is.

    The layer acts when following the path's tangent ``tangent`` [m/s] (d position / d theta)
    from the vehicle's ``position`` or from the reference's position meets a track sooner
    than :meth:`ReplanSpec.reaction_time` (:func:`auv_formation.reactive.needs_reaction`).
    It then replaces the reference by the velocity :func:`auv_formation.reactive.avoid`
    chooses, placed one step ahead of the vehicle (position + v dt), with no acceleration and
    the heading of that velocity. Theta is left to the consensus: the hand-back, the first
    step the layer does not act, is to the path at the fleet's current theta, and the lag
    the swerve cost is in the progress the vehicle reports, so its neighbours wait for it.

    Returns
    -------
    Reaction
        Whether it acts, the reference to publish, and whether the choice is free.
    """
    c = np.asarray(centers, dtype=float).reshape(-1, 3)
    if not spec.reactive_enabled or not len(c):
        return Reaction(False, reference, True)
    v_t = np.asarray(tangent, dtype=float).reshape(3)
    threshold = spec.reaction_time(latency_s)
    ref_pos = np.asarray(reference.pose[:3], dtype=float)
    pos = np.asarray(position, dtype=float).reshape(3)
    hit = (needs_reaction(pos, v_t, c, velocities, radii, l_min, threshold,
                          margin=spec.margin_m).any()
           or needs_reaction(ref_pos, v_t, c, velocities, radii, l_min, threshold,
                             margin=spec.margin_m).any())
    if not hit:
        return Reaction(False, reference, True)
    choice = avoid(pos, reference.velocity[:3], c, velocities, radii, l_min,
                   AvoidParams.from_spec(spec))
    v = choice.velocity
    yaw = reference.pose[3]
    if math.hypot(v[0], v[1]) > 1e-3:              # keep the yaw continuous with the path's
        yaw = yaw + math.remainder(math.atan2(v[1], v[0]) - yaw, 2.0 * math.pi)
    p = pos + v * dt
    ref = Reference((float(p[0]), float(p[1]), float(p[2]), yaw),
                    (float(v[0]), float(v[1]), float(v[2]), 0.0), (0.0, 0.0, 0.0, 0.0))
    return Reaction(True, ref, choice.free)
