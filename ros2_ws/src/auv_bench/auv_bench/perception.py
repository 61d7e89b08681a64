"""``auv-bench perception``: how well each vehicle's world model sees the world that moves.

An in-process loop, no DDS: per seed, two vehicles fly one straight leg at 1.5 m/s, the second
40 m behind the first (so it sees the leader in its cone, which the world model must drop as
a neighbour), through four obstacles, one of each kind, each placed 20-40 m to a side of the
leg and crossing the cone at 20-120 m: a static obstacle missing from the chart, a pop-up
appearing inside the cone, one moving at a constant velocity across the leg and one on a
piecewise-linear track. Each vehicle pings with the simulator's sonar
(:func:`auv_sim.sonar.ping`, the true world, the other vehicle as a sphere) and feeds the
detections, the pose it believes (the truth's, as no navigation filter exists) and the
positions its neighbour reported (every 0.5 s) to :class:`auv_formation.world_model.WorldModel`
with its default parameters.

Figures (a track belongs to the obstacle most of its detections came from; ``Ping.source``):

- **confirmed in 3 pings**: of the obstacles the sonar can see (in the cone on each of the
  first three pings after entering it: present, the centre within range and the field of
  view), the share whose track is confirmed on or before the third ping; beside it the same
  share counted from the ping the near surface comes within range (the sonar's rule for a
  sphere in view, under which the first pings may hold only a few returns of it, or none);
- **position RMS at 60 m**: |track centre - true centre| of confirmed tracks over the pings
  where the obstacle is 55-65 m from the vehicle;
- **velocity RMS after 10 pings**: |track velocity - true velocity| of confirmed tracks seen
  on at least 10 pings;
- **false tracks per vehicle-hour**: confirmed tracks whose detections were mostly false alarms
  or a fleet vehicle, over the hours flown;
- **control**: the same flights with ``detection_probability`` 0: confirmed tracks of
  obstacles (must be none) and confirmed tracks of any source.
"""

from __future__ import annotations

import math
import sys
from collections import Counter
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from auv_bench.report import commit, finish, progress
from auv_common.cli import ArgumentParser
from auv_common.world import Obstacle, World
from auv_formation.world_model import TrackerParams, WorldModel
from auv_sim.sonar import SonarSpec, ping, rotation_from_yaw

SUITE = 'perception'
SPEED = 1.5             # m/s along the leg
SPACING = 40.0          # m between the two vehicles
DEPTH = 50.0            # m
REPORT_PERIOD = 0.5     # s between two state packets of the neighbour
KINDS = ('static', 'pop-up', 'moving', 'track')
#: The window of "at 60 m" [m].
NEAR_60 = (55.0, 65.0)
#: Pings a track must have been seen on before its velocity counts.
VELOCITY_AFTER = 10
TARGETS = {'confirmed_share': 0.95, 'position_rms_60_m': 2.0, 'velocity_rms_m_s': 0.2,
           'false_tracks_per_vehicle_hour': 1.0}


@dataclass
class Flight:
    """The raw samples of one seed's flight (both vehicles).

    Attributes
    ----------
    visible, confirmed_in_3 : int
        Encounters (vehicle, obstacle) in the cone (centre rule) on each of the three pings
        after entering it, and those confirmed within them.
    visible_surface, confirmed_in_3_surface : int
        The same with the sonar's rule (near surface within range).
    position_errors_60 : list of float
        |track - truth| [m] at 55-65 m.
    velocity_errors : list of float
        |v_track - v_true| [m/s] of tracks seen on >= 10 pings.
    false_tracks : int
        Confirmed tracks of false alarms or fleet vehicles.
    obstacle_tracks : int
        Confirmed tracks of obstacles.
    hours : float
        Vehicle-hours flown.
    by_kind : dict
        Per obstacle kind: [visible, confirmed within 3 pings].
    """

    visible: int = 0
    confirmed_in_3: int = 0
    visible_surface: int = 0
    confirmed_in_3_surface: int = 0
    position_errors_60: list[float] = field(default_factory=list)
    velocity_errors: list[float] = field(default_factory=list)
    false_tracks: int = 0
    obstacle_tracks: int = 0
    hours: float = 0.0
    by_kind: dict[str, list[int]] = field(default_factory=lambda: {k: [0, 0] for k in KINDS})


