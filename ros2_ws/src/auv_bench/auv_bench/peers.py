"""``auv-bench peers``: our planner side by side with MEALPY, PyGAD and OMPL, and how it scales.

* **mealpy**: MEALPY's OriginalGWO against our GWO on the same objective
  (:func:`auv_planner.planner.make_objective`, wrapped per agent), the same population and
  iterations, the same seeds: ``mealpy_speedup`` = its median time / ours, ``mealpy_cost_ratio``
  = our median best cost / its.
* **pygad**: ``pygad.GA`` against our GA, likewise (``pygad_speedup``, ``pygad_cost_ratio``);
  PyGAD gets a whole population per fitness call (its fastest setting) and, for reference, one
  solution per call.
* **ompl**: the shortest path BIT* (or RRT*) finds in a few seconds, shortcut and simplified, on
  the paper scenarios and on seeded random fields of 5, 15 and 40 spheres:
  ``ompl_gap[scenario]`` = our median GWO length / OMPL's best.
* **scaling**: our plan time against the number of obstacles and of waypoints, a PNG and the
  log-log slope (growth exponent).

Ratios over the paper scenarios are geometric means (per-scenario values are in the JSON).
Ours and the peer run interleaved seed by seed, so load from other processes hits both alike.
Progress goes to stderr; the table (or with ``--json`` one JSON object) to stdout.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from enum import Enum
from pathlib import Path

from auv_common.process import blas_default

# A multi-threaded BLAS only adds thread hand-offs to these small matrices, and on a loaded
# 2-core machine they made plan times jump 2x at random; numpy reads the setting as it loads.
blas_default()

import numpy as np  # noqa: E402

from auv_bench import peers_libs  # noqa: E402
from auv_bench.peers_harness import (  # noqa: E402
    compare,
    geomean,
    length_gap,
    loglog_slope,
    random_scenario,
)

PAPER_SCENARIOS = ('paper-free', 'paper-moderate', 'paper-rich')
RANDOM_SIZES = (5, 15, 40)
SCALING_OBSTACLES = (0, 5, 10, 20, 50, 100, 150, 200)
SCALING_WAYPOINTS = (3, 5, 10, 15, 20, 25, 30)
QUICK_OBSTACLES = (0, 10, 50, 200)
QUICK_WAYPOINTS = (3, 10, 30)
ONE_PER_CALL_SEEDS = 3
SUITES = ('mealpy', 'pygad', 'ompl', 'scaling')
TARGETS = {'mealpy_speedup': ('>=', 10.0), 'mealpy_cost_ratio': ('<=', 1.0),
           'pygad_speedup': ('>=', 1.0), 'pygad_cost_ratio': ('<=', 1.0),
           'ompl_gap': ('<=', 1.02), 'obstacle_growth': ('<=', 1.0),
           'waypoint_growth': ('<=', 1.0)}
EXTRA_HINT = ("pip install -e 'ros2_ws/src/auv_bench[peers]' "
              '(in a separate venv: see BENCH-PEERS.md)')


def _log(msg: str) -> None:
    print(f'[peers] {msg}', file=sys.stderr, flush=True)


def _timed_plan(scenario, config, seed):
    from auv_planner.planner import plan

    t0 = time.perf_counter()
    res = plan(scenario, config, seed)
    return time.perf_counter() - t0, res


# --------------------------------------------------------------------------- suites


class Peer(Enum):
    """The optimiser libraries ours is timed against, each beside the algorithm it runs."""

    MEALPY = 'mealpy'   # MEALPY's OriginalGWO, against our GWO
    PYGAD = 'pygad'     # PyGAD's GA, against our GA

    @property
    def algorithm(self):
        """Our algorithm the peer runs against: GWO for MEALPY, GA for PyGAD."""
        from auv_planner.planner import Algorithm

        return Algorithm.GWO if self is Peer.MEALPY else Algorithm.GA


ROWS = ('our_time', 'our_cost', 'our_length', 'our_feasible', 'our_nfev', 'peer_time',
        'peer_cost', 'peer_nfev', 'peer1_time', 'greedy_time', 'greedy_cost', 'plain_time',
        'plain_cost')


def _one_seed(peer: Peer, sc, cfg, objective, seed: int, first_seeds: bool,
              rows: dict[str, list]) -> None:
    """Every run of one seed on one scenario, ours interleaved with the peer's."""
    if peer is Peer.MEALPY:
        # MEALPY's OriginalGWO keeps a wolf's old position when the new one is worse: our
        # gwo_greedy departure does the same, so this is the like-for-like run.
        tg, rg = _timed_plan(sc, dataclasses.replace(cfg, gwo_greedy=True), seed)
        rows['greedy_time'].append(tg)
        rows['greedy_cost'].append(rg.cost)
    # the optimiser alone (no roadmap seed, no polish): the pure algorithm comparison
    tp, rp = _timed_plan(sc, dataclasses.replace(cfg, seeding=False, polish=False), seed)
    rows['plain_time'].append(tp)
    rows['plain_cost'].append(rp.cost)
    t, res = _timed_plan(sc, cfg, seed)
    rows['our_time'].append(t)
    rows['our_cost'].append(res.cost)
    rows['our_length'].append(res.length)
    rows['our_feasible'].append(bool(res.feasible))
    rows['our_nfev'].append(res.evaluations)
    if peer is Peer.MEALPY:
        p = peers_libs.run_mealpy_gwo(objective, cfg.population, cfg.iterations, seed)
    else:
        p = peers_libs.run_pygad(objective, cfg.population, cfg.iterations, seed, batch=True)
        if first_seeds:
            p1 = peers_libs.run_pygad(objective, cfg.population, cfg.iterations, seed,
                                      batch=False)
            rows['peer1_time'].append(p1.time_s)
    rows['peer_time'].append(p.time_s)
    rows['peer_cost'].append(p.cost)
    rows['peer_nfev'].append(p.nfev)
    _log(f'{peer.value} seed {seed}: ours {t:.3f} s cost {res.cost:.2f} | '
         f'{peer.value} {p.time_s:.3f} s cost {p.cost:.2f}')


