"""``auv-bench overhead``: what a short run costs besides flying, and the share of the DDS
profile and of the zygote.

Campaigns and the topic-level tests fly many short runs, and in a short run start-up and shut-
down weigh as much as the flight. Each run here is a whole ``auv-mission --json`` process, as a
campaign starts it, recorded: its wall time from launch to exit, split into the flight
(simulated time over the real-time factor, first to last clock step) and the rest (imports,
discovery and planning before; the clock's verdict, the nodes' last flushes and the recorder's
close after), and the CPU time of every process it started (user + system, the kernel's
accounting of the children: the steadier figure when other work shares the host).

Two controls are the same run with a Fast DDS profile that differs from ours
(``auv_common/fastdds.xml``) in one element, set back to Fast DDS's default:

* ``heartbeat``: the writers' heartbeat period, 3 s. A reliable writer learns that its readers
  hold a sample when they answer a heartbeat, and waiting for that is part of every run's end.
* ``announcement``: the participants' announcement period, 3 s. Two processes that miss each
  other's first discovery messages match only at the next announcement, and a run's start
  waits for its slowest pair.

The third, ``zygote``, execs every child (``AUV_ZYGOTE=0``) where the launcher forks them from
its zygote (:mod:`auv_common.zygote`): each then imports its modules and builds its first
rclpy node from nothing.

Rounds interleave the configurations, in rotating order, and each saving is the median of the
rounds' paired differences (control minus ours).

``--fleet N`` flies a generated same-source fleet of N vehicles (``auv-bench mission``'s
scaling mission) instead of a shipped mission.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from auv_bench import report as bench_report
from auv_common.dds import FASTDDS_PROFILE, PROFILE_VARIABLES
from auv_common.process import find_executable

#: Each control's element of our profile, and Fast DDS's own default for it.
CONTROLS = {
    'heartbeat': ('heartbeatPeriod',
                  '<heartbeatPeriod><sec>3</sec><nanosec>0</nanosec></heartbeatPeriod>'),
    'announcement': ('leaseAnnouncement',
                     '<leaseAnnouncement><sec>3</sec><nanosec>0</nanosec></leaseAnnouncement>'),
}
#: Controls that change the environment instead: the variables each sets.
ENV_CONTROLS = {'zygote': {'AUV_ZYGOTE': '0'}}
CONFIGS = ('ours', *CONTROLS, *ENV_CONTROLS)


def period_s(profile: str, element: str) -> float:
    """The period ``element`` of a profile's text sets (``<sec>`` and ``<nanosec>``), in s."""
    m = re.search(rf'<{element}>\s*<sec>(\d+)</sec>\s*<nanosec>(\d+)</nanosec>\s*</{element}>',
                  profile)
    if m is None:
        raise RuntimeError(f'no {element} period in the profile')
    return int(m.group(1)) + int(m.group(2)) * 1e-9


def label(config: str) -> str:
    """A configuration's row name, with the periods read from the profiles themselves."""
    if config == 'ours':
        ours = FASTDDS_PROFILE.read_text()
        return 'ours (' + ', '.join(f'{e} {period_s(ours, e):g} s'
                                    for e, _ in CONTROLS.values()) + ', zygote)'
    if config in ENV_CONTROLS:
        return 'control: every child exec\'d (' + ' '.join(
            f'{k}={v}' for k, v in ENV_CONTROLS[config].items()) + ')'
    element, default = CONTROLS[config]
    return f"control: {element} at Fast DDS's {period_s(default, element):g} s"


def control_profile(control: str = 'heartbeat') -> str:
    """Our profile (``auv_common/fastdds.xml``) with one element at Fast DDS's default."""
    element, default = CONTROLS[control]
    ours = FASTDDS_PROFILE.read_text()
    text, n = re.subn(rf'<{element}>.*?</{element}>', default, ours, flags=re.S)
    if n != 1:
        raise RuntimeError(f'{FASTDDS_PROFILE} sets {element} {n} times, not once')
    return text


