"""``auv-bench mission``: how fast the full graph flies, recording included, and how that scales.

1. The rich different-sources mission, start to finish, recorded: its real-time factor (simulated
   seconds per wall second, counted from the first clock step), worst RMS tracking error, and a
   check that the recorder lost nothing: every lockstep topic in the bag holds one message per
   step, stamps 0, dt, 2 dt, ... with no gap.
2. Fleets of 1, 3, 6, 10 and 25 vehicles (leader plus followers on a 13 m grid of slots,
   same source) in the same box without obstacles, each flown for ``--until`` simulated seconds
   with recording: the real-time factor against fleet size. The leader starts at
   [40, 40, 30] and ends at [470, 470, 485] while every slot fits the bounds there; a wider
   fleet moves both inward until its grid fits (a 50-vehicle grid spans 104 m), and a fleet
   the box cannot hold is refused (exit 2) before anything flies: every configuration's
   mission is built and validated first. The open field keeps every follower
   on the translated leader path: among obstacles a wide grid cannot translate the leader's
   path, followers get paths of their own that cross, and the formation layer (which can only
   slow a vehicle along its path) lets them wait on each other. Each vehicle's three nodes
   share one process (``auv-vehicle``, the default), and as many vehicles share a process as
   the discovery limit asks (32 participants per host and domain, measured; two
   left spare): 25 vehicles still fly one to a process (30 participants with the launcher,
   recorder, channel, planner and clock). The table gives the layout the launcher started, from
   the run's summary.
3. The controls for the real-time factor: the rich mission without recording, so the
   recorder's share of the cost is visible; with recording but a process per node
   (``--no-compose``), so composition's share is; and the two process-placement controls
   (:data:`CONTROLS`), each with recording, for the rich mission and for the fleets of
   ``--control-fleets`` (10 vehicles, the target's fleet, by default): the normal scheduling
   policy (``--sched normal``; batch is the default, :mod:`auv_common.process`) and vehicles
   left where the kernel puts them (``--no-pin``; by default each vehicle's process is pinned
   to a CPU), so each one's share is visible. Each run also reports the CPU seconds of all
   its processes (the launcher's own included, start-up and planning too): on a shared machine
   the real-time factor swings with the neighbours, CPU seconds less. Beside each figure, the
   share of the machine's CPU time the hypervisor gave to others while it ran (steal, from
   ``/proc/stat``): this machine's speed swings with it.
4. ``--repeat N`` flies every run N times, in N interleaved rounds (each round flies the full
   mission, its controls and the fleets once), so a slow stretch of the machine lands in one
   round rather than on one configuration. Each figure is the median over the rounds with its
   range; what must hold every time (the recorder lost nothing, a run completed, the worst
   tracking RMS) is the worst round's.

5. What a feature costs (:data:`PAIRS`), each a shipped mission against the same file
   without the feature's blocks, both recorded for the pair's ``until`` simulated seconds
   (``--pair-until`` sets every pair's) and flown
   one after the other in each round; the figure is the median over the rounds of the paired
   ratio of their real-time factors:

   - ``sonar``: the rich mission with uncharted obstacles and traffic
     (``paper-rich-same-source-traffic``) with its sonars and world models and both
     re-planning layers off, against it without its ``sonar``, ``replan`` and ``reactive``
     blocks (nothing sees what is off the chart): what perception costs;
   - ``traffic``: the same mission whole (its sonars, world models and both re-planning
     layers) against the same control: what the moving world costs;
     ``--no-sonar``: neither is flown;
   - ``navigation``: the rich mission's navigation twin (``paper-rich-same-source-ins``: an
     IMU, a DVL and a depth sensor per hull, the navigation filters, USBL fixes and acoustic
     ranges) against it without its ``navigation`` block (its truth twin);
     ``--no-navigation``: not flown.

   Each pair's added CPU is split by kind of process (the summaries' ``process_cpu_s``:
   vehicles, recorder, launcher, channel, clock, planner).

Targets: the rich mission >= 20x real time with recording, no message lost by the
recorder, worst RMS tracking error <= 1 m; 10 vehicles >= 10x; 25 vehicles complete
``--until`` (120 s) at >= 2x; with the sonar, at least 0.8x its control's real-time factor,
in traffic (re-planning too) 0.6x, with navigation 0.7x; with ``--repeat``, judged on the
medians.
"""

from __future__ import annotations

import argparse
import math
import resource
import shutil
import sys
import tempfile
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from auv_bench import report as bench_report
from auv_bringup.catalog import find_mission
from auv_bringup.launcher import RunOptions, run_mission
from auv_bringup.summary import MissionSummary, Outcome, cpu_groups
from auv_planner.errors import PlannerError
from auv_planner.mission import load_mission
from auv_planner.validate import read_yaml

