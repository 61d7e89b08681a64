"""``auv-bench league``: every registered optimiser on the paper's cost at equal evaluations.

Problems: the three Table 1 environments and three random-scenario classes (15, 30 and 60
spheres in a 500 m cube, a third of them on the start-goal line). Seed i generates random
scenario i of each class and seeds every optimiser's generator, so every comparison is paired
by seed. Budgets: the paper's 5000 evaluations and a tenth of it, each as S = budget / 50
candidates for T = 50 iterations. Modes: ``alone`` (seeding and polish off: the optimisers
compared, not this planner's seeding) and ``full`` (the whole planner, which takes the seeding's
and the polish's reserve out of the same budget).

Statistics, per budget and mode: median cost [IQR], feasible share, median length and its
ratio to the OMPL reference where one exists, median plan time and evaluations per second; the
Friedman mean rank of each optimiser over every (problem, seed) block (rank 1: the lowest
cost) with Friedman's test; a two-sided Wilcoxon signed-rank test of each optimiser against
GWO on each problem, paired by seed, Holm-corrected over all (optimiser, problem) pairs of the
budget and mode. Convergence: one PNG per problem and budget (mode ``alone``), the median best
cost against evaluations. ``--json`` prints one object whose ``rows`` hold one row per
(optimiser, budget, mode, problem, seed).

Runs too long for one sitting are split: ``--first-seed`` starts the seeds elsewhere,
``--rows FILE.jsonl`` appends each row as it is made (what a stopped run finished is kept), and
``--merge A.json B.jsonl ...`` makes one report of the rows of earlier runs (a row of a later
file replaces the same (optimiser, budget, mode, problem, seed) of an earlier one) without
planning. Each optimiser's seeds are counted per budget and mode; the tests use the seeds an
optimiser shares with GWO, and the Friedman ranks the blocks every optimiser has.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from auv_bench import report as bench_report

PAPER = ('paper-free', 'paper-moderate', 'paper-rich')
RANDOM = {'random-15': 15, 'random-30': 30, 'random-60': 60}
PROBLEMS = (*PAPER, *RANDOM)
OPTIMIZERS = ('gwo', 'ga', 'pso-gwo', 'i-gwo', 'nevergrad:NGOpt', 'nevergrad:CMA')
BUDGETS = (5000, 500)
MODES = ('alone', 'full')
ITERATIONS = 50
#: OMPL BIT*'s best length per Table 1 environment, m (ros2_ws/src/auv_bench/BENCH-PEERS.md:
#: 3 s x 3 runs, simplified); ``--ompl FILE`` adds or replaces entries.
OMPL_REFERENCE = {'paper-free': 353.55, 'paper-moderate': 367.22, 'paper-rich': 365.99}
ALPHA = 0.05


def _progress(msg: str) -> None:
    bench_report.progress('league', msg)


def random_scenario(n: int, seed: int):
    """Random scenario ``seed`` of the ``n``-sphere class.

    Parameters
    ----------
    n : int
        Spheres (radius 10-35 m) in a 500 m cube; a third centred on the start-goal line.
    seed : int
        The scenario's seed (also the seed of the optimisers run on it).

    Returns
    -------
    Scenario
        Start (20, 20, 20) m, goal (480, 480, 480) m, safety distance 5 m.
    """
    from auv_planner.scenario import parse_scenario, random_field
    return parse_scenario(random_field(n, np.random.default_rng([n, seed]),
                                       f'random-{n}-{seed}'))


def run_one(scenario, optimizer: str, budget: int, mode: str, seed: int) -> dict:
    """One plan: its row of the league.

    Returns
    -------
    dict
        optimizer (its provenance), budget, mode, seed, cost, feasible, length (m), evaluations,
        time_s, evals_per_s and history (best cost per iteration).
    """
    from auv_planner.optimizers import Algorithm
    from auv_planner.planner import PlannerConfig, plan
    alone = mode == 'alone'
    cfg = PlannerConfig(algorithm=Algorithm(optimizer), population=budget // ITERATIONS,
                        iterations=ITERATIONS, seeding=not alone, polish=not alone)
    r = plan(scenario, cfg, seed=seed)
    return {'algorithm': optimizer, 'optimizer': r.optimizer, 'budget': budget, 'mode': mode,
            'seed': seed, 'cost': r.cost, 'feasible': r.feasible, 'length': r.length,
            'evaluations': r.evaluations, 'time_s': r.time_s,
            'evals_per_s': r.evaluations / r.time_s if r.time_s > 0 else math.inf,
            'history': np.asarray(r.history, dtype=float).tolist()}


def holm(p: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values of ``p``, in the same order.

    Returns
    -------
    list of float
        p_(i) adjusted = max over j <= i of min(1, (m - j + 1) p_(j)), sorted ascending.
    """
    order = np.argsort(p, kind='stable')
    m = len(p)
    out = [1.0] * m
    running = 0.0
    for j, i in enumerate(order):
        running = max(running, min(1.0, (m - j) * p[i]))
        out[i] = running
    return out


