"""``auv-bench startup``: what a plan costs from a cold process, and that none of it is start-up.

A first plan must not pay for start-up: one that imports ``scipy.optimize`` inside its timer
makes ``auv-plan --json`` report ``time_s`` 0.22-0.24 s for a plan that takes 0.02 s warm.
Measured here, each figure over ``--runs`` fresh processes per scenario (median
[inter-quartile range]):

1. ``auv-plan FILE --json`` as a subprocess: the ``time_s`` it reports (its first plan), the
   whole process's wall time (spawn to exit) and its CPU time (user + system, from the
   kernel's child accounting: the stable figure when other jobs share the machine).
2. The control, so that start-up cost is seen to be gone rather than hidden: a fresh
   interpreter that loads the scenario, then plans it twice with the same config and seed and
   prints both ``time_s``. The second plan runs with everything imported and every cache
   warm; a first plan that still paid for start-up would stand out against it.
3. ``auv-planner --ros-args -p scenario:=FILE`` (the node): wall time from spawn to the first
   ``/auv0/path`` at a latched subscriber that was listening before the spawn (discovery
   included), the node's own plan time from its log, and its CPU time at that moment.

Scenarios: the three shipped ones and ``--generated`` random obstacle fields (``--obstacles``
spheres of 10-35 m radius in the 500 m cube, a third of them on the start-goal line so that no
straight path is feasible; seeded, written to a temporary folder, validated like any file).

``--registry``: what the optimiser registry (:mod:`auv_planner.optimizers`) adds to a whole
``auv-plan SCENARIO --json`` process, measured alone. ``--runs`` pairs of processes, each pair
one process with the registry and one without it, in alternating order (ABBA) so that a drift
of the host's load falls on both arms. Without it means a stand-in ``auv_planner.optimizers``
module, put in ``sys.modules`` by the harness before the CLI loads, that calls GWO directly as
the planner did before optimisers were plug-ins; both arms start the same way
(``python -c`` calling ``auv_planner.cli.main``) and must print the same path. The figure is
the median of the paired CPU-time differences (with - without), beside the wall-time one and
the load averages before and after.

Targets: first-plan ``time_s`` <= 0.1 s and the whole ``auv-plan`` process <= 0.6 s
wall, on every scenario (medians); the node's first path within 1 s of its start. Wall times
assume a machine that is not saturated: under load read the CPU columns.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from auv_bench import report as bench_report
from auv_common.process import Supervisor, find_executable
from auv_planner.scenario import load_scenario

SHIPPED = ('paper-free', 'paper-moderate', 'paper-rich')
NODE_SCENARIOS = ('paper-rich',)               # plus the first generated field
TARGET_PLAN_S, TARGET_PROCESS_S, TARGET_NODE_S = 0.1, 0.6, 1.0
_CLK = 100.0                                   # USER_HZ: /proc/<pid>/stat counts in 1/100 s

# The control: the same plan as auv-plan's (default config, the same seed) twice in one
# process; the scenario is loaded first, as auv-plan does before its timer.
CONTROL = """
import json, sys
from auv_planner.planner import PlannerConfig, plan
from auv_planner.scenario import load_scenario
sc = load_scenario(sys.argv[1])
seed = int(sys.argv[2])
first = plan(sc, PlannerConfig(), seed=seed)
second = plan(sc, PlannerConfig(), seed=seed)
print(json.dumps({'first': first.time_s, 'second': second.time_s,
                  'same_path': bool((first.waypoints == second.waypoints).all())}))
"""


# The registry's two arms: the CLI as auv-plan runs it, and the CLI with the registry replaced
# by a stand-in that calls GWO directly (what the planner did before optimisers were plug-ins).
WITH_REGISTRY = """
import sys
from auv_planner.cli import main
sys.exit(main())
"""
WITHOUT_REGISTRY = """
import sys, types
from auv_planner.errors import PlannerError
from auv_planner.gwo import GWOConfig, gwo
from auv_planner.ga import GAConfig, ga
m = types.ModuleType('auv_planner.optimizers')
class Algorithm(str):
    @property
    def value(self):
        return str(self)
Algorithm.GWO, Algorithm.GA = Algorithm('gwo'), Algorithm('ga')
class OptimizerError(PlannerError):
    pass
