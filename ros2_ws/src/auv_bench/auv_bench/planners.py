"""``auv-bench planners``: the paper's Table 1 again, GWO vs GA at equal evaluations.

For each shipped paper environment (obstacle-free, moderate, rich) and each algorithm, ``--seeds``
plans at the default :class:`~auv_planner.planner.PlannerConfig` (same cost, encoding and budget
for both); prints and writes a markdown table (median and inter-quartile range of plan time,
length and cost, length over the straight line, feasible count) next to the paper's Table 1,
convergence plots (the paper's Figs 7, 9, 11) and path plots (Figs 6, 8, 10) as PNG.

Best known path per environment, found independently of the benchmarked runs and at a far larger
cost: ``--reference-runs`` long GWO runs (population 100 x 1000 iterations = 100 000 evaluations
each, half with 4 and half with 8 interior waypoints, seeds 1000+), then the four best distinct
results polished by scipy SLSQP (analytic gradients) on a 10-interior-waypoint resampling
(minimise the length subject to every segment keeping l_min from every sphere, inside the box),
the best of those polished again on 20 interior waypoints; the shortest polished path whose
clearance, re-measured, is at least l_min - 1 mm is the reference. With 20 waypoints it is
shorter than any path of the planner's 4 interior waypoints can be, so "GWO median within X % of
the best known" is measured against a harder target than the planner's own optimum.

Also, for contrast, the paper's formulation (eq. 38 as printed, free-point encoding) with GWO
and GA at the same budget.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from auv_bench import report as bench_report

ENVIRONMENTS = [('paper-free', 'No obstacle'), ('paper-moderate', 'Moderate obstacle'),
                ('paper-rich', 'Obstacle rich')]
# The paper's Table 1: processing time (s), path length, path cost.
PAPER_TABLE1 = {
    ('paper-free', 'ga'): (4.622250, 679.2387, 340.5812),
    ('paper-free', 'gwo'): (2.250550, 357.2106, 178.6053),
    ('paper-moderate', 'ga'): (6.702076, 983.0163, -1598.237),
    ('paper-moderate', 'gwo'): (5.140616, 913.8950, -4754.057),
    ('paper-rich', 'ga'): (7.386708, 855.6970, -1168.429),
    ('paper-rich', 'gwo'): (7.174185, 801.7171, -3585.289),
}
REF_POPULATION, REF_ITERATIONS, REF_POLISH_POINTS, REF_POLISHED = 100, 1000, (10, 20), 4


def _progress(msg: str) -> None:
    bench_report.progress('planners', msg)


# --------------------------------------------------------------------------- best known path


def _polish(sc, w: np.ndarray, n_inner: int):
    """Shortest path near ``w`` with ``n_inner`` interior points keeping l_min clearance.

    The planner's own SLSQP polish (:func:`auv_planner.polish.polish_path`), but resampled
    finer, with every (segment, sphere) pair constrained (``near`` = inf) and a budget a
    thousand times the planner's: the reference differs from the benchmarked plans in effort
    and resolution, not in the method of measuring a path, which it shares with them.
    """
    from auv_planner.cost import clearance, path_length
    from auv_planner.polish import polish_path
    from auv_planner.roadmap import resample

    p = polish_path(resample(np.asarray(w, dtype=float), n_inner), sc.centers, sc.radii,
                    sc.safety_distance, sc.lower, sc.upper, max_evaluations=20_000,
                    near=math.inf)
    wf = p.waypoints
    return wf, float(path_length(wf[None])[0]), float(clearance(wf[None], sc.centers,
                                                                 sc.radii)[0])


def best_known(sc, runs: int, iterations: int = REF_ITERATIONS) -> dict:
    """The reference path of an environment (method in the module docstring)."""
    from auv_planner.planner import PlannerConfig, plan
    t0 = time.perf_counter()
    candidates = []
    for k in range(runs):
        cfg = PlannerConfig(population=REF_POPULATION, iterations=iterations,
                            n_waypoints=4 if k % 2 == 0 else 8)
        r = plan(sc, cfg, 1000 + k)
        if r.feasible:
            candidates.append(r)
    best_raw = min((r.length for r in candidates), default=math.inf)
    # polish the REF_POLISHED best distinct local optima coarsely, then the best of them finely
    polished = []
    seen: list[float] = []
    coarse, fine = REF_POLISH_POINTS
    for r in sorted(candidates, key=lambda r: r.length):
        if len(seen) == REF_POLISHED:
            break
        if any(abs(r.length - s) < 1e-3 for s in seen):
            continue                                   # the same local optimum again
        seen.append(r.length)
        w, length, clear = _polish(sc, r.waypoints, coarse)
        if clear >= sc.safety_distance - 1e-3:
            polished.append((length, clear, w))
    if polished:
        w, length, clear = _polish(sc, min(polished, key=lambda p: p[0])[2], fine)
        if clear >= sc.safety_distance - 1e-3:
            polished.append((length, clear, w))
    best = min(polished, key=lambda p: p[0], default=None)
    return {
        'method': f'{runs} GWO runs of {REF_POPULATION}x{iterations} evaluations '
                  f'(4 and 8 interior waypoints); the {REF_POLISHED} best distinct results '
                  f'polished by SLSQP (minimum length, clearance >= l_min on every segment) on '
                  f'{coarse} interior waypoints, the best of them again on {fine}',
        'length': best[0] if best else best_raw,
        'clearance': best[1] if best else None,
        'best_long_run_length': best_raw,
        'waypoints': best[2].tolist() if best else None,
        'time_s': time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------- the benchmark


def run_env(sc, seeds: int, config) -> dict:
    """Plan ``sc`` with GWO and with GA, seeds 0..``seeds``-1, at ``config``.

    Returns per algorithm (``'gwo'``, ``'ga'``) the statistics of wall and CPU time [s], length
    [m], cost and length over the straight line, the smallest clearance [m], the feasible count,
    the convergence histories (seeds, iterations) and the median-length run's waypoints.
    """
    from auv_planner.planner import Algorithm, plan
    out = {}
    for alg in (Algorithm.GWO, Algorithm.GA):
        cfg = replace(config, algorithm=alg)
        results, cpu = [], []
        for seed in range(seeds):
            c0 = time.process_time()
            results.append(plan(sc, cfg, seed))
            cpu.append(time.process_time() - c0)
        straight = float(np.linalg.norm(sc.goal - sc.start))
        lengths = [r.length for r in results]
        median_run = results[int(np.argsort(lengths)[len(lengths) // 2])]
        out[alg.value] = {
            'time_s': bench_report.stats([r.time_s for r in results]),
            'cpu_s': bench_report.stats(cpu),
            'length': bench_report.stats(lengths),
            'cost': bench_report.stats([r.cost for r in results]),
            'length_over_straight': bench_report.stats(np.array(lengths) / straight),
            'clearance_min': float(min(r.clearance for r in results)),
            'feasible': int(sum(r.feasible for r in results)),
            'runs': seeds,
            'evaluations': results[0].evaluations,
            'histories': np.stack([r.history for r in results]),
            'median_path': median_run.waypoints,
        }
    return out


def _fmt(s: dict, digits: int = 1, scale: float = 1.0) -> str:
    return (f'{s["median"] * scale:.{digits}f} '
            f'[{s["q1"] * scale:.{digits}f}, {s["q3"] * scale:.{digits}f}]')


def markdown(report: dict) -> str:
    """The report: Table 1 beside the paper's, the paper formulation's table if run, targets."""
    cfg = report['config']
    lines = [
        '## Table 1 again: GA vs GWO at equal evaluations',
        '',
        f'{report["seeds"]} seeds per cell (0..{report["seeds"] - 1}); default planner config: '
        f'population {cfg["population"]} x iterations {cfg["iterations"]} = '
        f'{cfg["population"] * cfg["iterations"]} cost evaluations, {cfg["n_waypoints"]} '
        f'interior waypoints, `{cfg["encoding"]}` encoding, `{cfg["cost_mode"]}` cost. '
        'Ours: median [inter-quartile range]; time is wall time of `plan()` (what the target '
        'is about), CPU is the process time of the same call (the machine is shared: the gap is '
        'waiting for a core). Paper: one run each, MATLAB R2016.',
        '',
        '| environment | alg | paper time (s) | paper length | paper cost | time (ms) | '
        'CPU (ms) | length (m) | length / straight | cost | feasible | best known (m) | '
        'gap of median |',
        '| --- | --- |' + ' ---: |' * 11,
    ]
    for name, title in ENVIRONMENTS:
        env = report['environments'][name]
        ref = env['best_known']['length']
        for alg in ('ga', 'gwo'):
            r = env[alg]
            pt, pl, pc = PAPER_TABLE1[(name, alg)]
            gap = 100 * (r['length']['median'] - ref) / ref
            lines.append(
                f'| {title} | {alg.upper()} | {pt:.2f} | {pl:.1f} | {pc:.1f} | '
                f'{_fmt(r["time_s"], 1, 1000)} | {_fmt(r["cpu_s"], 1, 1000)} | '
                f'{_fmt(r["length"], 2)} | '
                f'{_fmt(r["length_over_straight"], 4)} | {_fmt(r["cost"], 2)} | '
                f'{r["feasible"]}/{r["runs"]} | {ref:.2f} | {gap:+.2f} % |')
    lines += ['', 'Best known path: ' + report['environments']['paper-rich']['best_known']
              ['method'] + '; the straight line is 353.553 m.', '']
    if report.get('paper_formulation'):
        lines += ['### The paper\'s formulation (eq. 38 as printed, free-point encoding), same '
                  'budget', '',
                  '| environment | alg | length (m) | cost | feasible |',
                  '| --- | --- | ---: | ---: | ---: |']
        for name, title in ENVIRONMENTS:
            for alg in ('ga', 'gwo'):
                r = report['paper_formulation'][name][alg]
                lines.append(f'| {title} | {alg.upper()} | {_fmt(r["length"], 1)} | '
                             f'{_fmt(r["cost"], 2)} | {r["feasible"]}/{r["runs"]} |')
        lines.append('')
    lines += ['### Targets', '']
    for t in report['targets']:
        lines.append(f'- [{"x" if t["met"] else " "}] {t["target"]}: {t["measured"]}')
    return '\n'.join(lines) + '\n'


def targets(report: dict) -> list[dict]:
    """The targets (module docstring), each with whether it is met and the measured value."""
    envs = report['environments']
    out = []
    free = envs['paper-free']['gwo']['length']['median']
    out.append({'target': 'obstacle-free median GWO length within 0.02 % of 353.553 m',
                'met': abs(free - 353.5534) / 353.5534 <= 2e-4,
                'measured': f'{free:.4f} m ({100 * (free / 353.5534 - 1):+.4f} %)'})
    for name in ('paper-moderate', 'paper-rich'):
        e = envs[name]
        all_feasible = all(e[a]['feasible'] == e[a]['runs'] for a in ('gwo', 'ga'))
        out.append({'target': f'{name}: every path feasible (GWO and GA)', 'met': all_feasible,
                    'measured': f'GWO {e["gwo"]["feasible"]}/{e["gwo"]["runs"]}, '
                                f'GA {e["ga"]["feasible"]}/{e["ga"]["runs"]}'})
        ref = e['best_known']['length']
        gap = (e['gwo']['length']['median'] - ref) / ref
        out.append({'target': f'{name}: median GWO length within 2 % of the best known',
                    'met': gap <= 0.02,
                    'measured': f'{e["gwo"]["length"]["median"]:.2f} m vs {ref:.2f} m '
                                f'({100 * gap:+.2f} %)'})
    t = max(envs[n]['gwo']['time_s']['median'] for n, _ in ENVIRONMENTS)
    out.append({'target': 'median GWO plan time <= 0.1 s at the default budget',
                'met': t <= 0.1, 'measured': f'worst environment median {1000 * t:.1f} ms'})
    for name, _ in ENVIRONMENTS:
        g, a = envs[name]['gwo']['cost']['median'], envs[name]['ga']['cost']['median']
        out.append({'target': f'{name}: GWO median cost <= GA median cost', 'met': g <= a,
                    'measured': f'GWO {g:.3f}, GA {a:.3f}'})
    return out


def _plots(report: dict, scenarios: dict, out: Path) -> list[str]:
    from auv_planner.plot import plot_histories, plot_paths
    files = []
    fig = {'paper-free': (6, 7), 'paper-moderate': (8, 9), 'paper-rich': (10, 11)}
    for name, title in ENVIRONMENTS:
        env = report['environments'][name]
        fp, fc = fig[name]
        paths = [(f'{a.upper()} (median-length run)', env[a]['median_path'])
                 for a in ('ga', 'gwo')]
        if env['best_known']['waypoints'] is not None:
            paths.append(('best known', np.array(env['best_known']['waypoints'])))
        files.append(str(plot_paths(scenarios[name], paths, out / f'fig{fp}-paths-{name}.png',
                                    title=f'Fig. {fp} again: {title} environment')))
        files.append(str(plot_histories(
            [(a.upper(), env[a]['histories']) for a in ('ga', 'gwo')],
            out / f'fig{fc}-convergence-{name}.png',
            title=f'Fig. {fc} again: {title} environment (best cost, median and IQR)')))
    return files


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, writing table.md, results.json and PNGs; 0, or 2 for bad options."""
    p = argparse.ArgumentParser(prog='auv-bench planners', description=__doc__.split('\n')[0])
    p.add_argument('--seeds', type=int, default=10, help='runs per cell (default 10)')
    p.add_argument('--json', action='store_true', help='print one JSON object instead')
    p.add_argument('--out', type=Path, default=Path('out/bench-planners'),
                   help='folder for the table, JSON and PNGs (default %(default)s)')
    p.add_argument('--reference-runs', type=int, default=8,
                   help='long GWO runs per environment for the best known path (default 8)')
    p.add_argument('--reference-iterations', type=int, default=REF_ITERATIONS,
                   help='iterations of each long run (default %(default)s)')
    p.add_argument('--no-paper-formulation', action='store_true',
                   help='skip the runs with eq. 38 as printed and the free encoding')
    args = p.parse_args(argv)
    if min(args.seeds, args.reference_runs, args.reference_iterations - 1) < 1:
        print('auv-bench planners: --seeds and --reference-runs must be >= 1, '
              '--reference-iterations >= 2', file=sys.stderr)
        return 2

    from auv_planner.cost import CostMode
    from auv_planner.encoding import Encoding
    from auv_planner.planner import PlannerConfig
    from auv_planner.scenario import load_scenario

    config = PlannerConfig()
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f'auv-bench planners: --out: cannot create {args.out} ({exc.strerror})',
              file=sys.stderr)
        return 2
    scenarios = {name: load_scenario(name) for name, _ in ENVIRONMENTS}
    report = {'seeds': args.seeds, 'config': {
        'population': config.population, 'iterations': config.iterations,
        'n_waypoints': config.n_waypoints, 'encoding': config.encoding.value,
        'cost_mode': config.cost_mode.value}, 'environments': {}}
    for name, _ in ENVIRONMENTS:
        _progress(f'{name}: {args.seeds} seeds x GWO, GA')
        env = run_env(scenarios[name], args.seeds, config)
        _progress(f'{name}: best known path ({args.reference_runs} long runs + SLSQP)')
        env['best_known'] = best_known(scenarios[name], args.reference_runs,
                                       args.reference_iterations)
        report['environments'][name] = env
    if not args.no_paper_formulation:
        paper_cfg = replace(config, cost_mode=CostMode.PAPER, encoding=Encoding.FREE)
        report['paper_formulation'] = {}
        for name, _ in ENVIRONMENTS:
            _progress(f'{name}: paper formulation')
            report['paper_formulation'][name] = run_env(scenarios[name], args.seeds, paper_cfg)
    report['targets'] = targets(report)
    report['figures'] = _plots(report, scenarios, args.out)
    table = markdown(report)
    (args.out / 'table.md').write_text(table)
    slim = _jsonable({k: v for k, v in report.items()})
    for section in ('environments', 'paper_formulation'):
        for env in slim.get(section, {}).values():
            for alg in ('gwo', 'ga'):
                env[alg].pop('histories', None)
    (args.out / 'results.json').write_text(json.dumps(slim, indent=1))
    if args.json:
        print(json.dumps(slim))
    else:
        print(table)
    _progress(f'wrote {args.out}/table.md, results.json and {len(report["figures"])} PNGs')
    return 0


if __name__ == '__main__':
    sys.exit(main())
