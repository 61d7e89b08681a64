"""A campaign's result per cell: mission x optimiser x comms model x dropout x fault set x
navigation, over seeds.

For each cell, from the result of each of its runs (the last row of each id in runs.jsonl):
the number of runs, how many went as asked (``ok``: auv-mission exit 0 or 3) and how many
completed the mission (every vehicle at its goal slot; a ``--until`` run stops before that),
the completion rate (completed / runs), and for formation error RMS and arrival spread the
median, the quartiles and a seeded bootstrap 95 % interval of the median (:mod:`stats`) over
the ok runs that have the value (arrival spread needs every vehicle to arrive; formation error
needs the fleet to have formed, 20 s after the last follower joined). The smallest separation
and clearance over the cell's runs are kept as safety figures. With a navigation filter, the
cell also spreads each run's worst navigation error RMS over its vehicles (what the filter
believed against the truth). A row without ``algorithm`` (a journal written before campaigns
named the optimiser) flew the planner's default, ``gwo``; one without ``navigation``, the
mission's own.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from auv_campaign import stats
from auv_campaign.campaign import DEFAULT_ALGORITHM, MISSION_NAVIGATION
from auv_campaign.journal import attempts, final_rows, is_settled

METRICS = {'formation_error_rms_m': 'formation error RMS m',
           'arrival_spread_s': 'arrival spread s',
           'navigation_error_rms_m': 'navigation error RMS m'}


def metric(summary: dict, key: str) -> float | None:
    """One of :data:`METRICS` from an auv-mission summary: the summary's own value, or for
    ``navigation_error_rms_m`` the worst vehicle's (None while navigation is the truth)."""
    if key != 'navigation_error_rms_m':
        return summary.get(key)
    errors = [v['navigation']['error_rms_m'] for v in summary.get('vehicles') or ()
              if v.get('navigation') and v['navigation'].get('error_rms_m') is not None]
    return max(errors, default=None)


@dataclass(frozen=True)
class Cell:
    """One cell: mission x optimiser x comms model x dropout x fault set, over its seeds (module
    docstring).

    ``metrics`` holds the spread of each of :data:`METRICS` over the ok runs; the minimum
    separation and clearance [m] are over the ok runs that report them.
    """
    mission: str
    model: str
    dropout: float
    faults: str
    runs: int
    ok: int
    completed: int
    seeds: tuple[int, ...]
    metrics: dict[str, stats.Spread] = field(default_factory=dict)
    min_separation_m: float | None = None
    min_clearance_m: float | None = None
    algorithm: str = DEFAULT_ALGORITHM
    navigation: str = MISSION_NAVIGATION

    @property
    def completion_rate(self) -> float:
        """Completed runs over all runs of the cell (NaN for a cell without runs)."""
        return self.completed / self.runs if self.runs else math.nan

    @property
    def line(self) -> str:
        """The cell's curve in the figure: everything but the dropout (and the optimiser,
        :meth:`label` adds it); the navigation block when the campaign names one."""
        line = f'{self.mission} / {self.model} / {self.faults}'
        return line if self.navigation == MISSION_NAVIGATION else f'{line} / {self.navigation}'

    def label(self, *, optimizer: bool) -> str:
        """The cell's curve, naming the optimiser too if ``optimizer`` (several are flown)."""
        return f'{self.line} / {self.algorithm}' if optimizer else self.line

    def as_dict(self) -> dict:
        """The cell for summary.json, each metric's spread under its own key."""
        return {'mission': self.mission, 'algorithm': self.algorithm, 'model': self.model,
                'dropout': self.dropout, 'navigation': self.navigation,
                'faults': self.faults, 'runs': self.runs, 'ok': self.ok,
                'completed': self.completed, 'completion_rate': self.completion_rate,
                'seeds': list(self.seeds),
                **{k: s.as_dict() for k, s in self.metrics.items()},
                'min_separation_m': self.min_separation_m,
                'min_clearance_m': self.min_clearance_m}