class Direct:
    def __init__(self, name):
        self.name, self.provenance = name, f'{name} (auv_planner 0.1.0)'
def call(reg, fun, lower, upper, *, budget, population, rng, x0=None, greedy=False):
    T = max(2, budget // population)
    if reg.name == 'ga':
        return ga(fun, lower, upper, GAConfig(population, T), rng=rng, x0=x0)
    return gwo(fun, lower, upper, GWOConfig(population, T, greedy), rng=rng, x0=x0)
m.Algorithm, m.OptimizerError, m.call, m.resolve = Algorithm, OptimizerError, call, Direct
m.is_registered = lambda name: name in ('gwo', 'ga')
m.registered_names = lambda: ['ga', 'gwo']
sys.modules['auv_planner.optimizers'] = m
from auv_planner.cli import main
sys.exit(main())
"""


def _progress(msg: str) -> None:
    bench_report.progress('startup', msg)


# --------------------------------------------------------------------------- scenarios


def random_field(rng: np.random.Generator, n_obstacles: int, name: str) -> dict:
    """A scenario mapping: ``n_obstacles`` spheres in the 500 m cube between two corners.

    A third of the spheres sit on the start-goal line (so the straight path is blocked), the
    rest anywhere; every sphere keeps 3 l_min + its radius from the start and the goal, so the
    file is valid. Spheres may overlap each other (the contract allows it).
    """
    start, goal = np.array([20.0, 20.0, 20.0]), np.array([480.0, 480.0, 480.0])
    l_min = 5.0
    spheres: list[dict] = []
    while len(spheres) < n_obstacles:
        radius = float(rng.uniform(10.0, 35.0))
        if len(spheres) < n_obstacles // 3:
            center = start + rng.uniform(0.1, 0.9) * (goal - start) + rng.normal(0, 5.0, 3)
        else:
            center = rng.uniform(0.0, 500.0, 3)
        if min(np.linalg.norm(center - start), np.linalg.norm(center - goal)) \
                < radius + 3 * l_min:
            continue
        spheres.append({'center': [round(float(c), 2) for c in center],
                        'radius': round(radius, 2)})
    return {'name': name, 'bounds': {'min': [0, 0, 0], 'max': [500, 500, 500]},
            'safety_distance': l_min, 'obstacles': spheres,
            'start': start.tolist(), 'goal': goal.tolist()}


def generated_scenarios(folder: Path, count: int, n_obstacles: int, seed: int) -> list[Path]:
    """``count`` random fields written to ``folder``, each validated with load_scenario."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        name = f'random-{n_obstacles}-{i}'
        path = folder / f'{name}.yaml'
        path.write_text(yaml.safe_dump(random_field(rng, n_obstacles, name), sort_keys=False))
        load_scenario(path)
        out.append(path)
    return out


# --------------------------------------------------------------------------- measurements


def run_cli(scenario: str, seed: int) -> dict:
    """One ``auv-plan SCENARIO --json`` process: its time_s, wall and CPU seconds."""
    exe = find_executable('auv-plan')
    cpu0 = bench_report.children_cpu_s()
    t0 = time.perf_counter()
    proc = subprocess.run([exe, scenario, '--json', '--seed', str(seed)], capture_output=True,
                          text=True, check=False)
    wall = time.perf_counter() - t0
    cpu = bench_report.children_cpu_s() - cpu0      # runs are sequential: the delta is this one
    if proc.returncode not in (0, 1):             # 1: no feasible path, still timed
        raise RuntimeError(f'auv-plan {scenario} exited {proc.returncode}: '
                           f'{proc.stderr.strip()}')
    result = json.loads(proc.stdout)
    return {'time_s': float(result['time_s']), 'wall_s': wall, 'cpu_s': cpu,
            'feasible': bool(result['feasible'])}


def run_control(scenario: str, seed: int) -> dict:
    """The same plan twice in one fresh interpreter: both time_s."""
    proc = subprocess.run([sys.executable, '-c', CONTROL, scenario, str(seed)],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f'control on {scenario} exited {proc.returncode}: '
                           f'{proc.stderr.strip()[-500:]}')
    return json.loads(proc.stdout)


def run_registry_arm(with_registry: bool, scenario: str, seed: int) -> dict:
    """One ``auv-plan SCENARIO --json`` process with the registry or the stand-in without it.

    Returns
    -------
    dict
        wall_s and cpu_s (user + system of the child, s) and the plan's cost and waypoints.
    """
    code = WITH_REGISTRY if with_registry else WITHOUT_REGISTRY
    cpu0 = bench_report.children_cpu_s()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, '-c', code, scenario, '--json', '--seed', str(seed)],
                          capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    cpu = bench_report.children_cpu_s() - cpu0
    if proc.returncode not in (0, 1):
        arm = 'with' if with_registry else 'without'
        raise RuntimeError(f'auv-plan {scenario} {arm} the registry exited {proc.returncode}: '
                           f'{proc.stderr.strip()[-500:]}')
    result = json.loads(proc.stdout)
    return {'wall_s': wall, 'cpu_s': cpu, 'cost': result['cost'],
            'waypoints': result['waypoints']}