def scenario(seed: int, duration: float) -> tuple[World, np.ndarray, float]:
    """The world of one seed and the leg.

    Returns
    -------
    world : World
        Four obstacles (:data:`KINDS` in order), none on the chart.
    start : (2, 3) ndarray
        The vehicles' positions at t = 0 [m, map_ned].
    yaw : float
        The heading of the leg [rad].
    """
    rng = np.random.default_rng([seed, 7])
    yaw = float(rng.uniform(-math.pi, math.pi))
    ahead = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    side = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    start = np.array([[0.0, 0.0, DEPTH], [0.0, 0.0, DEPTH]]) - SPACING * np.outer([0, 1], ahead)
    leg = SPEED * duration
    along = rng.uniform(0.2, 0.9, 4) * leg + 120.0     # m from the leader's start
    obstacles = []
    for kind, s in zip(KINDS, along, strict=True):
        lateral = float(rng.choice([-1.0, 1.0]) * rng.uniform(20.0, 40.0))
        radius = float(rng.uniform(3.0, 12.0))
        lateral += math.copysign(radius, lateral)
        dz = float(rng.uniform(-4.0, 4.0))
        c = s * ahead + lateral * side + np.array([0.0, 0.0, DEPTH + dz])
        t_pass = s / SPEED                                  # the leader abeam of it
        if kind == 'static':
            obstacles.append(Obstacle(radius, center=c, known=False))
        elif kind == 'pop-up':
            # appears while 60-100 m ahead of the leader: inside the cone
            t_up = max(0.0, t_pass - float(rng.uniform(60.0, 100.0)) / SPEED)
            obstacles.append(Obstacle(radius, center=c, appear_at=t_up, known=False))
        elif kind == 'moving':
            speed = float(rng.uniform(0.3, 1.5))
            v = -math.copysign(speed, lateral) * side       # towards the leg, across it
            # at its place when the leader is 80 m short of abeam, then drifting across
            t0 = t_pass - 80.0 / SPEED
            obstacles.append(Obstacle(radius, center=c - t0 * v, velocity=v, known=False))
        else:
            speed = float(rng.uniform(0.3, 1.5))
            t0 = t_pass - 80.0 / SPEED
            p1 = c + 0.25 * speed * 60.0 * ahead
            obstacles.append(Obstacle(radius, track=[(t0 - 60.0, c - speed * 60.0 * ahead),
                                                     (t0, c), (t0 + 60.0, p1)], known=False))
    return World(tuple(obstacles)), start, yaw


def _visible(spec: SonarSpec, centers: np.ndarray, radii: np.ndarray, present: np.ndarray,
             pos: np.ndarray, R: np.ndarray) -> dict[str, np.ndarray]:
    """Which obstacles are in the cone, by both rules, for (..., M, 3) centres [m] seen from
    (..., 3) positions [m] of rotation ``R``.

    Returns
    -------
    dict of str to (..., M) ndarray of bool
        ``'centre'``: present, the sonar outside, the centre within range and the field of
        view; ``'surface'``: the sonar's rule for a sphere in view, the near surface within
        range (a sphere whose centre is beyond range may show only a few returns, or none).
    """
    c = (centers - pos[..., None, :]) @ R
    d = np.linalg.norm(c, axis=-1)
    az = np.degrees(np.arctan2(c[..., 1], c[..., 0]))
    el = np.degrees(np.arctan2(c[..., 2], np.hypot(c[..., 0], c[..., 1])))
    fov = (np.abs(az) <= spec.fov_deg[0] / 2) & (np.abs(el) <= spec.fov_deg[1] / 2)
    base = present & (d > radii) & fov
    return {'centre': base & (d <= spec.range_m), 'surface': base & (d - radii <= spec.range_m)}