LOCKSTEP = ('odom', 'reference', 'thrust', 'control/error', 'comms/tx')


def grid_offsets(n: int, spacing: float = 13.0) -> list[list[float]]:
    """n slot offsets (the leader's [0, 0, 0] first) on a square grid, nearest first."""
    r = int(math.ceil(math.sqrt(n))) + 1
    cells = [(i, j) for i in range(-r, r + 1) for j in range(-r, r + 1)]
    cells.sort(key=lambda c: (c[0] ** 2 + c[1] ** 2, c))
    return [[i * spacing, j * spacing, 0.0] for i, j in cells[:n]]


#: The fleets' leader start and goal, where the whole grid fits the bounds there (m, map_ned).
FLEET_START = (40.0, 40.0, 30.0)
FLEET_GOAL = (470.0, 470.0, 485.0)


class FleetError(ValueError):
    """A fleet the mission's bounds cannot hold on the slot grid."""


def fleet_endpoints(lower, upper, offsets, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The leader's start and goal for a fleet with these slot offsets inside the bounds.

    Parameters
    ----------
    lower, upper : array_like
        The bounds' corners (m).
    offsets : list of list of float
        Every vehicle's slot offset from the leader (m), the leader's [0, 0, 0] first.
    margin : float
        Distance kept from the walls (m) when the leader has to move inward.

    Returns
    -------
    tuple of numpy.ndarray
        :data:`FLEET_START` and :data:`FLEET_GOAL` where every start and goal slot is inside
        the bounds; otherwise each moved inward, axis by axis, until the grid fits with
        ``margin`` to spare.

    Raises
    ------
    FleetError
        When the grid, with the margin, is wider than the bounds on some axis.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    off = np.asarray(offsets, float)
    low, high = off.min(axis=0), off.max(axis=0)          # the grid's extent about the leader
    start, goal = np.array(FLEET_START), np.array(FLEET_GOAL)

    def inside(p: np.ndarray) -> bool:
        return bool(np.all(p + low >= lower) and np.all(p + high <= upper))

    if inside(start) and inside(goal):
        return start, goal
    lo, hi = lower - low + margin, upper - high - margin    # where the leader may be
    if np.any(lo > hi):
        axis = int(np.argmax(lo - hi))
        raise FleetError(f"{len(off)} vehicles' slots span {high[axis] - low[axis]:g} m along "
                         f"{'xyz'[axis]}: the bounds' {upper[axis] - lower[axis]:g} m, less "
                         f'{margin:g} m from each wall, cannot hold them')
    return np.clip(start, lo, hi), np.clip(goal, lo, hi)


def fleet_mission(base: str | Path, n: int, folder: Path) -> Path:
    """A copy of mission ``base`` with a same-source fleet of n vehicles on a slot grid.

    The fleet flies an open field (no obstacles) from :data:`FLEET_START` to :data:`FLEET_GOAL`,
    moved inward where a wide grid would put slots outside the bounds
    (:func:`fleet_endpoints`). The file is validated as a shipped mission is: raises
    :class:`FleetError` for a fleet the bounds cannot hold, or the reader's
    :class:`~auv_planner.errors.ScenarioError`.
    """
    if n < 1:
        raise FleetError(f'a fleet needs at least 1 vehicle (got {n})')
    base_file = find_mission(base)
    mission = load_mission(base_file)
    data: dict[str, Any] = read_yaml(base_file)  # type: ignore[assignment]
    offsets = grid_offsets(n)
    start, goal = fleet_endpoints(mission.scenario.lower, mission.scenario.upper, offsets,
                                  mission.scenario.safety_distance)
    data['name'] = f'scaling-{n}'
    data['goal'] = goal.tolist()
    data['vehicles'] = [{'name': f'auv{k}', 'start': (start + off).tolist(), 'offset': off}
                        for k, off in enumerate(offsets)]
    data.setdefault('formation', {}).pop('edges', None)  # complete graph
    data['obstacles'] = []
    path = folder / f'scaling-{n}.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    load_mission(path)  # the same validation as a shipped mission
    return path


def prepare(mission: str, fleets: list[int], folder: Path) -> tuple[Path, dict[int, Path]]:
    """Every configuration's mission, built and validated before anything flies.

    Parameters
    ----------
    mission : str
        The full mission (a shipped name or a path), also the base of the fleets.
    fleets : list of int
        Fleet sizes of the scaling runs.
    folder : pathlib.Path
        Where the fleets' mission files are written.

    Returns
    -------
    tuple
        The full mission's file and each fleet size's mission file.

    Raises
    ------
    FleetError, auv_planner.errors.PlannerError
        For the first configuration that cannot fly, naming it.
    """
    full = find_mission(mission)
    try:
        load_mission(full)
    except PlannerError as exc:
        raise FleetError(f'--mission {mission}: {exc}') from None
    files = {}
    for n in dict.fromkeys(fleets):
        try:
            files[n] = fleet_mission(full, n, folder)
        except (FleetError, PlannerError) as exc:
            raise FleetError(f'--fleets {n}: {exc}') from None
    return full, files


def lockstep_gaps(bag: Path, names: list[str], steps: int | None = None) -> dict[str, int]:
    """Per lockstep topic: the steps the recording misses.

    Parameters
    ----------
    bag : pathlib.Path
        The run's recording.
    names : list of str
        The vehicles' names (their odometry, reference, thrust and control error are counted).
    steps : int, optional
        The run's steps (its summary's ``steps``: states 0 .. steps - 1). Given, every topic
        must hold stamps 0, dt, ..., (steps - 2) dt, the steps before the last state, which
        every one of them has, so a backlog lost at the end counts too; otherwise only the
        gaps between a topic's first and last stamp count.

    Returns
    -------
    dict of str to int
        Missing steps per topic; -1 for a topic with fewer than two messages (as bad as a gap).
    """
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    topics = {f'/{n}/{t}' for n in names for t in LOCKSTEP if t != 'comms/tx'}
    stamps: dict[str, list[int]] = {t: [] for t in topics}
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        for c, _, raw in reader.messages(connections=conns):
            msg: Any = store.deserialize_cdr(raw, c.msgtype)
            h = msg.header.stamp
            stamps[c.topic].append(h.sec * 10**9 + h.nanosec)
    gaps = {}
    for t, s in stamps.items():
        s = sorted(set(s))
        if len(s) < 2:
            gaps[t] = -1  # nothing recorded: as bad as a gap
            continue
        dt = min(b - a for a, b in zip(s, s[1:], strict=False))
        held = {x // dt for x in s}
        wanted = set(range(min(held), max(held) + 1))
        if steps is not None:
            wanted |= set(range(steps - 1))
        gaps[t] = len(wanted - held)
    return gaps


def main(argv: list[str] | None = None) -> int:
    """Fly ``--repeat`` rounds, combine and report them; exit status 0 if every target holds."""
    ap = argparse.ArgumentParser(prog='auv-bench mission', description=__doc__.split('\n\n')[0])
    ap.add_argument('--mission', default='paper-rich-same-source')
    ap.add_argument('--fleets', default='1,3,6,10,25', help='fleet sizes for the scaling runs')
    ap.add_argument('--until', type=float, default=120.0,
                    help='simulated seconds each scaling run flies')
    ap.add_argument('--pair-until', type=float, default=None, metavar='S',
                    help='simulated seconds every flight of a cost pair flies (default: each '
                         "pair's own, " + ', '.join(f'{p.key} {p.until:g}' for p in PAIRS)
                         + ')')
    ap.add_argument('--repeat', type=int, default=1,
                    help='rounds of every run, interleaved (a round flies each once); figures '
                         'are medians with their range, targets judged on the medians')
    ap.add_argument('--control-fleets', default=None,
                    help='fleet sizes also flown under the normal scheduling policy and '
                         "unpinned, the controls for batch scheduling's and pinning's share "
                         "(default: 10 if among --fleets; '' for none)")
    ap.add_argument('--no-sonar', dest='sonar', action='store_false',
                    help="leave out the costs of the sonar and of traffic (the traffic "
                         'mission with and without re-planning against its sonar-off control)')
    ap.add_argument('--no-navigation', dest='navigation', action='store_false',
                    help="leave out navigation's cost (the rich mission's navigation twin "
                         'against its truth twin)')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--out', type=Path, default=Path('out/bench-mission'))
    args = ap.parse_args(argv)
    problem = bad_options(args)
    if problem:
        print(f'auv-bench mission: {problem}', file=sys.stderr)
        return 2
    fleets = [int(x) for x in args.fleets.split(',') if x.strip()]
    controlled = control_fleets(args.control_fleets, fleets)
    args.out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix='bench-mission-', dir=args.out))
    try:                              # what every run will fly, checked before the first one
        _, fleet_files = prepare(args.mission, fleets, work)
        wanted = {'sonar': args.sonar, 'traffic': args.sonar, 'navigation': args.navigation}
        pairs = {p.key: control_pair(work, p) for p in PAIRS if wanted[p.key]}
    except FleetError as exc:
        shutil.rmtree(work, ignore_errors=True)
        print(f'auv-bench mission: {exc}', file=sys.stderr)
        return 2
    for stale in (args.out / 'mission.json', args.out / 'mission.md'):
        stale.unlink(missing_ok=True)   # an earlier run's report is not this one's
    until = {key: args.pair_until or UNTIL[key] for key in pairs}
    rounds: list[dict] = []
    for r in range(args.repeat):
        tag = f'round {r + 1}/{args.repeat}: ' if args.repeat > 1 else ''
        rounds.append(one_round(args.mission, fleets, args.until, args.seed,
                                work / f'round-{r + 1}', tag, controlled=controlled,
                                fleet_files=fleet_files))
        for key, files in pairs.items():
            rounds[-1][key] = pair_round(key, files, args.seed, work / f'round-{r + 1}', tag,
                                         until=until[key])
        result = report(rounds, args.repeat, until)
        if r + 1 < args.repeat:               # the rounds so far survive a kill of the rest
            bench_report.write(result, markdown(result), name='mission', out=args.out)
            bench_report.progress('mission', f'{r + 1} of {args.repeat} rounds: '
                                  f'{args.out / "mission.md"}')
    return bench_report.finish(result, markdown(result), name='mission', out=args.out,
                               as_json=args.json)


