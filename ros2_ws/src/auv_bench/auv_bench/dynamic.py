"""``auv-bench dynamic``: the fleet against what it was not told of, on the in-process twin.

Per seed, a base mission (:func:`base_mission`: two vehicles 20 m abeam on a 240 m straight leg
at 1.5 m/s, l_min 5 m, a forward-looking sonar of 120 m) is flown once undisturbed; the leader's
true track of that flight places one obstacle per kind, everything drawn from the seed:

- ``uncharted``: a static sphere (radius 5-8 m, ``known: false``) on the leader's track at 45-60 %
  of its flight time;
- ``pop-up``: the same sphere, appearing when the leader is 60-120 m from it;
- ``crossing``: a submersible (radius 3-5 m) crossing the track at right angles at 0.5-1.5 m/s,
  at the meeting point when the leader is;
- ``head-on``: a submersible coming at the leader at 0.5-1.5 m/s along a line 20 degrees off the
  track's reverse (straight reverse would run it through the goal slots), meeting it likewise.

A submersible moves on a two-point track: it waits (at most 130 m from the meeting point, off
the path, 10 m inside the bounds) until the time that brings it to the meeting point with the
leader, then goes on as far past it and stops.

Configurations: ``full`` (re-planning and the reactive layer), ``blind`` (both off: the control
that must fail), ``reactive`` (the reactive layer alone), ``replan`` (re-planning alone) and
``oracle``. The oracle of a static kind flies the mission with the sphere ``known: true`` and
present from the start, so the start-up plan goes round it; the oracle of a moving kind is the
undisturbed flight (the submersible absent), the arrival a perfect avoidance at no cost would
reach.

Figures, measured on the truth (:meth:`auv_common.world.World.clearance`): success (the clock's
end rule, every vehicle at its slot, and over the whole run every vehicle's clearance to the
obstacle's surface and its distance to the other vehicle >= l_min), collisions (clearance < 0),
near misses (0 <= clearance < l_min), re-plans (``switched`` events), decision-to-path latency
(from ``decided`` to ``switched``, simulated s), planner CPU per re-plan (p50, p95), arrival
time over the oracle's, the formation error (|p_j - p_0 - (o_j - o_0)| of the follower, m)
RMS during avoidance (from the first step the obstacle is within sonar range of a vehicle to
the last vehicle's closest approach to it) and the time to re-form (from then to the first
step of 10 s with the error <= 1 m).

``--graph K`` flies the ``full`` configuration of every kind for the first K seeds again
through the real graph (``auv-mission FILE --seed S --json``) and sets the summary beside the
twin's flight: the end step, the re-plan decisions (vehicle and time), the smallest clearance,
and the planner's CPU and wall time per re-plan in the graph's processes.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from auv_bench.report import commit, fly_document, progress
from auv_common.cli import ArgumentParser
from auv_planner.mission import Mission, parse_mission

SUITE = 'dynamic'
KINDS = ('uncharted', 'pop-up', 'crossing', 'head-on')
CONFIGS = ('full', 'blind', 'reactive', 'replan', 'oracle')
#: The layers of each configuration but the oracle: (replan.enabled, reactive.enabled).
LAYERS = {'full': (True, True), 'blind': (False, False), 'reactive': (False, True),
          'replan': (True, False), 'oracle': (True, True)}
SPEED = 1.5                   # m/s
L_MIN = 5.0                   # m
SONAR_RANGE = 120.0           # m
#: Seconds the formation error must stay <= REFORM_M to count as re-formed.
REFORM_HOLD_S = 10.0
REFORM_M = 1.0                # m
#: Farthest a submersible waits from the meeting point [m].
WAIT_M = 130.0
HEAD_ON_ANGLE = math.radians(20.0)
#: How far inside the bounds a submersible stays [m].
BOUNDS_MARGIN = 10.0
TARGETS = {'success_full': 0.95, 'blind_at_most': 0.5, 'arrival_ratio': 1.10,
           'formation_rms_m': 5.0, 'reform_s': 60.0, 'graph_cpu_p95_s': 0.1}


def base_mission() -> dict[str, Any]:
    """The base mission as a mission file's mapping (module docstring); no obstacle."""
    return {
        'name': 'dynamic-base', 'bounds': {'min': [0, 0, 0], 'max': [300, 300, 60]},
        'safety_distance': L_MIN, 'goal': [250.0, 150.0, 20.0],
        'vehicles': [{'name': 'auv0', 'start': [10.0, 150.0, 20.0]},
                     {'name': 'auv1', 'start': [10.0, 170.0, 20.0], 'offset': [0.0, 20.0, 0.0]}],
        'formation': {'range': 200.0, 'speed': SPEED},
        'comms': {'model': 'bernoulli', 'dropout': 0.0, 'delay': 0.2, 'period': 0.5},
        'timing': {'dt': 0.1, 'max_time': 400.0},
        'sonar': {'range': SONAR_RANGE, 'fov': [130.0, 20.0], 'rate': 2.0},
    }


