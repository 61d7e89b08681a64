"""The sweep engine: any picklable task mapped over Dask, journalled in runs.jsonl, resumable.

:func:`run_tasks` takes a task callable ``fn``, the items to map it over, a key naming each item
and a ``record`` function that turns an item's result into its ``runs.jsonl`` row. It reads
the journal, leaves out every item already *settled* there (an ok row, or
:data:`~auv_campaign.journal.MAX_ATTEMPTS` rows), submits one task ``fn(item)`` per item
still to fly, gathers them with ``as_completed`` and appends each row the moment its task
ends (flushed and fsync'ed). A failed attempt (a row with ``ok`` false, or a task that raised
or whose worker died) is retried once, as a new task. So a rerun on the same journal flies only
what is missing, whatever the task is: an ``auv-mission`` subprocess
(:func:`auv_campaign.runner.fly`, the campaigns) or a twin flight in the worker's own process
(the formation benchmark).

The cluster is a ``LocalCluster`` by default: one worker process per core, one thread each,
scheduler, nannies and workers bound to 127.0.0.1 and no dashboard, its logs at ERROR (a worker
lost under a task is that task's row). ``scheduler='tcp://HOST:PORT'`` sends the tasks to an
existing cluster instead; its workers need the workspace installed (they import ``fn``'s
module) and one thread each. Dask starts each local worker with one BLAS and OpenMP thread
(its ``distributed.nanny.pre-spawn-environ``), which suits a task that keeps a core busy.

Interrupted (KeyboardInterrupt), the client side of Dask is silenced before the queued tasks
are cancelled and the cluster is closed quietly: what Dask says while tearing down is no news
to the user, whom the caller tells in one line.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, TypeVar

from auv_campaign.errors import CampaignError
from auv_campaign.journal import MAX_ATTEMPTS, Journal, attempts, is_settled, next_attempt
from auv_campaign.progress import Progress

LOCALHOST = '127.0.0.1'
CONNECT_TIMEOUT_S = 20.0
#: Wall seconds an interrupted sweep gives the client and the local cluster to close.
CLOSE_TIMEOUT_S = 10.0
#: The loggers Dask tears down with (its own; tornado and asyncio for the event loops).
DASK_LOGGERS = ('distributed', 'tornado', 'asyncio')

T = TypeVar('T')
#: ``record(item, attempt, result, error) -> row | None``: the journal row of one attempt
#: (``ok`` and ``wall_s`` among its keys; the engine puts ``id`` and ``attempt`` first), or
#: None when the attempt does not count (the task was interrupted: a rerun flies it again).
#: ``result`` is None and ``error`` one line when the task raised or its worker died.
Record = Callable[[Any, int, Any, str], 'dict | None']


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def quiet_dask() -> None:
    """Silence Dask's loggers in this process (the client, and a LocalCluster's scheduler and
    nannies), for a shutdown after an interruption."""
    for name in DASK_LOGGERS:
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def interrupted() -> bool:
    """True inside an ``except``/``finally`` that a KeyboardInterrupt is passing through.

    Returns
    -------
    bool
        Whether the exception being handled is a KeyboardInterrupt.
    """
    return isinstance(sys.exc_info()[1], KeyboardInterrupt)


@dataclass
class Session:
    """What this invocation flew, for the throughput figures of a summary."""

    scheduler: str = ''
    workers: int = 0
    started: float = 0.0       # time.monotonic()
    cluster_s: float = 0.0     # to start or reach the cluster
    runs: int = 0              # attempts flown (retries count)
    run_wall_s: float = 0.0    # their wall times added up

    def as_dict(self) -> dict:
        """The session as a summary records it: wall time [s] so far, runs per hour and mean
        concurrency.

        Concurrency is the runs' wall times added up over the session's wall time (the mean number
        of runs in flight).
        """
        wall = time.monotonic() - self.started if self.started else 0.0
        return {'scheduler': self.scheduler, 'workers': self.workers, 'wall_s': wall,
                'cluster_start_s': self.cluster_s, 'runs': self.runs,
                'run_wall_s': self.run_wall_s,
                'runs_per_hour': 3600.0 * self.runs / wall if wall > 0 else 0.0,
                'concurrency': self.run_wall_s / wall if wall > 0 else 0.0}


def run_tasks(fn: Callable[[T], Any], items: Sequence[T], journal: Journal, *,
              key: Callable[[T], str], record: Record, rows: list[dict] | None = None,
              scheduler: str | None = None, workers: int | None = None,
              progress: bool = True, name: str = '', session: Session | None = None,
              log: Callable[[str], None] = _stderr) -> list[dict]:
    """Map ``fn`` over the ``items`` not settled in ``journal`` on Dask; return the rows written
    by this call, in the order they were written.

    Parameters
    ----------
    fn : callable
        The task, ``fn(item) -> result``; picklable (a module-level function), as is each item.
    items : sequence
        What to fly; ``key(item)`` must be unique among them.
    journal : Journal
        The runs.jsonl to read what is settled from and to append each row to.
    key : callable
        ``key(item) -> str``, the item's id in the journal.
    record : callable
        ``record(item, attempt, result, error) -> row or None`` (:data:`Record`).
    rows : list of dict, optional
        The journal's rows, if the caller has read them already (default: read, a last line
        cut by a kill repaired).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of an existing cluster (default: a new LocalCluster).
    workers : int, optional
        Local cluster only: worker processes (default: one per usable core).
    progress : bool
        Show the progress line on stderr.
    name : str
        What is swept, for the one line said before flying (none if empty).
    session : Session, optional
        Filled with this call's throughput figures.
    log : callable
        Where that line goes.

    Returns
    -------
    list of dict
        The rows appended to the journal by this call.

    Raises
    ------
    CampaignError
        ``workers`` with ``scheduler``, or the scheduler cannot be reached.
    KeyboardInterrupt
        Passed on once the queued tasks are cancelled (the rows so far are in the journal).
    """
    if scheduler and workers:
        raise CampaignError('workers: only for the local cluster (the scheduler has its own)')
    session = session if session is not None else Session(started=time.monotonic())
    if not session.started:
        session.started = time.monotonic()
    if rows is None:
        rows = journal.read(repair=True)
    ids = {key(i) for i in items}
    history = attempts(r for r in rows if r['id'] in ids)
    todo = [(i, n) for i in items if (n := next_attempt(history.get(key(i), []))) is not None]
    if not todo:
        return []
    if name:
        log(f'{name}: {len(todo)} of {len(items)} runs to fly'
            + (f' ({len(items) - len(todo)} done before)' if len(todo) < len(items) else ''))
    with connect(scheduler, workers, session) as client:
        return map_all(client, fn, todo, journal, key=key, record=record, total=len(items),
                       history=history, session=session, show=progress)


@contextmanager
def connect(scheduler: str | None, workers: int | None, session: Session) -> Iterator:
    """A Dask client: of the cluster at ``scheduler``, else of a new LocalCluster.

    Parameters
    ----------
    scheduler : str or None
        ``tcp://HOST:PORT``, or None for a LocalCluster on 127.0.0.1.
    workers : int or None
        LocalCluster worker processes (None: one per usable core).
    session : Session
        Given the scheduler, the worker count and the time to reach the cluster [s].

    Yields
    ------
    distributed.Client
        Closed on leaving (quietly when a KeyboardInterrupt passes).
    """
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
            close(client, quietly=interrupted())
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
        quietly = interrupted()
        if quietly:
            quiet_workers(client)
        close(client, quietly=quietly)
        close(cluster, quietly=quietly)


def quiet_workers(client) -> None:
    """Silence Dask's loggers in every worker process too, before an interrupted sweep
    closes the cluster: a worker whose scheduler closes first logs its failed heartbeat.

    Parameters
    ----------
    client : distributed.Client
        The local cluster's client; a worker that does not answer within
        :data:`CLOSE_TIMEOUT_S` is left as it is.
    """
    quiet_dask()
    with contextlib.suppress(Exception):
        client.run(quiet_dask, callback_timeout=CLOSE_TIMEOUT_S)


def _ignore(signum, frame) -> None:
    """A SIGINT handler that does nothing (unlike SIG_IGN, children do not inherit it)."""


def calm_on_ctrl_c():
    """A worker plugin for the local cluster: its workers let Ctrl-C pass.

    Ctrl-C in a terminal signals the whole process group, the local workers included, whose
    event loop would die with a KeyboardInterrupt traceback. The client stops the sweep and
    closes the cluster; a task's subprocess gets the signal itself (``auv-mission`` exits 130:
    an interrupted run, flown again by a rerun). A Python-level handler, not SIG_IGN, so the
    processes a task starts still take SIGINT. (Made here: distributed is imported only when
    something flies; cloudpickle sends the class by value.)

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
        The sweep was interrupted.
    """
    if not quietly:
        thing.close()
        return
    quiet_dask()
    with contextlib.suppress(Exception):
        thing.close(timeout=CLOSE_TIMEOUT_S)


def map_all(client, fn: Callable[[T], Any], todo: list[tuple[T, int]], journal: Journal, *,
            key: Callable[[T], str], record: Record, total: int,
            history: dict[str, list[dict]], session: Session, show: bool) -> list[dict]:
    """Submit one task per (item, attempt) to ``client``; journal each row as it arrives; retry
    a failed first attempt once.

    Parameters
    ----------
    client : distributed.Client
        Where the tasks run.
    fn, key, record
        As for :func:`run_tasks`.
    todo : list of (item, int)
        Each item still to fly with the attempt number it flies as.
    journal : Journal
        Where each row is appended.
    total : int
        Items of the whole sweep (settled ones included), for the progress line.
    history : dict
        The journal's rows so far by id.
    session : Session
        Counts the attempts and their wall times [s].
    show : bool
        Show the progress line.

    Returns
    -------
    list of dict
        The rows written.
    """
    from distributed import as_completed

    settled_before = [h for h in history.values() if is_settled(h)]
    progress = Progress(total, settled=len(settled_before),
                        ok=sum(1 for h in settled_before if h[-1]['ok']),
                        failed=sum(1 for h in settled_before if not h[-1]['ok']), enabled=show)
    token = uuid.uuid4().hex[:8]  # two sweeps on one cluster never share a task key
    pending: dict = {}

    def submit(item, attempt: int):
        future = client.submit(fn, item, key=f'fly-{key(item)}-a{attempt}-{token}', pure=False)
        pending[future] = (item, attempt)
        return future

    written: list[dict] = []
    queue = as_completed([submit(item, attempt) for item, attempt in todo])
    try:
        for future in queue:
            item, attempt = pending.pop(future)
            try:
                result, error = future.result(), ''
            except Exception as exc:  # the worker died under it (KilledWorker), or fn raised
                result, error = None, f'{type(exc).__name__}: {exc}'
            made = record(item, attempt, result, error)
            if made is None:  # not an attempt: a rerun flies it again
                continue
            row = {'id': key(item), 'attempt': attempt, **made}
            journal.append(row)
            written.append(row)
            session.runs += 1
            session.run_wall_s += float(row.get('wall_s') or 0.0)
            retry = not row['ok'] and attempt < MAX_ATTEMPTS
            if retry:
                queue.add(submit(item, attempt + 1))
            progress.update(key(item), row['ok'], settled=not retry,
                            wall_s=float(row.get('wall_s') or 0.0),
                            retrying=sum(1 for _, a in pending.values() if a > 1))
    finally:
        progress.close()
        if interrupted():
            quiet_dask()  # the cancellations below are not news
        for future in pending:
            future.cancel()
    return written