def wilcoxon_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of paired samples ``a`` and ``b`` (1.0 when every
    pair ties: nothing to tell them apart)."""
    from scipy.stats import wilcoxon
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if not np.any(d != 0):
        return 1.0
    return float(wilcoxon(a, b, zero_method='wilcox').pvalue)


def friedman(costs: np.ndarray) -> tuple[np.ndarray, float]:
    """Friedman mean ranks and p of a (blocks, optimisers) cost table.

    Returns
    -------
    tuple
        (optimisers,) mean rank (1: the lowest cost, ties share the mean rank) and Friedman's
        test p (NaN with fewer than three optimisers or every block tied).
    """
    from scipy.stats import friedmanchisquare, rankdata
    ranks = rankdata(costs, axis=1)
    p = math.nan
    if costs.shape[1] >= 3 and np.any(np.ptp(costs, axis=1) > 0):
        p = float(friedmanchisquare(*costs.T).pvalue)
    return ranks.mean(axis=0), p


def summarise(rows: list[dict], optimizers: list[str], problems: list[str],
              ompl: dict[str, float]) -> dict:
    """Per (budget, mode): the table cells, the Friedman ranks and the Wilcoxon tests.

    Returns
    -------
    dict
        ``{f'{budget}/{mode}': {'cells': {...}, 'friedman': {...}, 'wilcoxon': [...]}}``.
    """
    out: dict[str, dict] = {}
    for budget in sorted({r['budget'] for r in rows}, reverse=True):
        for mode in [m for m in MODES if any(r['mode'] == m for r in rows)]:
            sel = [r for r in rows if r['budget'] == budget and r['mode'] == mode]
            by = {(r['algorithm'], r['problem'], r['seed']): r for r in sel}
            seeds = sorted({r['seed'] for r in sel})
            cells: dict[str, dict[str, Any]] = {}
            for o in optimizers:
                for pr in problems:
                    rs = [by[(o, pr, s)] for s in seeds if (o, pr, s) in by]
                    if not rs:
                        continue
                    cost = bench_report.stats([r['cost'] for r in rs])
                    length = float(np.median([r['length'] for r in rs]))
                    cells[f'{o}|{pr}'] = {
                        'cost': cost, 'feasible': float(np.mean([r['feasible'] for r in rs])),
                        'length': length,
                        'length_over_ompl': length / ompl[pr] if pr in ompl else None,
                        'time_s': float(np.median([r['time_s'] for r in rs])),
                        'evals_per_s': float(np.median([r['evals_per_s'] for r in rs])),
                        'evaluations': float(np.median([r['evaluations'] for r in rs]))}
            counts = {o: len({s for (a, _, s) in by if a == o}) for o in optimizers}
            # an optimiser with no row at this budget and mode is not ranked here
            ranked = [o for o in optimizers if counts[o]]
            blocks = [(pr, s) for pr in problems for s in seeds
                      if all((o, pr, s) in by for o in ranked)]
            table = np.array([[by[(o, pr, s)]['cost'] for o in ranked] for pr, s in blocks])
            ranks, p_f = friedman(table) if len(blocks) else (np.full(len(ranked), np.nan),
                                                              math.nan)
            tests: list[dict[str, Any]] = []
            if 'gwo' in optimizers:
                for o in optimizers:
                    if o == 'gwo':
                        continue
                    for pr in problems:
                        paired = [s for s in seeds if (o, pr, s) in by and ('gwo', pr, s) in by]
                        if len(paired) < 2:
                            continue
                        a = np.array([by[(o, pr, s)]['cost'] for s in paired])
                        b = np.array([by[('gwo', pr, s)]['cost'] for s in paired])
                        tests.append({'optimizer': o, 'problem': pr, 'n': len(paired),
                                      'median_diff': float(np.median(a - b)),
                                      'p': wilcoxon_p(a, b)})
                for t, adj in zip(tests, holm([t['p'] for t in tests]), strict=True):
                    t['p_holm'] = adj
                    t['beats_gwo'] = bool(adj < ALPHA and t['median_diff'] < 0)
            out[f'{budget}/{mode}'] = {
                'cells': cells, 'blocks': len(blocks),
                'seeds': {o: counts[o] for o in ranked},
                'friedman': {'mean_rank': dict(zip(ranked, map(float, ranks), strict=True)),
                             'p': p_f},
                'wilcoxon': tests}
    return out


def convergence_pngs(rows: list[dict], optimizers: list[str], problems: list[str],
                     out: Path) -> list[str]:
    """One PNG per (problem, budget) of mode ``alone``: the median best cost against
    evaluations, one curve per optimiser. Returns the files written."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    files = []
    for budget in sorted({r['budget'] for r in rows}, reverse=True):
        for pr in problems:
            fig, ax = plt.subplots(figsize=(7, 4))
            drawn = False
            for o in optimizers:
                hs = [r['history'] for r in rows if r['algorithm'] == o and r['problem'] == pr
                      and r['budget'] == budget and r['mode'] == 'alone']
                if not hs:
                    continue
                n = min(len(h) for h in hs)
                med = np.median(np.array([h[:n] for h in hs]), axis=0)
                evals = np.linspace(budget / n, budget, n)      # iterations spread the budget
                ax.plot(evals, med, label=f'{o} (median of {len(hs)})')
                drawn = True
            if not drawn:
                plt.close(fig)
                continue
            ax.set_yscale('symlog')
            ax.set_xlabel('evaluations')
            ax.set_ylabel('best cost')
            ax.set_title(f'{pr}, {budget} evaluations, optimiser alone')
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
            f = out / f'league-{pr}-{budget}.png'
            fig.savefig(f, dpi=100, bbox_inches='tight')
            plt.close(fig)
            files.append(str(f))
    return files