def with_layers(data: dict[str, Any], replan: bool, reactive: bool) -> dict[str, Any]:
    """``data`` with the ``replan:`` and ``reactive:`` blocks set."""
    return {**data, 'replan': {'enabled': replan}, 'reactive': {'enabled': reactive}}


@dataclass(frozen=True)
class Scenario:
    """One generated scenario: its obstacle entry, where and when it meets the leader.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    seed : int
        The seed it was drawn from.
    obstacle : dict
        The mission file's obstacle entry.
    meet : (3,) ndarray
        The meeting point on the leader's undisturbed track [m].
    t_meet : float
        When the undisturbed leader is there [s].
    """

    kind: str
    seed: int
    obstacle: dict[str, Any]
    meet: np.ndarray
    t_meet: float


def scenario(kind: str, seed: int, t: np.ndarray, leader: np.ndarray) -> Scenario:
    """Draw the obstacle of ``kind`` for ``seed`` on the leader's undisturbed track.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    seed : int
        Seed of the draw (with the kind's index).
    t : (T,) ndarray
        Step times of the undisturbed flight [s].
    leader : (T, 3) ndarray
        The leader's true positions [m].

    Returns
    -------
    Scenario
        The obstacle and its meeting point and time.
    """
    rng = np.random.default_rng([seed, KINDS.index(kind)])
    T = len(t)
    i = int(rng.uniform(0.45, 0.60) * (T - 1))
    meet, t_meet = leader[i].copy(), float(t[i])
    ahead = leader[min(i + 10, T - 1)] - leader[max(i - 10, 0)]
    ahead[2] = 0.0
    u = ahead / np.linalg.norm(ahead)                          # the track's direction there
    side = np.array([-u[1], u[0], 0.0]) * (1.0 if rng.uniform() < 0.5 else -1.0)
    rnd = [round(float(x), 3) for x in meet]
    if kind in ('uncharted', 'pop-up'):
        entry: dict[str, Any] = {'center': rnd, 'radius': round(float(rng.uniform(5, 8)), 2),
                                 'known': False}
        if kind == 'pop-up':
            d = rng.uniform(60.0, 120.0)
            gap = np.linalg.norm(leader[:i] - meet, axis=1)
            j = int(np.nonzero(gap <= d)[0][0]) if np.any(gap <= d) else 0
            entry['appear_at'] = round(float(t[j]), 1)
        return Scenario(kind, seed, entry, meet, t_meet)
    v = float(rng.uniform(0.5, 1.5))
    if kind == 'crossing':
        heading = side
    else:                          # towards the leader, 20 degrees off the track's reverse,
        # on the side away from the follower's slot (+y here)
        c, s = math.cos(HEAD_ON_ANGLE), math.sin(HEAD_ON_ANGLE)
        heading = -(c * u) + s * np.array([-u[1], u[0], 0.0])
    reach = min(WAIT_M, v * t_meet, _room(meet, heading), _room(meet, -heading))
    start, end = meet - heading * reach, meet + heading * reach
    t0 = t_meet - reach / v
    track = [[round(t0, 2), [round(float(x), 3) for x in start]],
             [round(t_meet + reach / v, 2), [round(float(x), 3) for x in end]]]
    if t0 <= 0.0:
        track[0][0] = 0.0
    return Scenario(kind, seed, {'track': track, 'radius': round(float(rng.uniform(3, 5)), 2),
                                 'known': False}, meet, t_meet)


