"""Fly a mission through the whole node graph: :func:`run_mission` returns its summary.

Starts the recorder, channel, vehicles and planner as separate processes from their entry
points, in a ROS domain of its own with DDS kept on localhost; waits until every node is up and
the monitor and recorder hear every vehicle; starts the clock last (until it ticks nothing
advances, so nobody misses a step); then watches until the clock says the run is over (every
surviving vehicle at its goal slot, ``--until``, ``timing.max_time``: decided from the lockstep
data, so the same seed ends at the same step).

A vehicle whose process dies is declared lost (``/lockstep/lost``) and its other processes
are stopped; the survivors fly on and the mission ends degraded. A dead channel is declared
too: the formation nodes go on with what they last heard. A collision, a dead clock or
recorder, or the wall-clock timeout fail the mission. SIGINT or SIGTERM stop every child and
leave a finalised recording (the summary names the signal: ``auv-mission`` exits 130 or 143).

At the end of every run, normal or not, :meth:`Supervisor.stop` sends SIGINT to the children
still running, and they exit 130 (:func:`auv_common.node.run`): those exits are asked for
(``expected_exit``) and nothing judges them; only deaths nobody asked for, while the run is
watched (:meth:`MissionRun.handle_deaths`), count. The one exception is the recorder, stopped
last, which writes what it still holds: if it cannot (it exits 1, or is killed), a run that
had not failed fails (:meth:`MissionRun.judge_recorder`), so a bag cut short never passes
for a whole one.
"""

from __future__ import annotations

import json
import resource
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from auv_bringup.catalog import find_mission
from auv_bringup.graph import (
    MONITORED,
    RECORDED,
    Graph,
    GraphOptions,
    build_graph,
    navigates,
    replan_report,
    write_params_file,
)
from auv_bringup.summary import MissionSummary, Outcome, Series, summarise
from auv_common import domain as domains
from auv_common.frames import BELIEF_TOPIC, FLEET_TRUTH_TOPIC, TRUTH_TOPIC
from auv_common.lockstep import CHANNEL
from auv_common.process import Supervisor, cpus_of, policy_of, usable_cpus
from auv_common.stop import StopFlag
from auv_planner.mission import Mission, load_mission
from auv_planner.optimizers import Algorithm, describe

#: Two vehicles closer than this have collided (the paper's AUV is 4.215 m long).
HULL_LENGTH_M = 4.215


class MissionFailed(Exception):
    """The mission ended without every vehicle at its goal; the message says why."""


class Interrupted(Exception):
    """SIGINT or SIGTERM asked the run to stop (the launcher then stops every child)."""


@dataclass(frozen=True)
class RunOptions:
    """What ``auv-mission`` adds to a mission: its command-line options, with their defaults."""

    seed: int = 1
    dropout: float | None = None           # overrides the mission's comms.dropout
    model: str | None = None               # overrides the mission's comms.model
    bag: Path | None = None                # record to this folder (None: no recording)
    realtime: float | None = None          # simulated s per wall s (None: as fast as it runs)
    timeout: float = 900.0                 # wall seconds
    goal_tolerance: float = 2.0            # m
    algorithm: Algorithm = Algorithm.GWO
    domain: int | None = None              # None: allocate a free one on this host
    compose: bool = True                   # False: three processes per vehicle
    per_process: int | None = None         # composed vehicles per process
    progress: bool = True
    until: float | None = None             # stop after this many simulated seconds
    foxglove: int | None = None            # live view on this loopback port (None: none)
    sched: str = 'batch'                   # the processes' scheduling policy (auv_common.process)
    pin: bool = True                       # each vehicle's process on one CPU, round-robin

    def graph_options(self) -> GraphOptions:
        """The options that shape the graph (seed, planner, pacing, recording, layout)."""
        return GraphOptions(seed=self.seed, algorithm=self.algorithm, realtime=self.realtime,
                            bag=self.bag, compose=self.compose or self.per_process is not None,
                            per_process=self.per_process, until=self.until,
                            goal_tolerance=self.goal_tolerance, foxglove=self.foxglove)