def fly(mission: str, until: float, seed: int, bag: Path, profile: Path | None,
        env_extra: dict[str, str] | None = None) -> dict:
    """One recorded ``auv-mission`` process; ``profile`` None: the one dds_defaults picks;
    ``env_extra``: variables set for it (an environment control)."""
    env = {k: v for k, v in os.environ.items() if k not in PROFILE_VARIABLES}
    if profile is not None:
        env[PROFILE_VARIABLES[0]] = str(profile)
    env.update(env_extra or {})
    argv = [find_executable('auv-mission'), mission, '--until', f'{until:g}', '--seed',
            str(seed), '--bag', str(bag), '--json']
    t0, cpu0 = time.monotonic(), bench_report.children_cpu_s()
    proc = subprocess.run(argv, env=env, capture_output=True, text=True)
    wall, cpu = time.monotonic() - t0, bench_report.children_cpu_s() - cpu0
    try:
        summary = json.loads(proc.stdout)
    except json.JSONDecodeError:
        lines = proc.stderr.strip().splitlines()
        return {'ok': False, 'wall_s': wall, 'cpu_s': cpu,
                'reason': f'exit {proc.returncode}: {lines[-1] if lines else "no summary"}'}
    rtf = float(summary.get('real_time_factor') or math.nan)   # null: fewer than two ticks
    flight = summary['sim_time_s'] / rtf if rtf > 0 else math.nan
    ok = (proc.returncode == 0 and summary['outcome'] in ('completed', 'partial')
          and math.isfinite(flight))
    return {'ok': ok, 'reason': summary['reason'] or f'exit {proc.returncode}',
            'wall_s': wall, 'cpu_s': cpu, 'flight_s': flight,
            'rest_s': wall - flight, 'rtf': rtf, 'steps': summary['steps']}


def combine(rounds: list[dict[str, dict]]) -> dict:
    """Per configuration: the median and range of each figure; the paired saving."""
    out: dict = {}
    for config in CONFIGS:
        runs = [r[config] for r in rounds]
        good = [r for r in runs if r['ok']]
        out[config] = {'runs': len(runs), 'failed': len(runs) - len(good),
                       'reasons': sorted({r['reason'] for r in runs if not r['ok']})}
        for key in ('wall_s', 'cpu_s', 'flight_s', 'rest_s', 'rtf'):
            values = [r[key] for r in good]
            out[config][key] = bench_report.stats(values) if values else None
    for key, figure in (('saving_s', 'wall_s'), ('saving_cpu_s', 'cpu_s')):
        out[key] = {}
        for control in CONFIGS[1:]:
            pairs = [r[control][figure] - r['ours'][figure] for r in rounds
                     if r['ours']['ok'] and r[control]['ok']]
            out[key][control] = {'median': statistics.median(pairs), 'min': min(pairs),
                                 'max': max(pairs), 'pairs': len(pairs)} if pairs else None
    return out