def _room(point: np.ndarray, heading: np.ndarray) -> float:
    """How far [m] from ``point`` along the unit ``heading`` stays BOUNDS_MARGIN inside the
    base mission's bounds."""
    b = base_mission()['bounds']
    lo = np.array(b['min'], float) + BOUNDS_MARGIN
    hi = np.array(b['max'], float) - BOUNDS_MARGIN
    with np.errstate(divide='ignore', invalid='ignore'):
        s = np.where(heading > 0, (hi - point) / heading,
                     np.where(heading < 0, (lo - point) / heading, np.inf))
    return float(max(np.min(s), 0.0))


def oracle_obstacle(sc: Scenario) -> dict[str, Any] | None:
    """The oracle's obstacle entry: a static one charted from the start; None (absent) for
    a submersible."""
    if sc.kind in ('uncharted', 'pop-up'):
        return {'center': sc.obstacle['center'], 'radius': sc.obstacle['radius'],
                'known': True}
    return None


@dataclass
class Outcome:
    """The figures of one flight (module docstring).

    Attributes
    ----------
    kind, config : str
        Scenario kind and configuration.
    seed : int
        The seed.
    arrived : bool
        The clock's end rule: every vehicle at its slot.
    arrival_s : float
        Simulated time at the end [s] (NaN if not arrived).
    min_clearance : float
        Smallest true clearance of any vehicle to the obstacle's surface [m].
    min_separation : float
        Smallest distance between the two vehicles [m].
    success : bool
        Arrived, clearance and separation >= l_min throughout.
    replans : int
        ``switched`` events of the fleet.
    decisions : int
        ``decided`` events.
    latency_s : list of float
        Decision-to-path latency of each switch [s].
    cpu_s : list of float
        Planner CPU of each re-plan [s].
    reacting_s : float
        Simulated seconds the reactive layer replaced a reference (summed over vehicles).
    formation_rms : float
        Formation error RMS during avoidance [m].
    reform_s : float
        Time from the obstacle passed to re-formed [s] (NaN: never).
    wall_s : float
        Wall time of the flight [s].
    end_step : int
        The last step flown.
    decided : list of (str, float)
        Each re-plan decision: the vehicle and the simulated time [s].
    """

    kind: str
    config: str
    seed: int
    arrived: bool
    arrival_s: float
    min_clearance: float
    min_separation: float
    success: bool
    replans: int
    decisions: int
    latency_s: list[float] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)
    reacting_s: float = 0.0
    formation_rms: float = math.nan
    reform_s: float = math.nan
    wall_s: float = 0.0
    clearance: list[float] = field(default_factory=list, repr=False)   # per step, for plots
    end_step: int = 0
    decided: list[tuple[str, float]] = field(default_factory=list)     # (vehicle, at s)


def measure(kind: str, config: str, seed: int, mission: Mission, truth: Mission, run,
            wall_s: float) -> Outcome:
    """The figures of one twin flight ``run`` of ``mission``, measured on ``truth``'s world
    (the scenario's obstacle, also for the oracle flights).

    Returns
    -------
    Outcome
        Every figure of the module docstring.
    """
    dt = mission.timing.dt
    P, t = run.positions, run.t                                     # (V, T, 3), (T,)
    c = (truth.world.clearance(P, t)[..., 0] if len(truth.world)     # (V, T)
         else np.full(P.shape[:2], np.inf))
    finite = np.where(np.isfinite(c), c, np.nan)
    min_c = float(np.nanmin(finite)) if np.isfinite(finite).any() else math.inf
    sep = np.linalg.norm(P[1] - P[0], axis=-1)
    min_sep = float(np.nanmin(sep))
    arrived = run.end == 'arrived'
    ok = arrived and min_c >= L_MIN and min_sep >= L_MIN
    decided = [(n, e) for n, e in run.events if e.what == 'decided']
    switched = [(n, e) for n, e in run.events if e.what == 'switched']
    latency = []
    for n, e in switched:
        before = [d.step for m, d in decided if m == n and d.step < e.step]
        if before:
            latency.append((e.step - before[-1]) * dt)
    offsets = np.array([v.offset for v in mission.vehicles])
    err = np.linalg.norm(P[1] - P[0] - (offsets[1] - offsets[0]), axis=-1)   # (T,)
    near = np.nonzero(np.nan_to_num(c, nan=np.inf, posinf=np.inf).min(axis=0)
                      <= SONAR_RANGE)[0]
    rms, reform = math.nan, math.nan
    if near.size:
        passed = int(np.max(np.nanargmin(np.where(np.isfinite(c), c, np.inf), axis=1)))
        window = err[near[0]:passed + 1]
        rms = float(np.sqrt(np.nanmean(window ** 2)))
        hold = round(REFORM_HOLD_S / dt)
        good = err[passed:] <= REFORM_M
        for j in range(len(good)):
            if good[j:j + hold].all():
                reform = j * dt
                break
    reacting = 0.0 if run.reacting is None else float(run.reacting.sum()) * dt
    return Outcome(kind, config, seed, arrived, float(t[-1]) if arrived else math.nan, min_c,
                   min_sep, ok, len(switched), len(decided), latency,
                   [e.cpu_s for _, e in decided], reacting, rms, reform, wall_s,
                   np.nan_to_num(np.nanmin(c, axis=0), posinf=1e9).round(3).tolist(),
                   int(run.end_step), [(n, round(e.step * dt, 6)) for n, e in decided])