def report(rounds: list[dict], repeat: int, until: dict[str, float]) -> dict:
    """The report of the rounds flown so far (of ``repeat``): medians, costs and targets;
    ``until`` gives the simulated seconds of each cost pair flown."""
    full = combine([x['full'] for x in rounds])
    scaling = [combine([x['scaling'][i] for x in rounds])
               for i in range(len(rounds[0]['scaling']))]
    costs = {key: combine([x[key] for x in rounds]) for key in until}
    result = {'repeat': len(rounds), 'planned_rounds': repeat, 'full': full, 'scaling': scaling,
              'pair_until_s': until,
              **{p.key: costs.get(p.key) for p in PAIRS},
              'targets': targets(full, scaling, costs)}
    if len(rounds) > 1:
        result['rounds'] = rounds
    return result


def bad_options(args: argparse.Namespace) -> str:
    """What is wrong with the options, in one line naming the option ('' when nothing is)."""
    try:
        fleets = [int(x) for x in args.fleets.split(',') if x.strip()]
    except ValueError:
        return f'--fleets: not a list of whole numbers: {args.fleets!r}'
    try:
        controlled = control_fleets(args.control_fleets, fleets)
    except ValueError:
        return f'--control-fleets: not a list of whole numbers: {args.control_fleets!r}'
    if any(n < 1 for n in fleets):
        return f'--fleets: every fleet needs at least 1 vehicle (got {args.fleets!r})'
    if not controlled <= set(fleets):
        return (f'--control-fleets: {sorted(controlled - set(fleets))} not among --fleets '
                f'{args.fleets!r}')
    if args.repeat < 1:
        return f'--repeat: must be at least 1 (got {args.repeat})'
    if not (args.until > 0 and math.isfinite(args.until)):
        return f'--until: must be positive simulated seconds (got {args.until:g})'
    if args.pair_until is not None and not (args.pair_until > 0
                                            and math.isfinite(args.pair_until)):
        return f'--pair-until: must be positive simulated seconds (got {args.pair_until:g})'
    return ''


