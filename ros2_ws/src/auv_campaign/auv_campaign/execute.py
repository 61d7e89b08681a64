"""Fly a campaign on Dask: one task per run, results journalled as they arrive.

:func:`run_campaign` writes every run's mission into ``DIR/missions/``, submits one task
(:func:`auv_campaign.runner.fly`) per run still to fly to a Dask cluster, gathers them with
``as_completed`` and appends each result to ``DIR/runs.jsonl`` the moment it arrives (flushed
and fsync'ed), its output to ``DIR/logs/<id>.a<attempt>.log``. A failed attempt is retried
once, as a new task. At the end, and also when interrupted, it writes ``summary.json``,
``summary.md`` and ``formation-error.png`` from every row so far.

The cluster is a ``LocalCluster`` by default: one worker process per core, one thread each (a
run is a subprocess that keeps a core busy), scheduler, nannies and workers bound to 127.0.0.1
and no dashboard, its logs at ERROR (Dask's warnings are not the campaign's: a worker lost
under a run is that run's row). ``scheduler='tcp://HOST:PORT'`` sends the runs to an existing
cluster instead; its workers need the workspace installed (they import this package and start
``auv-mission`` there), and one thread each.

Interrupted (KeyboardInterrupt: SIGINT, or SIGTERM as the command line routes it), the client
side of Dask is silenced before the queued tasks are cancelled and the cluster is closed
quietly: what Dask says while tearing down (cancelled tasks, a worker killed because its run
was still flying) is no news to the user, whom the command line tells in one line.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from auv_campaign import figure
from auv_campaign.campaign import Campaign, RunSpec
from auv_campaign.errors import CampaignError
from auv_campaign.journal import MAX_ATTEMPTS, Journal, attempts, is_settled, next_attempt
from auv_campaign.progress import Progress
from auv_campaign.runner import RunResult, fly
from auv_campaign.summary import markdown, summarise

LOCALHOST = '127.0.0.1'
CONNECT_TIMEOUT_S = 20.0
#: Wall seconds an interrupted campaign gives the client and the local cluster to close.
CLOSE_TIMEOUT_S = 10.0
#: The loggers Dask tears down with (its own; tornado and asyncio for the event loops).
DASK_LOGGERS = ('distributed', 'tornado', 'asyncio')
FIGURE = 'formation-error.png'


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def quiet_dask() -> None:
    """Silence Dask's loggers in this process (the client, and a LocalCluster's scheduler and
    nannies), for a shutdown after an interruption."""
    for name in DASK_LOGGERS:
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _interrupted() -> bool:
    """True inside an ``except``/``finally`` that a KeyboardInterrupt is passing through."""
    return isinstance(sys.exc_info()[1], KeyboardInterrupt)


@dataclass
class Session:
    """What this invocation flew, for the throughput figures of summary.json."""

    scheduler: str = ''
    workers: int = 0
    started: float = 0.0       # time.monotonic()
    cluster_s: float = 0.0     # to start or reach the cluster
    runs: int = 0              # attempts flown (retries count)
    run_wall_s: float = 0.0    # their wall times added up

    def as_dict(self) -> dict:
        """The session for summary.json: wall time [s] so far, runs per hour and mean concurrency.

        Concurrency is the runs' wall times added up over the session's wall time (the mean number
        of runs in flight).
        """
        wall = time.monotonic() - self.started if self.started else 0.0
        return {'scheduler': self.scheduler, 'workers': self.workers, 'wall_s': wall,
                'cluster_start_s': self.cluster_s, 'runs': self.runs,
                'run_wall_s': self.run_wall_s,
                'runs_per_hour': 3600.0 * self.runs / wall if wall > 0 else 0.0,
                'concurrency': self.run_wall_s / wall if wall > 0 else 0.0}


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
    history = attempts(rows)
    todo = [(s, n) for s in specs if (n := next_attempt(history.get(s.id, []))) is not None]
    session = Session(started=time.monotonic())
    try:
        if todo:
            log(f'{campaign.name}: {len(todo)} of {len(specs)} runs to fly'
                + (f' ({len(specs) - len(todo)} done before)' if len(todo) < len(specs) else ''))
            with connect(scheduler, workers, session) as client:
                rows += fly_all(client, todo, journal, out, specs, history, session, progress)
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


@contextmanager
def connect(scheduler: str | None, workers: int | None, session: Session) -> Iterator:
    """A Dask client: of the cluster at ``scheduler``, else of a new LocalCluster."""
    from distributed import Client, LocalCluster

    t0 = time.monotonic()
    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise CampaignError(f'cannot reach the Dask scheduler at {scheduler}: {exc}') from None
        session.scheduler = scheduler
        try:
            session.workers = len(client.scheduler_info().get('workers', {}))
            session.cluster_s = time.monotonic() - t0
            yield client
        finally:
            close(client, quietly=_interrupted())
        return
    n = workers or len(os.sched_getaffinity(0))
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host=LOCALHOST,
                           scheduler_port=0, dashboard_address=None,
                           silence_logs=logging.ERROR,  # here and in the worker processes
                           # no dashboard; its health and metrics routes on a free local port
                           scheduler_kwargs={'dashboard': False,
                                             'dashboard_address': f'{LOCALHOST}:0'})
    client = Client(cluster)
    client.register_plugin(calm_on_ctrl_c(), name='auv-campaign-calm-on-ctrl-c')
    session.scheduler, session.workers = 'LocalCluster', n
    session.cluster_s = time.monotonic() - t0
    try:
        yield client
    finally:
        quietly = _interrupted()
        close(client, quietly=quietly)
        close(cluster, quietly=quietly)


def _ignore(signum, frame) -> None:
    """A SIGINT handler that does nothing (unlike SIG_IGN, children do not inherit it)."""


def calm_on_ctrl_c():
    """A worker plugin for the local cluster: its workers let Ctrl-C pass.

    Ctrl-C in a terminal signals the whole process group, the local workers included, whose
    event loop would die with a KeyboardInterrupt traceback. The client stops the campaign
    and closes the cluster; the run a worker flies gets the signal itself (``auv-mission``
    exits 130: an interrupted run, flown again by ``--resume``). A Python-level handler, not
    SIG_IGN, so the processes a run starts still take SIGINT. (Made here: distributed is
    imported only when a campaign flies; cloudpickle sends the class by value.)

    Returns
    -------
    distributed.WorkerPlugin
        The plugin, for ``client.register_plugin``.
    """
    from distributed import WorkerPlugin

    class CalmOnCtrlC(WorkerPlugin):
        def setup(self, worker) -> None:
            import signal
            import threading

            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, _ignore)

    return CalmOnCtrlC()


def close(thing, *, quietly: bool) -> None:
    """Close a Dask client or cluster; ``quietly`` (interrupted): its loggers silenced, a
    bounded wait, and whatever it raises while tearing down dropped.

    Parameters
    ----------
    thing : distributed.Client or distributed.LocalCluster
        What to close.
    quietly : bool
        The campaign was interrupted.
    """
    if not quietly:
        thing.close()
        return
    quiet_dask()
    with contextlib.suppress(Exception):
        thing.close(timeout=CLOSE_TIMEOUT_S)


def fly_all(client, todo: list[tuple[RunSpec, int]], journal: Journal, out: Path,
            specs: tuple[RunSpec, ...], history: dict[str, list[dict]], session: Session,
            show: bool) -> list[dict]:
    """Submit one task per (run, attempt); journal each result as it arrives; retry a failed
    first attempt once. Returns the rows written."""
    from distributed import as_completed

    settled_before = [h for h in history.values() if is_settled(h)]
    progress = Progress(len(specs), settled=len(settled_before),
                        ok=sum(1 for h in settled_before if h[-1]['ok']),
                        failed=sum(1 for h in settled_before if not h[-1]['ok']), enabled=show)
    token = uuid.uuid4().hex[:8]  # two campaigns on one cluster never share a task key
    pending: dict = {}

    def submit(spec: RunSpec, attempt: int):
        future = client.submit(fly, spec, key=f'fly-{spec.id}-a{attempt}-{token}', pure=False)
        pending[future] = (spec, attempt)
        return future

    written: list[dict] = []
    queue = as_completed([submit(spec, attempt) for spec, attempt in todo])
    try:
        for future in queue:
            spec, attempt = pending.pop(future)
            try:
                result = future.result()
            except Exception as exc:  # the worker died under it (KilledWorker), or fly raised
                now = time.time()
                result = RunResult(-1, None, '', now, now, '', f'{type(exc).__name__}: {exc}')
            if result.interrupted:  # not an attempt: --resume flies it again
                continue
            row = make_row(spec, attempt, result)
            (out / row['log']).write_text(result.log)
            journal.append(row)
            written.append(row)
            session.runs += 1
            session.run_wall_s += row['wall_s']
            retry = not row['ok'] and attempt < MAX_ATTEMPTS
            if retry:
                queue.add(submit(spec, attempt + 1))
            progress.update(spec.id, row['ok'], settled=not retry, wall_s=row['wall_s'],
                            retrying=sum(1 for _, a in pending.values() if a > 1))
    finally:
        progress.close()
        if _interrupted():
            quiet_dask()  # the cancellations below are not news
        for future in pending:
            future.cancel()
    return written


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
    data = {**summary.as_dict(), 'campaign': describe(campaign), 'session': session,
            'figure': FIGURE}
    write_atomic(out / 'summary.json', json.dumps(data, indent=1, allow_nan=False) + '\n')
    write_atomic(out / 'summary.md', markdown(summary, figure=FIGURE, session=session))


def describe(c: Campaign) -> dict:
    """The campaign as summary.json records it: source, mode, missions and the values swept."""
    dropout = (c.dropout if isinstance(c.dropout, tuple)
               else {'min': c.dropout.low, 'max': c.dropout.high})
    return {'source': c.source, 'mode': c.mode.value, 'draws': c.draws, 'seed': c.seed,
            'missions': [{'name': m.name, 'file': str(m.path)} for m in c.missions],
            'seeds': list(c.seeds), 'dropout': dropout, 'model': list(c.model),
            'faults': [f.name for f in c.faults], 'until': c.until, 'timeout': c.timeout}


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half written)."""
    tmp = path.with_name(f'.{path.name}.tmp')
    tmp.write_text(text)
    os.replace(tmp, path)