def fly_seed(seed: int, kinds, *, report=None, graph=None) -> list[Outcome]:
    """Every configuration of every kind for one seed.

    Parameters
    ----------
    seed : int
        The seed: the plan, the sims, the channel and the obstacles.
    kinds : sequence of str
        Kinds to fly.
    report : callable, optional
        Called with each :class:`Outcome` as it is measured.
    graph : callable, optional
        Called as ``graph(outcome, document)`` after each ``full`` flight, with the mission
        document it flew (to fly it through the graph as well).

    Returns
    -------
    list of Outcome
        One per (kind, configuration).
    """
    from auv_bringup import twin
    from auv_bringup.graph import GraphOptions

    opts = GraphOptions(seed=seed)
    base = base_mission()
    calm = parse_mission(with_layers(base, False, False))
    w0 = time.perf_counter()
    undisturbed = twin.fly(calm, opts)
    calm_wall = time.perf_counter() - w0
    out = []
    for kind in kinds:
        sc = scenario(kind, seed, undisturbed.t, undisturbed.positions[0])
        truth_data = {**base, 'obstacles': [sc.obstacle]}
        truth = parse_mission(truth_data)
        for config in CONFIGS:
            if config == 'oracle':
                ob = oracle_obstacle(sc)
                if ob is None:          # measured on its own world: the submersible absent
                    out.append(measure(kind, config, seed, calm, calm, undisturbed, calm_wall))
                    if report is not None:
                        report(out[-1])
                    continue
                else:
                    mission = parse_mission(with_layers({**base, 'obstacles': [ob]}, True, True))
                    w0 = time.perf_counter()
                    run = twin.fly(mission, opts)
                    wall = time.perf_counter() - w0
            else:
                doc = with_layers(truth_data, *LAYERS[config])
                mission = parse_mission(doc)
                w0 = time.perf_counter()
                run = twin.fly(mission, opts)
                wall = time.perf_counter() - w0
            o = measure(kind, config, seed, mission, truth, run, wall)
            out.append(o)
            if report is not None:
                report(o)
            if graph is not None and config == 'full':
                graph(o, doc)
    return out


def graph_row(twin: Outcome, summary: dict[str, Any]) -> dict[str, Any]:
    """A graph flight's summary beside the twin's ``full`` flight of the same kind and seed:
    end steps, re-plan decisions, smallest clearance, and the planner's CPU and wall time per
    re-plan in the graph (summary ``replans``); ``same`` when the steps, the decisions and the
    clearance (to 1e-6 m) agree."""
    replans = summary.get('replans') or []
    decided = [(r['vehicle'], round(float(r['at_s']), 6)) for r in replans]
    graph_c = summary.get('min_clearance_m')
    end = int(summary.get('steps', 0)) - 1
    clearance_ok = (graph_c is not None and math.isfinite(twin.min_clearance)
                    and abs(float(graph_c) - twin.min_clearance) <= 1e-6)
    return {'kind': twin.kind, 'seed': twin.seed, 'outcome': summary.get('outcome'),
            'twin_end_step': twin.end_step, 'graph_end_step': end,
            'twin_decided': [list(d) for d in twin.decided],
            'graph_decided': [list(d) for d in decided],
            'twin_min_clearance_m': twin.min_clearance, 'graph_min_clearance_m': graph_c,
            'graph_cpu_s': [float(r['cpu_s']) for r in replans],
            'graph_wall_s': [float(r['wall_s']) for r in replans],
            'same': (end == twin.end_step and decided == [tuple(d) for d in twin.decided]
                     and clearance_ok)}