def _entry(rows: dict[str, list]) -> dict:
    """The comparisons of one scenario from its runs."""
    c = compare(rows['our_time'], rows['our_cost'], rows['peer_time'], rows['peer_cost'])
    entry = c.to_json()
    entry['our_nfev'] = int(np.median(rows['our_nfev']))
    entry['peer_nfev'] = int(np.median(rows['peer_nfev']))
    if rows['greedy_time']:
        g = compare(rows['greedy_time'], rows['greedy_cost'], rows['peer_time'],
                    rows['peer_cost'])
        entry.update(greedy_time=g.our_time, greedy_cost=g.our_cost,
                     greedy_speedup=g.speedup, greedy_cost_ratio=g.cost_ratio)
    pl = compare(rows['plain_time'], rows['plain_cost'], rows['peer_time'], rows['peer_cost'])
    entry.update(plain_time=pl.our_time, plain_cost=pl.our_cost, plain_speedup=pl.speedup,
                 plain_cost_ratio=pl.cost_ratio)
    if rows['peer1_time']:
        # PyGAD one solution per call: its default, timed on the first few seeds only
        one = float(np.median(rows['peer1_time']))
        entry['peer_time_one_per_call'] = one
        entry['speedup_vs_one_per_call'] = one / c.our_time
    return entry