def measure_registry(scenario: str, pairs: int, seed: int) -> dict:
    """``pairs`` interleaved (with, without) pairs of whole ``auv-plan`` processes.

    Returns
    -------
    dict
        ``pairs`` (each arm's wall_s and cpu_s), the medians of the paired differences
        (with - without, s), whether every pair planned the same path, and the load averages
        (1, 5, 15 min) before and after.
    """
    import os
    load_before = os.getloadavg()
    rows, same = [], True
    for i in range(pairs):
        order = (True, False) if i % 2 == 0 else (False, True)
        arm = {w: run_registry_arm(w, scenario, seed) for w in order}
        same &= (arm[True]['cost'] == arm[False]['cost']
                 and arm[True]['waypoints'] == arm[False]['waypoints'])
        rows.append({'first': 'with' if order[0] else 'without',
                     **{f'{k}_{"with" if w else "without"}': arm[w][k]
                        for w in (True, False) for k in ('wall_s', 'cpu_s')}})
        _progress(f'registry pair {i + 1}/{pairs}: CPU with {rows[-1]["cpu_s_with"]:.3f} s, '
                  f'without {rows[-1]["cpu_s_without"]:.3f} s')
    d_cpu = [r['cpu_s_with'] - r['cpu_s_without'] for r in rows]
    d_wall = [r['wall_s_with'] - r['wall_s_without'] for r in rows]
    return {'scenario': scenario, 'pairs': rows, 'same_path': bool(same),
            'cpu_diff_s': bench_report.stats(d_cpu), 'wall_diff_s': bench_report.stats(d_wall),
            'cpu_with_s': bench_report.stats([r['cpu_s_with'] for r in rows]),
            'cpu_without_s': bench_report.stats([r['cpu_s_without'] for r in rows]),
            'load_before': list(load_before), 'load_after': list(os.getloadavg())}


def registry_markdown(r: dict) -> str:
    """The registry's pairs and its median paired difference [ms]."""
    lines = [f'`auv-bench startup --registry`: {len(r["pairs"])} pairs of `auv-plan '
             f'{r["scenario"]} --json` processes, with the registry and without it, ABBA order; '
             'milliseconds', '', '| pair | first | CPU with | CPU without | CPU diff | wall with '
             '| wall without |', '|---:|---|---:|---:|---:|---:|---:|']
    for i, p in enumerate(r['pairs']):
        lines.append(f'| {i + 1} | {p["first"]} | {1e3 * p["cpu_s_with"]:.0f} '
                     f'| {1e3 * p["cpu_s_without"]:.0f} '
                     f'| {1e3 * (p["cpu_s_with"] - p["cpu_s_without"]):+.0f} '
                     f'| {1e3 * p["wall_s_with"]:.0f} | {1e3 * p["wall_s_without"]:.0f} |')
    c, w = r['cpu_diff_s'], r['wall_diff_s']
    lines += ['', f'Median paired difference (with - without): CPU {1e3 * c["median"]:+.0f} ms '
              f'[{1e3 * c["q1"]:+.0f}, {1e3 * c["q3"]:+.0f}], wall {1e3 * w["median"]:+.0f} ms; '
              f'same path in every pair: {"yes" if r["same_path"] else "NO"}; load average '
              f'{r["load_before"][0]:.1f} before, {r["load_after"][0]:.1f} after.']
    return '\n'.join(lines)