def _pct(values, q: float) -> float:
    v = [x for x in values if math.isfinite(x)]
    return float(np.percentile(v, q)) if v else math.nan


def summarise(outcomes: list[Outcome]) -> dict[str, Any]:
    """Per kind and configuration: the rates and distributions of the table.

    Returns
    -------
    dict
        ``{kind: {config: figures}}``; arrival ratio against the same seed's oracle.
    """
    oracle = {(o.kind, o.seed): o.arrival_s for o in outcomes if o.config == 'oracle'}
    table: dict[str, Any] = {}
    for kind in KINDS:
        for config in CONFIGS:
            rows = [o for o in outcomes if o.kind == kind and o.config == config]
            if not rows:
                continue
            ratios = [o.arrival_s / oracle[(kind, o.seed)] for o in rows
                      if (kind, o.seed) in oracle and math.isfinite(o.arrival_s)]
            cpu = [c for o in rows for c in o.cpu_s]
            lat = [x for o in rows for x in o.latency_s]
            table.setdefault(kind, {})[config] = {
                'runs': len(rows),
                'success': sum(o.success for o in rows) / len(rows),
                'collisions': sum(o.min_clearance < 0 for o in rows),
                'near_misses': sum(0 <= o.min_clearance < L_MIN for o in rows),
                'arrived': sum(o.arrived for o in rows),
                'replans': sum(o.replans for o in rows),
                'latency_s_median': _pct(lat, 50),
                'cpu_s_p50': _pct(cpu, 50), 'cpu_s_p95': _pct(cpu, 95),
                'arrival_ratio_median': _pct(ratios, 50),
                'formation_rms_median_m': _pct([o.formation_rms for o in rows], 50),
                'formation_rms_max_m': max((o.formation_rms for o in rows
                                            if math.isfinite(o.formation_rms)),
                                           default=math.nan),
                'reform_s_median': _pct([o.reform_s for o in rows], 50),
                'reformed_within_60s': sum(o.reform_s <= 60.0 for o in rows),
                'min_clearance_m': min(o.min_clearance for o in rows),
                'reacting_s_median': _pct([o.reacting_s for o in rows], 50),
                'wall_s_median': _pct([o.wall_s for o in rows], 50),
            }
    return table


def targets(table: dict[str, Any], graph: Sequence[dict[str, Any]] = ()) -> list[dict[str, Any]]:
    """The targets against the table (one entry per (target, kind) with ``ok``) and, with
    graph flights, the planner's CPU per re-plan in the graph and the twin's agreement."""
    out = []
    if graph:
        cpu = [c for g in graph for c in g.get('graph_cpu_s', [])]
        p95 = _pct(cpu, 95)
        out.append({'target': 'graph: planner CPU per re-plan <= 0.1 s at p95', 'value': p95,
                    'wall_s_p95': _pct([w for g in graph for w in g.get('graph_wall_s', [])],
                                       95),
                    'ok': math.isfinite(p95) and p95 <= TARGETS['graph_cpu_p95_s']})
        same = sum(bool(g.get('same')) for g in graph)
        out.append({'target': 'graph: flies what the twin flies (end step, decisions, '
                              'clearance)', 'value': same, 'of': len(graph),
                    'ok': same == len(graph)})
    for kind, row in table.items():
        full = row.get('full')
        if full is not None:
            out.append({'target': f'{kind}: full success >= 95 %, 0 collisions',
                        'value': full['success'], 'collisions': full['collisions'],
                        'ok': full['success'] >= TARGETS['success_full']
                        and full['collisions'] == 0})
            r = full['arrival_ratio_median']
            out.append({'target': f'{kind}: full median arrival <= 1.10 x oracle',
                        'value': r, 'ok': math.isfinite(r) and r <= TARGETS['arrival_ratio']})
            f = full['formation_rms_max_m']
            out.append({'target': f'{kind}: formation RMS in avoidance <= 5 m (worst run)',
                        'value': f, 'ok': math.isfinite(f) and f <= TARGETS['formation_rms_m']})
            out.append({'target': f'{kind}: re-formed within 60 s (every run)',
                        'value': full['reformed_within_60s'], 'of': full['runs'],
                        'ok': full['reformed_within_60s'] == full['runs']})
        blind = row.get('blind')
        if blind is not None and kind != 'head-on':
            out.append({'target': f'{kind}: blind success <= 50 %', 'value': blind['success'],
                        'ok': blind['success'] <= TARGETS['blind_at_most']})
    return out


