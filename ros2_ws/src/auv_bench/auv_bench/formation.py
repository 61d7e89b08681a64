"""``auv-bench formation``: the formation under faults and message loss, a sweep.

Cases, each on a rich paper mission:

* ``nominal``: the same-source mission (formed from the start), no fault: the control showing
  that without a fault nothing needs communication.
* ``slow-follower``: the same mission, auv1's thrust at 25 % from 60 s.
* ``leader-hold``: the same mission, the leader holds 40 s from 60 s.
* ``slow-follower-different-sources``: the different-sources mission, auv1's thrust at 25 %
  from 30 s after the last follower has joined its slot. Joined means its reference (theta,
  nominal time along its own path) has reached the nominal time from which its path is the
  leader's translated (``auv_viz.metrics.join_time``); the fleet's theta runs behind the clock, so
  that happens after the nominal join, at a time a fault-free probe flight of the same seed
  finds (the plan, and so the join, depends on the seed).
* ``slow-follower-cut-off``: the slow follower whose links are cut from the fault on (a
  ``comms`` fault on auv1, dropout 1, to the end), on the loss-free bernoulli channel only:
  beside the slow follower at dropout 0 (everyone waits for it) and at dropout 1 (nobody hears
  anybody), it shows that the consensus is what holds a follower in place, and that the others
  keep theirs without it (per-follower figures, ``follower_rms_m``).
* ``wide-area``: the shipped ``wide-area-acoustic`` mission, no fault: vehicles that start 600
  to 850 m apart, beyond the acoustic critical range, so range loss drops packets until the
  approach legs close in; on the acoustic channels only, formation error from the last join.
* ``generated-SEED-INDEX``: fault missions drawn from a seed (:mod:`auv_bench.formation_missions`:
  heading, obstacles, two faults of the schema's kinds at random times), ``--generated`` of
  them; on bernoulli at dropout 0 and 1 and acoustic, formation error from the first fault.

Channels: ``bernoulli`` (independent) and ``gilbert-elliott`` (bursty) loss at every dropout
(default 0, 0.2, 0.4, 0.6, 0.8 and 1: the ablation, no message delivered), plus the acoustic
model at its defaults (its own dropout, 0) and with 30 % bursty loss on top. Seeds 1..5.

Law controls (``--laws``), each case on bernoulli at dropout 0 and acoustic at its defaults,
on the twin (``fly(..., consensus=...)``): ``no-eq40``, eq. 40's gain terms off (beta = delta_c
= 0) with the pace term kappa and the run-ahead brake kept; ``eq40-only``, eq. 40 kept with the
pace term (rate_gain = 0) and the brake (max_lead = 1e6 s) off. Beside the shipped law and the
dropout-1 ablation they say which part of the law holds the fleet (:func:`law_controls`).

Every run is a task of the sweep engine (:func:`auv_campaign.run_tasks`: a Dask LocalCluster,
one row per flight in ``--out``'s runs.jsonl, a rerun into the same folder flying only what is
missing): the in-process twin of the node graph (:func:`auv_bringup.twin.fly`: the same cores,
configured from the launcher's node parameters) inside the worker; ``--graph`` flies the same
sweep through the real graph (``auv-mission`` with a recording, a subprocess, read back for
the positions), one flight at a time. A small twin-vs-graph control runs by default
(``--no-graph-check`` skips it): the slow follower at dropout 0 and 1, seed 1, flown both ways,
end step and formation error side by side; the graph's figure is the one ``auv-mission``
prints, so the control says whether the twin measures what a user meets.

Figures of merit per run (:mod:`auv_viz.metrics`): formation error RMS and max over the
followers from the first fault (``nominal``: from the same 60 s; different sources: the fault,
30 s after the last follower has joined, so the junction of approach leg and formation is not
counted: the PASS line gives the max from the join too) up to the leader's arrival at its
goal (2 m); synchronisation error (RMS pairwise spread of theta, the whole run, as
``auv-mission`` reports it); arrival spread; the smallest separation and obstacle clearance
over the whole run; completed (every vehicle at its goal slot). Each cell (case x channel x
dropout) is reduced to the median and inter-quartile range over the seeds.

Targets (the PASS/FAIL lines): for each faulted case, bernoulli at dropout 0: formation error
RMS <= 2 m and max <= 5 m (medians), separation >= 2 l_min and every vehicle at its goal on
every seed; at dropout 1 the RMS at least 5x the dropout-0 figure (coordination is what holds
the fleet); acoustic with 30 % bursty loss: RMS <= 5 m, completed and no collision on every
seed; dropout 0.8 (both loss laws, every case): completed and no collision on every seed.
Controls: ``nominal`` at dropout 1 within the 2 m of the faulted cases at dropout 0, and the
twin-vs-graph agreement. A collision is what the launcher fails a mission for: two vehicles
closer than a hull length, or one inside an obstacle.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from auv_bench.formation_missions import generated_document, generated_name
from auv_bench.report import fly_document, json_safe
from auv_bringup.catalog import find_mission
from auv_bringup.graph import GraphOptions
from auv_bringup.launcher import HULL_LENGTH_M
from auv_campaign import CampaignError
from auv_common.stats import quartiles
from auv_planner.errors import PlannerError
from auv_planner.fleet import plan_fleet
from auv_planner.mission import FIXED_KEYS, Mission, parse_mission
from auv_planner.planner import PlannerConfig, plan
from auv_planner.validate import read_yaml
from auv_viz import metrics
from auv_viz.metrics import join_time

PROG = 'auv-bench formation'
SAME_SOURCE = 'paper-rich-same-source'
WIDE_AREA = 'wide-area-acoustic'
DIFFERENT_SOURCES = 'paper-rich-different-sources'
DROPOUTS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
SEEDS = (1, 2, 3, 4, 5)
FAULT_AT_S = 60.0            # same source: the fleet is formed from the start
JOIN_LAG_S = 30.0            # different sources: the fault this long after the last join
GOAL_TOLERANCE_M = GraphOptions().goal_tolerance

# Targets (module docstring)
RMS_P0_M = 2.0
MAX_P0_M = 5.0
ABLATION_RATIO = 5.0
RMS_ACOUSTIC_M = 5.0
ROBUST_DROPOUT = 0.8
ACOUSTIC_BURSTY_DROPOUT = 0.3


@dataclass(frozen=True)
class Case:
    """A fault scenario: which base mission, which faults (``at`` filled in per run).

    ``mission``: a shipped mission of its own (else the same-source or different-sources
    base); ``generated``: the faults are the generated mission's own (``formation_missions``).
    """

    name: str
    different_sources: bool
    faults: tuple[dict[str, Any], ...] = ()
    text: str = ''
    mission: str = ''
    generated: bool = False
    clean_only: bool = False        # only on the loss-free bernoulli channel


CASES = {c.name: c for c in (
    Case('nominal', False, (), 'same source, no fault'),
    Case('slow-follower', False, ({'vehicle': 'auv1', 'kind': 'thrust', 'scale': 0.25},),
         'same source, auv1 thrust x 0.25 from 60 s'),
    Case('leader-hold', False, ({'vehicle': 'auv0', 'kind': 'hold', 'duration': 40.0},),
         'same source, auv0 holds 40 s from 60 s'),
    Case('slow-follower-cut-off', False,
         ({'vehicle': 'auv1', 'kind': 'thrust', 'scale': 0.25},
          {'vehicle': 'auv1', 'kind': 'comms', 'dropout': 1.0}),
         "same source, auv1 thrust x 0.25 and its links cut from 60 s", clean_only=True),
    Case('slow-follower-different-sources', True,
         ({'vehicle': 'auv1', 'kind': 'thrust', 'scale': 0.25},),
         'different sources, auv1 thrust x 0.25 from 30 s after the last join'),
    Case('wide-area', True, (), 'wide-area-acoustic: starts 600-850 m apart, range loss '
         'until the approach legs close in, no fault', mission=WIDE_AREA),
)}
FAULTED = [n for n, c in CASES.items() if c.faults]
#: The control case whose slow follower's links are cut from the fault on.
CUT_OFF = 'slow-follower-cut-off'
#: The paper cases: every channel of the sweep.
PAPER_CASES = [n for n, c in CASES.items() if not c.mission]
#: ``--cases`` also takes this word: the generated fault missions (``--generated``).
GENERATED = 'generated'
GENERATED_COUNT = 5
GENERATED_SEED = 1


def generated_case(seed: int, index: int) -> Case:
    """The sweep case of generated mission ``index`` of ``seed`` (its faults its own)."""
    return Case(generated_name(seed, index), False, (), f'generated from seed {seed}, '
                f'mission {index}', generated=True)


def case_of(name: str) -> Case:
    """The case named ``name``: a fixed one, or ``generated-SEED-INDEX``; KeyError if none."""
    if name in CASES:
        return CASES[name]
    head, _, rest = name.partition('-')
    seed, _, index = rest.partition('-')
    if head == GENERATED and seed.isdigit() and index.isdigit():
        return generated_case(int(seed), int(index))
    raise KeyError(name)


#: The consensus law flown (formation parameters overriding the launcher's): ``full`` is
#: the law as shipped; ``no-eq40`` turns eq. 40's gain terms off (beta = delta_c = 0: no
#: potential gradient, no sgn term) and keeps the pace term kappa and the run-ahead brake;
#: ``eq40-only`` keeps eq. 40 and turns the pace term (rate_gain = 0) and the brake (a
#: max_lead of 1e6 s, never reached) off.
LAWS: dict[str, dict[str, float]] = {
    'full': {},
    'no-eq40': {'beta': 0.0, 'delta_c': 0.0},
    'eq40-only': {'rate_gain': 0.0, 'max_lead': 1e6},
}
CONTROL_LAWS = ('no-eq40', 'eq40-only')
#: A part of the law holds the fleet when the fleet without it is this many times off ...
HOLDS_RATIO = 2.0
#: ... and this much more, m.
HOLDS_MIN_M = 0.1


@dataclass(frozen=True)
class Channel:
    """A comms setting: the model, the loss law (acoustic only) and the dropout."""

    model: str
    dropout: float
    loss: str = 'bernoulli'

    @property
    def label(self) -> str:
        """The channel in tables: the model, with its loss law for a bursty acoustic channel."""
        return (f'{self.model}/{self.loss}' if self.model == 'acoustic' and
                self.loss != 'bernoulli' else self.model)

    def comms(self, base: dict[str, Any]) -> dict[str, Any]:
        """The mission's ``comms:`` mapping with this setting (acoustic: its own defaults)."""
        if self.model == 'acoustic':
            keep = {k: v for k, v in base.items() if k == 'burst_length'}
            return {**keep, 'model': 'acoustic', 'loss': self.loss, 'dropout': self.dropout}
        keep = {k: v for k, v in base.items() if k in FIXED_KEYS | {'burst_length'}}
        return {**keep, 'model': self.model, 'dropout': self.dropout}