def _proc_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process so far (/proc/<pid>/stat)."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return float('nan')
    fields = stat.rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _CLK


PLANNED = re.compile(r'planned \d+ path\(s\) in ([0-9.]+) s')


def run_node(probe, scenario: str, seed: int, logdir: Path, domain: int, *,
             timeout: float = 30.0) -> dict:
    """One ``auv-planner`` process: wall seconds from spawn to the probe's first path."""
    probe.reset()
    sup = Supervisor(logdir, {'ROS_DOMAIN_ID': str(domain)})
    try:
        t0 = time.monotonic()
        child = sup.start('auv-planner', 'auv-planner', [
            '--ros-args', '-p', f'scenario:={scenario}', '-p', f'seed:={seed}'])
        arrived = probe.wait(timeout)
        cpu = _proc_cpu_s(child.pid)
        if arrived is None:
            raise RuntimeError(f'auv-planner on {scenario}: no path within {timeout:g} s '
                               f'({child.tail()})')
        deadline = time.monotonic() + 5.0          # the log line follows the publish
        match = None
        while match is None and time.monotonic() < deadline:
            match = PLANNED.search(child.log())
            if match is None:
                time.sleep(0.02)
    finally:
        sup.stop(grace=5.0)
    return {'first_path_s': arrived - t0, 'cpu_s': cpu,
            'plan_s': float(match.group(1)) if match else float('nan')}


# --------------------------------------------------------------------------- the suite


def measure(scenarios: dict[str, str], node_scenarios: dict[str, str], runs: int, seed: int,
            workdir: Path, *, node: bool = True) -> dict:
    """Every measurement; ``scenarios`` maps a label to what auv-plan is given."""
    report: dict[str, Any] = {'runs': runs, 'seed': seed, 'cli': {}, 'node': {}}
    for label, arg in scenarios.items():
        _progress(f'auv-plan {label} x {runs}, control x {runs}')
        cli = [run_cli(arg, seed) for _ in range(runs)]
        control = [run_control(arg, seed) for _ in range(runs)]
        report['cli'][label] = {
            'time_s': bench_report.stats([c['time_s'] for c in cli]),
            'wall_s': bench_report.stats([c['wall_s'] for c in cli]),
            'cpu_s': bench_report.stats([c['cpu_s'] for c in cli]),
            'feasible': all(c['feasible'] for c in cli),
            'control_first_s': bench_report.stats([c['first'] for c in control]),
            'control_second_s': bench_report.stats([c['second'] for c in control]),
            'control_same_path': all(c['same_path'] for c in control),
        }
    if node:
        from auv_bench.startup_node import PathProbe
        from auv_common import domain as domains

        with domains.allocate() as dom:
            probe = PathProbe(dom.id)
            try:
                for label, arg in node_scenarios.items():
                    _progress(f'auv-planner {label} x {runs}')
                    rows = [run_node(probe, arg, seed, workdir / f'node-{label}-{i}', dom.id)
                            for i in range(runs)]
                    report['node'][label] = {
                        'first_path_s': bench_report.stats([r['first_path_s'] for r in rows]),
                        'cpu_s': bench_report.stats([r['cpu_s'] for r in rows]),
                        'plan_s': bench_report.stats([r['plan_s'] for r in rows]),
                    }
            finally:
                probe.close()
    report['targets'] = targets(report)
    return report


def targets(report: dict) -> list[dict]:
    """The targets (module docstring), each with its measured median and whether it holds."""
    out = []
    for label, c in report['cli'].items():
        plan_s, wall_s = c['time_s']['median'], c['wall_s']['median']
        out.append({'what': f'{label}: auv-plan first-plan time_s', 'value': plan_s,
                    'limit': TARGET_PLAN_S, 'ok': plan_s <= TARGET_PLAN_S})
        out.append({'what': f'{label}: auv-plan whole process wall', 'value': wall_s,
                    'limit': TARGET_PROCESS_S, 'ok': wall_s <= TARGET_PROCESS_S})
    for label, n in report['node'].items():
        v = n['first_path_s']['median']
        out.append({'what': f'{label}: auv-planner spawn to first /auv0/path', 'value': v,
                    'limit': TARGET_NODE_S, 'ok': v <= TARGET_NODE_S})
    return out