def markdown(result: dict, mission: str, until: float) -> str:
    """The report: wall, CPU, flight and rest times [s] per configuration, each control's
    saving (wall and CPU), failures."""
    def cell(s: dict | None, digits: int = 1) -> str:
        if s is None:
            return '-'
        return f'{s["median"]:.{digits}f} [{s["min"]:.{digits}f}-{s["max"]:.{digits}f}]'

    lines = [f'## auv-bench overhead: {mission}, --until {until:g}, recorded', '',
             '| configuration | runs | failed | wall s | CPU s | flight s | rest s | '
             'real-time factor |',
             '|---|---|---|---|---|---|---|---|']
    for config in CONFIGS:
        r = result[config]
        lines.append(f'| {label(config)} | {r["runs"]} | {r["failed"]} | {cell(r["wall_s"])} | '
                     f'{cell(r.get("cpu_s"))} | {cell(r["flight_s"])} | {cell(r["rest_s"])} | '
                     f'{cell(r["rtf"])} |')
    lines += ['', 'medians [min-max] over the rounds; rest = wall - flight'
              ' (start-up before the first step, the end after the last)']
    for control in CONFIGS[1:]:
        s = result['saving_s'][control]
        c = result.get('saving_cpu_s', {}).get(control)
        if s is not None:
            what = CONTROLS[control][0] if control in CONTROLS else 'zygote'
            cpu = (f'; CPU {c["median"]:.2f} s ({c["min"]:.2f} to {c["max"]:.2f} s)'
                   if c is not None else '')
            lines.append(f'our {what} saves {s["median"]:.2f} s per run '
                         f'(median of {s["pairs"]} paired rounds, {s["min"]:.2f} to '
                         f'{s["max"]:.2f} s){cpu}')
    for config in CONFIGS:
        for why in result[config]['reasons']:
            lines.append(f'{config} failed: {why}')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Fly every profile's rounds and report them; returns 0 (the suite has no targets)."""
    ap = argparse.ArgumentParser(prog='auv-bench overhead',
                                 description=__doc__.split('\n\n')[0])
    ap.add_argument('--mission', default='paper-rich-different-sources',
                    help='a shipped mission or a mission file')
    ap.add_argument('--fleet', type=int, default=0,
                    help='fly a generated same-source fleet of N vehicles instead (0: no)')
    ap.add_argument('--until', type=float, default=30.0, help='simulated seconds per run')
    ap.add_argument('--repeat', type=int, default=3,
                    help='rounds (each flies ours and every control)')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--out', type=Path, default=Path('out/bench-overhead'))
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f'--repeat must be at least 1 (got {args.repeat})')
    if args.fleet < 0:
        ap.error(f'--fleet must be 0 or more vehicles (got {args.fleet})')
    if not args.until > 0:
        ap.error(f'--until must be positive simulated seconds (got {args.until:g})')
    with tempfile.TemporaryDirectory(prefix='auv-bench-overhead-') as tmp:
        work = Path(tmp)
        profiles: dict[str, Path | None] = {'ours': None}
        for control in CONTROLS:
            path = work / f'control-{control}.xml'
            path.write_text(control_profile(control))
            profiles[control] = path
        for control in ENV_CONTROLS:
            profiles[control] = None
        mission = args.mission
        if args.fleet:
            from auv_bench.mission import FleetError, fleet_mission
            from auv_planner.errors import PlannerError

            try:
                mission = str(fleet_mission(args.mission, args.fleet, work))
            except (FleetError, PlannerError) as exc:
                print(f'auv-bench overhead: --fleet {args.fleet}: {exc}', file=sys.stderr)
                return 2
        rounds: list[dict[str, dict]] = []
        for k in range(args.repeat):
            shift = k % len(CONFIGS)
            order = CONFIGS[shift:] + CONFIGS[:shift]
            done: dict[str, dict] = {}
            for config in order:
                bag = work / f'bag-{k}-{config}'
                done[config] = fly(mission, args.until, args.seed, bag, profiles[config],
                                   ENV_CONTROLS.get(config))
                r = done[config]
                bench_report.progress('overhead', f'round {k + 1}/{args.repeat} {config}: '
                                      + (f'{r["wall_s"]:.1f} s wall, {r["cpu_s"]:.1f} s CPU, '
                                         f'flight {r["flight_s"]:.1f} s' if r['ok']
                                         else f'failed: {r["reason"]}'))
            rounds.append(done)
    name = f'{Path(mission).stem}' if args.fleet else args.mission
    result = combine(rounds)
    report = {'suite': 'overhead', 'mission': name, 'until': args.until, 'seed': args.seed,
              'rounds': rounds, **result}
    return bench_report.finish(report, markdown(result, name, args.until), name='overhead',
                               out=args.out, as_json=args.json)