def fly(seed: int, spec: SonarSpec, params: TrackerParams, duration: float) -> Flight:
    """One seed: both vehicles over ``duration`` s, every ping through the world model."""
    world, start, yaw = scenario(seed, duration)
    R = rotation_from_yaw(yaw)
    vel = SPEED * R[:, 0]
    every = 1.0 / spec.rate_hz
    n_pings = int(duration * spec.rate_hz) + 1
    out = Flight(hours=len(start) * duration / 3600.0)
    M = len(world)
    ts = np.arange(n_pings) * every
    truth_c = world.centers_at(ts)                                     # (T, M, 3)
    truth_v = (world.centers_at(ts + 0.05) - world.centers_at(ts - 0.05)) / 0.1
    present = world.present(ts)
    for v in range(len(start)):
        track = start[v] + ts[:, None] * vel                           # (T, 3)
        vis_all = _visible(spec, truth_c, world.radii, present, track, R)
        rules = tuple(vis_all)
        rng = np.random.default_rng([seed, v, 11])
        model = WorldModel(params)
        sources: dict[int, Counter] = {}
        confirmed_at: dict[int, int] = {}
        entered: dict[str, dict[int, int]] = {rule: {} for rule in rules}
        in_view: dict[str, dict[int, list[bool]]] = {rule: {m: [] for m in range(M)}
                                                     for rule in rules}
        seen_tracks: dict[int, set[int]] = {m: set() for m in range(M)}
        for i in range(n_pings):
            t = i * every
            pos = start[v] + t * vel
            others = np.array([start[j] + t * vel for j in range(len(start)) if j != v])
            t_rep = math.floor(t / REPORT_PERIOD) * REPORT_PERIOD
            reported = np.array([start[j] + t_rep * vel for j in range(len(start)) if j != v])
            p = ping(spec, world, t, pos, R, rng, others=others)
            res = model.ping(t, p.centers, p.radii, p.quality, pos, R, neighbours=reported,
                             neighbour_ages=np.full(len(reported), t - t_rep))
            for tid, src in zip(res.assigned, p.source, strict=True):
                if tid >= 0:
                    sources.setdefault(int(tid), Counter())[int(src)] += 1
                    if src >= 0:
                        seen_tracks[int(src)].add(int(tid))
            for tid in res.confirmed:
                confirmed_at[tid] = i
            for rule in rules:
                vis, ent, views = vis_all[rule][i], entered[rule], in_view[rule]
                for m in range(M):
                    if vis[m] and m not in ent:
                        ent[m] = i
                    if m in ent and i - ent[m] < 3:
                        views[m].append(bool(vis[m]))
            for tr in model.own():
                if not tr.confirmed:
                    continue
                src = sources[tr.track_id].most_common(1)[0][0]
                if src < 0:
                    continue
                rng_m = float(np.linalg.norm(truth_c[i, src] - pos))
                if NEAR_60[0] <= rng_m <= NEAR_60[1]:
                    out.position_errors_60.append(float(np.linalg.norm(tr.center
                                                                       - truth_c[i, src])))
                if tr.hits >= VELOCITY_AFTER:
                    out.velocity_errors.append(float(np.linalg.norm(tr.velocity
                                                                    - truth_v[i, src])))
        for tid in confirmed_at:
            src = sources[tid].most_common(1)[0][0]
            if src >= 0:
                out.obstacle_tracks += 1
            else:
                out.false_tracks += 1
        for rule in rules:
            for m in range(M):
                seen3 = in_view[rule][m]
                if len(seen3) < 3 or not all(seen3):
                    continue
                ok = any(confirmed_at.get(tid, 1 << 30) <= entered[rule][m] + 2
                         for tid in seen_tracks[m])
                if rule == 'surface':
                    out.visible_surface += 1
                    out.confirmed_in_3_surface += ok
                    continue
                out.visible += 1
                out.confirmed_in_3 += ok
                out.by_kind[KINDS[m]][0] += 1
                out.by_kind[KINDS[m]][1] += ok
    return out