def bench_optimiser(peer: Peer, scenarios: dict, config, seeds: list[int]) -> dict:
    """Ours (GWO for mealpy, GA for pygad) against the peer on each scenario, seed by seed."""
    from auv_planner.planner import make_objective

    cfg = dataclasses.replace(config, algorithm=peer.algorithm)
    per_scenario, runs = {}, {}
    for name, sc in scenarios.items():
        objective = make_objective(sc, cfg)
        rows: dict[str, list] = {k: [] for k in ROWS}
        for seed in seeds:
            _one_seed(peer, sc, cfg, objective, seed, seed in seeds[:ONE_PER_CALL_SEEDS], rows)
        per_scenario[name] = _entry(rows)
        runs[name] = rows
    out = {'by_scenario': per_scenario, 'runs': runs, 'algorithm': peer.algorithm.value}
    keys = ['speedup', 'cost_ratio', 'plain_speedup', 'plain_cost_ratio']
    if peer is Peer.MEALPY:
        keys += ['greedy_speedup', 'greedy_cost_ratio']
    for key in keys:
        out[key] = geomean(e[key] for e in per_scenario.values())
    return out


def bench_ompl(scenarios: dict, config, seeds: list[int], *, ompl_seeds: int, seconds: float,
               planner: str, resolution_m: float, ours: dict | None = None) -> dict:
    """OMPL's best length per scenario, our median GWO length, and the gap."""
    from auv_planner.cost import clearance
    from auv_planner.planner import Algorithm

    cfg = dataclasses.replace(config, algorithm=Algorithm.GWO)
    out = {}
    for name, sc in scenarios.items():
        if ours and name in ours:
            lengths, feasible = ours[name]['our_length'], ours[name]['our_feasible']
        else:
            lengths, feasible = [], []
            for seed in seeds:
                _, res = _timed_plan(sc, cfg, seed)
                lengths.append(res.length)
                feasible.append(bool(res.feasible))
        refs, raw, clear, best_path = [], [], [], None
        for k in range(ompl_seeds):
            r = peers_libs.ompl_reference(sc, seconds=seconds, seed=k, planner=planner,
                                          resolution_m=resolution_m)
            refs.append(r.length)
            raw.append(r.raw_length)
            if r.solved:
                cl = float(clearance(r.waypoints[None], sc.centers, sc.radii)[0])
                clear.append(cl if math.isfinite(cl) else None)
                if best_path is None or r.length <= min(x for x in refs if math.isfinite(x)):
                    best_path = r.waypoints
            _log(f'ompl {name} run {k + 1}/{ompl_seeds}: '
                 f'{"solved" if r.solved else "NOT solved"} length {r.length:.2f} m '
                 f'(raw {r.raw_length:.2f}) in {r.time_s:.2f} s')
        entry = length_gap(lengths, feasible, refs)
        entry.update({
            'ompl_lengths': [float(x) if math.isfinite(x) else None for x in refs],
            'ompl_raw_lengths': [float(x) if math.isfinite(x) else None for x in raw],
            'ompl_min_clearance': min((c for c in clear if c is not None), default=None),
            'our_best': float(np.min(np.asarray(lengths)[np.asarray(feasible, bool)]))
            if any(feasible) else None,
            'obstacles': sc.n_obstacles,
            'ompl_path': best_path.tolist() if best_path is not None else None,
        })
        out[name] = entry
        _log(f'ompl {name}: ours median {entry["our_median"]} m, OMPL best '
             f'{entry["reference_best"]} m, gap {entry["gap"]}')
    return out