def _ms(s: dict) -> str:
    return f'{1e3 * s["median"]:.0f} [{1e3 * s["q1"]:.0f}, {1e3 * s["q3"]:.0f}]'


def markdown(report: dict) -> str:
    """The report [ms]: auv-plan with its control, the planner node, then the targets."""
    rows = [f'`auv-bench startup`: {report["runs"]} fresh processes per row, seed '
            f'{report["seed"]}; milliseconds, median [inter-quartile range]', '',
            '| scenario | auv-plan time_s | auv-plan wall | auv-plan CPU | control: 1st plan '
            '| control: 2nd plan | feasible |', '|---|---:|---:|---:|---:|---:|---|']
    for label, c in report['cli'].items():
        rows.append(f'| {label} | {_ms(c["time_s"])} | {_ms(c["wall_s"])} | {_ms(c["cpu_s"])} '
                    f'| {_ms(c["control_first_s"])} | {_ms(c["control_second_s"])} '
                    f'| {"yes" if c["feasible"] else "NO"} |')
    if report['node']:
        rows += ['', '| scenario | auv-planner: spawn to first path | CPU by then '
                 '| its plan (log) |', '|---|---:|---:|---:|']
        for label, n in report['node'].items():
            rows.append(f'| {label} | {_ms(n["first_path_s"])} | {_ms(n["cpu_s"])} '
                        f'| {_ms(n["plan_s"])} |')
    rows.append('')
    for t in report['targets']:
        rows.append(f'- [{"x" if t["ok"] else " "}] {t["what"]}: {1e3 * t["value"]:.0f} ms '
                    f'<= {1e3 * t["limit"]:.0f} ms')
    return '\n'.join(rows)


def main(argv: list[str] | None = None) -> int:
    """Measure every scenario in fresh processes and report; 0 if every target holds, else 1."""
    ap = argparse.ArgumentParser(prog='auv-bench startup', description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=7, help='fresh processes per row (default 7)')
    ap.add_argument('--seed', type=int, default=0, help='plan seed (auv-plan default 0)')
    ap.add_argument('--generated', type=int, default=3, help='random obstacle fields (3)')
    ap.add_argument('--obstacles', type=int, default=30, help='spheres per random field (30)')
    ap.add_argument('--field-seed', type=int, default=12, help='seed of the random fields')
    ap.add_argument('--no-node', action='store_true', help='skip the planner node')
    ap.add_argument('--registry', action='store_true',
                    help='only time auv-plan with the optimiser registry against without it '
                         '(--runs pairs)')
    ap.add_argument('--registry-scenario', default='paper-rich',
                    help='the scenario of --registry (default paper-rich)')
    ap.add_argument('--json', action='store_true', help='print one JSON object')
    ap.add_argument('--out', type=Path, default=None, help='also write startup.{json,md} here')
    args = ap.parse_args(argv)
    if args.runs < 1 or args.generated < 0 or args.obstacles < 0:
        ap.error('--runs must be >= 1, --generated and --obstacles >= 0')
    if args.registry:
        try:
            load_scenario(args.registry_scenario)
        except Exception as exc:  # any bad scenario: one line naming it
            print(f'auv-bench startup: --registry-scenario {args.registry_scenario!r}: '
                  f'{" ".join(str(exc).split())}', file=sys.stderr)
            return 2
        reg = measure_registry(args.registry_scenario, args.runs, args.seed)
        return bench_report.finish({'suite': 'startup-registry', **reg}, registry_markdown(reg),
                                   name='startup-registry', out=args.out, as_json=args.json)
    with tempfile.TemporaryDirectory(prefix='bench-startup-') as tmp:
        work = Path(tmp)
        fields = generated_scenarios(work, args.generated, args.obstacles, args.field_seed)
        scenarios = {name: name for name in SHIPPED} | {p.stem: str(p) for p in fields}
        node_scenarios = {name: name for name in NODE_SCENARIOS} \
            | {p.stem: str(p) for p in fields[:1]}
        report = measure(scenarios, node_scenarios, args.runs, args.seed, work,
                         node=not args.no_node)
    return bench_report.finish(report, markdown(report), name='startup', out=args.out,
                               as_json=args.json)


if __name__ == '__main__':
    sys.exit(main())
