"""``auv-bench navigation``: how well the vehicles know where they are, beside its controls.

Each run flies a mission on the in-process twin (:func:`auv_bringup.twin.fly`, the filter the
graph runs) under one navigation configuration at one acoustic dropout and one seed:

- ``truth``: the navigation model ``truth`` (odometry is the true state): the control for
  the best the controllers and the consensus do with perfect knowledge;
- ``dead-reckoning``: ``ins-dvl`` without fixes (``fixes: []``): the control that shows what
  bounds the error is the fixes;
- ``usbl``: ``ins-dvl`` with USBL fixes, the shipped configuration;
- ``followers-ranging``: the leader on USBL fixes, the followers on acoustic ranges alone
  (``vehicles[].fixes: [ranging]``): what the ranges give a vehicle out of the station's
  service;
- ``usbl+ranging``: both kinds of fix on every vehicle;
- ``paper-law``: ``usbl+ranging`` with the controller reading the estimate as it reads the
  truth (``velocity_filter: 0``, ``boundary_layer`` the paper-tuned 0.02 m/s): the control
  that shows what the controller's smoothing of an estimate does to the thrust step;
- ``plain-filter``: ``usbl+ranging`` with the controller's velocity filter a plain low-pass
  of the same 3 s (``velocity_model: false``: no prediction with the vehicle model): the
  control that shows what the prediction does to the thrust step;
- ``model-only``: ``usbl+ranging`` with the prediction left to the model
  (``velocity_disturbance: 0``: nothing learnt from the IMU): the control that shows what
  learning the model's error does, where the model misjudges the vehicle;
- ``at-once``: ``usbl+ranging`` with ``handover: 0``, the controller and the consensus
  steering by the estimate as it is, each correction the step it is made: the control that
  shows what handing the corrections over (:mod:`auv_common.handover`, 20 s by default) does to
  the control-input step, the thrust step and the formation.

The dropout (``comms.dropout``) applies to the channel and to the USBL fixes alike. Per run and
vehicle (:mod:`auv_viz.navmetrics`): navigation error RMS and maximum, drift (final error over
distance travelled, in percent), consistency (share of steps with the truth inside the
filter's 3-sigma ellipsoid: a filter too sure of itself scores low) and the NEES (the mean
normalised error squared of the position, 3 for a consistent filter: one too unsure of itself
scores low here and not there); the true final error to the slot; per run: the formation error
RMS on the true positions and on the believed ones (from the fleet's formation, or the first
fault, to the leader's arrival, as the mission summary counts it), whether the run arrived,
the CPU seconds, the **control-input step**: the RMS over steps of |e(k+1) - e(k)|, e the
position error the controller acts on (the position it steers by, the belief with its
corrections handed over, less the reference position; the reference comes from the smoothed
paths at each step's theta, checked against the twin's own tracking error), which a fix
steered by at once jolts by the whole correction; and the
**thrust step**: the RMS over steps of the change of the force command |(dX, dY, dZ)|
(:func:`auv_viz.metrics.thrust_step_rms`) over the formation figures' window (the start-up
transient left out), which answers to every part of the belief the controller reads, its
velocity included. Its target is ``TARGETS['thrust_step_ratio']`` times the truth's of the
same mission and dropout; beside it, the same bound on dead reckoning's, the control with the
same sensors and no fixes, says what the fixes add to it.

Figures are medians over seeds with their range; a per-run figure over vehicles is the worst
vehicle's. ``--generated N`` also flies N missions the filter was not tuned on
(:mod:`auv_bench.navigation_missions`: the station anywhere on the surface, the seabed, the
current and the route drawn from ``--generated-seed``), each in ``usbl+ranging`` at the target
dropout beside its truth and ``model-only`` controls, and counts the missions each target
holds on; the exit
status stays that of the shipped missions' targets, the ones the issue sets.
``--graph K`` flies K runs of the missions as they ship (``usbl+ranging``) through
the real graph (``auv-mission NAME --seed S --dropout D --until U --json``) and sets the
summary's navigation figures beside the twin's for the same seed.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from auv_bench.report import auv_mission, json_safe, progress
from auv_bench.report import commit as head_commit
from auv_common.cli import ArgumentParser
from auv_common.errors import ParameterError
from auv_common.navspec import NavigationSpec, NavModel
from auv_common.stop import Terminated, raise_on_sigterm, signal_status
from auv_control.smc import SmcGains
from auv_viz import metrics, navmetrics

SUITE = 'navigation'
DEFAULT_MISSIONS = ('paper-rich-same-source-ins', 'paper-rich-different-sources-ins')
#: The configurations, in the order they fly and print.
CONFIGS = ('truth', 'dead-reckoning', 'usbl', 'followers-ranging', 'usbl+ranging', 'paper-law',
           'plain-filter', 'model-only', 'at-once')
#: Controller parameters a configuration sets beside its mission (every vehicle's).
CONTROLLER = {'plain-filter': {'velocity_model': False}}
DEFAULT_DROPOUTS = (0.0, 0.3)
#: Distance between two samples of the error profile [m].
PROFILE_STEP_M = 10.0
#: The dropout and configuration the targets judge, and the bounds.
TARGET_DROPOUT = 0.3
TARGET_CONFIG = 'usbl+ranging'
#: The configuration the shipped ``*-ins`` missions fly as they are, so the one ``--graph``
#: flies through ``auv-mission`` beside the twin.
GRAPH_CONFIG = 'usbl+ranging'
TARGETS = {'error_rms_m': 3.0, 'formation_truth_rms_m': 3.0, 'final_error_m': 3.0,
           'consistency': 0.90, 'nees': 0.75, 'thrust_step_ratio': 2.0}
#: Dead-reckoning drift band of the sensor class the mission defaults describe [% of distance]:
#: a magnetically aided MEMS heading with its constant bias and a 600 kHz DVL (navspec) make a
#: compass/DVL system, which drifts 1-3 % of distance in bottom lock (a navigation-grade
#: INS/DVL: 0.1-0.2 %). Through the water the DVL does not see the current, which adds up to
#: |mean current| / speed on the share of the way flown out of bottom lock
#: (:func:`drift_band`).
DRIFT_BAND_PERCENT = (1.0, 3.0)


@dataclass(frozen=True)
class RunSpec:
    """One twin flight: a mission (shipped name or path), a configuration of :data:`CONFIGS`,
    the acoustic dropout in [0, 1] and the seed."""

    mission: str
    config: str
    dropout: float
    seed: int

    @property
    def title(self) -> str:
        """``MISSION CONFIG dropout D seed S``, for progress lines."""
        return f'{self.mission} {self.config} dropout {self.dropout:g} seed {self.seed}'


def configure(mission, config: str, dropout: float):
    """``mission`` (an :class:`auv_planner.mission.Mission`) with navigation ``config`` of
    :data:`CONFIGS` and ``comms.dropout`` = ``dropout``; returns the new mission.

    Raises
    ------
    ValueError
        For a configuration not in :data:`CONFIGS`.
    """
    nav = mission.navigation if mission.navigation is not None else NavigationSpec()
    if config == 'truth':
        nav = replace(nav, model=NavModel.TRUTH)
    elif config == 'dead-reckoning':
        nav = replace(nav, model=NavModel.INS_DVL, fixes=())
    elif config == 'usbl':
        nav = replace(nav, model=NavModel.INS_DVL, fixes=('usbl',))
    elif config in ('usbl+ranging', 'plain-filter'):      # plain-filter: CONTROLLER too
        nav = replace(nav, model=NavModel.INS_DVL, fixes=('usbl', 'ranging'))
    elif config == 'paper-law':
        nav = replace(nav, model=NavModel.INS_DVL, fixes=('usbl', 'ranging'), velocity_filter=0.0,
                      boundary_layer=SmcGains().phi[0])
    elif config == 'at-once':
        nav = replace(nav, model=NavModel.INS_DVL, fixes=('usbl', 'ranging'), handover=0.0)
    elif config == 'model-only':
        nav = replace(nav, model=NavModel.INS_DVL, fixes=('usbl', 'ranging'),
                      velocity_disturbance=0.0)
    elif config == 'followers-ranging':
        # the leader on USBL fixes, the followers on acoustic ranges alone
        nav = replace(nav, model=NavModel.INS_DVL, fixes=('usbl',))
        vehicles = (mission.vehicles[0],
                    *(replace(v, fixes=('ranging',)) for v in mission.vehicles[1:]))
        mission = replace(mission, vehicles=vehicles)
    else:
        raise ValueError(f'configuration: must be one of {list(CONFIGS)} (got {config!r})')
    return replace(mission, navigation=nav, comms=replace(mission.comms, dropout=dropout))


def reference_positions(mission, run, opts) -> np.ndarray:
    """(V, T, 3) reference positions [m] of a twin run: each vehicle's smoothed path at the
    theta of each step, smoothed as the twin and the formation nodes smooth it (NaN where a
    vehicle has no theta)."""
    from auv_bringup.graph import node_parameters
    from auv_formation.config import FORMATION_PARAMETERS, formation_settings
    from auv_formation.smoothing import smooth_fleet

    names = mission.names
    params = node_parameters(mission, Path('mission.yaml'), opts)
    defaults = {k: p.default for k, p in FORMATION_PARAMETERS.items()}
    s0 = formation_settings({**defaults, **params[f'/{names[0]}/formation']}, names[0])
    sc = mission.scenario
    curves, _ = smooth_fleet([run.paths[n] for n in names], sc.centers, sc.radii,
                             safety_distance=s0.safety_distance, blend_time=s0.blend_time,
                             min_blend=s0.min_blend)
    ref = np.full(run.positions.shape, np.nan)
    for v, curve in enumerate(curves):
        for k, th in enumerate(run.theta[v]):
            if math.isfinite(th):
                ref[v, k] = curve.evaluate(float(th)).position
    return ref


def error_profile(truth: np.ndarray, error: np.ndarray, step: float = PROFILE_STEP_M
                  ) -> list[float]:
    """The navigation error [m] at every ``step`` m of distance truly travelled.

    Parameters
    ----------
    truth : (T, 3) ndarray
        True positions [m] (NaN rows left out).
    error : (T,) ndarray
        Navigation error at each step [m].
    step : float
        Sampling distance [m].

    Returns
    -------
    list of float
        The error at distances 0, step, 2 step, ... up to the distance travelled
        (interpolated between steps; empty without two finite steps).
    """
    ok = np.isfinite(truth).all(axis=1) & np.isfinite(error)
    p, e = truth[ok], error[ok]
    if len(p) < 2:
        return []
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    grid = np.arange(0.0, d[-1] + 1e-9, step)
    return [round(float(x), 4) for x in np.interp(grid, d, e)]


def water_track_share(mission, truth: np.ndarray) -> float:
    """The share of a vehicle's steps (``truth`` (T, 3), NaN rows left out) flown out of its
    DVL's bottom lock: the seabed more than ``bottom_range`` below (1 without a seabed)."""
    nav = mission.navigation if mission.navigation is not None else NavigationSpec()
    z = truth[np.isfinite(truth).all(axis=1), 2]
    if nav.seabed is None or not len(z):
        return 1.0
    return float(np.mean(nav.seabed - z > nav.dvl.bottom_range))