def control_fleets(option: str | None, fleets: list[int]) -> set[int]:
    """The fleets flown under :data:`CONTROLS`: those of ``--control-fleets``, or by default
    the target's 10 vehicles when they are among ``fleets``; raises ValueError for a list that
    is not of whole numbers."""
    if option is None:
        return {DEFAULT_CONTROL_FLEET} & set(fleets)
    return {int(x) for x in option.split(',') if x.strip()}


#: The fleet flown under the controls by default (the target's 10 vehicles).
DEFAULT_CONTROL_FLEET = 10


@dataclass(frozen=True)
class CostPair:
    """What a feature costs (module docstring, 5): the shipped ``mission`` against itself
    without ``blocks``, judged at ``floor`` x the control's real-time factor; ``what`` names
    the feature in the report."""

    key: str
    mission: str
    blocks: tuple[str, ...]
    floor: float
    what: str
    on: Mapping[str, Any] = field(default_factory=dict)   # blocks the flight with it sets
    until: float = 300.0          # simulated s each flight flies: a few wall seconds


#: Re-planning off, both layers: the sonar and world models alone.
_REPLAN_OFF = {'replan': {'enabled': False}, 'reactive': {'enabled': False}}


#: The features whose cost is flown, in the order they fly.
#: The traffic mission's pairs end before 189 s, where a fleet that does not re-plan (the
#: controls, and the sonar alone) meets its first uncharted obstacle and the run stops.
PAIRS = (CostPair('sonar', 'paper-rich-same-source-traffic', ('sonar', 'replan', 'reactive'),
                  0.8, 'the sonar and world model', _REPLAN_OFF, until=180.0),
         CostPair('traffic', 'paper-rich-same-source-traffic', ('sonar', 'replan', 'reactive'),
                  0.6, 'the sonar, world model and re-planning', until=180.0),
         CostPair('navigation', 'paper-rich-same-source-ins', ('navigation',), 0.7,
                  'navigation on its own sensors, USBL fixes and acoustic ranges'))