def format_report(summary: dict, optimizers: list[str], problems: list[str]) -> str:
    """The league as markdown: per (budget, mode) the cells, the ranks and the tests."""
    lines = []
    for key, s in summary.items():
        budget, mode = key.split('/')
        lines += [f'## {budget} evaluations, {mode}', '',
                  '| optimiser | ' + ' | '.join(problems) + ' | Friedman mean rank |',
                  '| --- |' + ' ---: |' * (len(problems) + 1)]
        seeds = s.get('seeds', {o: 1 for o in optimizers})
        for o in [o for o in optimizers if o in seeds]:
            cells = []
            for pr in problems:
                c = s['cells'].get(f'{o}|{pr}')
                if c is None:
                    cells.append('')
                    continue
                ratio = (f', L/OMPL {c["length_over_ompl"]:.4f}'
                         if c['length_over_ompl'] is not None else '')
                cells.append(f'{c["cost"]["median"]:.2f} [{c["cost"]["q1"]:.2f}, '
                             f'{c["cost"]["q3"]:.2f}], {100 * c["feasible"]:.0f} %{ratio}, '
                             f'{c["time_s"]:.3f} s, {c["evals_per_s"]:.0f}/s')
            rank = s['friedman']['mean_rank'].get(o, math.nan)
            lines.append(f'| {o} | ' + ' | '.join(cells) + f' | {rank:.2f} |')
        if len(set(seeds.values())) > 1:
            lines += ['', 'Seeds per optimiser: ' + ', '.join(f'{o} {n}'
                                                             for o, n in seeds.items()) + '.']
        lines += ['', f'Friedman over {s["blocks"]} (problem, seed) blocks of '
                  f'{", ".join(seeds)}: p = {s["friedman"]["p"]:.3g}', '']
        if s['wilcoxon']:
            lines += ['| optimiser | problem | median cost - GWO | p | p (Holm) | beats GWO |',
                      '| --- | --- | ---: | ---: | ---: | --- |']
            lines += [f'| {t["optimizer"]} | {t["problem"]} | {t["median_diff"]:+.3f} | '
                      f'{t["p"]:.3g} | {t["p_holm"]:.3g} | {"yes" if t["beats_gwo"] else "no"} |'
                      for t in s['wilcoxon']]
            lines.append('')
    return '\n'.join(lines)


