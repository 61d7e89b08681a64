"""``auv-mission MISSION``: fly a mission through the whole node graph and summarise it.

Starts the planner, clock, channel, recorder and, per vehicle, simulator, controller and
formation node as separate processes from their entry points, in a ROS domain of its own with
DDS kept on localhost; waits until every node is up; shows progress on one line; stops when every
vehicle has reached its goal slot, or fails with the reason (a node died: which; a timeout; a
collision). Ctrl-C or SIGTERM stops every child and leaves a finalised recording.

The library entry is :func:`run_mission`, which returns a :class:`MissionSummary`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import yaml

from auv_bringup import metrics
from auv_bringup.supervisor import Supervisor, SupervisorError
from auv_planner.errors import PlannerError
from auv_planner.mission import Mission, load_mission

#: How long after the last follower joins its formation slot the formation error starts to
#: count: the SMC needs a few seconds to settle on the junction of approach leg and formation.
SETTLE_S = 20.0
#: Two vehicles closer than this have collided (the paper's AUV is 4.215 m long).
HULL_LENGTH_M = 4.215
#: Vehicles composed into one process each above this fleet size (discovery reaches ~32
#: participants per host with LOCALHOST; four processes per vehicle would exceed it).
COMPOSE_ABOVE = 6


class MissionFailed(Exception):
    """The mission ended without every vehicle at its goal; the message says why."""


class Interrupted(Exception):
    pass


class _StopFlag:
    """Set by SIGINT/SIGTERM. The handler only sets it: an exception raised inside a signal
    handler can surface in the middle of rclpy's C++ code, which mangles it; the loops below
    check the flag between spins and raise :class:`Interrupted` themselves."""

    requested = False

    @classmethod
    def handler(cls, signum, frame) -> None:
        cls.requested = True

    @classmethod
    def check(cls) -> None:
        if cls.requested:
            raise Interrupted()


@dataclass
class RunOptions:
    seed: int = 1
    dropout: float | None = None
    bag: Path | None = None
    realtime: bool = False
    timeout: float = 900.0
    goal_tolerance: float = 2.0
    algorithm: str = 'gwo'
    domain: int | None = None
    compose: bool | None = None
    record: bool = True
    progress: bool = True
    until: float | None = None  # stop after this many simulated seconds (a partial run)


@dataclass
class VehicleSummary:
    name: str
    path_length_planned_m: float
    path_length_flown_m: float
    rms_tracking_error_m: float
    final_error_m: float
    arrival_time_s: float


@dataclass
class MissionSummary:
    mission: str
    seed: int
    dropout: float
    completed: bool
    reason: str
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    steps: int
    formation_error_rms_m: float
    formed_at_s: float
    sync_error_rms_s: float
    arrival_spread_s: float
    min_separation_m: float
    min_clearance_m: float
    safety_distance_m: float
    bag: str
    vehicles: list[VehicleSummary] = field(default_factory=list)

    def as_dict(self) -> dict:
        return _finite(asdict(self))


def _finite(obj):
    """JSON has no inf/nan: write them as null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj


# --------------------------------------------------------------------------- the graph


def effective_mission_file(source: Path, opts: RunOptions, run_dir: Path) -> Path:
    """The mission file every node reads: ``source`` with the run's overrides applied.

    The nodes take the mission as a file, so an override (``--dropout``) is written into a copy
    in the run directory rather than passed as a parameter that some nodes would not see.
    """
    if opts.dropout is None:
        return source
    from auv_planner.scenario import read_yaml
    data = read_yaml(source)
    data.setdefault('comms', {})['dropout'] = float(opts.dropout)
    out = run_dir / source.name
    run_dir.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    load_mission(out)  # the override must pass the same validation as the file
    return out


def node_parameters(mission: Mission, mission_file: Path, opts: RunOptions) -> dict:
    """ROS parameters of every node of the graph, keyed by fully qualified node name."""
    m = mission
    dt = m.timing.dt
    names = m.names
    sim_time = {'use_sim_time': True}
    params: dict[str, dict] = {
        '/planner': {'mission': str(mission_file), 'seed': opts.seed,
                     'algorithm': opts.algorithm},
        '/clock': {'vehicles': names, 'dt': dt, 'realtime': opts.realtime,
                   'max_time': m.timing.max_time},
        '/comms': {**sim_time, 'mission_file': str(mission_file), 'seed': opts.seed},
    }
    for k, v in enumerate(m.vehicles):
        ns = f'/{v.name}'
        params[f'{ns}/sim'] = {**sim_time, 'dt': dt, 'seed': opts.seed * 1000 + k,
                               'initial_pose': [*v.start, _initial_yaw(m, v)],
                               'current_mean': list(m.current.mean),
                               'current_sigma': list(m.current.sigma),
                               'current_time_constant': m.current.time_constant}
        params[f'{ns}/controller'] = {**sim_time}
        params[f'{ns}/formation'] = {**sim_time, 'mission_file': str(mission_file)}
    return params


