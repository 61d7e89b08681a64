"""What a flown mission amounts to: the summary ``auv-mission`` prints (text or JSON).

Built from the monitor's time series with :mod:`auv_viz.metrics`, so the launcher, the
benchmarks and the plots report the same numbers. Clearance is measured against the true world
(``Mission.world``) at each step's time, moving and pop-up obstacles included, and so are the
encounters (:func:`encounters`, after MOOS-IvP's uFldCollisionDetect, scaled to the hull).
"""

from __future__ import annotations

import math
import signal
from dataclasses import asdict, dataclass, field
from enum import Enum

import numpy as np

from auv_common.lockstep import CHANNEL, Lost
from auv_common.world import World
from auv_planner.mission import Mission
from auv_viz import metrics, navmetrics

#: Hull length [m] (Table 2): closer than this to an obstacle's surface is a near miss.
HULL_LENGTH_M = 4.215
#: Closer than this to an obstacle's surface [m] is an encounter (uFldCollisionDetect's
#: encounter range, for vehicles of a few metres).
ENCOUNTER_RANGE_M = 20.0
#: The bands of :func:`encounters`, widest first: name and the clearance below which it holds
#: [m].
BANDS = (('encounter', ENCOUNTER_RANGE_M), ('near_miss', HULL_LENGTH_M), ('collision', 0.0))


class Outcome(Enum):
    """How a mission run ended."""
    COMPLETED = 'completed'          # every vehicle at its goal slot
    DEGRADED = 'degraded'            # vehicles were lost; the survivors are at their slots
    PARTIAL = 'partial'              # stopped at --until, nothing failed before
    FAILED = 'failed'
    INTERRUPTED = 'interrupted'      # SIGINT or SIGTERM

    @property
    def exit_code(self) -> int:
        """``auv-mission``'s exit status for this outcome (0, 1, 3, or 130 for a signal:
        :attr:`MissionSummary.exit_code` knows which signal, 143 for SIGTERM)."""
        return {Outcome.COMPLETED: 0, Outcome.DEGRADED: 3, Outcome.PARTIAL: 0,
                Outcome.FAILED: 1, Outcome.INTERRUPTED: 130}[self]


@dataclass
class VehicleSummary:
    """One vehicle's figures in a :class:`MissionSummary`.

    Lengths and errors in metres, times in seconds of simulated time; ``final_error_m`` is the
    distance from its last known position to its goal slot, ``arrival_time_s`` the first time it
    was within the goal tolerance of it (NaN if never).
    """
    name: str
    path_length_planned_m: float
    path_length_flown_m: float
    rms_tracking_error_m: float
    final_error_m: float
    arrival_time_s: float
    # with a navigation filter: what the vehicle believed against the truth
    # (auv_viz.navmetrics: error_rms_m, error_max_m, final_error_m, distance_m,
    # drift_percent, consistency, nees), its believed distance to its slot at the end and its
    # heading error (heading_error_rms_deg, heading_error_max_deg) and the share of steps the
    # true heading lies within 3 sigma of the believed one (heading_consistency); None while
    # navigation is the truth
    navigation: dict | None = None