def bench_scaling(config, seeds: list[int], obstacles, waypoints) -> dict:
    """Median plan time against obstacles (n_waypoints fixed) and waypoints (15 obstacles)."""
    from auv_planner.planner import Algorithm

    cfg = dataclasses.replace(config, algorithm=Algorithm.GWO)
    result = {}
    series = (('obstacles', obstacles, lambda n: (random_scenario(n, 1000 + n, radius=(5, 20)),
                                                 cfg)),
              ('waypoints', waypoints, lambda n: (random_scenario(15, 1015),
                                                 dataclasses.replace(cfg, n_waypoints=n))))
    for key, values, build in series:
        problems = [build(n) for n in values]
        ts = np.empty((len(seeds), len(values)))
        # Round robin over the sizes, so a burst of load from other processes hits every size
        # alike instead of one point of the curve.
        for i, seed in enumerate(seeds):
            for j, (sc, c) in enumerate(problems):
                ts[i, j] = _timed_plan(sc, c, seed)[0]
        # Every seed does the same work (same array shapes, same number of evaluations), so the
        # spread between seeds is load from other processes: the fastest run is the cost.
        times = ts.min(axis=0).tolist()
        medians = np.median(ts, axis=0).tolist()
        for n, t, m in zip(values, times, medians, strict=True):
            _log(f'scaling {key}={n}: fastest {t * 1e3:.1f} ms, median {m * 1e3:.1f} ms '
                 f'of {len(seeds)}')
        x = np.asarray(values, dtype=float)
        y = np.asarray(times)
        upper = x >= np.median(x[x > 0])
        result[key] = {'n': [int(v) for v in values], 'time_s': times, 'median_time_s': medians,
                       'slope': loglog_slope(x, y), 'tail_slope': loglog_slope(x[upper], y[upper]),
                       'tail_from': float(x[upper].min()),
                       'time_per_evaluation_us': [t / cfg.budget * 1e6 for t in times]}
    return result


# --------------------------------------------------------------------------- report


def _check(value, op: str, bound: float) -> bool | None:
    if value is None or not math.isfinite(value):
        return None
    return value >= bound if op == '>=' else value <= bound


def targets(report: dict) -> dict:
    """{key: {value, target, met}} for every headline number present."""
    out = {}
    for key, (op, bound) in TARGETS.items():
        if key not in report:
            continue
        if key == 'ompl_gap':
            gaps = [g for g in report[key].values() if g is not None]
            worst = max(gaps) if gaps else None
            met = (None if worst is None else
                   bool(worst <= bound and len(gaps) == len(report[key])))
            out[key] = {'value': worst, 'target': f'{op} {bound:g} (every scenario)',
                        'met': met}
        else:
            out[key] = {'value': report[key], 'target': f'{op} {bound:g}',
                        'met': _check(report[key], op, bound)}
    return out