MODELS = ('bernoulli', 'gilbert-elliott', 'acoustic')
#: The channels the law controls fly on (each case's, where the sweep has them).
CONTROL_CHANNELS = (Channel('bernoulli', 0.0), Channel('acoustic', 0.0))
#: The channels a generated mission flies on: no loss, the ablation, the acoustic defaults.
GENERATED_CHANNELS = (Channel('bernoulli', 0.0), Channel('bernoulli', 1.0),
                      Channel('acoustic', 0.0))


def case_channels(case: Case, all_channels: list[Channel]) -> list[Channel]:
    """The channels of the sweep that ``case`` flies on: a paper case every one; the
    wide-area mission its acoustic ones (its range loss is the acoustic channel's); a
    generated mission :data:`GENERATED_CHANNELS`."""
    if case.generated:
        return [c for c in all_channels if c in GENERATED_CHANNELS]
    if case.clean_only:
        return [c for c in all_channels if c.model == 'bernoulli' and c.dropout == 0.0]
    if case.mission:
        return [c for c in all_channels if c.model == 'acoustic']
    return list(all_channels)


def channels(models: Iterable[str], dropouts: Iterable[float]) -> list[Channel]:
    """Each fixed-delay model at every dropout; acoustic at its defaults and 30 % bursty."""
    out = []
    models = list(models)
    for m in ('bernoulli', 'gilbert-elliott'):
        if m in models:
            out += [Channel(m, p) for p in dropouts]
    if 'acoustic' in models:
        out += [Channel('acoustic', 0.0),
                Channel('acoustic', ACOUSTIC_BURSTY_DROPOUT, 'gilbert-elliott')]
    return out


@dataclass(frozen=True)
class Spec:
    """One run: what to fly and how (picklable: a pool worker builds the mission itself)."""

    case: str
    channel: Channel
    seed: int
    mission_file: str                 # the case's base mission, a path
    fault_at: float = FAULT_AT_S
    join_lag: float = JOIN_LAG_S
    graph: bool = False
    workdir: str = ''                 # graph: mission files and recordings go here
    law: str = 'full'                 # a key of LAWS

    @property
    def id(self) -> str:
        """A file-safe id of the run, e.g. ``slow-follower_bernoulli_p0.2_s3`` (a control law
        appended: ``..._s3_no-eq40``)."""
        return (f'{self.case}_{self.channel.label.replace("/", "-")}_p{self.channel.dropout:g}'
                f'_s{self.seed}' + ('' if self.law == 'full' else f'_{self.law}'))

    @property
    def title(self) -> str:
        """The run in words, for logs and tables: ``slow-follower bernoulli p=0.2 seed 3``."""
        return (f'{self.case} {self.channel.label} p={self.channel.dropout:g} seed {self.seed}'
                + ('' if self.law == 'full' else f' law {self.law}'))

    def key(self) -> str:
        """The run's id in the journal: :attr:`id` and a digest of everything else that
        shapes the flight (the base mission's bytes, fault time, join lag, twin or graph), so
        a rerun into the same folder reuses only a run flown alike."""
        text = Path(self.mission_file).read_bytes() if self.mission_file else b''
        h = hashlib.sha256(text)
        h.update(repr((self.fault_at, self.join_lag, self.graph, self.law)).encode())
        return f'{self.id}_{h.hexdigest()[:10]}'

    @property
    def consensus(self) -> dict[str, float] | None:
        """The formation parameters the law overrides (None: the shipped law)."""
        return LAWS[self.law] or None


@dataclass
class Run:
    """What one run measured; ``row()`` is its JSON record."""

    spec: Spec
    completed: bool
    formation_error_rms_m: float
    formation_error_max_m: float
    sync_error_rms_s: float
    arrival_spread_s: float
    min_separation_m: float
    min_clearance_m: float
    safety_distance_m: float
    counted_from_s: float
    counted_to_s: float
    end_step: int
    wall_s: float
    how: str = 'twin'
    max_from_join_m: float = math.nan      # different sources: the max from the join on
    follower_rms_m: tuple[float, ...] = ()  # each follower's formation error RMS [m]

    @property
    def collided(self) -> bool:
        """True if two vehicles came closer than a hull length or one entered an obstacle."""
        return not (self.min_separation_m >= HULL_LENGTH_M and self.min_clearance_m >= 0.0)

    def row(self) -> dict[str, Any]:
        """The run's JSON record: case, channel, seed, completion and figures of merit [m, s]."""
        s = self.spec
        return {'case': s.case, 'model': s.channel.model, 'loss': s.channel.loss,
                'dropout': s.channel.dropout, 'seed': s.seed, 'completed': self.completed,
                'formation_error_rms_m': self.formation_error_rms_m,
                'formation_error_max_m': self.formation_error_max_m,
                'sync_error_rms_s': self.sync_error_rms_s,
                'arrival_spread_s': self.arrival_spread_s,
                'min_separation_m': self.min_separation_m,
                'min_clearance_m': self.min_clearance_m,
                'follower_rms_m': list(self.follower_rms_m)}


# ---------------------------------------------------------------------------------- one run


def base_document(mission_file: str) -> dict[str, Any]:
    """A deep copy of a mission file's YAML mapping; PlannerError if it is not a mapping."""
    data = read_yaml(mission_file)
    if not isinstance(data, dict):
        raise PlannerError(f'{mission_file}: not a mission mapping')
    return copy.deepcopy(data)