def _rms(values: list[float]) -> float | None:
    return float(np.sqrt(np.mean(np.square(values)))) if values else None


def run(seeds: int, duration: float, *, spec: SonarSpec | None = None,
        params: TrackerParams | None = None) -> dict:
    """Every seed and the control; the report with its targets (module docstring)."""
    spec = spec if spec is not None else SonarSpec()
    params = params if params is not None else tracker_for(spec)
    flights, controls = [], []
    for s in range(1, seeds + 1):
        progress(SUITE, f'seed {s}/{seeds}')
        flights.append(fly(s, spec, params, duration))
        controls.append(fly(s, replace(spec, detection_probability=0.0), params, duration))
    visible = sum(f.visible for f in flights)
    hours = sum(f.hours for f in flights)
    pos = [e for f in flights for e in f.position_errors_60]
    vel = [e for f in flights for e in f.velocity_errors]
    by_kind = {k: [sum(f.by_kind[k][0] for f in flights), sum(f.by_kind[k][1] for f in flights)]
               for k in KINDS}
    r: dict[str, Any] = {
        'seeds': seeds, 'duration_s': duration, 'vehicle_hours': hours,
        'sonar': {'range_m': spec.range_m, 'fov_deg': list(spec.fov_deg),
                  'rate_hz': spec.rate_hz, 'range_noise_m': spec.range_noise_m,
                  'bearing_noise_deg': spec.bearing_noise_deg,
                  'detection_probability': spec.detection_probability,
                  'false_alarm_rate': spec.false_alarm_rate},
        'tracker': {'confirm': [params.confirm_hits, params.confirm_window],
                    'delete_misses': params.delete_misses, 'gate': params.gate,
                    'accel_sigma': params.accel_sigma},
        'visible': visible,
        'confirmed_in_3': sum(f.confirmed_in_3 for f in flights),
        'confirmed_share': (sum(f.confirmed_in_3 for f in flights) / visible
                            if visible else None),
        'by_kind': by_kind,
        'visible_surface': sum(f.visible_surface for f in flights),
        'confirmed_in_3_surface': sum(f.confirmed_in_3_surface for f in flights),
        'position_rms_60_m': _rms(pos), 'position_samples_60': len(pos),
        'velocity_rms_m_s': _rms(vel), 'velocity_samples': len(vel),
        'velocity_p95_m_s': float(np.percentile(vel, 95)) if vel else None,
        'obstacle_tracks': sum(f.obstacle_tracks for f in flights),
        'false_tracks': sum(f.false_tracks for f in flights),
        'false_tracks_per_vehicle_hour': sum(f.false_tracks for f in flights) / hours,
        'control_obstacle_tracks': sum(f.obstacle_tracks for f in controls),
        'control_tracks': sum(f.obstacle_tracks + f.false_tracks for f in controls),
    }
    r['targets'] = targets(r)
    return r


def tracker_for(spec: SonarSpec) -> TrackerParams:
    """The world model's default parameters on ``spec``'s geometry and noise."""
    return TrackerParams(sonar=spec)


def targets(r: dict) -> list[dict]:
    """Each target with its measured value and whether it holds."""
    def le(x, bound):
        return x is not None and x <= bound

    share = r['confirmed_share']
    return [
        {'name': 'visible obstacles confirmed within 3 pings >= 95 %',
         'ok': share is not None and share >= TARGETS['confirmed_share'],
         'value': None if share is None else round(100 * share, 1)},
        {'name': 'track position RMS at 55-65 m <= 2 m',
         'ok': le(r['position_rms_60_m'], TARGETS['position_rms_60_m']),
         'value': r['position_rms_60_m']},
        {'name': 'velocity RMS after 10 pings <= 0.2 m/s',
         'ok': le(r['velocity_rms_m_s'], TARGETS['velocity_rms_m_s']),
         'value': r['velocity_rms_m_s']},
        {'name': 'false tracks per vehicle-hour <= 1',
         'ok': r['false_tracks_per_vehicle_hour'] <= TARGETS['false_tracks_per_vehicle_hour'],
         'value': r['false_tracks_per_vehicle_hour']},
        {'name': 'control: detection probability 0 gives no obstacle track',
         'ok': r['control_obstacle_tracks'] == 0, 'value': r['control_obstacle_tracks']},
    ]