def _csv(text: str) -> list[str]:
    return [x.strip() for x in text.split(',') if x.strip()]


def _parser() -> argparse.ArgumentParser:
    from auv_common.cli import ArgumentParser
    p = ArgumentParser(prog='auv-bench league', description=__doc__.split('\n\n')[0])
    p.add_argument('--optimizers',
                   help=f'comma-separated registered names (default {",".join(OPTIMIZERS)}; '
                        'with --merge, those in the rows)')
    p.add_argument('--budgets', default=','.join(map(str, BUDGETS)),
                   help=f'comma-separated evaluations per plan, multiples of {ITERATIONS} '
                        '(default %(default)s)')
    p.add_argument('--modes', default=','.join(MODES), help='alone, full (default both)')
    p.add_argument('--problems',
                   help=f'comma-separated (default {",".join(PROBLEMS)}; with --merge, those '
                        'in the rows)')
    p.add_argument('--seeds', type=int, default=20,
                   help='seeds FIRST..FIRST+N-1 (default 20)')
    p.add_argument('--first-seed', type=int, default=0, metavar='FIRST',
                   help='the first seed (default 0)')
    p.add_argument('--rows', type=Path, metavar='FILE.jsonl',
                   help='append each row to this file as soon as it is made')
    p.add_argument('--merge', type=Path, nargs='+', metavar='FILE',
                   help='report the rows of these runs (league.json or --rows files) instead '
                        'of planning; --optimizers and --problems (if given) select and order')
    p.add_argument('--ompl', type=Path, metavar='FILE.json',
                   help='OMPL reference lengths {problem: m}, added to the Table 1 ones')
    p.add_argument('--out', type=Path, help='write league.json, league.md and the PNGs here')
    p.add_argument('--json', action='store_true', help='print the report as one JSON object')
    return p


def check_args(args: argparse.Namespace) -> str | None:
    """The first problem with the options, as one line, or None."""
    from auv_planner.optimizers import is_registered, registered_names
    for o in _csv(args.optimizers or ''):
        if not args.merge and not is_registered(o):
            return (f'--optimizers {o!r} is not a registered optimizer (registered: '
                    f'{", ".join(registered_names())})')
    for b in _csv(args.budgets):
        if not b.isdigit() or int(b) % ITERATIONS or int(b) < 4 * ITERATIONS:
            return (f'--budgets {b!r}: each must be a multiple of {ITERATIONS} of at least '
                    f'{4 * ITERATIONS}')
    for m in _csv(args.modes):
        if m not in MODES:
            return f'--modes {m!r}: choose from {", ".join(MODES)}'
    for pr in _csv(args.problems or ''):
        if pr not in PROBLEMS:
            return f'--problems {pr!r}: choose from {", ".join(PROBLEMS)}'
    if not 2 <= args.seeds <= 10_000:
        return f'--seeds must be in 2-10000 (got {args.seeds})'
    if not 0 <= args.first_seed <= 1_000_000:
        return f'--first-seed must be in 0-1000000 (got {args.first_seed})'
    for f in args.merge or []:
        if not f.is_file():
            return f'--merge {f}: no such file'
    if args.ompl is not None and not args.ompl.is_file():
        return f'--ompl {args.ompl}: no such file'
    return None


def read_rows(files: list[Path]) -> list[dict]:
    """The rows of earlier runs, later files replacing the same row of earlier ones.

    Parameters
    ----------
    files : list of Path
        ``league.json`` reports (their ``rows``) or ``--rows`` files (one row per line).

    Returns
    -------
    list of dict
        One row per (optimiser, budget, mode, problem, seed), in the order first met.

    Raises
    ------
    ValueError
        A file is neither, or a row lacks a key; the message names the file.
    """
    merged: dict[tuple, dict] = {}
    for f in files:
        text = f.read_text()
        try:
            rows = ([json.loads(line) for line in text.splitlines() if line.strip()]
                    if f.suffix == '.jsonl' else json.loads(text)['rows'])
            for r in rows:
                merged[(r['algorithm'], r['budget'], r['mode'], r['problem'], r['seed'])] = \
                    _finite_again(r)
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f'--merge {f}: not a league report or rows file ({exc})') from None
    return list(merged.values())