def joins(mission: Mission, paths: dict[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """(V,) nominal time at which each vehicle's path becomes the leader's translated, s
    (0 for the leader and for a follower that starts in its slot)."""
    return np.array([join_time(paths, mission.names[0], n, np.array(v.offset))
                     for n, v in zip(mission.names, mission.vehicles, strict=True)])


def joined_at(t: np.ndarray, theta: np.ndarray, join: np.ndarray) -> float:
    """Simulated time at which the last follower has joined: its theta (nominal time along its
    own path, the formation node's reference) reaches its join time. Not the join time
    itself: the fleet's theta runs behind the clock (about 12 s by the joins on the rich
    different-sources mission), so at t = join the follower is still on its approach leg."""
    out = 0.0
    for k, j in enumerate(join):
        if j <= 0.0:
            continue
        with np.errstate(invalid='ignore'):
            hit = np.nonzero(theta[k] >= j)[0]
        if not hit.size:
            return math.inf
        out = max(out, float(t[hit[0]]))
    return out


#: A probe flight stops this long (simulated s) after the last nominal join.
PROBE_MARGIN_S = 300.0


def mission_of(spec: Spec) -> tuple[Mission, dict[str, Any], float, float]:
    """The mission a run flies, its document (what ``--graph`` writes), where the formation
    error starts to count (the fault; nominal: the same time) and when the last follower
    joined (NaN on the same-source mission), s. Different sources: the fault strikes
    ``join_lag`` after the last follower has joined, found by a fault-free twin flight up to
    then (the flight with the fault is the same up to its fault: the same seed, plan and
    channel draws). A generated mission keeps its own faults and counts from the first; a
    case without faults on different sources (the wide-area mission) counts from the last
    join, which the flight itself finds (NaN here)."""
    case = case_of(spec.case)
    if case.generated:
        doc = generated_document(*(int(x) for x in spec.case.split('-')[1:]))
        source = spec.case
    else:
        doc = base_document(spec.mission_file)
        doc.pop('faults', None)
        source = spec.mission_file
    doc['comms'] = spec.channel.comms(doc.get('comms') or {})
    if case.generated:
        mission = parse_mission(doc, source=source)
        at = min((f.at for f in mission.faults), default=spec.fault_at)
        return mission, doc, at, math.nan
    if case.different_sources and case.faults:
        from auv_bringup.twin import fly

        clean = parse_mission(doc, source=source)
        probe = fly(clean, GraphOptions(seed=spec.seed, until=min(
            clean.timing.max_time, float(np.max(joins(clean, planned_paths(clean, spec.seed))))
            + PROBE_MARGIN_S)), consensus=spec.consensus)
        joined = joined_at(probe.t, probe.theta, joins(clean, probe.paths))
        if not math.isfinite(joined):
            raise PlannerError(f'{spec.title}: a follower has not joined its slot by '
                               f't = {probe.t[-1]:.0f} s')
        at = round(joined + spec.join_lag, 1)
    elif case.different_sources:
        at, joined = math.nan, math.nan
    else:
        at, joined = spec.fault_at, math.nan
    if case.faults:
        doc['faults'] = [{**f, 'at': at} for f in case.faults]
    return parse_mission(doc, source=source), doc, at, joined


def planned_paths(mission: Mission, seed: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The fleet's paths as the twin and the planner node plan them for ``seed``."""
    config = PlannerConfig(algorithm=GraphOptions(seed=seed).algorithm)
    fleet = plan_fleet(mission, lambda sc, r: plan(sc, config, r), np.random.default_rng(seed))
    return {p.name: (p.points, p.times) for p in fleet.paths}


def measure(spec: Spec, mission: Mission, t: np.ndarray, positions: np.ndarray,
            theta_sync: float, *, start: float, joined: float, completed: bool, end_step: int,
            wall_s: float, how: str) -> Run:
    """The figures of merit of one flight: (T,) times [s], (V, T, 3) positions [m]."""
    goals = np.array([mission.goal_of(k) for k in range(len(mission.names))])
    offsets = np.array([v.offset for v in mission.vehicles])
    arrivals = metrics.arrival_times(positions, goals, t, GOAL_TOLERANCE_M)
    end = float(arrivals[0]) if np.isfinite(arrivals[0]) else float(t[-1])
    sc = mission.scenario
    return Run(
        spec, completed,
        formation_error_rms_m=metrics.formation_error_rms(positions, offsets, t, start, end),
        formation_error_max_m=metrics.formation_error_max(positions, offsets, t, start, end),
        sync_error_rms_s=theta_sync,
        arrival_spread_s=(float(np.max(arrivals) - np.min(arrivals))
                          if np.all(np.isfinite(arrivals)) else math.nan),
        min_separation_m=metrics.min_separation(positions),
        min_clearance_m=metrics.min_clearance(positions, sc.centers, sc.radii),
        safety_distance_m=sc.safety_distance, counted_from_s=start, counted_to_s=end,
        end_step=end_step, wall_s=wall_s, how=how,
        max_from_join_m=(metrics.formation_error_max(positions, offsets, t, joined, end)
                         if math.isfinite(joined) else math.nan),
        follower_rms_m=tuple(metrics.follower_error_rms(positions, offsets, t, start, end)))


def fly_twin(spec: Spec) -> Run:
    """Fly one run on the in-process twin and measure it.

    Raises RuntimeError if a different-sources flight joined at another time than its probe.
    """
    from auv_bringup.twin import fly

    wall0 = time.monotonic()
    mission, _, start, joined = mission_of(spec)
    run = fly(mission, GraphOptions(seed=spec.seed), consensus=spec.consensus)
    case = case_of(spec.case)
    if case.different_sources:
        again = joined_at(run.t, run.theta, joins(mission, run.paths))
        if not case.faults:
            start = joined = again        # no fault: the formation counts from the join
        elif again != joined:
            # the fault time came from a probe flight: this flight must have joined alike
            raise RuntimeError(f'{spec.title}: joined at t = {again:g} s, the probe at '
                               f't = {joined:g} s')
    positions = run.positions.copy()
    for k, name in enumerate(mission.names):
        lost = mission.lost_at(name)
        if lost is not None:
            # a lost vehicle has no state from its loss on (as in auv-mission's summary)
            positions[k, run.t > lost] = np.nan
    return measure(spec, mission, run.t, positions, metrics.sync_error_rms(run.theta),
                   start=start, joined=joined, completed=run.end == 'arrived',
                   end_step=run.end_step, wall_s=time.monotonic() - wall0, how='twin')


def auv_mission(doc: dict[str, Any], spec: Spec, folder: Path, *,
                bag: Path | None = None) -> dict[str, Any]:
    """Fly mission document ``doc`` through the real graph (:func:`auv_bench.report.
    fly_document`, named after the spec); its JSON summary. Raises RuntimeError if
    auv-mission printed no summary."""
    try:
        return fly_document(doc, spec.seed, folder, spec.id, bag=bag)
    except RuntimeError as exc:
        raise RuntimeError(f'{spec.title}: {exc}') from None


def fly_graph(spec: Spec) -> Run:
    """Through the real graph with a recording; positions from the recorded odometry."""
    from auv_viz.plot import load_series

    wall0 = time.monotonic()
    mission, doc, start, joined = mission_of(spec)
    own = not spec.workdir
    folder = Path(spec.workdir or tempfile.mkdtemp(prefix='auv-bench-formation-'))
    folder.mkdir(parents=True, exist_ok=True)
    bag = folder / f'{spec.id}.bag'
    try:
        s = auv_mission(doc, spec, folder, bag=bag)
        dt = mission.timing.dt
        end_step = max(int(s['steps']) - 1, 0)   # a run that failed at start-up: step 0 only
        t = np.arange(end_step + 1) * dt
        positions = np.full((len(mission.names), end_step + 1, 3), np.nan)
        series = load_series(bag)
        for k, n in enumerate(mission.names):
            v = series.vehicles.get(n)
            if v is None or v.odom_stamp_ns is None or v.odom_p is None:
                continue
            steps = np.rint(v.odom_stamp_ns * 1e-9 / dt).astype(int)
            ok = (steps >= 0) & (steps <= end_step)
            positions[k, steps[ok]] = v.odom_p[ok]
        if case_of(spec.case).different_sources:
            # from the join as this flight saw it (the probe that placed the fault was a twin)
            joined = joined_at(t, recorded_theta(bag, mission.names, dt, end_step),
                               joins(mission, planned_paths(mission, spec.seed)))
            if not case_of(spec.case).faults:
                start = joined
    finally:
        shutil.rmtree(bag, ignore_errors=True)
        shutil.rmtree(folder / f'.{bag.name}.logs', ignore_errors=True)
        if own:
            shutil.rmtree(folder, ignore_errors=True)
    sync = s.get('sync_error_rms_s')
    return measure(spec, mission, t, positions, math.nan if sync is None else float(sync),
                   start=start, joined=joined, completed=bool(s.get('completed')),
                   end_step=end_step, wall_s=time.monotonic() - wall0, how='graph')


def recorded_theta(bag: Path, names: list[str], dt: float, end_step: int) -> np.ndarray:
    """(V, T) theta of the recorded references (``time_from_start``), NaN where none."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    theta = np.full((len(names), end_step + 1), np.nan)
    index = {f'/{n}/reference': k for k, n in enumerate(names)}
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in index]
        for conn, _, raw in reader.messages(connections=conns):
            msg: Any = store.deserialize_cdr(raw, conn.msgtype)
            step = round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) / dt)
            if msg.points and 0 <= step <= end_step:
                d = msg.points[0].time_from_start
                theta[index[conn.topic], step] = d.sec + d.nanosec * 1e-9
    return theta


def fly_one(spec: Spec) -> Run:
    """Fly one run: through the real graph if ``spec.graph``, else on the twin (the sweep
    engine's task)."""
    return fly_graph(spec) if spec.graph else fly_twin(spec)


#: Fields of :class:`Run` a journal row carries besides the spec (for a rerun's table).
RUN_FIELDS = ('completed', 'formation_error_rms_m', 'formation_error_max_m', 'sync_error_rms_s',
              'arrival_spread_s', 'min_separation_m', 'min_clearance_m', 'safety_distance_m',
              'counted_from_s', 'counted_to_s', 'end_step', 'wall_s', 'how', 'max_from_join_m',
              'follower_rms_m')


def journal_row(run: Run | None, error: str) -> dict[str, Any]:
    """The runs.jsonl row of one flight: ok, its title, every figure (NaN and inf as null);
    a failed flight: ok false and why."""
    if run is None:
        return {'ok': False, 'reason': error, 'wall_s': 0.0}
    return {'ok': True, 'title': run.spec.title,
            **json_safe({f: getattr(run, f) for f in RUN_FIELDS})}


def run_of(spec: Spec, row: dict[str, Any]) -> Run:
    """The :class:`Run` a journal row of ``spec`` records (null figures as NaN)."""
    values: dict[str, Any] = {f: (math.nan if row.get(f) is None else row[f])
                              for f in RUN_FIELDS}
    values['completed'] = bool(row['completed'])
    values['end_step'] = int(row['end_step'])
    values['how'] = str(row['how'])
    values['follower_rms_m'] = tuple(math.nan if x is None else x
                                     for x in row.get('follower_rms_m') or ())
    return Run(spec, **values)


def sweep(specs: list[Spec], workers: int, *, journal: Path | None = None,
          progress: bool = False,
          log: Callable[[str], None] = lambda s: print(s, file=sys.stderr, flush=True)
          ) -> tuple[list[Run], list[tuple[Spec, str]]]:
    """Fly every spec through the sweep engine (:func:`auv_campaign.run_tasks`: a Dask
    LocalCluster of ``workers`` processes) and return the runs in spec order, and each spec
    that failed twice with why.

    ``journal`` is the runs.jsonl: a spec it holds settled is not flown again (None: a
    scratch journal, removed after).
    """
    from auv_campaign import Journal, run_tasks

    scratch = None
    if journal is None:
        scratch = Path(tempfile.mkdtemp(prefix='auv-bench-formation-journal-'))
        journal = scratch / 'runs.jsonl'
    n = len(specs)
    counted = [0]

    def record(spec: Spec, attempt: int, run: Run | None, error: str) -> dict[str, Any]:
        counted[0] += 1
        if run is None:
            log(f'[{counted[0]}] {spec.title}: FAILED (attempt {attempt}): {error}')
        else:
            log(f'[{counted[0]}/{n}] {run.spec.title}: rms {run.formation_error_rms_m:.2f} m, '
                f'{"completed" if run.completed else "NOT completed"}, {run.wall_s:.0f} s')
        return journal_row(run, error)

    try:
        book = Journal(journal)
        run_tasks(fly_one, specs, book, key=Spec.key, record=record, workers=workers,
                  progress=progress, name=PROG, log=log)
        last: dict[str, dict[str, Any]] = {r['id']: r for r in book.read()}
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    runs, failed = [], []
    for spec in specs:
        got = last.get(spec.key())
        if got is not None and got['ok']:
            runs.append(run_of(spec, got))
        else:
            failed.append((spec, got['reason'] if got else 'not flown'))
    return runs, failed


# ------------------------------------------------------------------------------ reduction


METRICS = ('formation_error_rms_m', 'formation_error_max_m', 'sync_error_rms_s',
           'arrival_spread_s', 'min_separation_m', 'min_clearance_m')


@dataclass
class Cell:
    """A case x channel over its seeds: median and [25 %, 75 %] of each metric."""

    case: str
    channel: Channel
    runs: list[Run] = field(default_factory=list)

    def stat(self, name: str) -> tuple[float, float, float]:
        """(median, 25 %, 75 %) of metric ``name`` over the seeds' finite values; NaNs if none."""
        return quartiles(getattr(r, name) for r in self.runs)

    def median(self, name: str) -> float:
        """Median of metric ``name`` over the seeds' finite values (NaN if none)."""
        return self.stat(name)[0]

    def worst(self, name: str, *, low: bool) -> float:
        """The worst seed's figure (NaN counts as worst: a run that measured nothing)."""
        x = np.array([getattr(r, name) for r in self.runs], dtype=float)
        if not x.size or np.isnan(x).any():
            return math.nan
        return float(x.min() if low else x.max())

    @property
    def completed(self) -> int:
        """Seeds on which every vehicle reached its goal slot."""
        return sum(r.completed for r in self.runs)

    @property
    def collisions(self) -> int:
        """Seeds on which the fleet collided (``Run.collided``)."""
        return sum(r.collided for r in self.runs)

    def summary(self) -> dict[str, Any]:
        """The cell's JSON record: case, channel, counts, each metric's median and quartiles."""
        d: dict[str, Any] = {'case': self.case, 'model': self.channel.model,
                             'loss': self.channel.loss, 'dropout': self.channel.dropout,
                             'seeds': len(self.runs), 'completed': self.completed,
                             'collisions': self.collisions}
        for m in METRICS:
            med, q25, q75 = self.stat(m)
            d[m] = {'median': med, 'q25': q25, 'q75': q75}
        return d


def cells(runs: list[Run]) -> dict[tuple[str, Channel], Cell]:
    """The runs of the shipped law grouped by (case, channel), in the order first met."""
    out: dict[tuple[str, Channel], Cell] = {}
    for r in runs:
        if r.spec.law != 'full':
            continue
        key = (r.spec.case, r.spec.channel)
        out.setdefault(key, Cell(*key)).runs.append(r)
    return out


def law_controls(runs: list[Run]) -> list[dict[str, Any]]:
    """Per case and control channel: the median formation error RMS and max [m] and the
    seeds completed under each law (``full``, the controls) and with no message delivered
    (bernoulli at dropout 1, where the sweep has it), and which part of the law
    holds the fleet: the law whose removal raises the RMS the most (``eq40`` when turning
    eq. 40's gain terms off does, ``pace+brake`` when turning the pace term and the brake off
    does; ``neither`` when neither control is 2x the full law's figure and 0.1 m more)."""
    groups: dict[tuple[str, Channel], dict[str, list[Run]]] = {}
    for r in runs:
        ch = r.spec.channel
        if ch in CONTROL_CHANNELS:
            groups.setdefault((r.spec.case, ch), {}).setdefault(r.spec.law, []).append(r)
    cut_off = Channel('bernoulli', 1.0)     # nothing delivered: the channel model is moot
    out = []
    for (case, ch), by_law in groups.items():
        if 'full' not in by_law or len(by_law) < 2:
            continue
        row: dict[str, Any] = {'case': case, 'model': ch.model, 'dropout': ch.dropout}
        for law, rs in by_law.items():
            c = Cell(case, ch, rs)
            row[law] = {'formation_error_rms_m': c.median('formation_error_rms_m'),
                        'formation_error_max_m': c.median('formation_error_max_m'),
                        'completed': c.completed, 'seeds': len(rs)}
        cut = [r for r in runs if r.spec.case == case and r.spec.law == 'full'
               and r.spec.channel == cut_off]
        if cut:
            c = Cell(case, cut_off, cut)
            row['no-messages'] = {'formation_error_rms_m': c.median('formation_error_rms_m'),
                                  'formation_error_max_m': c.median('formation_error_max_m'),
                                  'completed': c.completed, 'seeds': len(c.runs)}
        full = row['full']['formation_error_rms_m']
        rise = {'eq40': row.get('no-eq40', {}).get('formation_error_rms_m', math.nan),
                'pace+brake': row.get('eq40-only', {}).get('formation_error_rms_m', math.nan)}
        worst = max(rise, key=lambda k: rise[k] if math.isfinite(rise[k]) else -math.inf)
        # a part holds the fleet if the fleet without it is 2x off and 0.1 m more at least
        # (the nominal case's centimetres double without meaning anything)
        row['holds'] = (worst if rise[worst] >= max(HOLDS_RATIO * full, full + HOLDS_MIN_M)
                        else 'neither')
        out.append(row)
    return out


def write_generated(specs: list[Spec], folder: Path) -> None:
    """Each generated mission of ``specs`` as a mission file in ``folder`` (its own channel:
    the sweep's channel replaces it), for a person to read or fly with ``auv-mission``."""
    import yaml

    names = sorted({s.case for s in specs if case_of(s.case).generated})
    if not names:
        return
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        seed, index = (int(x) for x in name.split('-')[1:])
        (folder / f'{name}.yaml').write_text(
            yaml.safe_dump(generated_document(seed, index), sort_keys=False))


@dataclass(frozen=True)
class Target:
    """A PASS/FAIL line: its text, whether it holds, and its kind ('target' or 'control')."""
    text: str
    ok: bool
    kind: str = 'target'            # or 'control'


def targets(table: dict[tuple[str, Channel], Cell], check: list[dict[str, Any]] | None
            ) -> list[Target]:
    """Every target and control the sweep has the cells for (module docstring)."""
    out: list[Target] = []

    def cell(case: str, ch: Channel) -> Cell | None:
        return table.get((case, ch))

    for case in FAULTED:
        c0 = cell(case, Channel('bernoulli', 0.0))
        if case == CUT_OFF:
            continue          # a control, judged below: cut off, it must not hold its slot
        if c0 is not None:
            l_min = c0.runs[0].safety_distance_m
            rms0, mx0 = c0.median('formation_error_rms_m'), c0.median('formation_error_max_m')
            sep = c0.worst('min_separation_m', low=True)
            n = len(c0.runs)
            also = ''
            if CASES[case].different_sources:
                # the window opens at the fault, 30 s after the join: say what the junction
                # of approach leg and formation adds before it
                also = (f'; counted from the join instead: '
                        f'{c0.median("max_from_join_m"):.2f} m')
            out += [
                Target(f'{case}, bernoulli p=0: formation error RMS {rms0:.2f} m <= '
                       f'{RMS_P0_M:g} m (median; worst seed '
                       f'{c0.worst("formation_error_rms_m", low=False):.2f} m)',
                       rms0 <= RMS_P0_M),
                Target(f'{case}, bernoulli p=0: formation error max {mx0:.2f} m <= '
                       f'{MAX_P0_M:g} m (median; worst seed '
                       f'{c0.worst("formation_error_max_m", low=False):.2f} m{also})',
                       mx0 <= MAX_P0_M),
                Target(f'{case}, bernoulli p=0: min separation {sep:.1f} m >= 2 l_min = '
                       f'{2 * l_min:g} m (every seed)', sep >= 2 * l_min),
                Target(f'{case}, bernoulli p=0: every vehicle at its goal slot, '
                       f'{c0.completed}/{n} seeds', c0.completed == n)]
            c1 = cell(case, Channel('bernoulli', 1.0))
            if c1 is not None:
                rms1 = c1.median('formation_error_rms_m')
                ratio = rms1 / rms0 if rms0 > 0 else math.inf
                out.append(Target(f'{case}, bernoulli p=1 (ablation): formation error RMS '
                                  f'{rms1:.2f} m = {ratio:.1f}x the p=0 figure >= '
                                  f'{ABLATION_RATIO:g}x', ratio >= ABLATION_RATIO))
        ca = cell(case, Channel('acoustic', ACOUSTIC_BURSTY_DROPOUT, 'gilbert-elliott'))
        if ca is not None:
            rms, n = ca.median('formation_error_rms_m'), len(ca.runs)
            out += [
                Target(f'{case}, acoustic + {ACOUSTIC_BURSTY_DROPOUT:.0%} bursty loss: '
                       f'formation error RMS {rms:.2f} m <= {RMS_ACOUSTIC_M:g} m (median; worst '
                       f'seed {ca.worst("formation_error_rms_m", low=False):.2f} m)',
                       rms <= RMS_ACOUSTIC_M),
                Target(f'{case}, acoustic + {ACOUSTIC_BURSTY_DROPOUT:.0%} bursty loss: '
                       f'completed {ca.completed}/{n}, collisions {ca.collisions}/{n}',
                       ca.completed == n and ca.collisions == 0)]
    for case in CASES:
        for model in ('bernoulli', 'gilbert-elliott'):
            c = cell(case, Channel(model, ROBUST_DROPOUT))
            if c is not None:
                n = len(c.runs)
                out.append(Target(f'{case}, {model} p={ROBUST_DROPOUT:g}: completed '
                                  f'{c.completed}/{n}, collisions {c.collisions}/{n}',
                                  c.completed == n and c.collisions == 0))
    cut, linked = cell(CUT_OFF, Channel('bernoulli', 0.0)), cell('slow-follower',
                                                                 Channel('bernoulli', 0.0))
    if cut is not None and linked is not None:
        slow, other = (float(np.nanmedian([r.follower_rms_m[i] for r in cut.runs
                                            if len(r.follower_rms_m) == 2]))
                       for i in (0, 1))
        ratio = slow / linked.median('formation_error_rms_m')
        out.append(Target(f'control: the slow follower cut off (comms fault, p=0): its '
                          f'formation error RMS {slow:.2f} m = {ratio:.1f}x the linked figure '
                          f'>= {ABLATION_RATIO:g}x, the other follower {other:.2f} m <= '
                          f'{RMS_P0_M:g} m', ratio >= ABLATION_RATIO and other <= RMS_P0_M,
                          'control'))
    nominal1 = cell('nominal', Channel('bernoulli', 1.0))
    if nominal1 is not None:
        rms = nominal1.median('formation_error_rms_m')
        out.append(Target(f'control: nominal, bernoulli p=1 (no message, no fault): formation '
                          f'error RMS {rms:.2f} m <= {RMS_P0_M:g} m, so without a fault the '
                          f'fleet needs no communication', rms <= RMS_P0_M, 'control'))
    for row in check or []:
        out.append(Target(
            f'control: twin = graph, {row["title"]}: end step {row["twin_end_step"]} vs '
            f'{row["graph_end_step"]}, formation error RMS {row["twin_rms_m"]:.3f} vs '
            f'{row["graph_rms_m"]:.3f} m (difference {row["rms_difference_m"]:+.2e} m)',
            row['agrees'], 'control'))
    return out


# ------------------------------------------------------------------------ twin vs graph


def graph_summary(spec: Spec) -> dict[str, Any]:
    """Fly ``spec`` through the real graph as ``auv-mission`` does (no recording): its summary,
    with ``wall_s``, the wall seconds the flight took (the sweep engine's graph task)."""
    _, doc, _, _ = mission_of(spec)
    folder = Path(tempfile.mkdtemp(prefix='auv-bench-formation-check-'))
    try:
        wall0 = time.monotonic()
        summary = auv_mission(doc, spec, folder)
        return {**summary, 'wall_s': time.monotonic() - wall0}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def graph_row(spec: Spec, twin: Run, s: dict[str, Any]) -> dict[str, Any]:
    """The twin's figures beside the graph's summary ``s`` (``auv-mission --json``): the same
    end step and formation error, or the twin does not measure what a user meets. The formation
    error windows agree by construction (from the first fault to the leader's arrival in
    both); that is checked too."""
    start = twin.counted_from_s
    rms = math.nan if s.get('formation_error_rms_m') is None else s['formation_error_rms_m']
    diff = rms - twin.formation_error_rms_m
    counted = s.get('counted_from_s')
    same_window = counted is not None and abs(counted - start) < 1e-9
    row = {'title': spec.title, 'case': spec.case, 'model': spec.channel.model,
           'dropout': spec.channel.dropout, 'seed': spec.seed,
           'twin_end_step': twin.end_step, 'graph_end_step': int(s['steps']) - 1,
           'twin_rms_m': twin.formation_error_rms_m, 'graph_rms_m': rms,
           'rms_difference_m': diff, 'twin_completed': twin.completed,
           'graph_completed': bool(s.get('completed')), 'graph_reason': s.get('reason', ''),
           'graph_counted_from_s': counted, 'twin_counted_from_s': start,
           'twin_wall_s': twin.wall_s, 'graph_wall_s': float(s.get('wall_s') or 0.0)}
    row['agrees'] = bool(twin.end_step == row['graph_end_step'] and abs(diff) <= 1e-3 and
                         twin.completed == row['graph_completed'] and same_window)
    return row


def graph_check(specs: list[Spec], twins: dict[Spec, Run], log: Callable[[str], None], *,
                journal: Path | None = None) -> list[dict[str, Any]]:
    """Fly each spec through the real graph (:func:`graph_summary`, one at a time through the
    sweep engine: a graph keeps both cores busy) and put its summary beside the twin's figures
    (:func:`graph_row`). ``journal`` as for :func:`sweep`; its graph rows are keyed
    ``graph-check_<key>``."""
    from auv_campaign import Journal, run_tasks

    scratch = None
    if journal is None:
        scratch = Path(tempfile.mkdtemp(prefix='auv-bench-formation-journal-'))
        journal = scratch / 'runs.jsonl'

    def key(spec: Spec) -> str:
        return f'graph-check_{spec.key()}'

    def record(spec: Spec, attempt: int, summary: dict | None, error: str) -> dict[str, Any]:
        if summary is None:
            log(f'graph check {spec.title}: FAILED (attempt {attempt}): {error}')
            return {'ok': False, 'reason': error, 'wall_s': 0.0}
        return {'ok': True, 'wall_s': summary['wall_s'], 'summary': json_safe(summary)}

    try:
        book = Journal(journal)
        run_tasks(graph_summary, specs, book, key=key, record=record, workers=1,
                  progress=False, name=f'{PROG} graph check', log=log)
        last = {r['id']: r for r in book.read()}
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    rows = []
    for spec in specs:
        twin = twins[spec]
        got = last.get(key(spec))
        if got is None or not got['ok']:
            rows.append({'title': spec.title, 'agrees': False, 'twin_end_step': twin.end_step,
                         'graph_end_step': -1, 'twin_rms_m': twin.formation_error_rms_m,
                         'graph_rms_m': math.nan, 'rms_difference_m': math.nan,
                         'twin_completed': twin.completed, 'graph_completed': False,
                         'graph_reason': got['reason'] if got else 'not flown',
                         'twin_wall_s': twin.wall_s, 'graph_wall_s': 0.0})
            continue
        row = graph_row(spec, twin, got['summary'])
        log(f'graph check {spec.title}: end step twin {twin.end_step} / graph '
            f'{row["graph_end_step"]}, formation RMS twin {twin.formation_error_rms_m:.3f} / '
            f'graph {row["graph_rms_m"]:.3f} m (difference {row["rms_difference_m"]:+.2e}), '
            f'{twin.wall_s:.0f} s / {row["graph_wall_s"]:.0f} s wall')
        rows.append(row)
    return rows


# ------------------------------------------------------------------------------- reports


def _f(x: float, digits: int) -> str:
    return f'{x:.{digits}f}' if math.isfinite(x) else '-'


def _stat(c: Cell, name: str, digits: int) -> str:
    med, q25, q75 = c.stat(name)
    return f'{_f(med, digits)} [{_f(q25, digits)}, {_f(q75, digits)}]'


def cut_off_table(rows: list[dict[str, Any]]) -> list[tuple[str, tuple[float, float]]]:
    """(label, (auv1, auv2) median RMS [m]) of the slow follower linked, cut off and with no
    message delivered, from the bernoulli rows; empty without the cut-off case."""
    def med(case: str, dropout: float) -> tuple[float, float] | None:
        got = [r['follower_rms_m'] for r in rows if r['case'] == case and r['model'] ==
               'bernoulli' and r['dropout'] == dropout and len(r.get('follower_rms_m') or ()) == 2]
        if not got:
            return None
        a = np.array([[math.nan if x is None else x for x in g] for g in got], dtype=float)
        return float(np.nanmedian(a[:, 0])), float(np.nanmedian(a[:, 1]))

    picks = [('slow follower, linked (p=0)', med('slow-follower', 0.0)),
             ('slow follower cut off (comms fault)', med('slow-follower-cut-off', 0.0)),
             ('slow follower, no message at all (p=1)', med('slow-follower', 1.0))]
    if picks[1][1] is None:
        return []
    return [(label, v) for label, v in picks if v is not None]


def markdown(result: dict[str, Any], table: dict[tuple[str, Channel], Cell],
             checks: list[Target]) -> str:
    """The report: cells (median [IQR]), the source, the twin-vs-graph table, PASS/FAIL lines."""
    rows = [f'`{PROG}` ({result["mode"]}; law controls on the twin): seeds '
            f'{", ".join(map(str, result["seeds"]))}, '
            f'l_min = {result["safety_distance"]:g} m; median [inter-quartile range] over the '
            f'seeds', '',
            '| case | channel | dropout | completed | formation RMS m | formation max m | '
            'sync RMS s | arrival spread s | min separation m | min clearance m |',
            '|' + '---|' * 3 + '---:|' * 7]
    for (case, ch), c in table.items():
        rows.append(f'| {case} | {ch.label} | {ch.dropout:g} | {c.completed}/{len(c.runs)} | '
                    f'{_stat(c, "formation_error_rms_m", 2)} | '
                    f'{_stat(c, "formation_error_max_m", 2)} | '
                    f'{_stat(c, "sync_error_rms_s", 2)} | {_stat(c, "arrival_spread_s", 1)} | '
                    f'{_stat(c, "min_separation_m", 1)} | {_stat(c, "min_clearance_m", 1)} |')
    src = result.get('source') or {}
    if src:
        mods = src.get('modified') or []
        rows += ['', f'Source: commit {src["commit"][:12]}' +
                 (f', with uncommitted changes in {", ".join(mods)}' if mods else ', clean') +
                 f'; {len(result["runs"])} runs on {result["workers"]} workers in '
                 f'{result["wall_s"]:.0f} s wall.']
    rows += ['', 'Formation error counts from the first fault (nominal: from '
             f'{result["fault_at_s"]:g} s; different sources: from the fault, '
             f'{result["join_lag_s"]:g} s after the last follower has joined, its theta past '
             'its join time) '
             'to the leader\'s arrival; dropout 1 '
             'is the ablation (no message delivered).', '']
    gen = result.get('generated') or {}
    if gen.get('missions'):
        rows += [f'Generated fault missions ({", ".join(gen["missions"])}): drawn from seed '
                 f'{gen["seed"]} (auv_bench.formation_missions: heading, obstacles, two faults '
                 'and their times); formation error from the first fault, a lost vehicle '
                 'counted up to its loss; completed: every vehicle still flying at its slot.',
                 '']
    if any(r['case'] == 'wide-area' for r in result['runs']):
        rows += [f'wide-area: `{WIDE_AREA}`, starts 600-850 m apart (beyond the 500 m critical '
                 'range: range loss until the approach legs close in); formation error from '
                 'the last follower\'s join.', '']
    cut = cut_off_table(result['runs'])
    if cut:
        rows += ['One follower cut off (auv1 at 25 % thrust from the fault; `comms` fault on its '
                 'links from then on): each follower\'s formation error RMS, m, median over the '
                 'seeds:', '', '| flight | auv1 | auv2 |', '|---|---:|---:|',
                 *[f'| {label} | {_f(a, 2)} | {_f(b, 2)} |' for label, (a, b) in cut], '']
    if result.get('law_controls'):
        rows += ['Which part of the law holds the fleet: formation error RMS / max, m (median '
                 'over the seeds; completed seeds in brackets) with the shipped law, with eq. '
                 "40's gain terms off (no-eq40: beta = delta_c = 0), with the pace term and the "
                 'brake off (eq40-only: rate_gain = 0, max_lead = 1e6 s), and with no message '
                 'delivered (bernoulli p=1):', '',
                 '| case | channel | full | no-eq40 | eq40-only | no messages | holds it |',
                 '|---|---|---:|---:|---:|---:|---|']

        def law(row: dict[str, Any], name: str) -> str:
            v = row.get(name)
            if not v:
                return '-'
            return (f'{_f(v["formation_error_rms_m"], 2)} / {_f(v["formation_error_max_m"], 2)}'
                    f' ({v["completed"]}/{v["seeds"]})')

        for row in result['law_controls']:
            rows.append(f'| {row["case"]} | {row["model"]} p={row["dropout"]:g} | '
                        f'{law(row, "full")} | {law(row, "no-eq40")} | {law(row, "eq40-only")} '
                        f'| {law(row, "no-messages")} | {row["holds"]} |')
        rows.append('')
    if result.get('failed'):
        rows += ['Runs that failed twice (left out of the tables):', '']
        rows += [f'- {f["title"]}: {f["reason"]}' for f in result['failed']]
        rows.append('')
    if result.get('graph_check'):
        rows += ['Twin against graph (the graph\'s figures are `auv-mission`\'s summary):', '',
                 '| run | end step twin | end step graph | formation RMS twin m | '
                 'formation RMS graph m | difference m | completed twin / graph | wall s '
                 'twin / graph |', '|---|---:|---:|---:|---:|---:|---|---|']
        for g in result['graph_check']:
            rows.append(f'| {g["title"]} | {g["twin_end_step"]} | {g["graph_end_step"]} | '
                        f'{g["twin_rms_m"]:.3f} | {g["graph_rms_m"]:.3f} | '
                        f'{g["rms_difference_m"]:+.2e} | {"yes" if g["twin_completed"] else "no"}'
                        f' / {"yes" if g["graph_completed"] else "no"} | '
                        f'{g["twin_wall_s"]:.0f} / {g["graph_wall_s"]:.0f} |')
        rows.append('')
    rows += [f'- {"PASS" if t.ok else "FAIL"} {t.text}' for t in checks]
    if not checks:
        rows.append('- (no target applies to the cells of this sweep)')
    return '\n'.join(rows)


def figure(table: dict[tuple[str, Channel], Cell], path: Path) -> None:
    """Formation error RMS (median, IQR band) against dropout, a line per case and loss law;
    the acoustic settings as points, the dropout-1 ablation marked, the targets dashed."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5.5))
    colours = {c: f'C{i}' for i, c in enumerate(CASES)}
    styles = {'bernoulli': '-', 'gilbert-elliott': '--'}
    floor = 1e-3                     # log axis: a zero error is drawn at the floor
    ablation_labelled = False
    for case in CASES:
        for model, style in styles.items():
            cs = sorted((c for (k, ch), c in table.items() if k == case and ch.model == model),
                        key=lambda c: c.channel.dropout)
            if not cs:
                continue
            p = np.array([c.channel.dropout for c in cs])
            st = np.array([c.stat('formation_error_rms_m') for c in cs])
            med, q25, q75 = (np.maximum(st[:, i], floor) for i in range(3))
            ax.plot(p, med, style, color=colours[case], marker='o', ms=4,
                    label=f'{case}, {model}')
            ax.fill_between(p, q25, q75, color=colours[case], alpha=0.15, lw=0)
            at1 = p == 1.0
            if at1.any():
                ax.plot(p[at1], med[at1], 'X', color=colours[case], ms=11, mec='black',
                        label=None if ablation_labelled else 'ablation: no message delivered')
                ablation_labelled = True
        for ch_loss, marker in (('bernoulli', 's'), ('gilbert-elliott', '^')):
            cs = [c for (k, ch), c in table.items()
                  if k == case and ch.model == 'acoustic' and ch.loss == ch_loss]
            for c in cs:
                med, q25, q75 = (max(v, floor) for v in c.stat('formation_error_rms_m'))
                ax.errorbar([c.channel.dropout], [med], yerr=[[med - q25], [q75 - med]],
                            fmt=marker, color=colours[case], mec='black', ms=7, capsize=3,
                            label=f'{case}, acoustic' + ('' if ch_loss == 'bernoulli'
                                                           else ', bursty'))
    if any(ch.dropout == 1.0 for _, ch in table):
        ax.annotate('ablation\n(dropout 1)', xy=(1.0, 1.0), xycoords=('data', 'axes fraction'),
                    xytext=(-4, -4), textcoords='offset points', ha='right', va='top',
                    fontsize=8)
        ax.axvline(1.0, color='grey', lw=0.6, ls=':')
    ax.axhline(RMS_P0_M, color='black', ls='--', lw=1)
    ax.text(0.0, RMS_P0_M, f' target at dropout 0: {RMS_P0_M:g} m', va='bottom', fontsize=8)
    ax.axhline(RMS_ACOUSTIC_M, color='dimgrey', ls='--', lw=1)
    ax.text(0.0, RMS_ACOUSTIC_M, f' target acoustic, 30 % bursty: {RMS_ACOUSTIC_M:g} m',
            va='bottom', fontsize=8, color='dimgrey')
    ax.set_yscale('log')
    ax.set_xlabel('dropout (probability a packet is lost)')
    ax.set_ylabel('formation error RMS, m (median over seeds, IQR band)')
    ax.set_title('Formation error against message dropout')
    ax.grid(True, which='both', alpha=0.3)
    if ax.get_legend_handles_labels()[0]:   # a sweep of generated missions draws no line
        ax.legend(fontsize=7, loc='center left', bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def source_state() -> dict[str, Any]:
    """The commit the sweep ran on and the files that differed from it (others edit the same
    tree: the numbers belong to this state, not to the commit alone)."""
    here = Path(__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(['git', *args], cwd=here, capture_output=True, text=True,
                              timeout=10, check=True).stdout

    try:
        commit = git('rev-parse', 'HEAD').strip()
        dirty = [line[3:] for line in git('status', '--porcelain', '--untracked-files=no')
                 .splitlines()]
    except (OSError, subprocess.SubprocessError):
        return {}
    return {'commit': commit, 'modified': dirty}


# ---------------------------------------------------------------------------------- CLI


class BadArgument(Exception):
    """A bad command line: ``main`` prints it as one line and returns 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise BadArgument(message)


def _floats(text: str, name: str) -> list[float]:
    try:
        out = [float(x) for x in text.split(',') if x.strip()]
    except ValueError:
        raise BadArgument(f'--{name}: not comma-separated numbers ({text!r})') from None
    if not out or any(not 0.0 <= p <= 1.0 for p in out):
        raise BadArgument(f'--{name}: every value must be in [0, 1] (got {text!r})')
    return sorted(set(out))


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    try:
        for part in (p.strip() for p in text.split(',') if p.strip()):
            a, _, b = part.partition('-')
            lo, hi = int(a), int(b or a)
            if hi < lo:
                raise ValueError
            out += range(lo, hi + 1)
    except ValueError:
        raise BadArgument(f'--seeds: not a list of seeds like 1,2,3 or 1-5 ({text!r})') from None
    if not out or min(out) < 0:
        raise BadArgument(f'--seeds: need seeds >= 0 (got {text!r})')
    return sorted(set(out))


def _names(text: str, allowed: Iterable[str], name: str) -> list[str]:
    allowed = list(allowed)
    out = [x.strip() for x in text.split(',') if x.strip()]
    bad = [x for x in out if x not in allowed]
    if bad or not out:
        raise BadArgument(f'--{name}: {bad[0] if bad else text!r} is not one of '
                          f'{", ".join(allowed)}')
    return [x for x in allowed if x in out]


def _mission_file(name: str, flag: str) -> str:
    try:
        path = find_mission(name)
    except (OSError, PlannerError, ValueError) as exc:
        raise BadArgument(f'--{flag}: {exc}') from None
    if not Path(path).is_file():
        raise BadArgument(f'--{flag}: no such mission ({name!r})')
    return str(Path(path).resolve())


def build_specs(args: argparse.Namespace) -> list[Spec]:
    """Every run the command line asks for; BadArgument for a bad option or mission.

    Each case flies with the shipped law on the channels :func:`case_channels` gives it, and
    with each control law of ``--laws`` on those of :data:`CONTROL_CHANNELS` among them.
    """
    cases = _names(args.cases, [*CASES, GENERATED], 'cases')
    models = _names(args.models, MODELS, 'models')
    dropouts = _floats(args.dropouts, 'dropouts')
    laws = _names(args.laws, CONTROL_LAWS, 'laws') if args.laws else []
    seeds = [1] if args.quick else _seeds(args.seeds)
    files = {False: _mission_file(args.same_source, 'same-source'),
             True: _mission_file(args.different_sources, 'different-sources')}
    if not args.fault_at > 0:
        raise BadArgument(f'--fault-at: must be positive (got {args.fault_at:g})')
    if args.workers is not None and args.workers < 1:
        raise BadArgument(f'--workers: must be at least 1 (got {args.workers})')
    if args.generated < 1:
        raise BadArgument(f'--generated: must be at least 1 (got {args.generated})')
    if args.generated_seed < 0:
        raise BadArgument(f'--generated-seed: must be >= 0 (got {args.generated_seed})')
    chosen: list[Case] = []
    for name in cases:
        if name == GENERATED:
            chosen += [generated_case(args.generated_seed, i)
                       for i in range(1, args.generated + 1)]
        else:
            chosen.append(CASES[name])
    all_channels = channels(models, dropouts)
    specs = []
    for case in chosen:
        file = ('' if case.generated else
                _mission_file(case.mission, 'cases') if case.mission
                else files[case.different_sources])
        for ch in case_channels(case, all_channels):
            for law in ['full', *(x for x in laws if ch in CONTROL_CHANNELS)]:
                # a law control flies on the twin only: auv-mission takes no consensus
                # override (the law is the launcher's, from the mission's channel)
                specs += [Spec(case.name, ch, seed, file, args.fault_at, JOIN_LAG_S,
                               args.graph and law == 'full', law=law) for seed in seeds]
    checked: set[str] = set()
    for spec in specs:            # every bad mission is one line before flying
        if spec.mission_file in checked or (case_of(spec.case).generated
                                            and spec.case in checked):
            continue
        checked.add(spec.mission_file or spec.case)
        try:
            mission_of(replace(spec, case='nominal') if not (case_of(spec.case).generated
                               or case_of(spec.case).mission) else spec)
        except PlannerError as exc:
            raise BadArgument(str(exc)) from None
    return specs


def main(argv: list[str] | None = None) -> int:
    """Fly the sweep and report; exit status 0 if every target holds, 1 if not, 2 bad options."""
    ap = _Parser(prog=PROG, description=__doc__.split('\n\n')[0])
    ap.add_argument('--cases', default=','.join([*CASES, GENERATED]),
                    help=f'comma-separated, of {", ".join([*CASES, GENERATED])} (default all;'
                         f' {GENERATED}: the --generated missions drawn from --generated-seed)')
    ap.add_argument('--laws', default=','.join(CONTROL_LAWS),
                    help='the consensus-law controls flown beside the shipped law, '
                         f'comma-separated, of {", ".join(CONTROL_LAWS)} (default both; '
                         'empty: none)')
    ap.add_argument('--generated', type=int, default=GENERATED_COUNT, metavar='N',
                    help=f'generated fault missions flown (default {GENERATED_COUNT})')
    ap.add_argument('--generated-seed', type=int, default=GENERATED_SEED, metavar='SEED',
                    help=f'seed the generated missions are drawn from (default '
                         f'{GENERATED_SEED})')
    ap.add_argument('--models', default=','.join(MODELS),
                    help='comma-separated, of bernoulli, gilbert-elliott, acoustic (default all;'
                         ' acoustic: at its defaults and with 30 %% bursty loss)')
    ap.add_argument('--dropouts', default=','.join(f'{p:g}' for p in DROPOUTS),
                    help='comma-separated probabilities in [0, 1] (1: the ablation)')
    ap.add_argument('--seeds', default=f'{SEEDS[0]}-{SEEDS[-1]}', help='e.g. 1,2,3 or 1-5')
    ap.add_argument('--quick', action='store_true', help='seed 1 only')
    ap.add_argument('--workers', type=int, default=None,
                    help='processes flying at once (default: the CPU count; --graph: 1)')
    ap.add_argument('--graph', action='store_true',
                    help='fly the sweep through the real node graph (hours) instead of the twin')
    ap.add_argument('--no-graph-check', dest='graph_check', action='store_false',
                    help='skip the twin-vs-graph control (slow follower, dropout 0 and 1)')
    ap.add_argument('--same-source', default=SAME_SOURCE, metavar='MISSION',
                    help='base mission of the same-source cases')
    ap.add_argument('--different-sources', default=DIFFERENT_SOURCES, metavar='MISSION',
                    help='base mission of the different-sources case')
    ap.add_argument('--fault-at', type=float, default=FAULT_AT_S, metavar='S',
                    help='when the same-source faults strike, simulated s (default 60)')
    ap.add_argument('--json', action='store_true', help='print the JSON instead of the table')
    ap.add_argument('--out', type=Path,
                    help='write formation.json, formation.md, formation.png, runs.jsonl and '
                         'the generated missions here; a rerun into the same folder flies only '
                         'the runs it does not hold yet')
    ap.add_argument('--progress', action=argparse.BooleanOptionalAction, default=False,
                    help="the sweep engine's progress line on stderr (default: a line per run)")
    try:
        args = ap.parse_args(argv)
        specs = build_specs(args)
    except BadArgument as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    workers = args.workers or (1 if args.graph else (os.cpu_count() or 1))
    log = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    wall0 = time.monotonic()
    journal = None
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        journal = args.out / 'runs.jsonl'
        write_generated(specs, args.out / 'missions')
    check_specs: list[Spec] = []
    if args.graph_check:
        base = _mission_file(args.same_source, 'same-source')
        seed = 1 if args.quick else _seeds(args.seeds)[0]
        check_specs = [Spec('slow-follower', Channel('bernoulli', p), seed, base, args.fault_at)
                       for p in (0.0, 1.0)]
    graph_specs = [s for s in specs if s.graph]
    twin_specs = [s for s in specs if not s.graph]
    # the check's twins: flown with the sweep (kept out of its table if it has them not)
    extra = [s for s in check_specs if s not in twin_specs]
    try:
        flown, failed = sweep(twin_specs + extra, workers, journal=journal,
                              progress=args.progress, log=log)
        if graph_specs:
            on_graph, failed_graph = sweep(graph_specs, 1, journal=journal,
                                           progress=args.progress, log=log)
            flown, failed = flown + on_graph, failed + failed_graph
    except CampaignError as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    twins = {r.spec: r for r in flown}
    order = {s: i for i, s in enumerate(specs)}
    runs = sorted((r for r in flown if r.spec in order), key=lambda r: order[r.spec])
    check_rows: list[dict[str, Any]] = []
    if check_specs and all(s in twins for s in check_specs):
        check_rows = graph_check(check_specs, twins, log, journal=journal)
    table = cells(runs)
    checks = targets(table, check_rows)
    checks += [Target(f'{s.title}: flown ({why})', False) for s, why in failed]
    l_min = runs[0].safety_distance_m if runs else math.nan
    result = {'safety_distance': l_min, 'mode': 'graph' if args.graph else 'twin',
              'seeds': sorted({s.seed for s in specs}), 'fault_at_s': args.fault_at,
              'join_lag_s': JOIN_LAG_S, 'wall_s': round(time.monotonic() - wall0, 1),
              'workers': workers, 'source': source_state(),
              'runs': [r.row() for r in runs if r.spec.law == 'full'],
              'control_runs': [{**r.row(), 'law': r.spec.law} for r in runs
                               if r.spec.law != 'full'],
              'cells': [c.summary() for c in table.values()],
              'laws': {k: v for k, v in LAWS.items()},
              'law_controls': law_controls(runs),
              'generated': {'seed': args.generated_seed,
                            'missions': sorted({s.case for s in specs
                                                if case_of(s.case).generated})},
              'failed': [{'title': s.title, 'reason': why} for s, why in failed],
              'graph_check': check_rows,
              'targets': [{'text': t.text, 'ok': t.ok, 'kind': t.kind} for t in checks]}
    text = markdown(result, table, checks)
    if args.out:
        (args.out / 'formation.json').write_text(json.dumps(json_safe(result), indent=2) + '\n')
        (args.out / 'formation.md').write_text(text + '\n')
        figure(table, args.out / 'formation.png')
    print(json.dumps(json_safe(result)) if args.json else text)
    return 0 if all(t.ok for t in checks) else 1


if __name__ == '__main__':
    sys.exit(main())