def _f(x, spec: str) -> str:
    return '-' if x is None else format(x, spec)


def table(r: dict, commit: str, date: str) -> str:
    """The report as a markdown table, with the commit and the date."""
    lines = [f'perception benchmark: {r["seeds"]} seeds x 2 vehicles x {r["duration_s"]:g} s '
             f'({r["vehicle_hours"]:.2f} vehicle-hours), commit {commit}, {date}', '',
             '| figure | value | target |', '| --- | --- | --- |',
             f'| visible obstacles confirmed within 3 pings | {r["confirmed_in_3"]}/'
             f'{r["visible"]} ({_f(r["confirmed_share"] and 100 * r["confirmed_share"], ".1f")}'
             ' %) | >= 95 % |']
    for k, (vis, ok) in r['by_kind'].items():
        lines.append(f'| - {k} | {ok}/{vis} | |')
    vs, cs = r['visible_surface'], r['confirmed_in_3_surface']
    lines.append(f'| counted from the near surface entering range | {cs}/{vs} '
                 f'({_f(vs and 100 * cs / vs, ".1f")} %) | |')
    lines += [
        f'| track position RMS at 55-65 m | {_f(r["position_rms_60_m"], ".2f")} m '
        f'({r["position_samples_60"]} samples) | <= 2 m |',
        f'| velocity RMS after 10 pings | {_f(r["velocity_rms_m_s"], ".3f")} m/s (95th '
        f'percentile {_f(r["velocity_p95_m_s"], ".3f")}, {r["velocity_samples"]} samples) '
        '| <= 0.2 m/s |',
        f'| false tracks per vehicle-hour | {r["false_tracks_per_vehicle_hour"]:.2f} '
        f'({r["false_tracks"]} track{"" if r["false_tracks"] == 1 else "s"}) | <= 1 |',
        f'| confirmed obstacle tracks | {r["obstacle_tracks"]} | |',
        f'| control (detection probability 0): obstacle tracks, all tracks | '
        f'{r["control_obstacle_tracks"]}, {r["control_tracks"]} | 0 obstacle tracks |', '']
    for t in r['targets']:
        lines.append(f'{"PASS" if t["ok"] else "FAIL"}  {t["name"]}')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Fly every seed and the control, print the table (or JSON); 0 if every target holds,
    1 if one is missed, 2 on a bad option."""
    ap = ArgumentParser(prog='auv-bench perception', description=__doc__.split('\n')[0])
    ap.add_argument('--seeds', type=int, default=20, help='seeds (default 20)')
    ap.add_argument('--duration', type=float, default=300.0,
                    help='simulated seconds per flight (default 300)')
    ap.add_argument('--json', action='store_true', help='print one JSON object')
    ap.add_argument('--out', type=Path, default=None,
                    help='also write perception.json and perception.md in this directory')
    args = ap.parse_args(argv)
    if args.seeds < 1:
        print(f'auv-bench perception: --seeds: must be at least 1 (got {args.seeds})',
              file=sys.stderr)
        return 2
    if not (math.isfinite(args.duration) and args.duration >= 60.0):
        print(f'auv-bench perception: --duration: must be at least 60 s (got '
              f'{args.duration:g})', file=sys.stderr)
        return 2
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        print(f'auv-bench perception: --out: {args.out} is not a directory', file=sys.stderr)
        return 2
    r = run(args.seeds, args.duration)
    r['commit'] = commit()
    r['date'] = datetime.now(UTC).strftime('%Y-%m-%d')
    return finish(r, table(r, r['commit'], r['date']), name=SUITE, out=args.out,
                  as_json=args.json)


if __name__ == '__main__':
    sys.exit(main())