def _f(x: float, spec: str) -> str:
    return '-' if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, spec)


def text_table(table: dict[str, Any]) -> str:
    """The table as Markdown: a row per kind and configuration."""
    head = ('| kind | config | runs | success | collisions | near misses | re-plans | '
            'latency s | CPU p50/p95 ms | arrival / oracle | formation RMS m (median, worst) '
            '| re-formed <= 60 s | min clearance m |')
    lines = [head, '|' + ' --- |' * 13]
    for kind, row in table.items():
        for config, r in row.items():
            lines.append(
                f"| {kind} | {config} | {r['runs']} | {100 * r['success']:.0f} % | "
                f"{r['collisions']} | {r['near_misses']} | {r['replans']} | "
                f"{_f(r['latency_s_median'], '.1f')} | {_f(1e3 * r['cpu_s_p50'], '.0f')} / "
                f"{_f(1e3 * r['cpu_s_p95'], '.0f')} | {_f(r['arrival_ratio_median'], '.3f')} | "
                f"{_f(r['formation_rms_median_m'], '.2f')}, "
                f"{_f(r['formation_rms_max_m'], '.2f')} | "
                f"{r['reformed_within_60s']}/{r['runs']} | {r['min_clearance_m']:.2f} |")
    return '\n'.join(lines)


def graph_table(rows: list[dict[str, Any]]) -> str:
    """The graph flights beside the twin's as Markdown: a row per (kind, seed)."""
    lines = ['| kind | seed | end step graph / twin | re-plans | smallest clearance graph / '
             'twin m | planner CPU per re-plan ms (max) | wall ms (max) | the same |',
             '|' + ' --- |' * 8]
    for r in rows:
        if 'error' in r:
            lines.append(f"| {r['kind']} | {r['seed']} | {r['error']} | | | | | no |")
            continue
        lines.append(
            f"| {r['kind']} | {r['seed']} | {r['graph_end_step']} / {r['twin_end_step']} | "
            f"{len(r['graph_decided'])} | {_f(r['graph_min_clearance_m'], '.3f')} / "
            f"{_f(r['twin_min_clearance_m'], '.3f')} | "
            f"{_f(1e3 * max(r['graph_cpu_s'], default=math.nan), '.0f')} | "
            f"{_f(1e3 * max(r['graph_wall_s'], default=math.nan), '.0f')} | "
            f"{'yes' if r['same'] else 'no'} |")
    return '\n'.join(lines)