def _initial_yaw(m: Mission, v) -> float:
    """Start facing the goal slot, so the first metres need no turn on the spot."""
    k = m.names.index(v.name)
    d = m.goal_of(k) - np.array(v.start)
    return float(math.atan2(d[1], d[0]))


def write_params_file(params: dict, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {name: {'ros__parameters': p} for name, p in params.items()}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def start_graph(sup: Supervisor, mission: Mission, params_file: Path, opts: RunOptions,
                compose: bool) -> None:
    ros = ['--ros-args', '--params-file', str(params_file)]
    if opts.record and opts.bag is not None:
        sup.start('recorder', 'auv-record', ['--output', str(opts.bag), '--use-sim-time'],
                  stop_order=2)
    sup.start('comms', 'auv-comms', [*ros, '-r', '__node:=comms'], stop_order=1)
    for v in mission.vehicles:
        ns = ['-r', f'__ns:=/{v.name}']
        if compose:
            sup.start(f'{v.name}/vehicle', 'auv-vehicle', [*ros, *ns], stop_order=1)
            continue
        sup.start(f'{v.name}/sim', 'auv-sim', [*ros, *ns, '-r', '__node:=sim'], stop_order=1)
        sup.start(f'{v.name}/controller', 'auv-controller',
                  [*ros, *ns, '-r', '__node:=controller'], stop_order=1)
        sup.start(f'{v.name}/formation', 'auv-formation',
                  [*ros, *ns, '-r', '__node:=formation'], stop_order=1)
    sup.start('planner', 'auv-planner', [*ros, '-r', '__node:=planner'], stop_order=1)


def start_clock(sup: Supervisor, params_file: Path) -> None:
    """The clock last: until it ticks, nothing advances, so nobody can miss a step."""
    sup.start('clock', 'auv-clock', ['--ros-args', '--params-file', str(params_file), '-r',
                                     '__node:=clock'], stop_order=0)


def expected_nodes(mission: Mission) -> set[str]:
    """Every node but the clock (composed vehicles keep their three node names)."""
    nodes = {'/planner', '/comms'}
    for v in mission.vehicles:
        nodes |= {f'/{v.name}/sim', f'/{v.name}/controller', f'/{v.name}/formation'}
    return nodes


# --------------------------------------------------------------------------- running


def run_mission(mission_file: str | Path, opts: RunOptions, *,
                log=lambda text: print(text, file=sys.stderr)) -> MissionSummary:
    """Fly ``mission_file`` through the real graph; return the summary (also on failure)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from auv_bringup.monitor_node import MonitorNode

    mission = load_mission(mission_file)
    run_dir = (opts.bag.parent / f'.{opts.bag.name}.logs' if opts.bag
               else Path('bags') / f'.{mission.name}.logs')
    mission_path = effective_mission_file(Path(_resolve(mission_file)), opts, run_dir)
    mission = load_mission(mission_path)
    names = mission.names
    compose = opts.compose if opts.compose is not None else len(names) > COMPOSE_ABOVE
    domain = opts.domain if opts.domain is not None else random.randint(1, 100)
    params_file = write_params_file(node_parameters(mission, mission_path, opts),
                                    run_dir / 'params.yaml')
    env = {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'PYTHONUNBUFFERED': '1'}
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # our own node too
    sup = Supervisor(run_dir, env)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    monitor = MonitorNode(names, context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(monitor)
    goals = np.array([mission.goal_of(k) for k in range(len(names))])
    centers, radii = mission.scenario.centers, mission.scenario.radii
    reason, completed = '', False
    wall0 = time.monotonic()
    _StopFlag.requested = False
    previous = {s: signal.signal(s, _StopFlag.handler) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        start_graph(sup, mission, params_file, opts, compose)
        log(f'{mission.name}: {len(names)} vehicles, {len(sup.children)} processes, '
            f'ROS domain {domain}, logs in {run_dir}')
        _wait_for_nodes(executor, monitor, sup, expected_nodes(mission), timeout=60.0)
        listeners = ['mission_monitor'] + (['recorder'] if opts.record and opts.bag else [])
        _wait_for_listeners(executor, monitor, sup, names, listeners, timeout=30.0)
        start_clock(sup, params_file)
        _wait_for_nodes(executor, monitor, sup, {'/clock'}, timeout=30.0)
        last_progress = 0.0
        period = 0.5 if sys.stderr.isatty() else 5.0  # one updating line, or a line per 5 s
        checked = 0  # monitor.complete[:checked] has been checked for collisions
        while True:
            # Spin a tenth of a second between checks: the checks are vectorised over every
            # step that arrived meanwhile, so the monitor costs the graph little CPU.
            until = time.monotonic() + 0.1
            while time.monotonic() < until:
                executor.spin_once(timeout_sec=0.02)
                _StopFlag.check()
            _raise_if_dead(sup)
            steps = monitor.complete[checked:]
            checked += len(steps)
            if steps:
                batch = monitor.positions_at(steps)  # (V, n, 3)
                _check_collisions(names, batch, steps, centers, radii)
                if np.all(np.linalg.norm(batch[:, -1] - goals, axis=1) <= opts.goal_tolerance):
                    completed, reason = True, 'every vehicle reached its goal slot'
                    break
            sim_t = monitor.clock_ns * 1e-9
            if opts.until is not None and sim_t >= opts.until:
                reason = f'stopped at t = {opts.until:g} s as asked (--until)'
                break
            if sim_t > mission.timing.max_time:
                raise MissionFailed(f'timeout: simulated time passed timing.max_time = '
                                    f'{mission.timing.max_time:g} s')
            if time.monotonic() - wall0 > opts.timeout:
                raise MissionFailed(f'timeout: {opts.timeout:g} s of wall time passed '
                                    f'(simulated t = {sim_t:.1f} s)')
            now = time.monotonic()
            if opts.progress and now - last_progress > period:
                last_progress = now
                _progress(log, monitor, mission, goals, sim_t)
    except MissionFailed as exc:
        reason = str(exc)
    except Interrupted:
        reason = 'interrupted'
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        if opts.progress:
            log('')
        sup.stop()
        end = time.monotonic()
        summary = _summarise(mission, monitor, opts, completed, reason, end - wall0, goals)
        executor.shutdown()
        monitor.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return summary


def _resolve(path: str | Path) -> str:
    from auv_planner.scenario import find_data_file
    return str(find_data_file(path, 'missions', package='auv_bringup').resolve())


def _raise_if_dead(sup: Supervisor, when: str = '') -> None:
    """MissionFailed naming the first child that exited unasked, with its last log lines."""
    dead = sup.dead()
    if dead:
        c = dead[0]
        raise MissionFailed(f'{c.label} died{when} (exit code {c.returncode}): '
                            f'{c.tail(3) or "no output"}')


def _wait_for_nodes(executor, monitor, sup, expected: set[str], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        executor.spin_once(timeout_sec=0.1)
        _StopFlag.check()
        _raise_if_dead(sup, ' at start-up')
        up = {('/' + n if ns == '/' else f'{ns}/{n}')
              for n, ns in monitor.get_node_names_and_namespaces()}
        missing = expected - up
        if not missing:
            return
        if time.monotonic() > deadline:
            raise MissionFailed(f'nodes not up after {timeout:g} s: {", ".join(sorted(missing))}')


def _wait_for_listeners(executor, monitor, sup, names, listeners, timeout: float) -> None:
    """Wait until the monitor (and recorder) subscribe to every vehicle's lockstep topics."""
    watched = {'mission_monitor': ('odom', 'control/error', 'comms/tx'),
               'recorder': ('odom', 'thrust', 'reference', 'control/error', 'comms/tx',
                            'comms/rx')}
    wanted = [(f'/{n}/{t}', who) for who in listeners for n in names for t in watched[who]]
    deadline = time.monotonic() + timeout
    while True:
        executor.spin_once(timeout_sec=0.1)
        _StopFlag.check()
        missing = [(t, who) for t, who in wanted
                   if who not in {i.node_name for i in monitor.get_subscriptions_info_by_topic(t)}]
        if not missing:
            return
        _raise_if_dead(sup, ' at start-up')
        if time.monotonic() > deadline:
            t, who = missing[0]
            raise MissionFailed(f'{who} did not subscribe to {t} within {timeout:g} s')


def _check_collisions(names, batch: np.ndarray, steps: list[int], centers, radii) -> None:
    """Raise MissionFailed at the first step of ``batch`` (V, n, 3) with a collision."""
    if len(radii):
        gaps = np.linalg.norm(batch[:, :, None, :] - centers, axis=-1) - radii  # (V, n, K)
        v, i, k = np.unravel_index(np.argmin(gaps), gaps.shape)
        if gaps[v, i, k] < 0:
            raise MissionFailed(f'collision: {names[v]} inside obstacles[{k}] at t = '
                                f'{steps[i] * 1e-9:.1f} s, {batch[v, i].round(1).tolist()}')
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            d = np.linalg.norm(batch[a] - batch[b], axis=1)
            i = int(np.argmin(d))
            if d[i] < HULL_LENGTH_M:
                raise MissionFailed(f'collision: {names[a]} and {names[b]} {d[i]:.2f} m apart '
                                    f'at t = {steps[i] * 1e-9:.1f} s')


def _progress(log, monitor, mission, goals, sim_t) -> None:
    parts = [f't={sim_t:7.1f} s', f'{monitor.real_time_factor():5.1f}x']
    for k, n in enumerate(mission.names):
        if n not in monitor.last:
            parts.append(f'{n}: waiting')
            continue
        p = np.asarray(monitor.last[n][1][:3])
        togo = float(np.linalg.norm(p - goals[k]))
        frac = _progress_along(monitor.paths.get(n), p)
        parts.append(f'{n} {frac:4.0%} {togo:6.1f} m to go')
    line = '  '.join(parts)
    if sys.stderr.isatty():
        sys.stderr.write('\r' + line[:200].ljust(120))
        sys.stderr.flush()
    else:
        log(line)


def _progress_along(path, p) -> float:
    if path is None or len(path[0]) < 2:
        return 0.0
    pts = path[0]
    seg = np.diff(pts, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    t = np.clip(np.einsum('ij,ij->i', p - pts[:-1], seg) / np.maximum(lengths ** 2, 1e-12), 0, 1)
    d = np.linalg.norm(pts[:-1] + t[:, None] * seg - p, axis=1)
    i = int(np.argmin(d))
    return float((lengths[:i].sum() + t[i] * lengths[i]) / max(lengths.sum(), 1e-9))


def _summarise(mission, monitor, opts, completed, reason, wall, goals) -> MissionSummary:
    names = mission.names
    t, tracks = monitor.tracks()
    pos = tracks[..., :3]
    offsets = np.array([v.offset for v in mission.vehicles])
    joins = [_join_time(monitor.paths, names[0], n, offsets[k]) for k, n in enumerate(names)]
    formed_at = max(joins) + SETTLE_S if joins else 0.0  # inf: the fleet never formed
    has = len(t) > 0
    arrivals = metrics.arrival_times(pos, goals, t, opts.goal_tolerance) if has else np.full(
        len(names), np.nan)
    vehicles = []
    for k, n in enumerate(names):
        err = monitor.error_array(n)
        planned = monitor.paths.get(n)
        vehicles.append(VehicleSummary(
            name=n,
            path_length_planned_m=metrics.path_length(planned[0]) if planned else float('nan'),
            path_length_flown_m=metrics.path_length(pos[k]) if has else 0.0,
            rms_tracking_error_m=metrics.rms(np.linalg.norm(err[:, 1:4], axis=1)),
            final_error_m=float(np.linalg.norm(pos[k, -1] - goals[k])) if has else float('nan'),
            arrival_time_s=float(arrivals[k])))
    sim_t = float(t[-1]) if has else 0.0
    dropout = mission.comms.dropout if opts.dropout is None else opts.dropout
    return MissionSummary(
        mission=mission.name, seed=opts.seed, dropout=dropout, completed=completed,
        reason=reason, sim_time_s=sim_t, wall_time_s=wall,
        real_time_factor=monitor.real_time_factor(), steps=len(t),
        formation_error_rms_m=metrics.formation_error_rms(pos, offsets, t, formed_at)
        if has else float('nan'),
        formed_at_s=formed_at,
        sync_error_rms_s=metrics.sync_error_rms(monitor.theta_array()[1]),
        arrival_spread_s=float(np.nanmax(arrivals) - np.nanmin(arrivals))
        if np.all(np.isfinite(arrivals)) else float('nan'),
        min_separation_m=metrics.min_separation(pos) if has else float('nan'),
        min_clearance_m=metrics.min_clearance(pos, mission.scenario.centers,
                                              mission.scenario.radii) if has else float('nan'),
        safety_distance_m=mission.scenario.safety_distance,
        bag=str(opts.bag) if opts.bag else '',
        vehicles=vehicles)


def _join_time(paths: dict, leader: str, name: str, offset: np.ndarray) -> float:
    """Nominal time from which ``name``'s path is the leader's path translated by ``offset``:
    the earliest waypoint from which every waypoint lies on the translate at its own stamp."""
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


# --------------------------------------------------------------------------- command line


def format_table(summaries: list[MissionSummary]) -> str:
    head = ('| mission | done | sim s | wall s | RTF | formation RMS m | min sep m | '
            'min clear m | worst track RMS m | arrival spread s |')
    rows = [head, '|' + '---|' * 10]
    for s in summaries:
        worst = max((v.rms_tracking_error_m for v in s.vehicles), default=float('nan'))
        rows.append(f'| {s.mission} | {"yes" if s.completed else "NO"} | {s.sim_time_s:.0f} | '
                    f'{s.wall_time_s:.0f} | {s.real_time_factor:.1f} | '
                    f'{s.formation_error_rms_m:.2f} | {s.min_separation_m:.1f} | '
                    f'{s.min_clearance_m:.1f} | {worst:.2f} | {s.arrival_spread_s:.1f} |')
    return '\n'.join(rows)


def format_summary(s: MissionSummary) -> str:
    lines = [f'{s.mission}: {"completed" if s.completed else "FAILED"} ({s.reason})',
             f'  simulated {s.sim_time_s:.1f} s in {s.wall_time_s:.1f} s wall '
             f'({s.real_time_factor:.1f}x real time, {s.steps} steps)',
             f'  formation error RMS {s.formation_error_rms_m:.2f} m (from t = '
             f'{s.formed_at_s:.0f} s), sync error RMS {s.sync_error_rms_s:.2f} s, '
             f'min separation {s.min_separation_m:.1f} m, '
             f'min clearance {s.min_clearance_m:.1f} m (l_min {s.safety_distance_m:g} m)']
    for v in s.vehicles:
        lines.append(f'  {v.name}: planned {v.path_length_planned_m:.1f} m, flown '
                     f'{v.path_length_flown_m:.1f} m, tracking RMS {v.rms_tracking_error_m:.2f} '
                     f'm, final error {v.final_error_m:.2f} m, arrived t = '
                     f'{v.arrival_time_s:.1f} s')
    if s.bag:
        lines.append(f'  recording: {s.bag}')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='auv-mission', description=__doc__.split('\n\n')[0])
    ap.add_argument('mission', help='mission file, or the name of a shipped mission')
    ap.add_argument('--seed', type=int, default=1, help='seed of planner, channel and current')
    ap.add_argument('--dropout', type=float, help='override comms.dropout (0 <= p < 1)')
    ap.add_argument('--bag', type=Path, help='record to this rosbag2 directory (must not exist)')
    ap.add_argument('--realtime', action='store_true', help='pace the clock with the wall clock')
    ap.add_argument('--timeout', type=float, default=900.0, help='wall-clock limit, seconds')
    ap.add_argument('--until', type=float, help='stop after this many simulated seconds '
                    '(a partial run: exit 0 if nothing failed before)')
    ap.add_argument('--algorithm', choices=['gwo', 'ga'], default='gwo')
    ap.add_argument('--domain', type=int, help='ROS domain id (default: a random one in 1-100)')
    ap.add_argument('--compose', action=argparse.BooleanOptionalAction, default=None,
                    help=f'one process per vehicle (default: above {COMPOSE_ABOVE} vehicles)')
    ap.add_argument('--json', action='store_true', help='print the summary as one JSON object')
    args = ap.parse_args(argv)
    if args.dropout is not None and not 0.0 <= args.dropout < 1.0:
        print(f'auv-mission: --dropout must be in [0, 1) (got {args.dropout})', file=sys.stderr)
        return 2
    if args.domain is not None and not (0 <= args.domain <= 101 or 215 <= args.domain <= 232):
        print(f'auv-mission: --domain must be in 0-101 or 215-232 (got {args.domain})',
              file=sys.stderr)
        return 2
    if args.bag is not None and args.bag.exists():
        print(f'auv-mission: --bag {args.bag} exists already; choose a new directory',
              file=sys.stderr)
        return 2
    opts = RunOptions(seed=args.seed, dropout=args.dropout, bag=args.bag,
                      realtime=args.realtime, timeout=args.timeout, algorithm=args.algorithm,
                      compose=args.compose, record=args.bag is not None, domain=args.domain,
                      until=args.until)
    try:
        summary = run_mission(args.mission, opts)
    except PlannerError as exc:
        print(f'auv-mission: {exc}', file=sys.stderr)
        return 2
    except SupervisorError as exc:
        print(f'auv-mission: {exc}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(summary.as_dict()))
    else:
        print(format_summary(summary))
    if summary.reason == 'interrupted':
        return 130
    partial = args.until is not None and summary.reason.startswith('stopped at')
    return 0 if summary.completed or partial else 1


if __name__ == '__main__':
    sys.exit(main())