@dataclass
class MissionSummary:
    """What a flown mission amounts to: what ``auv-mission`` prints and writes as JSON.

    Fields ending in ``_m`` are metres, in ``_s`` seconds (simulated, except ``wall_time_s``).
    Formation errors count from ``counted_from_s`` (the first fault, or the formation settled)
    to the leader's arrival; ``sync_error_rms_s`` is the RMS spread of theta across vehicles.
    """
    mission: str
    seed: int
    dropout: float
    outcome: Outcome
    reason: str
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    steps: int
    formation_error_rms_m: float
    formation_error_max_m: float
    formed_at_s: float
    counted_from_s: float            # the formation error counts from here (formed, or fault)
    sync_error_rms_s: float
    arrival_spread_s: float
    min_separation_m: float
    min_clearance_m: float
    safety_distance_m: float
    bag: str
    vehicles: list[VehicleSummary] = field(default_factory=list)
    lost_vehicles: list[dict] = field(default_factory=list)   # {name, at_s, reason}
    channel_lost_at_s: float | None = None
    # the graph the launcher started: its processes (the clock's included) and the most
    # vehicles any one of them runs (a vehicle's three nodes count once)
    processes: int = 0
    vehicles_per_process: int = 0
    sched: str = ''                  # their scheduling policy as the kernel reported it
                                     # (auv_common.process; 'batch,normal' if mixed)
    pinned: bool = False             # each vehicle's process ran on the CPU it was given
    stopped_by: str | None = None    # the signal that interrupted the run (SIGINT, SIGTERM)
    optimizer: str = ''              # the planner's optimiser: name (distribution version)
    # the nodes (fully qualified) subscribed to a vehicle's truth when the clock started
    truth_readers: list[str] = field(default_factory=list)
    # per vehicle-obstacle pair with at least one encounter: {vehicle, obstacle (its index in
    # the mission's obstacles), encounter, near_miss, collision} (:func:`encounters`)
    encounters: list[dict] = field(default_factory=list)
    # with a navigation filter: the formation error the vehicles believe, beside the one
    # measured on the truth above (formation_error_rms_m)
    formation_error_believed_rms_m: float | None = None
    # every re-plan: {at_s, vehicle, reason, version, cpu_s, wall_s} (the CPU and wall times
    # are the only ones of the run not on a topic: compare summaries without them)
    replans: list[dict] = field(default_factory=list)
    # CPU seconds (user and system) of each process of the graph by its label, the launcher's
    # own (its monitor and scene included) as 'launcher', start-up and planning counted: what
    # a run costs, and where (a process the zygote did not fork is not measured)
    process_cpu_s: dict[str, float] = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        """True when every vehicle reached its goal slot."""
        return self.outcome is Outcome.COMPLETED

    @property
    def exit_code(self) -> int:
        """``auv-mission``'s exit status: the outcome's, 128 + the signal's number for an
        interrupted run (130 SIGINT, 143 SIGTERM)."""
        if self.outcome is Outcome.INTERRUPTED and self.stopped_by:
            return 128 + signal.Signals[self.stopped_by].value
        return self.outcome.exit_code

    @property
    def worst_tracking_rms_m(self) -> float:
        """The largest of the vehicles' RMS tracking errors, m (NaN without vehicles)."""
        return max((v.rms_tracking_error_m for v in self.vehicles), default=math.nan)

    def as_dict(self) -> dict:
        """The summary as JSON-ready values: the outcome by name, inf and NaN as None."""
        d = asdict(self)
        d['outcome'] = self.outcome.value
        d['completed'] = self.completed
        return _finite(d)