def prepare(mission_file: str | Path, opts: RunOptions) -> tuple[Path, Mission]:
    """The mission file's path and the mission with the run's overrides applied."""
    path = find_mission(mission_file).resolve()
    mission = load_mission(path)
    if opts.model is not None:
        mission = mission.with_comms(model=opts.model)
    if opts.dropout is not None:
        mission = mission.with_comms(dropout=float(opts.dropout))
    return path, mission


def run_mission(mission_file: str | Path, opts: RunOptions, *,
                log: Callable[[str], None] = lambda text: print(text, file=sys.stderr)
                ) -> MissionSummary:
    """Fly ``mission_file`` (a path or a shipped name) through the real graph; return the
    summary, also when it fails. Raises PlannerError for a bad mission file."""
    path, mission = prepare(mission_file, opts)
    return MissionRun(path, mission, opts, log).run()


class MissionRun:
    """One run's state; :meth:`run` walks through the steps of the module docstring."""

    def __init__(self, path: Path, mission: Mission, opts: RunOptions, log):
        self.mission, self.opts, self.log = mission, opts, log
        bag = opts.bag
        # next to the bag; without one, a folder of its own, so concurrent runs never share
        self.run_dir = (bag.parent / f'.{bag.name}.logs' if bag
                        else Path(tempfile.mkdtemp(prefix=f'auv-mission-{mission.name}-')))
        params_file = self.run_dir / 'params.yaml'
        self.graph: Graph = build_graph(mission, path, params_file, opts.graph_options())
        write_params_file(self.graph.parameters, params_file)
        self.goals = np.array([mission.goal_of(k) for k in range(len(mission.names))])
        self.stop = StopFlag()
        self.wall0 = time.monotonic()
        self.cpu0 = _own_cpu_s()     # the launcher's CPU before this run (run() resets it)
        self.checked = 0             # steps before this one have been checked for collisions
        self.end_step = 0            # the last step of the run, once known
        self.planned_lost = {n for n in mission.names if mission.lost_at(n) is not None}
        self.declared: set[str] = set()
        self.pinned = False          # vehicles' processes pinned to CPUs (RunOptions.pin)
        self.sched = ''              # the policy the processes got, as the kernel says
        self.truth_readers: list[str] = []   # who subscribes to the truth (ARCHITECTURE.md)

    def run(self) -> MissionSummary:
        """Lease a domain, start the graph, watch it to its end; the summary, also on failure."""
        from auv_bringup.monitor_node import Monitor

        self.cpu0 = _own_cpu_s()
        lease = (domains.allocate() if self.opts.domain is None
                 else domains.hold(self.opts.domain))
        env = {'ROS_DOMAIN_ID': str(lease.id), 'PYTHONUNBUFFERED': '1'}
        self.sup = Supervisor(self.run_dir, env, sched=self.opts.sched)
        # the zygote imports every node's modules once, while the monitor starts
        self.sup.warm([p.executable for p in (*self.graph.processes, self.graph.clock)])
        self.monitor = Monitor(self.mission.names, lease.id, self.mission.timing.dt,
                               self.graph.scene_args, navigation=navigates(self.mission))
        previous = self.stop.install()
        outcome, reason = Outcome.FAILED, ''
        try:
            self.start(lease.id)
            outcome, reason = self.watch()
        except MissionFailed as exc:
            reason = str(exc)
        except Interrupted:
            outcome, reason = Outcome.INTERRUPTED, 'interrupted'
        finally:
            StopFlag.restore(previous)
            if self.opts.progress:
                self.log('')
            self.sup.stop()
            outcome, reason = self.judge_recorder(outcome, reason)
            summary = self.summary(outcome, reason)
            self.monitor.close()
            lease.release()
        return summary

    # ------------------------------------------------------------------ steps

    def start(self, domain_id: int) -> None:
        """Start every process on ``domain_id``, wait until all nodes are up and heard, then
        start the clock last."""
        cpus = self.graph.vehicle_cpus(usable_cpus(), domain_id) if self.opts.pin else {}
        for p in self.graph.processes:
            self.sup.start(p.label, p.executable, p.args, stop_order=p.stop_order,
                           cpu=cpus.get(p.label))
        # what the kernel did, not what was asked (a policy or a CPU can be refused)
        children = self.sup.children
        self.sched = ','.join(sorted({policy_of(c.pid) or 'other' for c in children}))
        self.pinned = bool(cpus) and all(cpus_of(c.pid) == {cpus[c.label]}
                                         for c in children if c.label in cpus)
        used = sorted(set(cpus.values()))
        pinned = (f', vehicles pinned to CPU{"s" if len(used) > 1 else ""} '
                  f'{", ".join(map(str, used))}' if self.pinned else '')
        # the summary's count: these and the clock, which starts once they are all up
        self.log(f'{self.mission.name}: {len(self.mission.names)} vehicles, '
                 f'{self.graph.process_count} processes with the clock ({self.sched} '
                 f'scheduling{pinned}), ROS domain {domain_id}, logs in {self.run_dir}')
        if self.opts.foxglove is not None:
            port = self.opts.foxglove or '(a free port: see foxglove.log)'
            self.log(f'live view on ws://127.0.0.1:{port}: in the Foxglove app, Open '
                     f'connection, Foxglove WebSocket; layouts in auv_viz/foxglove/')
        self.wait_for_nodes(self.graph.expected_nodes, timeout=60.0)
        self.wait_for_listeners(timeout=30.0)
        clock = self.graph.clock
        self.sup.start(clock.label, clock.executable, clock.args, stop_order=clock.stop_order)
        # the clock steps at once: from here a death is a loss in flight, not a failed start
        self.wait_for_nodes({'/clock'}, timeout=30.0, flying=True)
        self.note_truth_readers()

    def watch(self) -> tuple[Outcome, str]:
        """Watch the flight until the clock's verdict; the outcome and its reason."""
        opts = self.opts
        last_progress = last_readers = 0.0
        period = 0.5 if sys.stderr.isatty() else 5.0  # one updating line, or a line per 5 s
        while True:
            # a tenth of a second between checks: the checks are vectorised over every step
            # that arrived meanwhile, so watching costs the graph little CPU
            self.spin(0.1)
            self.handle_deaths()
            self.check_new_steps()
            if self.monitor.end is not None:
                self.note_truth_readers()      # the clock waits for acknowledgements: up
                return self.finish(*self.monitor.end)
            if time.monotonic() - self.wall0 > opts.timeout:
                raise MissionFailed(f'timeout: {opts.timeout:g} s of wall time passed '
                                    f'(simulated t = {self.monitor.clock_ns * 1e-9:.1f} s)')
            now = time.monotonic()
            if now - last_readers > 1.0:       # the graph's view of who reads settles late
                last_readers = now
                self.note_truth_readers()
            if opts.progress and now - last_progress > period:
                last_progress = now
                self.show_progress(self.monitor.clock_ns * 1e-9)

    def note_truth_readers(self) -> None:
        """Add the nodes subscribed to any vehicle's truth now to :attr:`truth_readers`."""
        topics = [f'/{n}/{TRUTH_TOPIC}' for n in self.mission.names] + [FLEET_TRUTH_TOPIC]
        seen = set(self.truth_readers).union(*map(self.monitor.readers, topics))
        self.truth_readers = sorted(seen)

    def finish(self, why: str, step: int) -> tuple[Outcome, str]:
        """The clock said the run is over at ``step``: let the graph settle, then judge."""
        self.end_step = step
        flying = [n for n in self.mission.names if n not in self.monitor.lost]
        deadline = time.monotonic() + 10.0
        while any(self.monitor.newest_step(n) < step for n in flying):
            if time.monotonic() > deadline:
                break
            self.spin(0.05)
        self.check_new_steps()
        # the recorder hears what the monitor heard; its queues drain in well under a second
        self.spin(1.0)
        lost = [n for n in self.mission.names if n in self.monitor.lost]
        t = step * self.mission.timing.dt
        if why == 'arrived' and lost:
            return Outcome.DEGRADED, (f'{", ".join(lost)} lost; the survivors reached their '
                                      f'goal slots at t = {t:.1f} s')
        if why == 'arrived' and CHANNEL in self.monitor.lost:
            return Outcome.DEGRADED, (f'the channel was lost; the vehicles reached their goal '
                                      f'slots at t = {t:.1f} s on what they had heard')
        if why == 'arrived':
            return Outcome.COMPLETED, f'every vehicle reached its goal slot at t = {t:.1f} s'
        until = self.opts.until
        if why == 'max_time' and until is not None and until <= self.mission.timing.max_time:
            return Outcome.PARTIAL, f'stopped at t = {until:g} s as asked (--until)'
        if why == 'max_time':
            raise MissionFailed(f'timeout: simulated time reached timing.max_time = '
                                f'{self.mission.timing.max_time:g} s')
        raise MissionFailed(f'{why} (t = {t:.1f} s)')

    def judge_recorder(self, outcome: Outcome, reason: str) -> tuple[Outcome, str]:
        """The outcome once every child has stopped: a recorder that failed while it finished
        the bag (it writes what it still holds when stopped, last) fails a run that had not
        failed already, so a bag cut short never passes for a whole one."""
        if outcome in (Outcome.FAILED, Outcome.INTERRUPTED):
            return outcome, reason
        try:
            rec = self.sup.child('recorder')
        except StopIteration:
            return outcome, reason                     # no bag asked for
        code = rec.returncode
        if code in (0, 130, 143):                      # finished: by itself, SIGINT, SIGTERM
            return outcome, reason
        how = (f'killed by signal {-code}' if code is not None and code < 0
               else f'exit code {code}')
        return Outcome.FAILED, (f'recorder died while finishing the bag ({how}): '
                                f'{last_words(rec)}; the run itself: {reason}')

    def handle_deaths(self) -> None:
        """A vehicle's or the channel's process died: declare it lost and go on; the
        planner after planning may go; anyone else dying fails the mission."""
        for c in self.sup.dead():
            c.expected_exit = True
            owners = self.graph.vehicles_of(c.label)
            if owners:
                for owner in owners:
                    if owner in self.planned_lost and c.returncode == 0:
                        continue                   # it ended at its planned loss, as told to
                    self.lose(owner, f'{c.label} died (exit code {c.returncode})')
            elif c.label == 'comms':
                self.log(f'the channel died (exit code {c.returncode}); the vehicles go on')
                self.monitor.declare(CHANNEL, f'comms died (exit code {c.returncode})')
            elif c.label == 'planner' and len(self.monitor.paths) == len(self.mission.names):
                continue                           # its paths are latched; replan is gone
            elif c.label in Graph.VIEWERS:
                self.log(f'{c.label} died (exit code {c.returncode}): {last_words(c)}; the '
                         f'mission goes on without it')
            elif c.label == 'clock' and c.returncode == 0 and self.await_end():
                continue                           # it ended the run, as it should
            else:
                raise MissionFailed(f'{c.label} died (exit code {c.returncode}): '
                                    f'{last_words(c)}')

    def await_end(self, seconds: float = 5.0) -> bool:
        """The clock exited cleanly: its verdict (/lockstep/end) is on its way, or there."""
        deadline = time.monotonic() + seconds
        while self.monitor.end is None and time.monotonic() < deadline:
            self.spin(0.05)
        return self.monitor.end is not None

    def lose(self, name: str, why: str) -> None:
        """Declare vehicle ``name`` lost (once) and stop the processes that run its nodes."""
        if name in self.declared:
            return
        self.declared.add(name)
        self.log(f'{name} lost: {why}; the others go on')
        self.monitor.declare(name, why)
        for c in self.sup.children:
            if name in self.graph.vehicles_of(c.label) and c.returncode is None:
                self.sup.stop_child(c)

    def summary(self, outcome: Outcome, reason: str) -> MissionSummary:
        """The run's summary from what the monitor recorded up to the last step."""
        mon = self.monitor
        last = self.end_step or max((mon.newest_step(n) for n in self.mission.names),
                                    default=0)
        last = max(last, 0)
        t, tracks = mon.tracks(last)
        series = Series(t, tracks, mon.tracking_errors(last), mon.theta_array(last),
                        dict(mon.paths), mon.real_time_factor(), tuple(mon.lost.values()),
                        mon.beliefs(last))
        summary = summarise(self.mission, series, seed=self.opts.seed, outcome=outcome,
                            reason=reason, wall_s=time.monotonic() - self.wall0,
                            goal_tolerance=self.opts.goal_tolerance,
                            bag=str(self.opts.bag) if self.opts.bag else '')
        stopped_by = (signal.Signals(self.stop.signal).name
                      if outcome is Outcome.INTERRUPTED and self.stop.signal else None)
        return replace(summary, replans=self.replans(), processes=self.graph.process_count,
                       vehicles_per_process=self.graph.vehicles_per_process,
                       sched=self.sched, pinned=self.pinned, stopped_by=stopped_by,
                       truth_readers=self.truth_readers,
                       optimizer=describe(self.opts.algorithm),
                       process_cpu_s=self.process_cpu())

    def process_cpu(self) -> dict[str, float]:
        """CPU seconds of each child that has exited and was measured (forked by the zygote),
        by label, and the launcher's own since :meth:`run` began as ``launcher``."""
        out = {c.label: round(c.cpu_s, 3) for c in self.sup.children if c.cpu_s is not None}
        out['launcher'] = round(_own_cpu_s() - self.cpu0, 3)
        return out

    def replans(self) -> list[dict]:
        """Every re-plan of the run, in time order, from the formation nodes' reports (the
        only place their CPU and wall times are written: never a recorded topic)."""
        out = []
        for name in self.mission.names:
            path = replan_report(self.run_dir / 'params.yaml', name)
            if not path.exists():
                continue
            for line in path.read_text().splitlines():
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError:
                    continue                  # a line cut short by a crash: the rest stand
        return sorted(out, key=lambda r: (r.get('at_s', 0.0), str(r.get('vehicle', ''))))

    # ------------------------------------------------------------------ helpers

    def spin(self, seconds: float) -> None:
        """Spin the monitor for ``seconds`` of wall time; Interrupted once a signal came."""
        self.monitor.spin(seconds)
        if self.stop.requested:
            raise Interrupted()

    def raise_if_dead(self, when: str = '') -> None:
        """At start-up any death fails: MissionFailed naming the child, with its last lines."""
        dead = self.sup.dead()
        if dead:
            c = dead[0]
            raise MissionFailed(f'{c.label} died{when} (exit code {c.returncode}): '
                                f'{last_words(c)}')

    def wait_for_nodes(self, expected: set[str], timeout: float, *, flying: bool = False) -> None:
        """Until ``expected`` are in the graph; a death meanwhile fails the start, or once the
        clock runs (``flying``) is handled as in flight (:meth:`handle_deaths`)."""
        deadline = time.monotonic() + timeout
        while True:
            self.spin(0.1)
            if flying:
                self.handle_deaths()
            else:
                self.raise_if_dead(' at start-up')
            missing = expected - self.monitor.nodes_up()
            if not missing:
                return
            if time.monotonic() > deadline:
                raise MissionFailed(f'nodes not up after {timeout:g} s: '
                                    f'{", ".join(sorted(missing))}')

    def wait_for_listeners(self, timeout: float) -> None:
        """Until the monitor (and recorder) subscribe to every vehicle's lockstep topics."""
        from auv_bringup.monitor_node import NAME

        names = self.mission.names
        monitored = (*MONITORED, BELIEF_TOPIC) if navigates(self.mission) else MONITORED
        wanted = [(f'/{n}/{t}', NAME) for n in names for t in monitored]
        if self.opts.bag is not None:
            wanted += [(f'/{n}/{t}', 'recorder') for n in names for t in RECORDED]
        deadline = time.monotonic() + timeout
        while True:
            self.spin(0.1)
            missing = [(t, who) for t, who in wanted if who not in self.monitor.subscribers(t)]
            if not missing:
                return
            self.raise_if_dead(' at start-up')
            if time.monotonic() > deadline:
                t, who = missing[0]
                raise MissionFailed(f'{who} did not subscribe to {t} within {timeout:g} s')

    def check_new_steps(self) -> None:
        """Collisions on the steps every flying vehicle has reported since the last call."""
        flying = [n for n in self.mission.names if n not in self.monitor.lost]
        newest = min((self.monitor.newest_step(n) for n in flying), default=-1)
        if newest < self.checked:
            return
        batch = self.monitor.positions(self.checked, newest)  # (V, n, 3), NaN if lost
        check_collisions(self.mission, batch, self.checked)
        self.checked = newest + 1

    def show_progress(self, sim_t: float) -> None:
        """One progress line at simulated time ``sim_t`` [s]: speed, and per vehicle, both
        along its planned path (which ends at its goal slot), the share of the path's length
        behind the point of it nearest the vehicle and the length ahead of that point [m]
        ("m of path to go"); before its path arrived, the straight distance to the goal slot
        ("m to goal, no path yet")."""
        mon = self.monitor
        rtf = mon.real_time_factor()                # NaN until the clock has ticked twice
        parts = [f't={sim_t:7.1f} s', f'{rtf:5.1f}x' if np.isfinite(rtf) else '    -x']
        for k, n in enumerate(self.mission.names):
            if n not in mon.last:
                parts.append(f'{n}: waiting')
                continue
            p = np.asarray(mon.last[n][1][:3])
            path = mon.paths.get(n)
            if path is None or len(path[0]) < 2:
                togo = float(np.linalg.norm(p - self.goals[k]))
                parts.append(f'{n} {togo:6.1f} m to goal, no path yet')
                continue
            done, ahead = path_progress(path, p)
            parts.append(f'{n} {done:4.0%} {ahead:6.1f} m of path to go')
        line = '  '.join(parts)
        if sys.stderr.isatty():
            sys.stderr.write('\r' + line[:200].ljust(120))
            sys.stderr.flush()
        else:
            self.log(line)