@dataclass(frozen=True)
class CampaignSummary:
    """A campaign's result: run counts, the cells in order, failed runs, the bootstrap seed."""
    name: str
    planned: int                  # runs in the campaign
    settled: int                  # runs with a result (ok, or failed twice)
    ok: int
    retried: int                  # runs that needed a second attempt
    cells: tuple[Cell, ...]
    failed: tuple[dict, ...]      # {id, attempts, reason} of every run whose result failed
    seed: int
    resamples: int

    def as_dict(self) -> dict:
        """The summary for summary.json."""
        return {'name': self.name, 'runs': self.planned, 'settled': self.settled, 'ok': self.ok,
                'failed': len(self.failed), 'retried': self.retried,
                'bootstrap': {'resamples': self.resamples, 'seed': self.seed, 'level': 0.95,
                              'statistic': 'median'},
                'cells': [c.as_dict() for c in self.cells], 'failed_runs': list(self.failed)}


def summarise(rows: Iterable[dict], *, ids: Sequence[str] | None = None, name: str = 'campaign',
              seed: int = 1, resamples: int = stats.RESAMPLES) -> CampaignSummary:
    """Cells from runs.jsonl rows; with ``ids``, only those runs (and ``planned`` counts them).
    The bootstrap of each cell is seeded from ``seed`` and the cell, so adding a cell leaves
    the others' intervals as they were."""
    rows = list(rows)
    history = attempts(rows)
    results = final_rows(rows, ids)
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        key = (r['mission'], algorithm_of(r), r['model'], r['faults'], navigation_of(r),
               r['dropout'])
        groups.setdefault(key, []).append(r)
    first: dict[tuple, int] = {}
    for k in groups:
        first.setdefault(k[:5], len(first))
    order = sorted(groups, key=lambda k: (first[k[:5]], k[5]))
    cells = tuple(cell(groups[k], seed=seed, resamples=resamples) for k in order)
    failed = tuple({'id': r['id'], 'attempts': len(history[r['id']]), 'reason': r['reason']}
                   for r in results if not r['ok'])
    return CampaignSummary(
        name=name, planned=len(ids) if ids is not None else len(results),
        settled=sum(1 for r in results if is_settled(history[r['id']])),
        ok=sum(1 for r in results if r['ok']),
        retried=sum(1 for r in results if len(history[r['id']]) > 1),
        cells=cells, failed=failed, seed=seed, resamples=resamples)


def algorithm_of(row: dict) -> str:
    """The optimiser a runs.jsonl row flew (module docstring)."""
    return row.get('algorithm') or DEFAULT_ALGORITHM


def navigation_of(row: dict) -> str:
    """The navigation block a runs.jsonl row flew (module docstring)."""
    return row.get('navigation') or MISSION_NAVIGATION


def cell(rows: Sequence[dict], *, seed: int, resamples: int) -> Cell:
    """The Cell of one group's final rows; its bootstrap is seeded from ``seed`` and the cell."""
    r0 = rows[0]
    algorithm = algorithm_of(r0)
    key = f'{r0["mission"]}|{r0["model"]}|{r0["faults"]}|{r0["dropout"]!r}'
    if algorithm != DEFAULT_ALGORITHM:  # the default's cells keep the intervals they had
        key += f'|{algorithm}'
    navigation = navigation_of(r0)
    if navigation != MISSION_NAVIGATION:
        key += f'|nav:{navigation}'
    rng = np.random.default_rng([seed, zlib.crc32(key.encode())])
    good = [r['summary'] for r in rows if r['ok'] and r.get('summary')]
    sep = [s['min_separation_m'] for s in good if s.get('min_separation_m') is not None]
    clear = [s['min_clearance_m'] for s in good if s.get('min_clearance_m') is not None]
    return Cell(
        mission=r0['mission'], model=r0['model'], dropout=r0['dropout'], faults=r0['faults'],
        runs=len(rows), ok=sum(1 for r in rows if r['ok']),
        completed=sum(1 for r in rows if (r.get('summary') or {}).get('outcome') == 'completed'),
        seeds=tuple(sorted(r['seed'] for r in rows)),
        metrics={k: stats.spread([metric(s, k) for s in good], rng, resamples=resamples)
                 for k in METRICS},
        min_separation_m=min(sep, default=None), min_clearance_m=min(clear, default=None),
        algorithm=algorithm, navigation=navigation)