def run(args) -> dict:
    """Run the suites of ``args.only``; the report: settings, versions, figures, targets."""
    from auv_planner.planner import PlannerConfig
    from auv_planner.scenario import load_scenario

    base = PlannerConfig()
    overrides = {k: getattr(args, k) for k in ('population', 'iterations', 'n_waypoints')
                 if getattr(args, k) is not None}
    config = dataclasses.replace(base, **overrides)
    seeds = list(range(args.seeds))
    paper = {n: load_scenario(n) for n in PAPER_SCENARIOS}
    _timed_plan(paper['paper-rich'], config, 0)                       # warm-up, untimed
    report: dict = {
        'config': {'population': config.population, 'iterations': config.iterations,
                   'n_waypoints': config.n_waypoints, 'encoding': config.encoding.value,
                   'cost_mode': config.cost_mode.value, 'budget': config.budget,
                   'seeds': args.seeds, 'scaling_repeats': args.scaling_repeats,
                   'quick': bool(args.quick)},
        'versions': {'numpy': np.__version__, **peers_libs.available()},
        'openblas_threads': os.environ.get('OPENBLAS_NUM_THREADS'),
    }
    ours_gwo = None
    if 'mealpy' in args.only:
        r = bench_optimiser(Peer.MEALPY, paper, config, seeds)
        report.update(mealpy_speedup=r['speedup'], mealpy_cost_ratio=r['cost_ratio'],
                      mealpy_speedup_greedy=r['greedy_speedup'],
                      mealpy_cost_ratio_greedy=r['greedy_cost_ratio'],
                      mealpy_speedup_plain=r['plain_speedup'],
                      mealpy_cost_ratio_plain=r['plain_cost_ratio'], mealpy=r['by_scenario'])
        ours_gwo = r['runs']
    if 'pygad' in args.only:
        r = bench_optimiser(Peer.PYGAD, paper, config, seeds)
        report.update(pygad_speedup=r['speedup'], pygad_cost_ratio=r['cost_ratio'],
                      pygad_speedup_plain=r['plain_speedup'],
                      pygad_cost_ratio_plain=r['plain_cost_ratio'], pygad=r['by_scenario'])
    if 'ompl' in args.only:
        scen = dict(paper)
        for k in RANDOM_SIZES:
            sc = random_scenario(k, args.random_seed + k)
            scen[sc.name] = sc
        r = bench_ompl(scen, config, seeds, ompl_seeds=args.ompl_seeds,
                       seconds=args.ompl_time, planner=args.ompl_planner,
                       resolution_m=args.ompl_resolution, ours=ours_gwo)
        report['ompl_gap'] = {k: v['gap'] for k, v in r.items()}
        report['ompl'] = r
        report['ompl_settings'] = {'planner': args.ompl_planner, 'seconds': args.ompl_time,
                                   'runs': args.ompl_seeds, 'resolution_m': args.ompl_resolution,
                                   'random_seed': args.random_seed}
    if 'scaling' in args.only:
        obstacles = QUICK_OBSTACLES if args.quick else SCALING_OBSTACLES
        waypoints = QUICK_WAYPOINTS if args.quick else SCALING_WAYPOINTS
        r = bench_scaling(config, list(range(args.scaling_repeats)), obstacles, waypoints)
        report['scaling'] = r
        # the upper half of each range: the fixed cost of a plan (the optimiser's own
        # arithmetic, Python overhead) flattens the curve at the small end
        report['obstacle_growth'] = r['obstacles']['tail_slope']
        report['waypoint_growth'] = r['waypoints']['tail_slope']
        report['scaling_plot'] = str(plot_scaling(r, Path(args.out)))
    report['targets'] = targets(report)
    return report