def last_words(child, lines: int = 3) -> str:
    """What a dead child said last, without its ROS info and debug logging."""
    said = [line for line in child.tail(50).splitlines()
            if line.strip() and not line.lstrip().startswith(('[INFO]', '[DEBUG]'))]
    return ' | '.join(said[-lines:]) or 'no output'


def check_collisions(mission: Mission, batch: np.ndarray, first: int) -> None:
    """Raise MissionFailed at the first step of ``batch`` (V, n, 3; steps from ``first``) with
    a collision: a vehicle inside an obstacle, or two closer than a hull's length."""
    names, dt = mission.names, mission.timing.dt
    if len(mission.world):
        # against the true world at each step's time: moving and pop-up obstacles too
        gaps, which = mission.world.nearest(batch, (first + np.arange(batch.shape[1])) * dt)
        if np.nanmin(gaps, initial=np.inf) < 0:
            v, i = np.unravel_index(np.nanargmin(gaps), gaps.shape)
            k = int(which[v, i])
            raise MissionFailed(f'collision: {names[v]} inside obstacles[{k}] at t = '
                                f'{(first + i) * dt:.1f} s, {batch[v, i].round(1).tolist()}')
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            d = np.linalg.norm(batch[a] - batch[b], axis=1)
            if np.nanmin(d, initial=np.inf) < HULL_LENGTH_M:
                j = int(np.nanargmin(d))
                raise MissionFailed(f'collision: {names[a]} and {names[b]} {d[j]:.2f} m apart '
                                    f'at t = {(first + j) * dt:.1f} s')


def path_progress(path, p) -> tuple[float, float]:
    """Along a planned path (``(points, stamps)``), from the point of it nearest to ``p``:
    the fraction of its length behind, and the length ahead [m] (to its end, the goal slot);
    (0, nan) without a path of two points or more."""
    if path is None or len(path[0]) < 2:
        return 0.0, float('nan')
    pts = path[0]
    seg = np.diff(pts, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    t = np.clip(np.einsum('ij,ij->i', p - pts[:-1], seg) / np.maximum(lengths ** 2, 1e-12), 0, 1)
    d = np.linalg.norm(pts[:-1] + t[:, None] * seg - p, axis=1)
    i = int(np.argmin(d))
    behind = float(lengths[:i].sum() + t[i] * lengths[i])
    total = float(lengths.sum())
    return behind / max(total, 1e-9), max(total - behind, 0.0)


def _own_cpu_s() -> float:
    """This process's CPU seconds so far, user and system, every thread."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    return own.ru_utime + own.ru_stime