def _num(x: float | None) -> str:
    return '-' if x is None else f'{x:.3g}'


def _spread(s: stats.Spread) -> str:
    if s.n == 0:
        return '-'
    return (f'{_num(s.median)} [{_num(s.q25)}, {_num(s.q75)}] '
            f'({_num(s.ci_low)}-{_num(s.ci_high)})')


def _table(cells: Sequence[Cell]) -> list[str]:
    """The cells' table; the navigation column and figure only when a cell has them (a
    campaign that names navigation blocks, or flies a filter)."""
    navigation = any(c.navigation != MISSION_NAVIGATION
                     or c.metrics['navigation_error_rms_m'].n for c in cells)
    metrics = [k for k in METRICS if navigation or k != 'navigation_error_rms_m']
    nav_head = 'navigation | ' if navigation else ''
    lines = ['| mission | model | faults | algorithm | ' + nav_head + 'dropout | runs | ok | '
             'done | completion | ' + ' | '.join(METRICS[k] for k in metrics)
             + ' | min sep m | min clear m |',
             '|' + '---|' * (11 + navigation + len(metrics))]
    for c in cells:
        nav = f'{c.navigation} | ' if navigation else ''
        lines.append(f'| {c.mission} | {c.model} | {c.faults} | {c.algorithm} | {nav}'
                     f'{c.dropout:g} | {c.runs} | {c.ok} | {c.completed} | '
                     f'{c.completion_rate:.0%} | '
                     + ' | '.join(_spread(c.metrics[k]) for k in metrics)
                     + f' | {_num(c.min_separation_m)} | {_num(c.min_clearance_m)} |')
    return lines


def markdown(summary: CampaignSummary, *, figure: str = '', session: dict | None = None,
             optimizers: dict[str, str] | None = None) -> str:
    """summary.md: the counts, this invocation's throughput, the optimisers (``optimizers``:
    name -> name with distribution and version), the cells' table, the failed runs."""
    s = summary
    lines = [f'# Campaign {s.name}', '',
             f'{s.planned} runs: {s.ok} ok, {len(s.failed)} failed, '
             f'{s.planned - s.settled} not flown yet; {s.retried} needed a retry.', '']
    if session and session.get('runs'):
        lines += [f'This invocation: {session["runs"]} attempts in {session["wall_s"]:.0f} s '
                  f'on {session["workers"]} workers ({session["runs_per_hour"]:.0f} runs/h; '
                  f'the runs took {session["run_wall_s"]:.0f} s of wall time together).', '']
    if optimizers:
        lines += [f'Optimizer{"s" * (len(optimizers) > 1)}: {", ".join(optimizers.values())}.',
                  '']
    lines += ['Per cell over seeds: median [inter-quartile range] (bootstrap 95 % interval of '
              f'the median, {s.resamples} resamples, seed {s.seed}); "ok" = ran as asked, '
              '"done" = completed the mission.', '',
              *_table(s.cells)]
    if s.failed:
        lines += ['', '## Failed runs', '']
        lines += [f'- `{f["id"]}` ({f["attempts"]} attempts): {" ".join(f["reason"].split())}'
                  for f in s.failed]
    if figure:
        lines += ['', f'![formation error against dropout]({figure})']
    return '\n'.join(lines) + '\n'