def plot(outcomes: list[Outcome], path: Path, dt: float) -> None:
    """Clearance over time of the first seed's flights of each kind, every configuration
    but the oracle, with l_min, to the PNG ``path``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    kinds = [k for k in KINDS if any(o.kind == k for o in outcomes)]
    fig, axes = plt.subplots(len(kinds), 1, figsize=(8, 2.6 * len(kinds)), squeeze=False)
    for ax, kind in zip(axes[:, 0], kinds, strict=True):
        rows = [o for o in outcomes if o.kind == kind]
        seed = min(o.seed for o in rows)
        for o in rows:
            if o.seed != seed or o.config == 'oracle':
                continue
            c = np.array(o.clearance)
            ax.plot(np.arange(len(c)) * dt, np.where(c > 1e8, np.nan, c), label=o.config)
        ax.axhline(L_MIN, color='k', ls='--', lw=0.8, label='l_min')
        ax.axhline(0.0, color='r', lw=0.8)
        ax.set_ylim(-10, 60)
        ax.set_ylabel('clearance m')
        ax.set_title(f'{kind} (seed {seed}): nearest vehicle to the obstacle surface')
        ax.legend(fontsize=7, ncol=5, loc='upper right')
    axes[-1, 0].set_xlabel('t s')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Fly every seed, kind and configuration, print the table; write results.json and the
    PNG in ``--out``. 0 if every target holds, 1 if one is missed, 2 on a bad option, 130
    when interrupted (what finished is kept)."""
    ap = ArgumentParser(prog='auv-bench dynamic', description=__doc__.split('\n')[0])
    ap.add_argument('--kinds', nargs='+', default=list(KINDS), metavar='KIND',
                    help=f'scenario kinds (default all: {", ".join(KINDS)})')
    ap.add_argument('--seeds', type=int, default=20, help='seeds per kind (default 20)')
    ap.add_argument('--first-seed', type=int, default=0, help='first seed (default 0)')
    ap.add_argument('--out', type=Path, default=Path('dynamic-results'),
                    help='directory of results.json, dynamic.md and clearance.png '
                         '(default dynamic-results)')
    ap.add_argument('--graph', type=int, default=0, metavar='K',
                    help='fly the full configuration of every kind for the first K seeds '
                         'through the real graph as well (default 0)')
    args = ap.parse_args(argv)
    bad = [k for k in args.kinds if k not in KINDS]
    if bad:
        print(f'auv-bench dynamic: --kinds: unknown kind {bad[0]!r} (choose from '
              f'{", ".join(KINDS)})', file=sys.stderr)
        return 2
    if args.seeds < 1:
        print(f'auv-bench dynamic: --seeds: must be at least 1 (got {args.seeds})',
              file=sys.stderr)
        return 2
    if args.first_seed < 0:
        print(f'auv-bench dynamic: --first-seed: must be >= 0 (got {args.first_seed})',
              file=sys.stderr)
        return 2
    if args.graph < 0:
        print(f'auv-bench dynamic: --graph: must be >= 0 (got {args.graph})', file=sys.stderr)
        return 2
    if args.out.exists() and not args.out.is_dir():
        print(f'auv-bench dynamic: --out: {args.out} is not a directory', file=sys.stderr)
        return 2
    kinds = [k for k in KINDS if k in args.kinds]
    outcomes: list[Outcome] = []
    cpu0 = time.process_time()
    interrupted = False

    def said(o: Outcome) -> None:
        progress(SUITE, f'seed {o.seed} {o.kind:9s} {o.config:8s} '
                        f'{"ok  " if o.success else "FAIL"} clearance {o.min_clearance:6.2f} m, '
                        f're-plans {o.replans}, {o.wall_s:.1f} s wall')
        outcomes.append(o)

    graph_rows: list[dict[str, Any]] = []
    workdir = Path(tempfile.mkdtemp(prefix='auv-bench-dynamic-'))

    def through_graph(o: Outcome, doc: dict[str, Any]) -> None:
        name = f'{o.kind}-s{o.seed}'
        try:
            row = graph_row(o, fly_document({**doc, 'name': name}, o.seed, workdir, name))
        except (RuntimeError, subprocess.TimeoutExpired) as exc:
            row = {'kind': o.kind, 'seed': o.seed, 'same': False, 'error': str(exc)}
        graph_rows.append(row)
        progress(SUITE, f'graph seed {o.seed} {o.kind}: '
                        + (f"end step {row['graph_end_step']} (twin {row['twin_end_step']}), "
                           f"{len(row['graph_decided'])} re-plans, "
                           f"{'the same' if row['same'] else 'NOT the same'}"
                           if 'error' not in row else row['error']))

    try:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            graph = through_graph if seed < args.first_seed + args.graph else None
            fly_seed(seed, kinds, report=said, graph=graph)
    except KeyboardInterrupt:
        interrupted = True
        progress(SUITE, f'interrupted: keeping the {len(outcomes)} flights that finished')
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    if not outcomes:
        return 130 if interrupted else 1
    table = summarise(outcomes)
    report: dict[str, Any] = {
        'suite': SUITE, 'commit': commit(), 'date': datetime.now(UTC).strftime('%Y-%m-%d'),
        'seeds': sorted({o.seed for o in outcomes}), 'kinds': kinds,
        'cpu_s': time.process_time() - cpu0, 'interrupted': interrupted,
        'table': table, 'targets': targets(table, graph_rows), 'graph': graph_rows,
        'runs': [{k: v for k, v in o.__dict__.items() if k != 'clearance'} for o in outcomes]}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'results.json').write_text(json.dumps(report, indent=1) + '\n')
    text = text_table(table) + (('\n\n' + graph_table(graph_rows)) if graph_rows else '')
    (args.out / 'dynamic.md').write_text(text + '\n')
    plot(outcomes, args.out / 'clearance.png', base_mission()['timing']['dt'])
    print(text)
    for t in report['targets']:
        print(f"{'ok  ' if t['ok'] else 'MISS'} {t['target']}: {t['value']}")
    if interrupted:
        return 130
    return 0 if all(t['ok'] for t in report['targets']) else 1


if __name__ == '__main__':
    sys.exit(main())