def _finite_again(row: dict) -> dict:
    """A row as a report's strict JSON gives it back: its figures null where they were not
    finite (:func:`auv_bench.report.json_safe`), read as NaN again."""
    for key in ('cost', 'length', 'time_s', 'evals_per_s'):
        if key in row and row[key] is None:
            row[key] = math.nan
    if 'history' in row:
        row['history'] = [math.nan if v is None else v for v in row['history']]
    return row


def _named(given: str | None, found: list[str], default: tuple[str, ...]) -> list[str]:
    """The names asked for, else those found, in the default order first."""
    if given:
        return _csv(given)
    return [n for n in default if n in found] + [n for n in found if n not in default]


def _plan_rows(args: argparse.Namespace, optimizers: list[str], problems: list[str]
               ) -> list[dict]:
    from auv_planner.scenario import load_scenario
    paper = {pr: load_scenario(pr) for pr in problems if pr in PAPER}
    rows: list[dict] = []
    t0 = time.perf_counter()
    sink = args.rows.open('a') if args.rows is not None else None
    try:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            for pr in problems:
                sc = paper[pr] if pr in paper else random_scenario(RANDOM[pr], seed)
                for budget in map(int, _csv(args.budgets)):
                    for mode in _csv(args.modes):
                        for o in optimizers:
                            row = run_one(sc, o, budget, mode, seed)
                            row['problem'] = pr
                            rows.append(row)
                            if sink is not None:
                                sink.write(json.dumps(row) + '\n')
                                sink.flush()
            _progress(f'seed {seed} done ({seed - args.first_seed + 1}/{args.seeds}), '
                      f'{time.perf_counter() - t0:.0f} s')
    finally:
        if sink is not None:
            sink.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run (or merge) the league; 0 when done, 2 on bad options (one line)."""
    args = _parser().parse_args(argv)
    problem = check_args(args)
    if problem:
        print(f'auv-bench league: {problem}', file=sys.stderr)
        return 2
    ompl = dict(OMPL_REFERENCE)
    if args.ompl is not None:
        try:
            ompl.update({str(k): float(v) for k, v in json.loads(args.ompl.read_text()).items()})
        except (ValueError, AttributeError) as exc:
            print(f'auv-bench league: --ompl {args.ompl}: {exc}', file=sys.stderr)
            return 2
    t0 = time.perf_counter()
    if args.merge:
        try:
            rows = read_rows(args.merge)
        except ValueError as exc:
            print(f'auv-bench league: {exc}', file=sys.stderr)
            return 2
        optimizers = _named(args.optimizers, list(dict.fromkeys(r['algorithm'] for r in rows)),
                            OPTIMIZERS)
        problems = _named(args.problems, list(dict.fromkeys(r['problem'] for r in rows)),
                          PROBLEMS)
        rows = [r for r in rows if r['algorithm'] in optimizers and r['problem'] in problems]
        seeds = len({r['seed'] for r in rows})
    else:
        optimizers = _csv(args.optimizers or ','.join(OPTIMIZERS))
        problems = _csv(args.problems or ','.join(PROBLEMS))
        rows = _plan_rows(args, optimizers, problems)
        seeds = args.seeds
    summary = summarise(rows, optimizers, problems, ompl)
    text = format_report(summary, optimizers, problems)
    report = {'suite': 'league', 'optimizers': optimizers, 'problems': problems,
              'seeds': seeds, 'iterations': ITERATIONS, 'ompl_reference': ompl,
              'wall_s': time.perf_counter() - t0, 'summary': summary, 'rows': rows}
    if args.merge:
        report['merged'] = [str(f) for f in args.merge]
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        report['pngs'] = convergence_pngs(rows, optimizers, problems, args.out)
    return bench_report.finish(report, text, name='league', out=args.out, as_json=args.json)