#: How long each pair's flights fly [s simulated], unless --pair-until says.
UNTIL = {p.key: p.until for p in PAIRS}


def control_pair(folder: Path, pair: CostPair) -> tuple[Path, Path]:
    """``pair``'s mission file (the shipped one, with ``pair.on`` set) and its control (the
    file less ``pair.blocks``), written to ``folder`` where they differ from the shipped file;
    both are loaded once, so a bad one is refused before anything flies."""
    on = find_mission(pair.mission)
    raw = read_yaml(on)
    assert isinstance(raw, dict), on
    doc = {k: v for k, v in raw.items() if k not in pair.blocks}
    doc['name'] = f'{doc["name"]}-{pair.key}-off'
    off = folder / f'{pair.mission}-{pair.key}-off.yaml'
    off.write_text(yaml.safe_dump(doc, sort_keys=False))
    if pair.on:
        on = folder / f'{pair.mission}-{pair.key}-on.yaml'
        on.write_text(yaml.safe_dump({**raw, 'name': f'{raw["name"]}-{pair.key}-on',
                                      **pair.on}, sort_keys=False))
    load_mission(on)
    load_mission(off)
    return on, off


def pair_round(name: str, pair: tuple[Path, Path], seed: int, work: Path, tag: str = '', *,
               until: float) -> dict:
    """A feature's cost once: the mission with it, then its control, both recorded for
    ``until`` simulated seconds."""
    rec: dict[str, Any] = {}
    groups = {}
    for key, path in zip(('on', 'off'), pair, strict=True):
        print(f'[{name}] {tag}{path.stem}, {until:g} s simulated', file=sys.stderr)
        r, cpu_s, _ = fly(path, RunOptions(seed=seed, bag=work / f'{name}-{key}',
                                           until=until))
        rec[f'real_time_factor_{key}'] = r.real_time_factor
        rec[f'cpu_s_{key}'] = cpu_s
        rec[f'{key}_ok'] = r.outcome in (Outcome.COMPLETED, Outcome.PARTIAL)
        rec[f'reason_{key}'] = r.reason
        groups[key] = cpu_groups(r.process_cpu_s)
    rec['ratio'] = rec['real_time_factor_on'] / rec['real_time_factor_off']
    for g in CPU_GROUPS:            # where the feature's CPU goes, process by process
        rec[f'cpu_added_{g}'] = groups['on'].get(g, math.nan) - groups['off'].get(g, math.nan)
    return rec


#: The kinds of process a cost pair's added CPU is split over (auv_bringup.summary.cpu_groups).
CPU_GROUPS = ('vehicles', 'recorder', 'launcher', 'comms', 'clock', 'planner')


def added_cpu_text(record: dict) -> str:
    """'vehicles +11.9 s, recorder +2.6 s, ...': a pair's added CPU by kind of process,
    largest first (medians over the rounds; '-' where a kind was not measured)."""
    keyed = [(g, record.get(f'cpu_added_{g}', math.nan)) for g in CPU_GROUPS]
    keyed.sort(key=lambda kv: -kv[1] if math.isfinite(kv[1]) else math.inf)
    return ', '.join(f'{g} {v:+.1f} s' if math.isfinite(v) else f'{g} -' for g, v in keyed)


def fly(mission: str | Path, opts: RunOptions) -> tuple[MissionSummary, float, float]:
    """The run's summary, the CPU seconds of all its processes and the steal share."""
    before, ticks = cpu_seconds(), cpu_ticks()
    summary = run_mission(mission, opts)
    if summary.outcome is Outcome.INTERRUPTED:     # Ctrl-C stops the benchmark too
        raise KeyboardInterrupt
    return summary, cpu_seconds() - before, steal_share(ticks, cpu_ticks())


