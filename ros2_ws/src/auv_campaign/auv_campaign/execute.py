"""Fly a campaign on Dask: one task per run, results journalled as they arrive.

:func:`run_campaign` writes every run's mission into ``DIR/missions/`` and hands the sweep
engine (:func:`auv_campaign.engine.run_tasks`) one task (:func:`auv_campaign.runner.fly`) per
run still to fly; each result is appended to ``DIR/runs.jsonl`` the moment it arrives (flushed
and fsync'ed), its output to ``DIR/logs/<id>.a<attempt>.log``. A failed attempt is retried
once, as a new task. At the end, and also when interrupted, it writes ``summary.json``,
``summary.md`` and ``formation-error.png`` from every row so far.

The cluster is the engine's: a ``LocalCluster`` by default (one worker process per core, one
thread each: a run is a subprocess that keeps a core busy), or ``scheduler='tcp://HOST:PORT'``
for an existing cluster, whose workers need the workspace installed (they import this package
and start ``auv-mission`` there), and one thread each. Interrupted (KeyboardInterrupt: SIGINT,
or SIGTERM as the command line routes it), the engine cancels the queued tasks and closes the
cluster quietly; the command line tells the user in one line.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

from auv_campaign import figure
from auv_campaign.campaign import Campaign, RunSpec
from auv_campaign.engine import Session, run_tasks
from auv_campaign.errors import CampaignError
from auv_campaign.journal import Journal
from auv_campaign.runner import RunResult, fly
from auv_campaign.summary import markdown, summarise
from auv_planner.optimizers import describe as describe_optimizer

FIGURE = 'formation-error.png'


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def run_campaign(campaign: Campaign, out_dir: str | Path, *, scheduler: str | None = None,
                 workers: int | None = None, resume: bool = False, progress: bool = True,
                 log: Callable[[str], None] = _stderr) -> list[dict]:
    """Fly every run of ``campaign`` not settled yet in ``out_dir``; return the campaign's rows
    (every attempt, in the order written, earlier invocations' included).

    Raises CampaignError when ``out_dir`` holds rows and ``resume`` is false, or holds another
    campaign, or the scheduler cannot be reached; KeyboardInterrupt after writing the reports
    of what finished (``resume=True`` then flies the rest)."""
    if scheduler and workers:
        raise CampaignError('workers: only for the local cluster (the scheduler has its own)')
    out = Path(out_dir)
    journal = Journal(out / 'runs.jsonl')
    specs = campaign.run_specs
    ids = {s.id for s in specs}
    rows = [r for r in prepare(campaign, out, journal, resume=resume) if r['id'] in ids]
    session = Session(started=time.monotonic())

    def record(spec: RunSpec, attempt: int, result: RunResult | None, error: str) -> dict | None:
        if result is None:  # the worker died under it (KilledWorker), or fly raised
            now = time.time()
            result = RunResult(-1, None, '', now, now, '', error)
        if result.interrupted:  # not an attempt: --resume flies it again
            return None
        row = make_row(spec, attempt, result)
        (out / row['log']).write_text(result.log)
        return row

    try:
        rows += run_tasks(fly, specs, journal, key=lambda s: s.id, record=record, rows=rows,
                          scheduler=scheduler, workers=workers, progress=progress,
                          name=campaign.name, session=session, log=log)
    finally:
        write_reports(campaign, out, rows, session.as_dict())
    return rows


def prepare(campaign: Campaign, out: Path, journal: Journal, *, resume: bool) -> list[dict]:
    """The output folder ready for this campaign: its rows so far (after a kill, a cut last
    line is dropped), campaign.json and every run's mission file."""
    out.mkdir(parents=True, exist_ok=True)
    rows = journal.read(repair=resume)
    if rows and not resume:
        raise CampaignError(f'{journal.path} holds {len(rows)} rows already: pass --resume to '
                            'finish that campaign, or choose another --out')
    meta = out / 'campaign.json'
    fingerprint = campaign.fingerprint()
    if resume and meta.exists():
        try:
            old = json.loads(meta.read_text()).get('runs')
        except (json.JSONDecodeError, AttributeError):
            old = None
        if old != fingerprint:
            raise CampaignError(f'{out} holds another campaign (its campaign.json lists other '
                                'runs, missions or limits): choose another --out')
    write_atomic(meta, json.dumps({'name': campaign.name, 'source': campaign.source,
                                   'mode': campaign.mode.value, 'runs': fingerprint},
                                  indent=1) + '\n')
    missions = out / 'missions'
    missions.mkdir(exist_ok=True)
    for spec in campaign.run_specs:
        path = missions / f'{spec.id}.yaml'
        if not path.exists() or path.read_text() != spec.mission_yaml:
            path.write_text(spec.mission_yaml)
    (out / 'logs').mkdir(exist_ok=True)
    return rows


def make_row(spec: RunSpec, attempt: int, result: RunResult) -> dict:
    """The runs.jsonl row of one attempt: parameters, result, times [Unix s], files, summary."""
    summary = result.summary
    return {'id': spec.id, 'attempt': attempt, 'ok': result.ok, 'reason': result.reason(),
            **spec.params, 'outcome': (summary or {}).get('outcome'),
            'exit_code': result.exit_code, 'started_at': result.started_at,
            'finished_at': result.finished_at,
            'wall_s': result.finished_at - result.started_at, 'host': result.host,
            'mission_yaml': f'missions/{spec.id}.yaml', 'mission_sha256': spec.mission_sha256,
            'log': f'logs/{spec.id}.a{attempt}.log', 'summary': summary}


def write_reports(campaign: Campaign, out: Path, rows: list[dict], session: dict) -> None:
    """summary.json, summary.md and the figure, from every row so far."""
    ids = [s.id for s in campaign.run_specs]
    summary = summarise(rows, ids=ids, name=campaign.name, seed=campaign.seed)
    figure.plot(summary, out / FIGURE)
    about = describe(campaign)
    data = {**summary.as_dict(), 'campaign': about, 'session': session, 'figure': FIGURE}
    write_atomic(out / 'summary.json', json.dumps(data, indent=1, allow_nan=False) + '\n')
    write_atomic(out / 'summary.md', markdown(summary, figure=FIGURE, session=session,
                                              optimizers=about['optimizers']))


def describe(c: Campaign) -> dict:
    """The campaign as summary.json records it: source, mode, missions and the values swept;
    ``optimizers`` maps each optimiser the runs plan with to its distribution and version."""
    dropout = (c.dropout if isinstance(c.dropout, tuple)
               else {'min': c.dropout.low, 'max': c.dropout.high})
    return {'source': c.source, 'mode': c.mode.value, 'draws': c.draws, 'seed': c.seed,
            'missions': [{'name': m.name, 'file': str(m.path)} for m in c.missions],
            'seeds': list(c.seeds), 'dropout': dropout, 'model': list(c.model),
            'faults': [f.name for f in c.faults],
            'navigation': {n.name: n.block for n in c.navigation},
            'algorithm': list(c.algorithm),
            'optimizers': optimizers(c), 'until': c.until, 'timeout': c.timeout}


def optimizers(c: Campaign) -> dict[str, str]:
    """Each optimiser the campaign's runs plan with: its name -> ``name (distribution
    version)`` (:func:`auv_planner.optimizers.describe`, which imports no plug-in)."""
    return {name: describe_optimizer(name)
            for name in dict.fromkeys(s.optimizer for s in c.run_specs)}


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half written)."""
    tmp = path.with_name(f'.{path.name}.tmp')
    tmp.write_text(text)
    os.replace(tmp, path)