def _finite(obj):
    """JSON has no inf/nan: write them as null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj


@dataclass(frozen=True)
class Series:
    """The monitor's record of a run, steps 0..end: (T,) step times [s], (V, T, 4) [x, y, z,
    yaw] tracks, (V, T) tracking errors [m] (position to reference position: the controller's
    e) and (V, T) theta (NaN where a vehicle has none: lost), the planned paths, who was
    lost."""

    t: np.ndarray
    tracks: np.ndarray
    tracking: np.ndarray
    theta: np.ndarray
    paths: dict[str, tuple[np.ndarray, np.ndarray]]
    real_time_factor: float
    lost: tuple[Lost, ...] = ()
    # (V, T, 11) what each vehicle believed (x, y, z, yaw, the position covariance's upper
    # triangle, the yaw's variance), with a navigation filter; None while navigation is the
    # truth
    belief: np.ndarray | None = None


def entries(gaps: np.ndarray, below: float) -> np.ndarray:
    """How many times each series enters the band ``gap < below``.

    Parameters
    ----------
    gaps : (..., T) ndarray
        Clearance over time [m]; NaN (no state) and +inf (no obstacle) count as outside.
    below : float
        The band's bound [m].

    Returns
    -------
    (...) ndarray of int
        Entries: steps inside the band whose previous step (or none, at the first) was not.
    """
    with np.errstate(invalid='ignore'):
        inside = np.asarray(gaps) < below            # NaN compares False: outside
    before = np.concatenate([np.zeros(inside.shape[:-1] + (1,), bool), inside[..., :-1]],
                            axis=-1)
    return np.sum(inside & ~before, axis=-1)


def encounters(positions: np.ndarray, t: np.ndarray, world: World, names: list[str]
               ) -> list[dict]:
    """Encounters, near misses and collisions per vehicle-obstacle pair, against the truth.

    After MOOS-IvP's uFldCollisionDetect, scaled to the hull: a collision is a clearance below
    0, a near miss below one hull length (:data:`HULL_LENGTH_M`), an encounter below
    :data:`ENCOUNTER_RANGE_M`. Each band counts its entries, not its steps, and the bands nest
    (a near miss is inside an encounter).

    Parameters
    ----------
    positions : (V, T, 3) ndarray
        True positions [m, map_ned]; NaN where a vehicle has no state.
    t : (T,) ndarray
        Step times [s].
    world : World
        The true world, each obstacle where it is at each step, only while present.
    names : list of str
        The V vehicle names.

    Returns
    -------
    list of dict
        ``{vehicle, obstacle, encounter, near_miss, collision}`` (counts) for each pair with
        at least one encounter, by vehicle then obstacle (its index in the world).
    """
    if not len(world) or not positions.size:
        return []
    gaps = np.moveaxis(world.clearance(positions, t), -1, 1)       # (V, M, T)
    counts = {band: entries(gaps, below) for band, below in BANDS}  # each (V, M)
    return [{'vehicle': names[v], 'obstacle': m,
             **{band: int(counts[band][v, m]) for band, _ in BANDS}}
            for v in range(len(names)) for m in range(len(world))
            if counts['encounter'][v, m] > 0]


def summarise(mission: Mission, series: Series, *, seed: int, outcome: Outcome, reason: str,
              wall_s: float, goal_tolerance: float, bag: str = '') -> MissionSummary:
    """Build the :class:`MissionSummary` of a run from the monitor's record.

    Parameters
    ----------
    mission : Mission
        The mission flown.
    series : Series
        The monitor's time series of the run.
    seed : int
        The run's seed.
    outcome : Outcome
        How the run ended.
    reason : str
        Why, in words.
    wall_s : float
        Wall-clock duration of the run, s.
    goal_tolerance : float
        Distance to its goal slot at which a vehicle counts as arrived, m.
    bag : str
        Path of the recording ('' without one).
    """
    names = mission.names
    t, pos = series.t, series.tracks[..., :3]
    goals = np.array([mission.goal_of(k) for k in range(len(names))])
    offsets = np.array([v.offset for v in mission.vehicles])
    formed_at = metrics.formed_at(series.paths, names, offsets)  # inf: the fleet never formed
    has = len(t) > 0
    nan = float('nan')
    arrivals = (metrics.arrival_times(pos, goals, t, goal_tolerance) if has
                else np.full(len(names), np.nan))
    start = min((f.at for f in mission.faults), default=formed_at)
    end = float(arrivals[0]) if np.isfinite(arrivals[0]) else float(t[-1]) if has else 0.0
    believed = None if series.belief is None else series.belief[..., :3]
    vehicles = []
    for k, n in enumerate(names):
        planned = series.paths.get(n)
        finite = pos[k][np.all(np.isfinite(pos[k]), axis=1)]
        nav = None
        if believed is not None and series.belief is not None and has:
            figures = navmetrics.figures(pos[k], believed[k], navmetrics.covariance_from_upper(
                series.belief[k, :, 4:10]))
            last = believed[k][np.all(np.isfinite(believed[k]), axis=1)]
            nav = {**asdict(figures), 'believed_final_error_m': (
                float(np.linalg.norm(last[-1] - goals[k])) if len(last) else nan),
                   **navmetrics.heading_figures(series.tracks[k, :, 3], series.belief[k, :, 3],
                                                series.belief[k, :, 10])}
        vehicles.append(VehicleSummary(
            name=n,
            path_length_planned_m=metrics.path_length(planned[0]) if planned else nan,
            path_length_flown_m=metrics.path_length(pos[k]) if has else 0.0,
            rms_tracking_error_m=metrics.rms(series.tracking[k]),
            final_error_m=(float(np.linalg.norm(finite[-1] - goals[k])) if len(finite)
                           else nan),
            arrival_time_s=float(arrivals[k]), navigation=nav))
    alive = [k for k, n in enumerate(names) if n not in {e.name for e in series.lost}]
    spread = arrivals[alive]
    sc = mission.scenario
    lost = [{'name': e.name, 'at_s': round((e.step - 1) * mission.timing.dt, 6),
             'reason': e.reason} for e in series.lost if e.name in names]
    channel = [e for e in series.lost if e.name == CHANNEL]
    return MissionSummary(
        mission=mission.name, seed=seed, dropout=mission.comms.dropout, outcome=outcome,
        reason=reason, sim_time_s=float(t[-1]) if has else 0.0, wall_time_s=wall_s,
        real_time_factor=series.real_time_factor, steps=len(t),
        formation_error_rms_m=(metrics.formation_error_rms(pos, offsets, t, start, end)
                               if has else nan),
        formation_error_max_m=(metrics.formation_error_max(pos, offsets, t, start, end)
                               if has else nan),
        formed_at_s=formed_at, counted_from_s=start,
        sync_error_rms_s=metrics.sync_error_rms(series.theta),
        arrival_spread_s=(float(np.max(spread) - np.min(spread))
                          if spread.size and np.all(np.isfinite(spread)) else nan),
        min_separation_m=metrics.min_separation(pos) if has else nan,
        min_clearance_m=metrics.world_min_clearance(pos, t, mission.world) if has else nan,
        safety_distance_m=sc.safety_distance, bag=bag, vehicles=vehicles, lost_vehicles=lost,
        channel_lost_at_s=(channel[0].step * mission.timing.dt if channel and channel[0].step
                           >= 0 else None),
        encounters=encounters(pos, t, mission.world, names) if has else [],
        formation_error_believed_rms_m=(
            metrics.formation_error_rms(believed, offsets, t, start, end)
            if believed is not None and has else None))


def format_table(summaries: list[MissionSummary]) -> str:
    """A Markdown table of the summaries, one row per mission ('-': no figure)."""
    head = ('| mission | done | sim s | wall s | RTF | formation RMS m | min sep m | '
            'min clear m | worst track RMS m | arrival spread s |')
    rows = [head, '|' + '---|' * 10]
    for s in summaries:
        rows.append(f'| {s.mission} | {"yes" if s.completed else "NO"} | {s.sim_time_s:.0f} | '
                    f'{s.wall_time_s:.0f} | {figure(s.real_time_factor, ".1f")} | '
                    f'{figure(s.formation_error_rms_m, ".2f")} | '
                    f'{figure(s.min_separation_m, ".1f")} | '
                    f'{figure(s.min_clearance_m, ".1f")} | '
                    f'{figure(s.worst_tracking_rms_m, ".2f")} | '
                    f'{figure(s.arrival_spread_s, ".1f")} |')
    return '\n'.join(rows)


def figure(value: float | None, spec: str, unit: str = '') -> str:
    """``value`` formatted with ``spec`` and ``unit``, or '-' when there is no figure (NaN,
    infinite or None: e.g. a partial run that never formed)."""
    if value is None or not math.isfinite(value):
        return '-'
    return f'{value:{spec}}{unit}'


def _formation_text(s: MissionSummary) -> str:
    """The formation error figures, or why there are none."""
    if math.isfinite(s.formation_error_rms_m):
        return (f'formation error RMS {s.formation_error_rms_m:.2f} m, max '
                f'{figure(s.formation_error_max_m, ".2f", " m")} (from t = '
                f'{s.counted_from_s:.0f} s)')
    if not math.isfinite(s.counted_from_s):
        return 'formation error - (the fleet never formed)'
    if s.sim_time_s <= s.counted_from_s:
        return (f'formation error - (it counts from t = {s.counted_from_s:.0f} s; the run '
                f'ended at {s.sim_time_s:.1f} s)')
    return f'formation error - (no data from t = {s.counted_from_s:.0f} s)'


def format_summary(s: MissionSummary) -> str:
    """The multi-line text summary of one mission, as ``auv-mission`` prints it; '-' stands
    for a figure a run did not produce (JSON: null)."""
    lines = [f'{s.mission}: {s.outcome.value.upper()} ({s.reason})',
             f'  simulated {s.sim_time_s:.1f} s in {s.wall_time_s:.1f} s wall '
             f'({figure(s.real_time_factor, ".1f", "x")} real time, {s.steps} steps)',
             f'  {_formation_text(s)}, sync error RMS {figure(s.sync_error_rms_s, ".2f", " s")}, '
             f'min separation {figure(s.min_separation_m, ".1f", " m")}, '
             f'min clearance {figure(s.min_clearance_m, ".1f", " m")} '
             f'(l_min {s.safety_distance_m:g} m)']
    for v in s.vehicles:
        arrived = (f'arrived t = {v.arrival_time_s:.1f} s' if math.isfinite(v.arrival_time_s)
                   else 'not arrived')
        lines.append(f'  {v.name}: planned {figure(v.path_length_planned_m, ".1f", " m")}, '
                     f'flown {v.path_length_flown_m:.1f} m, tracking RMS '
                     f'{figure(v.rms_tracking_error_m, ".2f", " m")}, final error '
                     f'{figure(v.final_error_m, ".2f", " m")}, {arrived}')
        if v.navigation is not None:
            n = v.navigation
            lines.append(f'    navigation error RMS {figure(n["error_rms_m"], ".2f", " m")}, '
                         f'max {figure(n["error_max_m"], ".2f", " m")}, drift '
                         f'{figure(n["drift_percent"], ".2f", " %")} of '
                         f'{figure(n["distance_m"], ".0f", " m")}, consistency '
                         f'{figure(100.0 * n["consistency"], ".0f", " %")}, NEES '
                         f'{figure(n["nees"], ".2f", " (3 consistent)")}, heading error '
                         f'max {figure(n["heading_error_max_deg"], ".1f", " deg")}, heading '
                         f'consistency {figure(100.0 * n["heading_consistency"], ".0f", " %")}; '
                         f'believed '
                         f'final error {figure(n["believed_final_error_m"], ".2f", " m")}')
    if s.formation_error_believed_rms_m is not None:
        lines.append(f'  formation error the vehicles believe: RMS '
                     f'{figure(s.formation_error_believed_rms_m, ".2f", " m")}')
    for e in s.encounters:
        if e['near_miss'] or e['collision']:
            lines.append(f'  {e["vehicle"]}: obstacles[{e["obstacle"]}] {e["near_miss"]} near '
                         f'miss(es), {e["collision"]} collision(s) in {e["encounter"]} '
                         f'encounter(s)')
    for e in s.lost_vehicles:
        lines.append(f'  {e["name"]}: LOST at t = {e["at_s"]:.1f} s ({e["reason"]})')
    if s.channel_lost_at_s is not None:
        lines.append(f'  the channel was lost at t = {s.channel_lost_at_s:.1f} s')
    if s.process_cpu_s:
        lines.append(f'  CPU: {cpu_text(s.process_cpu_s)}')
    if s.bag:
        lines.append(f'  recording: {s.bag}')
    return '\n'.join(lines)


def cpu_groups(process_cpu_s: dict[str, float]) -> dict[str, float]:
    """CPU seconds by kind of process: the vehicles' processes (``<names>/vehicle``, or a
    node's own with ``--no-compose``: ``auv0/sim``) summed as ``vehicles``, every other
    process under its label."""
    out: dict[str, float] = {}
    for label, cpu in process_cpu_s.items():
        key = 'vehicles' if _runs_vehicles(label) else label
        out[key] = out.get(key, 0.0) + cpu
    return out


def _runs_vehicles(label: str) -> bool:
    """Whether a process label is a vehicle's (``auv0+auv1/vehicle``, ``auv0/sim``)."""
    return '/' in label


def cpu_text(process_cpu_s: dict[str, float]) -> str:
    """'vehicles 19.7 s (3 processes), recorder 5.6 s, ... (41.2 s)', largest first."""
    groups = cpu_groups(process_cpu_s)
    n = sum(map(_runs_vehicles, process_cpu_s))
    parts = [f'{k} {v:.1f} s' + (f' ({n} processes)' if k == 'vehicles' and n > 1 else '')
             for k, v in sorted(groups.items(), key=lambda kv: -kv[1])]
    return ', '.join(parts) + f' ({sum(groups.values()):.1f} s)'