def one_round(mission: str | Path, fleets: list[int], until: float, seed: int, work: Path,
              tag: str = '', *, controlled: Collection[int] = (),
              fleet_files: dict[int, Path] | None = None) -> dict:
    """Every run once: the full mission and its controls, then each fleet (those in
    ``controlled`` also under each of :data:`CONTROLS`). ``fleet_files``: the fleets' missions
    as :func:`prepare` built them (None: built here)."""
    work.mkdir(parents=True)
    if fleet_files is None:
        fleet_files = {n: fleet_mission(mission, n, work) for n in dict.fromkeys(fleets)}
    print(f'[full] {tag}{mission}', file=sys.stderr)
    s, cpu_s, steal = fly(mission, RunOptions(seed=seed, bag=work / 'full'))
    gaps = lockstep_gaps(work / 'full', [v.name for v in s.vehicles], s.steps)
    full: dict[str, Any] = {'mission': s.mission, 'completed': s.completed, 'reason': s.reason,
            'real_time_factor': s.real_time_factor, 'sim_time_s': s.sim_time_s,
            'wall_time_s': s.wall_time_s,
            'worst_tracking_rms_m': max(v.rms_tracking_error_m for v in s.vehicles),
            'formation_error_rms_m': s.formation_error_rms_m,
            'recorder_missing_steps': sum(max(g, 0) for g in gaps.values()),
            'recorder_empty_topics': sorted(t for t, g in gaps.items() if g < 0),
            'cpu_s': cpu_s, 'steal': steal}
    print(f'[control] {tag}{mission} without recording', file=sys.stderr)
    bare, full['cpu_s_unrecorded'], full['steal_unrecorded'] = fly(
        mission, RunOptions(seed=seed))
    full['real_time_factor_unrecorded'] = bare.real_time_factor
    print(f'[control] {tag}{mission} with recording, a process per node', file=sys.stderr)
    apart, full['cpu_s_apart'], full['steal_apart'] = fly(
        mission, RunOptions(seed=seed, bag=work / 'apart', compose=False))
    full['real_time_factor_apart'] = apart.real_time_factor
    full['apart_completed'] = apart.completed
    for key, (what, change) in CONTROLS.items():
        print(f'[control] {tag}{mission} with recording, {what}', file=sys.stderr)
        c, full[f'cpu_s_{key}'], full[f'steal_{key}'] = fly(
            mission, RunOptions(seed=seed, bag=work / key, **change))
        full[f'real_time_factor_{key}'] = c.real_time_factor
        full[f'{key}_completed'] = c.completed
    scaling = []
    for n in fleets:
        print(f'[scaling] {tag}{n} vehicle(s), {until:g} s simulated', file=sys.stderr)
        path = fleet_files[n]
        r, cpu_s, steal = fly(path, RunOptions(seed=seed, bag=work / f'scaling-{n}',
                                               until=until))
        ok = r.outcome in (Outcome.COMPLETED, Outcome.PARTIAL)
        fleet_gaps = lockstep_gaps(work / f'scaling-{n}', [v.name for v in r.vehicles],
                                   r.steps)
        row = {'vehicles': n, 'ok': ok, 'reason': r.reason, 'processes': r.processes,
               'vehicles_per_process': r.vehicles_per_process,
               'real_time_factor': r.real_time_factor, 'steps': r.steps,
               'wall_time_s': r.wall_time_s, 'cpu_s': cpu_s, 'steal': steal,
               'recorder_missing_steps': sum(max(g, 0) for g in fleet_gaps.values())}
        for key, (what, change) in CONTROLS.items():
            row.update({f'real_time_factor_{key}': math.nan, f'cpu_s_{key}': math.nan,
                        f'{key}_ok': True})
            if n in controlled:
                print(f'[control] {tag}{n} vehicle(s), {what}', file=sys.stderr)
                c, row[f'cpu_s_{key}'], _ = fly(path, RunOptions(
                    seed=seed, bag=work / f'scaling-{n}-{key}', until=until, **change))
                row[f'real_time_factor_{key}'] = c.real_time_factor
                row[f'{key}_ok'] = c.outcome in (Outcome.COMPLETED, Outcome.PARTIAL)
        scaling.append(row)
    return {'full': full, 'scaling': scaling}


def _highest(values: list) -> float:
    """The largest value, NaN if any is NaN (``max`` would keep or drop it by position)."""
    return math.nan if any(v is None or math.isnan(v) for v in values) else max(values)


#: The process-placement controls: key, what the run changes, and the RunOptions that do it.
CONTROLS: dict[str, tuple[str, dict[str, Any]]] = {
    'normal': ('normal scheduling (`--sched normal`)', {'sched': 'normal'}),
    'unpinned': ('vehicles not pinned (`--no-pin`)', {'pin': False})}