def drift_band(mission, share: float) -> tuple[float, float]:
    """The dead-reckoning drift band [% of distance] of ``mission``'s sensors for a run
    ``share`` of which is out of bottom lock: :data:`DRIFT_BAND_PERCENT`, its top raised by
    ``share`` x 100 |mean current| / speed."""
    lo, hi = DRIFT_BAND_PERCENT
    ratio = float(np.linalg.norm(mission.current.mean)) / mission.formation.speed
    return lo, hi + 100.0 * share * ratio


def grows(profile: Sequence[float]) -> bool:
    """Whether an error profile (:func:`error_profile`) grows with distance: its mean over
    the last third above that over the first."""
    n = len(profile) // 3
    return n > 0 and float(np.mean(profile[-n:])) > float(np.mean(profile[:n]))


def median_profile(profiles: Sequence[Sequence[float]]) -> list[float]:
    """The median over vehicle runs of their error profiles, up to the shortest one's length
    (so a run much shorter than the others, a vehicle lost early, shortens the comparison);
    empty without a profile."""
    profiles = [p for p in profiles if len(p)]
    if not profiles:
        return []
    n = min(len(p) for p in profiles)
    return [float(x) for x in np.median(np.array([p[:n] for p in profiles]), axis=0)]


def control_step_rms(steered: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """RMS and largest |e(k+1) - e(k)| [m] of e = steered - reference position, over the
    steps where both are known; ``steered`` (the position the controller steers by) and
    ``ref`` (T, 3) [m]. NaN, NaN without two."""
    e = np.asarray(steered, float) - np.asarray(ref, float)
    d = np.linalg.norm(np.diff(e, axis=0), axis=1)
    d = d[np.isfinite(d)]
    if not d.size:
        return math.nan, math.nan
    return float(np.sqrt(np.mean(d ** 2))), float(d.max())


def measure(mission, run, *, cpu_s: float, ref: np.ndarray | None,
            goal_tolerance: float) -> dict[str, Any]:
    """The figures of one twin run (module docstring) as a JSON-ready dict.

    Parameters
    ----------
    mission : Mission
        The mission as flown (its configuration applied).
    run : TwinRun
        The flight.
    cpu_s : float
        CPU seconds the flight took.
    ref : (V, T, 3) ndarray or None
        Reference positions [m] (:func:`reference_positions`); None: no control-input step.
    goal_tolerance : float
        Distance to the slot at which a vehicle counts as arrived [m].
    """
    names = mission.names
    t, pos = run.t, run.positions
    believed = run.believed if run.believed is not None else pos
    steered = run.steered if run.steered is not None else believed
    cov = (run.believed_cov if run.believed_cov is not None
           else np.full(pos.shape + (3,), np.nan))
    goals = np.array([mission.goal_of(k) for k in range(len(names))])
    offsets = np.array([v.offset for v in mission.vehicles])
    arrivals = metrics.arrival_times(pos, goals, t, goal_tolerance)
    formed = metrics.formed_at(run.paths, names, offsets)
    start = min((f.at for f in mission.faults), default=formed)
    end = float(arrivals[0]) if np.isfinite(arrivals[0]) else float(t[-1])
    counted = (t >= start) & (t <= end)           # the formation figures' window
    vehicles = []
    for k, n in enumerate(names):
        f = navmetrics.figures(pos[k], believed[k], cov[k])
        err = navmetrics.navigation_errors(pos[k], believed[k])
        last = pos[k][np.isfinite(pos[k]).all(axis=1)]
        step_rms, step_max = (control_step_rms(steered[k], ref[k]) if ref is not None
                              else (math.nan, math.nan))
        heading = ({'heading_error_max_deg': math.nan, 'heading_consistency': math.nan}
                   if run.yaw is None or run.believed_yaw is None
                   else navmetrics.heading_figures(run.yaw[k], run.believed_yaw[k, :, 0],
                                                   run.believed_yaw[k, :, 1]))
        vehicles.append({
            'name': n, 'error_rms_m': f.error_rms_m, 'error_max_m': f.error_max_m,
            'nav_final_error_m': f.final_error_m, 'distance_m': f.distance_m,
            'drift_percent': f.drift_percent, 'consistency': f.consistency, 'nees': f.nees,
            'heading_error_max_deg': heading['heading_error_max_deg'],
            'heading_consistency': heading['heading_consistency'],
            'final_error_m': (float(np.linalg.norm(last[-1] - goals[k])) if len(last)
                              else math.nan),
            'control_step_rms_m': step_rms, 'control_step_max_m': step_max,
            'thrust_step_rms_n': (metrics.thrust_step_rms(run.thrust[k][counted])
                                  if run.thrust is not None else math.nan),
            'water_track_share': water_track_share(mission, pos[k]),
            'profile_m': error_profile(pos[k], err)})
    check = math.nan
    if ref is not None:
        # the reference rebuilt here against the twin's own |truth - reference|
        rebuilt = np.linalg.norm(pos - ref, axis=-1)
        diff = np.abs(rebuilt - run.tracking)
        check = float(np.nanmax(diff)) if np.isfinite(diff).any() else math.nan
    return {
        'end': run.end, 'arrived': run.end == 'arrived', 'end_step': int(run.end_step),
        'sim_time_s': float(t[-1]), 'cpu_s': cpu_s,
        'formation_truth_rms_m': metrics.formation_error_rms(pos, offsets, t, start, end),
        'formation_believed_rms_m': metrics.formation_error_rms(believed, offsets, t, start,
                                                                end),
        'counted_from_s': start, 'reference_check_m': check,
        'drift_band_percent': list(drift_band(mission, max(
            (v['water_track_share'] for v in vehicles), default=1.0))),
        'vehicles': vehicles}


def fly_one(spec: RunSpec, until: float | None) -> dict[str, Any]:
    """Fly ``spec`` on the twin (up to ``until`` simulated s; None: the whole mission) and
    measure it; returns the spec's fields and :func:`measure`'s figures."""
    from auv_bringup.catalog import find_mission
    from auv_bringup.graph import GraphOptions
    from auv_bringup.twin import fly
    from auv_planner.mission import load_mission

    mission = configure(load_mission(find_mission(spec.mission)), spec.config, spec.dropout)
    opts = GraphOptions(seed=spec.seed, until=until)
    cpu0 = time.process_time()
    run = fly(mission, opts, controller=CONTROLLER.get(spec.config))
    cpu_s = time.process_time() - cpu0
    ref = reference_positions(mission, run, opts)
    row = measure(mission, run, cpu_s=cpu_s, ref=ref, goal_tolerance=opts.goal_tolerance)
    return {'mission': spec.mission, 'config': spec.config, 'dropout': spec.dropout,
            'seed': spec.seed, **row}


def specs(missions: Sequence[str], dropouts: Sequence[float], seeds: int) -> list[RunSpec]:
    """Every run, seed by seed (so that a partial table covers every configuration)."""
    return [RunSpec(m, c, d, s) for s in range(1, seeds + 1) for m in missions
            for d in dropouts for c in CONFIGS]


# ------------------------------------------------------------------------------ statistics

def _worst(row: dict[str, Any], key: str, *, low: bool = False) -> float:
    vals = [v[key] for v in row['vehicles'] if math.isfinite(v[key])]
    if not vals:
        return math.nan
    return float(min(vals) if low else max(vals))


def _spread(values: Sequence[float]) -> dict[str, float]:
    v = np.asarray([x for x in values if math.isfinite(x)], float)
    if not v.size:
        return {'median': math.nan, 'min': math.nan, 'max': math.nan, 'n': 0}
    return {'median': float(np.median(v)), 'min': float(v.min()), 'max': float(v.max()),
            'n': int(v.size)}


#: Per-run figures over vehicles: (key in the vehicle dict, the worst is the lowest).
VEHICLE_FIGURES = {'error_rms_m': False, 'error_max_m': False, 'drift_percent': False,
                   'consistency': True, 'nees': True, 'heading_error_max_deg': False,
                   'heading_consistency': True, 'final_error_m': False,
                   'control_step_rms_m': False, 'control_step_max_m': False,
                   'thrust_step_rms_n': False}
RUN_FIGURES = ('formation_truth_rms_m', 'formation_believed_rms_m', 'cpu_s')


def cells(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One cell per (mission, configuration, dropout) of ``rows`` that were flown: medians and
    ranges over seeds of each figure (the worst vehicle's of a run), per-vehicle medians and
    how many runs arrived."""
    keys = list(dict.fromkeys((r['mission'], r['config'], r['dropout']) for r in rows))
    out = []
    for mission, config, dropout in keys:
        rs = [r for r in rows if (r['mission'], r['config'], r['dropout'])
              == (mission, config, dropout)]
        cell: dict[str, Any] = {'mission': mission, 'config': config, 'dropout': dropout,
                                'runs': len(rs), 'arrived': sum(r['arrived'] for r in rs),
                                'seeds': sorted(r['seed'] for r in rs)}
        for key, low in VEHICLE_FIGURES.items():
            cell[key] = _spread([_worst(r, key, low=low) for r in rs])
        for key in RUN_FIGURES:
            cell[key] = _spread([r[key] for r in rs])
        bands = [r['drift_band_percent'] for r in rs if 'drift_band_percent' in r]
        cell['drift_band_percent'] = ([bands[0][0], float(np.median([b[1] for b in bands]))]
                                      if bands else list(DRIFT_BAND_PERCENT))
        profiles = [v['profile_m'] for r in rs for v in r['vehicles']]
        cell['grows'] = [sum(map(grows, profiles)), len(profiles)]
        cell['median_grows'] = grows(median_profile(profiles))
        names = [v['name'] for v in rs[0]['vehicles']]
        cell['per_vehicle'] = {
            n: {key: _spread([r['vehicles'][i][key] for r in rs])['median']
                for key in VEHICLE_FIGURES}
            for i, n in enumerate(names)}
        out.append(cell)
    return out


def targets(table: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each target on the cells of :data:`TARGET_CONFIG` at :data:`TARGET_DROPOUT` and of
    dead reckoning, per mission: the median over seeds of the worst vehicle, its worst seed,
    and whether the median holds. Each entry names its ``mission`` and, in ``what``, the
    target apart from the mission (the same for every mission: :func:`tally` counts by it)."""
    out: list[dict[str, Any]] = []

    def add(mission: str, config: str, dropout: float, what: str, ok: bool, value: float,
            worst: float, **extra: Any) -> None:
        what = f'{config} dropout {dropout:g}: {what}'
        out.append({'name': f'{mission} {what}', 'mission': mission, 'what': what, 'ok': ok,
                    'value': value, 'worst_seed': worst, **extra})

    by = {(c['mission'], c['config'], c['dropout']): c for c in table}
    for c in table:
        if c['dropout'] != TARGET_DROPOUT:
            continue
        m = c['mission']
        for control, what in (('truth', "the truth's"),
                              ('dead-reckoning', "dead reckoning's (no fixes)")):
            base = by.get((m, control, c['dropout']))
            if c['config'] != TARGET_CONFIG or base is None:
                continue
            ratio = c['thrust_step_rms_n']['median'] / base['thrust_step_rms_n']['median']
            bound = TARGETS['thrust_step_ratio']
            add(m, TARGET_CONFIG, TARGET_DROPOUT,
                f'thrust step RMS <= {bound:g}x {what}, worst vehicle',
                math.isfinite(ratio) and ratio <= bound, ratio,
                c['thrust_step_rms_n']['max'] / base['thrust_step_rms_n']['median'])
        if c['config'] == 'followers-ranging':
            s, bound = c['error_rms_m'], TARGETS['error_rms_m']
            add(m, 'followers-ranging', TARGET_DROPOUT,
                f'navigation error RMS <= {bound:g} m, every vehicle',
                math.isfinite(s['median']) and s['median'] <= bound, s['median'], s['max'])
        if c['config'] == TARGET_CONFIG:
            for key, name, low in (
                    ('error_rms_m', f'navigation error RMS <= {TARGETS["error_rms_m"]:g} m, '
                                    'every vehicle', False),
                    ('formation_truth_rms_m', 'formation error on the truth <= '
                                              f'{TARGETS["formation_truth_rms_m"]:g} m', False),
                    ('final_error_m', f'true final error <= {TARGETS["final_error_m"]:g} m, '
                                      'every vehicle', False),
                    ('consistency', f'consistency >= {100 * TARGETS["consistency"]:.0f} %, '
                                    'every vehicle', True),
                    ('nees', f'NEES >= {TARGETS["nees"]:g} (not too unsure: sigma at most '
                             "twice the error's), every vehicle", True)):
                s, bound = c[key], TARGETS[key]
                ok = math.isfinite(s['median']) and (s['median'] >= bound if low
                                                     else s['median'] <= bound)
                add(m, TARGET_CONFIG, TARGET_DROPOUT, name, ok, s['median'],
                    s['min'] if low else s['max'])
        elif c['config'] == 'dead-reckoning':
            s = c['drift_percent']
            lo, hi = c.get('drift_band_percent', DRIFT_BAND_PERCENT)
            add(m, 'dead-reckoning', c['dropout'],
                f"drift within the sensors' {lo:g}-{hi:.2g} % of distance",
                math.isfinite(s['median']) and lo <= s['median'] <= hi, s['median'], s['max'])
            # the median over vehicle runs: a single run's error may peak and close again
            # (its track turns, and the heading bias and the misread current partly cancel)
            n, total = c.get('grows', (0, 0))
            ok = bool(c.get('median_grows'))
            add(m, 'dead-reckoning', c['dropout'],
                'error grows with distance, median over vehicle runs', ok, math.nan, math.nan,
                runs_growing=n, runs=total,
                said=f'{"yes" if ok else "no"}, {n} of {total} vehicle runs on their own')
    return out


# ------------------------------------------------------------------------- hidden missions

#: The configurations a generated mission flies: the shipped one, its truth control and the
#: control for learning the model's error.
HIDDEN_CONFIGS = ('truth', 'model-only', TARGET_CONFIG)


def write_generated(folder: Path, count: int, seed: int) -> list[Path]:
    """``count`` navigation missions drawn from ``seed``
    (:func:`auv_bench.navigation_missions.generated_document`, indices 0 .. count - 1),
    written to ``folder`` as mission files a user can fly again (``auv-mission FILE``);
    each is validated as the launcher would."""
    import yaml

    from auv_bench.navigation_missions import generated_document
    from auv_planner.mission import load_mission

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for index in range(count):
        doc = generated_document(seed, index)
        path = folder / f'{doc["name"]}.yaml'
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        load_mission(path)
        paths.append(path)
    return paths


def hidden_specs(missions: Sequence[str]) -> list[RunSpec]:
    """The flights of generated missions: each in :data:`HIDDEN_CONFIGS` at
    :data:`TARGET_DROPOUT`, seed 1 (the mission is the draw)."""
    return [RunSpec(m, c, TARGET_DROPOUT, 1) for m in missions for c in HIDDEN_CONFIGS]


def tally(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per target (``what`` of :func:`targets`), over the missions it was judged on: how many
    held, out of how many, and the worst value."""
    out: dict[str, dict[str, Any]] = {}
    for t in entries:
        e = out.setdefault(t['what'], {'what': t['what'], 'held': 0, 'missions': 0,
                                       'failed': [], 'values': []})
        e['missions'] += 1
        e['held'] += bool(t['ok'])
        if not t['ok']:
            e['failed'].append(Path(t['mission']).stem)
        if math.isfinite(t['value']):
            e['values'].append(t['value'])
    return list(out.values())


# ---------------------------------------------------------------------------- the graph

def graph_summary(spec: RunSpec, until: float | None,
                  run: Callable[..., subprocess.CompletedProcess] = subprocess.run
                  ) -> dict[str, Any]:
    """``auv-mission MISSION --seed S --dropout D [--until U] --json`` as a user runs it (the
    shipped mission's own configuration, :data:`GRAPH_CONFIG`), in a ROS domain it leases
    itself, DDS on
    loopback; its JSON summary with ``wall_s``.

    Raises
    ------
    RuntimeError
        If auv-mission printed no summary.
    """
    options = ['--dropout', f'{spec.dropout:g}']
    if until is not None:
        options += ['--until', f'{until:g}']
    wall0 = time.monotonic()
    try:
        summary = auv_mission(spec.mission, spec.seed, options, run=run)
    except RuntimeError as exc:
        raise RuntimeError(f'{spec.title}: {exc}') from None
    return {**summary, 'wall_s': time.monotonic() - wall0}


#: The navigation figures the summary and the twin share.
SHARED = ('error_rms_m', 'error_max_m', 'drift_percent', 'consistency', 'nees',
          'heading_error_max_deg', 'heading_consistency')


def graph_row(twin: dict[str, Any], summary: dict[str, Any]) -> dict[str, Any]:
    """The graph's summary navigation figures (``vehicles[].navigation``) beside the twin's
    row of the same spec: per vehicle both values and the largest absolute difference."""
    vehicles = []
    worst = 0.0
    by_name = {v['name']: v for v in summary.get('vehicles', [])}
    for tv in twin['vehicles']:
        nav = (by_name.get(tv['name']) or {}).get('navigation') or {}
        pair = {}
        for key in SHARED:
            g = nav.get(key)
            g = math.nan if g is None else float(g)
            pair[key] = {'twin': tv[key], 'graph': g}
            d = abs(g - tv[key])
            worst = max(worst, d) if math.isfinite(d) else math.inf
        vehicles.append({'name': tv['name'], **pair})
    return {'mission': twin['mission'], 'dropout': twin['dropout'], 'seed': twin['seed'],
            'twin_end_step': twin['end_step'], 'graph_end_step': int(summary['steps']) - 1,
            'graph_outcome': summary.get('outcome'), 'graph_wall_s': summary.get('wall_s'),
            'max_difference': worst, 'vehicles': vehicles}


# -------------------------------------------------------------------------------- reports

def _f(x: float, fmt: str) -> str:
    return format(x, fmt) if isinstance(x, int | float) and math.isfinite(x) else '-'


def _s(s: dict[str, float], fmt: str, scale: float = 1.0) -> str:
    if not s['n']:
        return '-'
    med, lo, hi = (scale * s[k] for k in ('median', 'min', 'max'))
    if s['n'] == 1:
        return _f(med, fmt)
    return f'{_f(med, fmt)} [{_f(lo, fmt)}-{_f(hi, fmt)}]'


def table(report: dict[str, Any]) -> str:
    """The report as markdown: the cells, per-vehicle medians of the target configuration,
    the graph rows and the targets."""
    until = 'the end' if report['until'] is None else f'{report["until"]:g} s'
    lines = [f'navigation benchmark: {report["seeds"]} seeds, until {until}, '
             f'{len(report["rows"])}/{report["planned_runs"]} runs, commit {report["commit"]}, '
             f'{report["date"]}' + (' (interrupted: partial)' if report['interrupted'] else ''),
             '',
             'median [min-max] over seeds; nav RMS, max, drift, heading max, final error, step: '
             'worst vehicle of a run; consistency (position, heading), NEES: lowest vehicle',
             '',
             '| mission | config | dropout | nav RMS m | nav max m | drift % | consistency % '
             '| NEES | heading max deg | heading consistency % '
             '| formation truth m | formation believed m | final error m | arrived | '
             'control step mm | thrust step N | CPU s |', '|' + ' --- |' * 17]
    for c in report['cells']:
        lines.append(
            f'| {c["mission"]} | {c["config"]} | {c["dropout"]:g} | '
            f'{_s(c["error_rms_m"], ".2f")} | {_s(c["error_max_m"], ".2f")} | '
            f'{_s(c["drift_percent"], ".2f")} | {_s(c["consistency"], ".0f", 100.0)} | '
            f'{_s(c["nees"], ".2f")} | {_s(c["heading_error_max_deg"], ".1f")} | '
            f'{_s(c["heading_consistency"], ".0f", 100.0)} | '
            f'{_s(c["formation_truth_rms_m"], ".2f")} | '
            f'{_s(c["formation_believed_rms_m"], ".2f")} | {_s(c["final_error_m"], ".2f")} | '
            f'{c["arrived"]}/{c["runs"]} | {_s(c["control_step_rms_m"], ".1f", 1000.0)} | '
            f'{_s(c["thrust_step_rms_n"], ".1f")} | {_s(c["cpu_s"], ".1f")} |')
    names = list(report['cells'][0]['per_vehicle']) if report['cells'] else []
    lines += ['', 'per vehicle, median over seeds (nav RMS m / true final error m / '
              'consistency %):', '',
              '| mission | config | dropout | ' + ' | '.join(names) + ' |',
              '|' + ' --- |' * (3 + len(names))]
    for c in report['cells']:
        per = ' | '.join(f'{_f(v["error_rms_m"], ".2f")} / {_f(v["final_error_m"], ".2f")} / '
                         f'{_f(100 * v["consistency"], ".0f")}'
                         for v in c['per_vehicle'].values())
        lines.append(f'| {c["mission"]} | {c["config"]} | {c["dropout"]:g} | {per} |')
    if report['graph']:
        lines += ['', f'graph against twin ({GRAPH_CONFIG}; nav RMS m, consistency %, per '
                  'vehicle twin/graph):', '']
        for g in report['graph']:
            if 'error' in g:
                lines.append(f'- {g["mission"]} dropout {g["dropout"]:g} seed {g["seed"]}: '
                             f'FAILED: {g["error"]}')
                continue
            per = '; '.join(f'{v["name"]} {_f(v["error_rms_m"]["twin"], ".3f")}/'
                            f'{_f(v["error_rms_m"]["graph"], ".3f")} m, '
                            f'{_f(100 * v["consistency"]["twin"], ".1f")}/'
                            f'{_f(100 * v["consistency"]["graph"], ".1f")} %'
                            for v in g['vehicles'])
            lines.append(f'- {g["mission"]} dropout {g["dropout"]:g} seed {g["seed"]}: end '
                         f'step {g["twin_end_step"]}/{g["graph_end_step"]}, largest difference '
                         f'{g["max_difference"]:.2e}; {per}')
    lines.append('')
    for t in report['targets']:
        said = t.get('said') or (f'median {_f(t["value"], ".3g")}, worst seed '
                                 f'{_f(t["worst_seed"], ".3g")}')
        lines.append(f'{"PASS" if t["ok"] else "FAIL"}  {t["name"]}: {said}')
    if report.get('hidden'):
        lines += ['', *hidden_table(report['hidden'])]
    return '\n'.join(lines)


def hidden_table(hidden: dict[str, Any]) -> list[str]:
    """The generated missions' lines of :func:`table`: a row per mission (its
    :data:`TARGET_CONFIG` flight, worst or lowest vehicle) and how many held each target."""
    lines = [f'hidden missions: {len(hidden["missions"])} generated from seed {hidden["seed"]} '
             f'(auv_bench.navigation_missions), {TARGET_CONFIG} at dropout '
             f'{TARGET_DROPOUT:g} beside its truth and model-only controls, seed 1; '
             f'{len(hidden["rows"])}/{hidden["planned_runs"]} runs', '',
             '| mission | nav RMS m | consistency % | NEES | formation truth m | final error m '
             '| arrived | thrust step / truth | thrust step N: truth, model only, shipped |',
             '|' + ' --- |' * 9]
    ratios = {t['mission']: t['value'] for t in hidden['targets']
              if t['what'].startswith(f'{TARGET_CONFIG} dropout {TARGET_DROPOUT:g}: thrust')}
    by = {(c['mission'], c['config']): c for c in hidden['cells']}
    for c in hidden['cells']:
        if c['config'] != TARGET_CONFIG:
            continue
        ratio = _f(ratios.get(c['mission'], math.nan), '.2f')
        steps = ', '.join(_s(by[(c['mission'], k)]['thrust_step_rms_n'], '.1f')
                          if (c['mission'], k) in by else '-' for k in HIDDEN_CONFIGS)
        lines.append(f'| {c["mission"]} | {_s(c["error_rms_m"], ".2f")} | '
                     f'{_s(c["consistency"], ".0f", 100.0)} | {_s(c["nees"], ".2f")} | '
                     f'{_s(c["formation_truth_rms_m"], ".2f")} | '
                     f'{_s(c["final_error_m"], ".2f")} | {c["arrived"]}/{c["runs"]} | {ratio} | '
                     f'{steps} |')
    lines.append('')
    for e in hidden['tally']:
        failed = f'; failed on {", ".join(e["failed"])}' if e['failed'] else ''
        lines.append(f'held on {e["held"]}/{e["missions"]}: {e["what"]}{failed}')
    return lines


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """``path``: navigation error against distance truly travelled, a panel per dropout, one
    line per configuration (median over missions, seeds and vehicles, up to the shortest
    run's distance)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    dropouts = sorted({r['dropout'] for r in rows})
    fig, axes = plt.subplots(1, max(1, len(dropouts)), figsize=(5.5 * max(1, len(dropouts)), 4),
                             sharey=True, squeeze=False)
    for ax, d in zip(axes[0], dropouts, strict=False):
        for config in CONFIGS:
            profiles = [v['profile_m'] for r in rows if r['dropout'] == d
                        and r['config'] == config for v in r['vehicles'] if v['profile_m']]
            if not profiles:
                continue
            med = median_profile(profiles)
            ax.plot(np.arange(len(med)) * PROFILE_STEP_M, med,
                    label=f'{config} ({len(profiles)})')
        ax.set_title(f'acoustic dropout {d:g}')
        ax.set_xlabel('distance travelled [m]')
        ax.grid(alpha=0.3)
        ax.legend(title='median over vehicle-runs')
    axes[0][0].set_ylabel('navigation error [m]')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(report: dict[str, Any], out: Path) -> None:
    """``out``/results.json, atomically (a partial report survives a kill between runs)."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / 'results.json.tmp'
    tmp.write_text(json.dumps(json_safe(report), indent=1) + '\n')
    tmp.replace(out / 'results.json')


def build(rows: list[dict[str, Any]], graph: list[dict[str, Any]], *, seeds: int,
          until: float | None, planned: int, interrupted: bool, commit: str, date: str,
          hidden: dict[str, Any] | None = None) -> dict[str, Any]:
    """The report: its settings, every run's row, the cells, the graph rows, the targets;
    with ``hidden`` (``seed``, ``missions``, ``rows`` of generated missions), their cells,
    targets and :func:`tally`."""
    table_ = cells(rows)
    report = {'suite': SUITE, 'seeds': seeds, 'until': until, 'planned_runs': planned,
              'interrupted': interrupted, 'commit': commit, 'date': date,
              'drift_band_percent': list(DRIFT_BAND_PERCENT), 'cells': table_,
              'targets': targets(table_), 'graph': graph, 'rows': rows, 'hidden': None}
    if hidden is not None:
        hidden_cells = cells(hidden['rows'])
        judged = targets(hidden_cells)
        report['hidden'] = {**hidden, 'cells': hidden_cells, 'targets': judged,
                            'tally': tally(judged)}
    return report


def run(missions: Sequence[str], dropouts: Sequence[float], seeds: int, until: float | None,
        out: Path | None, graph: int = 0, *, hidden: Sequence[str] = (), hidden_seed: int = 1,
        log: Callable[[str], None] | None = None) -> tuple[dict[str, Any], int]:
    """Fly every run, then the ``hidden`` (generated) missions' (:func:`hidden_specs`, drawn
    from ``hidden_seed``), then ``graph`` graph flights, writing results.json after each
    into ``out`` (None: nowhere); returns the report and 0, or the exit status of the
    signal that cut it short (130 SIGINT, 143 SIGTERM)."""
    log = log or (lambda msg: progress(SUITE, msg))
    todo = specs(missions, dropouts, seeds)
    hidden_todo = hidden_specs(hidden)
    rows: list[dict[str, Any]] = []
    hidden_rows: list[dict[str, Any]] = []
    graph_rows: list[dict[str, Any]] = []
    commit, date = head_commit(), datetime.now(UTC).strftime('%Y-%m-%d')
    interrupted = False
    status = 0

    def report() -> dict[str, Any]:
        extra = ({'seed': hidden_seed, 'missions': [str(m) for m in hidden],
                  'planned_runs': len(hidden_todo), 'rows': hidden_rows} if hidden else None)
        return build(rows, graph_rows, seeds=seeds, until=until, planned=len(todo),
                     interrupted=interrupted, commit=commit, date=date, hidden=extra)

    previous = raise_on_sigterm()
    try:
        for i, spec in enumerate(todo, 1):
            row = fly_one(spec, until)
            rows.append(row)
            log(f'{i}/{len(todo)} {spec.title}: nav RMS {_f(_worst(row, "error_rms_m"), ".2f")}'
                f' m (worst vehicle), formation {_f(row["formation_truth_rms_m"], ".2f")} m, '
                f'{row["end"]}, {row["cpu_s"]:.1f} CPU s')
            if out is not None:
                write(report(), out)
        for i, spec in enumerate(hidden_todo, 1):
            row = fly_one(spec, until)
            hidden_rows.append({**row, 'mission': Path(spec.mission).stem})
            log(f'hidden {i}/{len(hidden_todo)} {Path(spec.mission).stem} {spec.config}: nav '
                f'RMS {_f(_worst(row, "error_rms_m"), ".2f")} m (worst vehicle), final error '
                f'{_f(_worst(row, "final_error_m"), ".2f")} m, {row["end"]}')
            if out is not None:
                write(report(), out)
        shipped = [r for r in rows if r['config'] == GRAPH_CONFIG][:graph]
        for i, twin in enumerate(shipped, 1):
            spec = RunSpec(twin['mission'], GRAPH_CONFIG, twin['dropout'], twin['seed'])
            try:
                g = graph_row(twin, graph_summary(spec, until))
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                g = {'mission': spec.mission, 'dropout': spec.dropout, 'seed': spec.seed,
                     'error': str(exc)}
            graph_rows.append(g)
            log(f'graph {i}/{len(shipped)} {spec.title}: largest difference to the twin '
                f'{_f(g.get("max_difference", math.nan), ".2e")}')
            if out is not None:
                write(report(), out)
    except (KeyboardInterrupt, Terminated) as exc:
        interrupted = True
        status = signal_status(getattr(exc, 'signum', signal.SIGINT))
        log(f'interrupted: {len(rows)}/{len(todo)} runs and {len(hidden_rows)}/'
            f'{len(hidden_todo)} hidden ones kept')
    finally:
        signal.signal(signal.SIGTERM, previous)
    r = report()
    if out is not None:
        write(r, out)
        if rows:
            plot(rows, out / 'navigation_error.png')
    return r, status


def _check(args) -> str:
    """'' when the options are sound, else the one-line complaint."""
    if args.seeds < 1:
        return f'--seeds: must be at least 1 (got {args.seeds})'
    if args.until is not None and not (math.isfinite(args.until) and args.until > 0):
        return f'--until: must be positive simulated seconds (got {args.until:g})'
    for d in args.dropouts:
        if not (math.isfinite(d) and 0.0 <= d <= 1.0):
            return f'--dropouts: each must be in [0, 1] (got {d:g})'
    if args.graph < 0:
        return f'--graph: must be 0 or more (got {args.graph})'
    if args.generated < 0:
        return f'--generated: must be 0 or more (got {args.generated})'
    if args.generated_seed < 0:
        return f'--generated-seed: must be 0 or more (got {args.generated_seed})'
    if args.out.exists() and not args.out.is_dir():
        return f'--out: {args.out} is not a directory'
    return ''


def main(argv: list[str] | None = None) -> int:
    """Fly every run, print the table, write results.json and navigation_error.png; 0 if
    every target holds, 1 if one is missed, 2 on a bad option or mission, 130/143 when a
    signal stopped it (the partial results written)."""
    from auv_bringup.catalog import find_mission
    from auv_planner.mission import load_mission

    ap = ArgumentParser(prog='auv-bench navigation', description=__doc__.split('\n')[0])
    ap.add_argument('--missions', nargs='+', default=list(DEFAULT_MISSIONS),
                    help='missions with a navigation: block, names or paths (default: '
                         f'{" ".join(DEFAULT_MISSIONS)})')
    ap.add_argument('--seeds', type=int, default=5, help='seeds 1..N (default 5)')
    ap.add_argument('--until', type=float, default=None,
                    help='simulated seconds per run (default: the whole mission)')
    ap.add_argument('--dropouts', type=float, nargs='+', default=list(DEFAULT_DROPOUTS),
                    help='acoustic dropouts, each in [0, 1] (default 0 0.3)')
    ap.add_argument('--out', type=Path, default=Path('out/bench-navigation'),
                    help='folder of results.json and navigation_error.png '
                         '(default out/bench-navigation)')
    ap.add_argument('--graph', type=int, default=0, metavar='K',
                    help='also fly the first K usbl+ranging runs (the missions as they ship) '
                         'through the real graph (auv-mission) '
                         'and set its navigation figures beside the twin\'s (default 0)')
    ap.add_argument('--generated', type=int, default=0, metavar='N',
                    help='also fly N navigation missions drawn from --generated-seed, missions '
                         'the filter was not tuned on (written to OUT/missions), in '
                         f'{", ".join(HIDDEN_CONFIGS)} at dropout {TARGET_DROPOUT:g}, and '
                         'count the missions each target holds on (default 0)')
    ap.add_argument('--generated-seed', type=int, default=1, metavar='S',
                    help='seed the generated missions are drawn from (default 1)')
    args = ap.parse_args(argv)
    problem = _check(args)
    if problem:
        print(f'auv-bench navigation: {problem}', file=sys.stderr)
        return 2
    for name in args.missions:
        try:
            mission = load_mission(find_mission(name))
        except (ParameterError, OSError) as exc:
            print(f'auv-bench navigation: --missions: {name}: {" ".join(str(exc).split())}',
                  file=sys.stderr)
            return 2
        if mission.navigation is None or not mission.navigation.active:
            print(f'auv-bench navigation: --missions: {name} has no navigation: block with '
                  'model ins-dvl', file=sys.stderr)
            return 2
    hidden = (write_generated(args.out / 'missions', args.generated, args.generated_seed)
              if args.generated else [])
    report, status = run(args.missions, args.dropouts, args.seeds, args.until, args.out,
                         args.graph, hidden=[str(p) for p in hidden],
                         hidden_seed=args.generated_seed)
    print(table(report))
    if status:
        return status
    return 0 if all(t['ok'] for t in report['targets']) else 1


if __name__ == '__main__':
    sys.exit(main())