def _f(v, fmt='.3f') -> str:
    return '—' if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def format_table(report: dict) -> str:
    """The markdown tables of a report."""
    c = report['config']
    lines = [f'Budget: population {c["population"]} x iterations {c["iterations"]} = '
             f'{c["budget"]} cost evaluations, {c["n_waypoints"]} interior waypoints, '
             f'{c["encoding"]} encoding, {c["cost_mode"]} cost, {c["seeds"]} seeds.', '']
    for peer, ours in (('mealpy', 'GWO'), ('pygad', 'GA')):
        if peer not in report:
            continue
        lines += [f'| scenario | our {ours} time (s) | {peer} time (s) | speed-up | '
                  f'our median cost | {peer} median cost | cost ratio |',
                  '| --- | ---: | ---: | ---: | ---: | ---: | ---: |']
        for name, e in report[peer].items():
            extra = ''
            if 'speedup_vs_one_per_call' in e:
                extra = f' ({_f(e["speedup_vs_one_per_call"], ".1f")} one per call)'
            lines.append(f'| {name} | {_f(e["our_time"], ".4f")} | {_f(e["peer_time"], ".4f")} '
                         f'| {_f(e["speedup"], ".1f")}{extra} | {_f(e["our_cost"], ".2f")} | '
                         f'{_f(e["peer_cost"], ".2f")} | {_f(e["cost_ratio"], ".4f")} |')
        lines += [f'| **geometric mean** | | | **{_f(report[peer + "_speedup"], ".1f")}** | | | '
                  f'**{_f(report[peer + "_cost_ratio"], ".4f")}** |']
        if 'plain_cost' in next(iter(report[peer].values())):
            lines += ['', f'The optimiser alone (our {ours} with `seeding=False, polish=False`):',
                      '', f'| scenario | our plain {ours} time (s) | speed-up | our median cost '
                      '| cost ratio |', '| --- | ---: | ---: | ---: | ---: |']
            for name, e in report[peer].items():
                lines.append(f'| {name} | {_f(e["plain_time"], ".4f")} | '
                             f'{_f(e["plain_speedup"], ".1f")} | {_f(e["plain_cost"], ".2f")} '
                             f'| {_f(e["plain_cost_ratio"], ".4f")} |')
            lines.append(f'| **geometric mean** | | **{_f(report[peer + "_speedup_plain"], ".1f")}'
                         f'** | | **{_f(report[peer + "_cost_ratio_plain"], ".4f")}** |')
        if peer == 'mealpy':
            lines += ['', 'Like for like (our GWO with greedy selection, as MEALPY\'s):', '',
                      '| scenario | our greedy GWO time (s) | speed-up | our median cost | '
                      'cost ratio |', '| --- | ---: | ---: | ---: | ---: |']
            for name, e in report[peer].items():
                lines.append(f'| {name} | {_f(e["greedy_time"], ".4f")} | '
                             f'{_f(e["greedy_speedup"], ".1f")} | {_f(e["greedy_cost"], ".2f")} '
                             f'| {_f(e["greedy_cost_ratio"], ".4f")} |')
            lines.append(f'| **geometric mean** | | **{_f(report["mealpy_speedup_greedy"], ".1f")}'
                         f'** | | **{_f(report["mealpy_cost_ratio_greedy"], ".4f")}** |')
        lines.append('')
    if 'ompl' in report:
        s = report['ompl_settings']
        lines += [f'OMPL {s["planner"]}, {s["seconds"]:g} s x {s["runs"]} runs per scenario, '
                  f'simplified; motion checked every {s["resolution_m"]:g} m.', '',
                  '| scenario | obstacles | our median (m) | our best (m) | feasible | '
                  'OMPL best (m) | OMPL clearance (m) | gap |',
                  '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
        for name, e in report['ompl'].items():
            lines.append(f'| {name} | {e["obstacles"]} | {_f(e["our_median"], ".2f")} | '
                         f'{_f(e["our_best"], ".2f")} | {e["feasible_fraction"]:.0%} | '
                         f'{_f(e["reference_best"], ".2f")} | '
                         f'{_f(e["ompl_min_clearance"], ".2f")} | {_f(e["gap"], ".4f")} |')
        lines.append('')
    if 'scaling' in report:
        for key in ('obstacles', 'waypoints'):
            e = report['scaling'][key]
            lines += [f'| {key} | ' + ' | '.join(str(n) for n in e['n']) + ' |',
                      '| --- |' + ' ---: |' * len(e['n']),
                      '| plan time (ms), fastest | '
                      + ' | '.join(f'{t * 1e3:.1f}' for t in e['time_s']) + ' |',
                      '| plan time (ms), median | '
                      + ' | '.join(f'{t * 1e3:.1f}' for t in e['median_time_s']) + ' |', '',
                      f'{key}: log-log slope {_f(e["tail_slope"], ".2f")} from '
                      f'{e["tail_from"]:g} up (the growth rate), {_f(e["slope"], ".2f")} over '
                      'the whole range.', '']
        lines += [f'Plot: {report["scaling_plot"]}', '']
    lines += ['| target | value | wanted | met |', '| --- | ---: | --- | --- |']
    for key, t in report['targets'].items():
        met = {True: 'yes', False: '**no**', None: 'n/a'}[t['met']]
        lines.append(f'| {key} | {_f(t["value"], ".4f")} | {t["target"]} | {met} |')
    return '\n'.join(lines) + '\n'


def plot_scaling(scaling: dict, out_dir: Path) -> Path:
    """Two panels: plan time against obstacles and against waypoints; returns the PNG path."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, key, label in zip(axes, ('obstacles', 'waypoints'),
                              ('obstacles K (interior waypoints fixed)',
                               'interior waypoints I (15 obstacles)'), strict=True):
        e = scaling[key]
        x, y = np.asarray(e['n'], float), np.asarray(e['time_s']) * 1e3
        ax.plot(x, y, 'o-', label='plan time (fastest of the seeds)')
        a, b = np.polyfit(x, y, 1)[::-1]
        ax.plot(x, a + b * x, '--', color='grey', label=f'linear fit {b:.3f} ms per unit')
        ax.set_xlabel(label)
        ax.set_ylabel('plan time (ms)')
        ax.set_title(f'log-log slope {e["tail_slope"]:.2f} from {e["tail_from"]:g} up '
                     f'({e["slope"]:.2f} overall)')
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend()
    path = out_dir / 'scaling.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- CLI


def _positive_int(text: str) -> int:
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1, got {v}')
    return v


def _positive_float(text: str) -> float:
    v = float(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f'must be a positive number, got {text}')
    return v


def _suites(text: str) -> tuple[str, ...]:
    names = tuple(s.strip() for s in text.split(',') if s.strip())
    bad = [s for s in names if s not in SUITES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f'choose from {",".join(SUITES)}, got {text!r}')
    return names


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The ``auv-bench peers`` options of ``argv``, defaults filled in (less with ``--quick``)."""
    p = argparse.ArgumentParser(prog='auv-bench peers', description=__doc__.split('\n')[0])
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.add_argument('--out', default='out/bench-peers', help='folder for plots')
    p.add_argument('--seeds', type=_positive_int, default=None,
                   help='seeds per optimiser and scenario (default 10, --quick 2)')
    p.add_argument('--quick', action='store_true', help='a small run (minutes -> seconds)')
    p.add_argument('--only', type=_suites, default=SUITES,
                   help=f'comma-separated subset of {",".join(SUITES)}')
    p.add_argument('--population', type=_positive_int, default=None)
    p.add_argument('--iterations', type=_positive_int, default=None)
    p.add_argument('--n-waypoints', dest='n_waypoints', type=_positive_int, default=None)
    p.add_argument('--ompl-time', type=_positive_float, default=None,
                   help='seconds per OMPL run (default 3, --quick 0.5)')
    p.add_argument('--ompl-seeds', type=_positive_int, default=None,
                   help='OMPL runs per scenario (default 3, --quick 1)')
    p.add_argument('--ompl-planner', choices=sorted(peers_libs.OMPL_PLANNERS), default='bitstar')
    p.add_argument('--ompl-resolution', type=_positive_float, default=0.5,
                   help='motion checking step, metres')
    p.add_argument('--random-seed', type=int, default=0, help='seed of the random scenarios')
    p.add_argument('--scaling-repeats', type=_positive_int, default=None,
                   help='plans per point of the scaling curves, the fastest counts '
                        '(default 15, --quick 3)')
    args = p.parse_args(argv)
    if args.seeds is None:
        args.seeds = 2 if args.quick else 10
    if args.ompl_time is None:
        args.ompl_time = 0.5 if args.quick else 3.0
    if args.ompl_seeds is None:
        args.ompl_seeds = 1 if args.quick else 3
    if args.scaling_repeats is None:
        args.scaling_repeats = min(args.seeds, 3) if args.quick else 15
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the suites and print the table (or JSON); returns 0, or 2 if a library or plan fails."""
    args = parse_args(list(sys.argv[1:] if argv is None else argv))
    have = peers_libs.available()
    missing = [s for s in args.only if s in have and have[s] is None]
    if missing:
        print(f'auv-bench peers: {", ".join(missing)} not installed; {EXTRA_HINT}, '
              f'or leave it out with --only', file=sys.stderr)
        return 2
    from auv_planner.errors import PlannerError

    try:
        report = run(args)
    except PlannerError as exc:
        print(f'auv-bench peers: {exc}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(_plain(report), allow_nan=False))
    else:
        print(format_table(report), end='')
    if 'ompl' in sys.modules:
        # OMPL's nanobind bindings report leaked objects at interpreter exit; skip it.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
    return 0


def _plain(obj):
    """JSON-able copy: numpy scalars to Python, NaN and infinities to None."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