#: How rounds combine, per key: the worst for what must hold every time, else the median.
WORST: dict[str, Callable[[list], Any]] = {
    'recorder_missing_steps': max, 'completed': all, 'apart_completed': all, 'ok': all,
    'on_ok': all, 'off_ok': all,
    'worst_tracking_rms_m': _highest,
    **{f'{key}_{what}': all for key in CONTROLS for what in ('completed', 'ok')}}


def combine(records: list[dict]) -> dict:
    """One record of several rounds' records of the same run: medians of the figures (with
    ``KEY_range``, [min, max], when there are several), the worst of what must always hold
    (:data:`WORST`), a failed round's reason, the union of empty topics."""
    keys = list(records[0])
    for r in records[1:]:
        if list(r) != keys:
            raise ValueError(f'rounds disagree on their fields: {keys} against {list(r)}')
    out: dict[str, Any] = {}
    for key, first in records[0].items():
        values = [r[key] for r in records]
        if key in WORST:
            out[key] = WORST[key](values)
        elif key == 'reason':
            bad = [r['reason'] for r in records if not r.get('ok', r.get('completed', True))]
            out[key] = bad[0] if bad else first
        elif isinstance(first, list):
            out[key] = sorted({v for vs in values for v in vs})
        elif (isinstance(first, bool) or not isinstance(first, (int, float))
              or all(v == first for v in values)):
            out[key] = first
        else:
            finite = [float(v) for v in values if v is not None and math.isfinite(v)]
            out[key] = float(np.median(finite)) if finite else math.nan
            if len(records) > 1 and finite:
                out[f'{key}_range'] = [min(finite), max(finite)]
    return out


def targets(full: dict, scaling: list[dict], costs: dict[str, dict] | None = None
            ) -> list[dict]:
    """The targets (module doc), each with its value and whether it holds (``costs``: each
    flown feature's cost by its :class:`CostPair` key, :func:`pair_round` combined)."""
    by_n = {x['vehicles']: x for x in scaling}
    out = [{'what': 'rich mission with recording: completed', 'ok': full['completed'],
            'value': full['reason']},
           {'what': 'rich mission with recording: >= 20x real time',
            'ok': full['real_time_factor'] >= 20, 'value': full['real_time_factor']},
           {'what': 'rich mission: no message lost by the recorder',
            'ok': full['recorder_missing_steps'] == 0 and not full['recorder_empty_topics'],
            'value': full['recorder_missing_steps']},
           {'what': 'rich mission: worst tracking RMS <= 1 m',
            'ok': full['worst_tracking_rms_m'] <= 1.0, 'value': full['worst_tracking_rms_m']}]
    for n, floor in ((10, 10.0), (25, 2.0)):
        if n in by_n:
            x = by_n[n]
            out.append({'what': f'{n} vehicles: flown, >= {floor:g}x, recorder lost nothing',
                        'ok': x['ok'] and x['real_time_factor'] >= floor
                        and x['recorder_missing_steps'] == 0, 'value': x['real_time_factor']})
    for p in PAIRS:
        c = (costs or {}).get(p.key)
        if c is not None:
            out.append({'what': f'{p.key} on: flown, >= {p.floor:g}x the real-time factor of '
                                f'its {p.key}-off control (paired)',
                        'ok': c['on_ok'] and c['ratio'] >= p.floor, 'value': c['ratio']})
    return out


def figure(record: dict, key: str, digits: int = 1, scale: float = 1.0) -> str:
    """``record[key]``, with its range over the rounds when there were several."""
    text = f'{scale * record[key]:.{digits}f}'
    if f'{key}_range' in record:
        low, high = record[f'{key}_range']
        text += f' [{scale * low:.{digits}f}-{scale * high:.{digits}f}]'
    return text


def markdown(result: dict) -> str:
    """The report: the full mission, its controls, the fleets' table and the targets."""
    f = result['full']
    n = result.get('repeat', 1)
    rows = [f'`auv-bench mission`: {f["mission"]} with recording'
            + (f', {n} interleaved rounds (medians [min-max])' if n > 1 else '')
            + (f' (partial: {n} of {result["planned_rounds"]} rounds flown)'
               if result.get('planned_rounds', n) > n else '') + ': '
            f'{"completed" if f["completed"] else "FAILED (" + f["reason"] + ")"}, '
            f'{figure(f, "real_time_factor")}x real time ({f["sim_time_s"]:.0f} s simulated '
            f'in {figure(f, "wall_time_s", 0)} s wall), worst tracking RMS '
            f'{f["worst_tracking_rms_m"]:.2f} m, formation RMS '
            f'{f["formation_error_rms_m"]:.2f} m, '
            f'recorder: {f["recorder_missing_steps"]} missing steps, '
            f'{figure(f, "cpu_s")} CPU s, steal {figure(f, "steal", 0, 100)} %', '',
            '| control | real-time factor | CPU s (all processes) | steal % |',
            '|---|---|---|---|',
            f'| without recording | {figure(f, "real_time_factor_unrecorded")} | '
            f'{figure(f, "cpu_s_unrecorded")} | {figure(f, "steal_unrecorded", 0, 100)} |',
            f'| recorded, a process per node (`--no-compose`)'
            f'{"" if f["apart_completed"] else " (did not complete)"} | '
            f'{figure(f, "real_time_factor_apart")} | {figure(f, "cpu_s_apart")} | '
            f'{figure(f, "steal_apart", 0, 100)} |',
            *[f'| recorded, {what}'
              f'{"" if f[f"{key}_completed"] else " (did not complete)"} | '
              f'{figure(f, f"real_time_factor_{key}")} | {figure(f, f"cpu_s_{key}")} | '
              f'{figure(f, f"steal_{key}", 0, 100)} |' for key, (what, _) in CONTROLS.items()],
            '',
            '| vehicles | processes | real-time factor | CPU s | steal % | steps | recorder '
            'missing steps | ok | '
            + ' | '.join(f'control: {what}, real-time factor / CPU s'
                         for what, _ in CONTROLS.values()) + ' |',
            '|---|---|---|---|---|---|---|---|' + '---|' * len(CONTROLS)]
    for x in result['scaling']:
        per = x['vehicles_per_process']
        layout = 'a vehicle each' if per == 1 else f'up to {per} vehicles each'
        rows.append(f'| {x["vehicles"]} | {x["processes"]}, {layout} | '
                    f'{figure(x, "real_time_factor")} | {figure(x, "cpu_s")} | '
                    f'{figure(x, "steal", 0, 100)} | {x["steps"]:.0f} | '
                    f'{x["recorder_missing_steps"]} | '
                    f'{"yes" if x["ok"] else x["reason"]} | '
                    + ' | '.join(control_cell(x, key) for key in CONTROLS) + ' |')
    for p in PAIRS:
        so = result.get(p.key)
        if so is None:
            continue
        until = result.get('pair_until_s', {}).get(p.key, UNTIL[p.key])
        rows += ['', f'{p.key.capitalize()}: {p.mission}, {until:g} s simulated, '
                 f'recorded: {figure(so, "real_time_factor_on")}x real time with {p.what} '
                 f'({figure(so, "cpu_s_on")} CPU s'
                 f'{"" if so["on_ok"] else ", " + so["reason_on"]}); control without them '
                 f'{figure(so, "real_time_factor_off")}x ({figure(so, "cpu_s_off")} CPU s'
                 f'{"" if so["off_ok"] else ", " + so["reason_off"]}); paired ratio '
                 f'{figure(so, "ratio", 2)}; the CPU it adds, by process: '
                 f'{added_cpu_text(so)}']
    rows.append('')
    rows += [f'- [{"x" if t["ok"] else " "}] {t["what"]}: '
             + (f'{t["value"]:.4g}' if isinstance(t['value'], float) else f'{t["value"]}')
             for t in result['targets']]
    return '\n'.join(rows)


def control_cell(row: dict, key: str) -> str:
    """A fleet's control ``key`` (:data:`CONTROLS`), or '-' where it was not flown."""
    if not math.isfinite(row[f'real_time_factor_{key}']):
        return '-'
    cell = f'{figure(row, f"real_time_factor_{key}")} / {figure(row, f"cpu_s_{key}")}'
    return cell if row[f'{key}_ok'] else cell + ' (failed)'


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and of every child it has waited for."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    return own.ru_utime + own.ru_stime + bench_report.children_cpu_s()


def cpu_ticks() -> tuple[int, int] | None:
    """(steal, total) ticks of the whole machine from /proc/stat (None where there is none)."""
    try:
        fields = [int(x) for x in Path('/proc/stat').read_text().split('\n', 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def steal_share(before: tuple[int, int] | None, after: tuple[int, int] | None) -> float:
    """The share of the machine's CPU time stolen by the hypervisor between two readings."""
    if before is None or after is None or after[1] <= before[1]:
        return math.nan
    return (after[0] - before[0]) / (after[1] - before[1])


if __name__ == '__main__':
    sys.exit(main())
