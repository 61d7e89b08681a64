"""``auv-bench soak``: a mission three times the paper's length; does anything grow or get lost?

The mission is a shipped paper mission (``--mission``, default paper-rich-same-source)
slowed to ``1 / --slow`` of its formation speed, ``timing.max_time``
raised by the same factor and any planned faults removed (a lost vehicle would end its topics
early), written to a temporary file and validated with
:func:`auv_planner.mission.load_mission`. The default 3.5 (1.5 -> 0.43 m/s) flies about 2000
simulated seconds, three times the ~660 s of the mission as shipped; a third of the speed gives
only 2.6 times (1705 s), since at 1.5 m/s the dives are paced by the 0.8 m/s vertical limit, at
0.5 m/s not. It is flown by ``auv-mission FILE --bag DIR --json`` as a subprocess, exactly as a
user runs it.

Resident memory. Every ``--interval`` wall seconds, the VmRSS (``/proc/<pid>/status``) of the
auv-mission process (it holds the launcher's monitor) and of each of its children (the nodes;
found by parent pid, labelled by entry point and ``__ns:=`` from the command line, checked to
carry the run's params file or bag). Each sample gets a simulated time by interpolating, in
wall time, the launcher's progress lines (``t=  123.4 s`` on its stderr, one per 5 wall s).
The clock process starts last and ends the run, so the first and the last sample of it bound
the flight: 0 and T simulated seconds (T: the run's simulated length). A process's RSS "at the
first tenth" is the median of its samples with simulated time in (0, T/10], "at the last tenth"
the median in [9T/10, T].

What a process keeps by design: the monitor stores, per step and vehicle, the pose and the
reference (theta and its position), 4 floats each, in numpy chunks of 4096 steps
(:class:`auv_bringup.series.StepTable`: 64 B per vehicle and step). Its budget in bytes per
step is measured on a synthetic fill of the same structures (same fleet size, same step range
as the two windows): the RSS it adds in a fresh
interpreter (and, for the record, the Python objects alone, with tracemalloc). The auv-mission
process's RSS growth per simulated step must not exceed it from the middle tenth of the flight
(simulated time in [0.45 T, 0.55 T]) to the last. Its growth from the first tenth is reported
beside it. The first half holds a warm-up: in the first ~10000 steps, the process's native heap
(glibc's bytes in use; tracemalloc sees no Python objects but the tables') gains 1-2 MiB
besides the tables, with the monitor's reader history 5000 deep or 50, and from then on
nothing but the tables' chunks (measured on 2000 and 4000 s soaks at 50x). A leak grows on
through the second half. Everything else must stay flat from the first tenth to the last.

Messages. Per vehicle, from the bag: odometry, reference, thrust and control error carry the
step in their header stamp, one each per step 0..E (E: the end step, the run's simulated time
over dt, or the step in the clock's verdict ``/lockstep/end`` when the bag holds it); ``/clock``
ticks 0..E-1 (the clock decides the end at E from odom(t_E)). When the run ends at
``timing.max_time`` (``--until``) the clock has ticked t_E before it ends the run, the
simulators integrate once more and every per-step topic holds E + 1 too (observed here; a
run's last step L is E or E + 1, the same for every topic, and /clock ticks 0..L-1); comms/tx
holds a packet (its step inside) at every step the channel schedule lets the vehicle send;
comms/rx batches hold the channel's verdict on every packet of the other vehicles whose
verdict falls due by the last batch recorded. The bag's own counts (metadata) are checked
against those expectations, and the stamps themselves (no step missing, none twice, none out
of range) are the independent control.

Targets: simulators, controllers, formation nodes, the channel and the recorder grow less than
10 % in RSS between the first and the last tenth; the monitor's process no more than its budget
per step; zero messages lost by the recorder. The clock and the planner are reported, without
a target. Exit 0 when every target holds.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from auv_bench import report as bench_report
from auv_bringup.catalog import find_mission
from auv_common.dds import dds_environment
from auv_common.lockstep import END_TOPIC
from auv_common.process import descendants, find_executable
from auv_planner.mission import Mission, load_mission
from auv_planner.validate import read_yaml

GROWTH_LIMIT_PCT = 10.0
#: Entry points held to the 10 % target; auv-mission is held to the monitor's budget.
FLAT = ('auv-sim', 'auv-controller', 'auv-formation', 'auv-vehicle', 'auv-comms', 'auv-record')
PER_STEP = ('odom', 'reference', 'thrust', 'control/error')
PROGRESS = re.compile(r't=\s*([0-9]+(?:\.[0-9]*)?) s')


# --------------------------------------------------------------------------- the mission


def soak_mission(base: str | Path, folder: Path, *, slow: float = 3.0) -> Path:
    """A copy of mission ``base`` flown ``slow`` times slower for ``slow`` times longer, without
    planned faults; validated like any mission file. ``slow`` = 1 keeps the mission as is."""
    data: dict[str, Any] = copy.deepcopy(read_yaml(find_mission(base)))  # type: ignore[arg-type]
    if slow != 1.0:
        formation = data.setdefault('formation', {})
        formation['speed'] = float(formation.get('speed', 1.5)) / slow
        timing = data.setdefault('timing', {})
        timing['max_time'] = float(timing.get('max_time', 1500.0)) * slow
        data['name'] = f'{data.get("name", Path(base).stem)}-soak'
    data.pop('faults', None)
    path = folder / f'{data.get("name", "soak")}.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    load_mission(path)
    return path


# --------------------------------------------------------------------------- sampling /proc


def rss_bytes(pid: int) -> int | None:
    """VmRSS of a live process, bytes (None once it is gone)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def cmdline(pid: int) -> list[str]:
    """A process's command line as a list of arguments (empty once it is gone)."""
    try:
        raw = Path(f'/proc/{pid}/cmdline').read_bytes()
    except OSError:
        return []
    return [a.decode(errors='replace') for a in raw.split(b'\0') if a]


def label_of(argv: list[str]) -> tuple[str, str]:
    """(label, entry point) from a node's command line: ``auv1/auv-sim``, ``auv-comms``."""
    exe = next((Path(a).name for a in argv[:2] if Path(a).name.startswith('auv-')),
               Path(argv[0]).name if argv else '?')
    ns = next((a.split(':=', 1)[1].strip('/') for a in argv if a.startswith('__ns:=')), '')
    return (f'{ns}/{exe}' if ns else exe), exe


#: The zygote's command line holds this word (``python -m auv_common.zygote``): it forks the
#: nodes and is not one.
ZYGOTE_MODULE = 'auv_common.zygote'


@dataclass
class Sampler:
    """Samples the RSS of ``root`` and the processes below it every ``interval`` s in a thread;
    keeps
    (wall, label, entry point, pid, rss) rows. ``marks``: strings one of which every child's
    command line must hold (the run's params file, its bag) to count as the run's."""

    root: int
    interval: float
    marks: tuple[str, ...]
    rows: list[tuple[float, str, str, int, int]] = field(default_factory=list)
    foreign: set[int] = field(default_factory=set)
    _stop: threading.Event = field(default_factory=threading.Event)
    _labels: dict[int, tuple[str, str]] = field(default_factory=dict)

    def sample(self) -> None:
        """Take one sample of the root and of every child of the run (foreign ones are skipped)."""
        now = time.monotonic()
        rss = rss_bytes(self.root)
        if rss is not None:
            self.rows.append((now, 'auv-mission', 'auv-mission', self.root, rss))
        root_argv = cmdline(self.root)
        for pid in descendants(self.root):
            if pid not in self._labels:
                argv = cmdline(pid)
                if not argv or argv == root_argv or ZYGOTE_MODULE in argv:
                    continue            # not yet exec'd (the launcher's image), or the zygote
                if not any(m in a for a in argv for m in self.marks):
                    self.foreign.add(pid)
                self._labels[pid] = label_of(argv)
            if pid in self.foreign:
                continue
            rss = rss_bytes(pid)
            if rss is not None:
                self.rows.append((now, *self._labels[pid], pid, rss))

    def run(self) -> None:
        """Sample every ``interval`` s until :meth:`stop`."""
        while not self._stop.is_set():
            self.sample()
            self._stop.wait(self.interval)

    def start(self) -> threading.Thread:
        """Start sampling in a daemon thread; returns the thread."""
        t = threading.Thread(target=self.run, daemon=True)
        t.start()
        return t

    def stop(self) -> None:
        """Stop the sampling thread (after the sample in progress)."""
        self._stop.set()


def fly(mission_file: Path, bag: Path, *, interval: float, timeout: float,
        until: float | None = None) -> dict:
    """Run auv-mission on ``mission_file`` recording to ``bag`` while sampling; returns the
    samples, the (wall, simulated time) progress points, the summary and the exit code."""
    argv = [find_executable('auv-mission'), str(mission_file), '--bag', str(bag), '--json',
            '--timeout', str(timeout)]
    if until is not None:
        argv += ['--until', str(until)]
    env = {**os.environ, **dds_environment(os.environ), 'PYTHONUNBUFFERED': '1'}
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    params = str(bag.parent / f'.{bag.name}.logs' / 'params.yaml')
    sampler = Sampler(proc.pid, interval, (params, str(bag)))
    progress: list[tuple[float, float]] = []
    stderr: list[str] = []

    def read_stderr() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            stderr.append(line)
            m = PROGRESS.search(line)
            if m:
                progress.append((time.monotonic(), float(m.group(1))))

    stdout: list[str] = []

    def read_stdout() -> None:
        assert proc.stdout is not None
        stdout.append(proc.stdout.read())

    # each pipe has its own reader: communicate() would read stderr too, racing the progress
    # reader for its lines and closing the pipe under it
    readers = [threading.Thread(target=f, daemon=True) for f in (read_stderr, read_stdout)]
    for r in readers:
        r.start()
    thread = sampler.start()
    wall0 = time.monotonic()
    try:
        proc.wait(timeout=timeout + 120)
    finally:
        sampler.stop()
        thread.join()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for r in readers:
            r.join(timeout=5)
    out = ''.join(stdout)
    summary = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
    return {'samples': sampler.rows, 'progress': progress, 'summary': summary,
            'returncode': proc.returncode, 'wall_s': time.monotonic() - wall0,
            'stderr_tail': ''.join(stderr[-5:]), 'foreign_children': len(sampler.foreign)}


# --------------------------------------------------------------------------- growth


def sim_times(walls: np.ndarray, flight: tuple[float, float] | None,
              progress: list[tuple[float, float]], total_s: float) -> np.ndarray:
    """Simulated seconds at each wall time: 0 when the clock process appeared, ``total_s``
    when it went (it ends the run), the launcher's progress points in between, linear between
    them; NaN outside the flight (start-up and planning before, the summary after)."""
    if flight is None:
        return np.full(len(walls), np.nan)
    start, end = flight
    inside = sorted((w, t) for w, t in progress if start < w < end and 0 < t < total_s)
    pw = np.array([start, *(w for w, _ in inside), end])
    pt = np.maximum.accumulate(np.array([0.0, *(t for _, t in inside), total_s]))
    t = np.interp(walls, pw, pt)
    t[(walls < start) | (walls > end)] = np.nan
    return t


def flight_of(samples: list) -> tuple[float, float] | None:
    """Wall times of the first and last sample of the clock process (the run's flight)."""
    walls = [s[0] for s in samples if s[2] == 'auv-clock']
    return (min(walls), max(walls)) if len(walls) >= 2 else None


def growth(samples: list, progress: list[tuple[float, float]], total_s: float) -> dict:
    """Per process label: RSS (median) at the first and the last tenth of the run, growth %,
    the samples counted and the windows' median simulated times."""
    if not samples:
        return {}
    walls = np.array([s[0] for s in samples], dtype=float)
    t = sim_times(walls, flight_of(samples), progress, total_s)
    out: dict[str, dict] = {}
    for label in sorted({s[1] for s in samples}):
        rows = [i for i, s in enumerate(samples) if s[1] == label]
        rss = np.array([samples[i][4] for i in rows], dtype=float)
        ts = t[rows]
        first = (ts > 0) & (ts <= total_s / 10)
        mid = (ts >= total_s * 0.45) & (ts <= total_s * 0.55)
        last = ts >= total_s * 0.9
        entry: dict[str, Any] = {'entry_point': samples[rows[0]][2],
                                 'samples_first': int(first.sum()),
                                 'samples_mid': int(mid.sum()),
                                 'samples_last': int(last.sum())}
        if first.any() and last.any():
            a, b = float(np.median(rss[first])), float(np.median(rss[last]))
            entry.update(rss_first=a, rss_last=b, growth_pct=100.0 * (b - a) / a,
                         t_first=float(np.median(ts[first])), t_last=float(np.median(ts[last])))
        if mid.any():
            entry.update(rss_mid=float(np.median(rss[mid])), t_mid=float(np.median(ts[mid])))
        out[label] = entry
    return out


# --------------------------------------------------------------------------- monitor budget


def synthetic_fill(n_vehicles: int, dt_ns: int, step_a: int, step_b: int,
                   measure: Callable[[], int]) -> tuple[int, int]:
    """Fill the monitor's per-step structures for steps 0..step_b as MonitorNode keeps them:
    per vehicle two :class:`auv_bringup.series.StepTable` of 4 floats (the pose; theta and the
    reference position). Returns ``measure()`` at step_a and at step_b, less its value before.
    (``dt_ns`` is kept for the call's shape: the tables are indexed by step.)
    """
    from auv_bringup.series import StepTable

    values = np.random.default_rng(0).uniform(-500, 500, (step_b + 1, 4))
    odom = {f'auv{k}': StepTable(4) for k in range(n_vehicles)}
    refs = {f'auv{k}': StepTable(4) for k in range(n_vehicles)}
    base = measure()
    at_a = base
    for step in range(step_b + 1):
        v = values[step]
        for k in range(n_vehicles):
            name = f'auv{k}'
            odom[name].put(step, v + k)
            refs[name].put(step, v - k)
        if step == step_a:
            at_a = measure()
    return at_a - base, measure() - base


def rss_fill(n_vehicles: int, dt_ns: int, step_a: int, step_b: int) -> tuple[int, int]:
    """:func:`synthetic_fill` measured in resident memory (run it in a fresh interpreter)."""
    return synthetic_fill(n_vehicles, dt_ns, step_a, step_b,
                          lambda: rss_bytes(os.getpid()) or 0)


def monitor_budget(n_vehicles: int, dt_ns: int, step_a: int, step_b: int) -> dict:
    """What the monitor's per-step structures may add between ``step_a`` and ``step_b``.

    * ``bytes_per_step``: the stated cost, 2 tables x 4 float64 per vehicle and step
      (:class:`auv_bringup.series.StepTable`), 64 B per vehicle;
    * ``allowance_bytes``: what the process may grow between the two windows: the stated cost
      of the steps between them plus one chunk per table (a chunk is allocated whole, so one
      may start just inside the window);
    * ``fill_rss_bytes`` / ``python_bytes``: the same fill measured in a fresh interpreter
      (RSS) and as traced allocations (tracemalloc), the check that the statement is true.
    """
    from auv_bringup.series import CHUNK

    code = ('import json, sys\nfrom auv_bench.soak import rss_fill\n'
            'print(json.dumps(rss_fill(*map(int, sys.argv[1:]))))')
    proc = subprocess.run([sys.executable, '-c', code, str(n_vehicles), str(dt_ns),
                           str(step_a), str(step_b)], capture_output=True, text=True,
                          check=True)
    rss_a, rss_b = json.loads(proc.stdout)
    tracemalloc.start()
    try:
        py_a, py_b = synthetic_fill(n_vehicles, dt_ns, step_a, step_b,
                                    lambda: tracemalloc.get_traced_memory()[0])
    finally:
        tracemalloc.stop()
    per_step = 2 * 4 * 8 * n_vehicles
    steps = max(1, step_b - step_a)
    return {'vehicles': n_vehicles, 'step_a': step_a, 'step_b': step_b,
            'bytes_per_step': per_step,
            'allowance_bytes': per_step * (steps + CHUNK),
            'fill_rss_bytes': rss_b - rss_a, 'python_bytes': py_b - py_a,
            'python_bytes_total': py_b}


# --------------------------------------------------------------------------- messages


def _stamp_step(raw: bytes, dt_ns: int) -> int:
    """The step of a message whose first field is a std_msgs/Header (CDR: 4 bytes of
    encapsulation, then stamp.sec int32 and stamp.nanosec uint32); -1 if off the grid."""
    sec, nsec = struct.unpack_from('<iI', raw, 4)
    t = sec * 10**9 + nsec
    return t // dt_ns if t % dt_ns == 0 else -1


def _steps_check(got: list[int], expected: set[int], count: int) -> dict:
    seen = set(got)
    return {'expected': len(expected), 'recorded': count, 'stamps': len(got),
            'missing': len(expected - seen), 'extra': len(seen - expected),
            'duplicates': len(got) - len(seen)}


def end_step_of(bag: Path) -> int | None:
    """The step at which the clock ended the run, from its verdict in the bag
    (``/lockstep/end``, status ``end``, value ``step``); None if it is not there."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == END_TOPIC]
        for c, _, raw in reader.messages(connections=conns) if conns else ():
            msg: Any = store.deserialize_cdr(raw, c.msgtype)
            for status in msg.status:
                if status.name == 'end':
                    values = {kv.key: kv.value for kv in status.values}
                    return int(values['step']) if 'step' in values else None
    return None


def message_check(bag: Path, mission: Mission, end_step: int) -> tuple[dict, int]:
    """Per topic: what the run must have produced against what the bag holds (module doc);
    and the last step the vehicles computed."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    from auv_formation import packets

    dt_ns = round(mission.timing.dt * 1e9)
    names = mission.names
    schedule = mission.comms.schedule(len(names), mission.timing.dt)
    store = get_typestore(Stores.ROS2_JAZZY)
    counts: dict[str, int] = {}
    stamped = {f'/{n}/{t}' for n in names for t in PER_STEP} | {'/clock'}
    comms = {f'/{n}/comms/{d}' for n in names for d in ('tx', 'rx')}
    steps: dict[str, list[int]] = {t: [] for t in stamped | {f'/{n}/comms/tx' for n in names}}
    verdicts: dict[str, set[tuple[int, int]]] = {n: set() for n in names}
    rx_steps: dict[str, list[int]] = {n: [] for n in names}
    with Reader(bag) as reader:
        for c in reader.connections:            # the bag's own counts (its MCAP summary)
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        conns = [c for c in reader.connections if c.topic in stamped | comms]
        for c, _, raw in reader.messages(connections=conns):
            if c.topic in stamped:
                steps[c.topic].append(_stamp_step(raw, dt_ns))
                continue
            msg: Any = store.deserialize_cdr(raw, c.msgtype)
            data = bytes(msg.data)
            name, direction = c.topic.split('/')[1], c.topic.split('/')[-1]
            if direction == 'tx':
                steps[c.topic].append(packets.decode(data).sent_step)
            else:
                step, records = packets.decode_rx(data)
                rx_steps[name].append(step)
                verdicts[name] |= {(r.sender, r.sent_step) for r in records}
    report: dict[str, dict] = {}
    # the last step: E, or E + 1 after a max_time (--until) end, where the clock ticks t_E
    # before it ends the run and every vehicle answers that tick (observed; see module doc)
    newest = max((max(steps[f'/{n}/{t}'], default=-1) for n in names for t in PER_STEP),
                 default=-1)
    last = newest if newest in (end_step, end_step + 1) else end_step
    every = set(range(last + 1))
    for n in names:
        for t in PER_STEP:
            topic = f'/{n}/{t}'
            report[topic] = _steps_check(steps[topic], every, counts.get(topic, 0))
    report['/clock'] = _steps_check(steps['/clock'], set(range(last)),
                                    counts.get('/clock', 0))
    for k, n in enumerate(names):
        topic = f'/{n}/comms/tx'
        sends = {j for j in range(last + 1) if schedule.sends(k, j)}
        report[topic] = _steps_check(steps[topic], sends, counts.get(topic, 0))
    tx = {k: set(steps[f'/{n}/comms/tx']) for k, n in enumerate(names)}
    for r, n in enumerate(names):
        topic = f'/{n}/comms/rx'
        last_rx = max(rx_steps[n], default=-1)
        owed = {(s, j) for s in tx if s != r for j in tx[s]
                if j + schedule.latency_steps <= last_rx}
        report[topic] = {'expected': len(owed), 'recorded': counts.get(topic, 0),
                         'stamps': len(rx_steps[n]), 'missing': len(owed - verdicts[n]),
                         'extra': 0, 'duplicates': len(rx_steps[n]) - len(set(rx_steps[n])),
                         'unit': 'verdicts'}
    return report, last


def lost_messages(check: dict) -> int:
    """Messages the recorder lost or mangled: missing and duplicate steps, and any count that
    differs from what the run must have produced (rx: verdicts missing)."""
    out = 0
    for c in check.values():
        out += c['missing'] + c['duplicates'] + c['extra']
        if c.get('unit') != 'verdicts':
            out += abs(c['expected'] - c['recorded'])
    return out


# --------------------------------------------------------------------------- the report


def analyse(run: dict, mission: Mission, bag: Path | None, *,
            until: float | None = None) -> dict:
    """The soak report from one run: growth per process, the monitor against its budget, the
    message check; ``targets`` says what holds."""
    summary = run['summary']
    dt = mission.timing.dt
    total_s = float(summary.get('sim_time_s') or 0.0)
    end_step = round(total_s / dt)
    procs = growth(run['samples'], run['progress'], total_s)
    report: dict[str, Any] = {
        'mission': mission.name, 'vehicles': len(mission.names), 'dt': dt,
        'sim_time_s': total_s, 'end_step': end_step, 'outcome': summary.get('outcome'),
        'reason': summary.get('reason'), 'returncode': run['returncode'], 'until': until,
        'wall_s': run['wall_s'], 'real_time_factor': summary.get('real_time_factor'),
        'interval_s': run.get('interval_s'), 'samples': len(run['samples']),
        'processes': procs, 'foreign_children': run.get('foreign_children', 0)}
    flight = flight_of(run['samples'])
    report['flight_wall_s'] = flight[1] - flight[0] if flight else None
    report['undersampled'] = sorted(label for label, p in procs.items()
                                    if 'growth_pct' not in p
                                    or (label == 'auv-mission' and 'rss_mid' not in p))
    mon = procs.get('auv-mission', {})
    if 'rss_first' in mon and 'rss_mid' in mon:
        # held from the middle tenth: the first half holds a bounded warm-up (module doc)
        a, b = round(mon['t_mid'] / dt), round(mon['t_last'] / dt)
        budget = monitor_budget(len(mission.names), round(dt * 1e9), a, b)
        growth_mid = mon['rss_last'] - mon['rss_mid']
        first = round(mon['t_first'] / dt)
        report['monitor'] = {**budget, 'rss_growth_bytes': growth_mid,
                             'rss_bytes_per_step': growth_mid / max(1, b - a),
                             'step_first': first,
                             'rss_growth_from_first_bytes': mon['rss_last'] - mon['rss_first'],
                             'rss_bytes_per_step_from_first':
                                 (mon['rss_last'] - mon['rss_first']) / max(1, b - first)}
    if bag is not None and (bag / 'metadata.yaml').exists():
        # the clock's own word on the last step; with --until it runs one step past the time
        # the summary reports
        report['end_step'] = end_step = end_step_of(bag) or end_step
        report['messages'], report['last_step'] = message_check(bag, mission, end_step)
        report['messages_lost'] = lost_messages(report['messages'])
    report['targets'] = targets(report)
    return report


def targets(report: dict) -> list[dict]:
    """Each target with its value and whether it holds (module doc)."""
    ends = ('completed', 'partial') if report.get('until') is not None else ('completed',)
    out = [{'what': 'the mission ran to its end', 'ok': report['outcome'] in ends,
            'value': report['outcome']}]
    procs = report['processes']
    for label, p in procs.items():
        if p['entry_point'] not in FLAT:
            continue
        ok = 'growth_pct' in p and p['growth_pct'] < GROWTH_LIMIT_PCT
        out.append({'what': f'{label}: RSS growth < {GROWTH_LIMIT_PCT:g} %', 'ok': ok,
                    'value': p.get('growth_pct')})
    seen = {p['entry_point'] for p in procs.values()}
    vehicle = ('auv-vehicle',) if 'auv-vehicle' in seen else \
        ('auv-sim', 'auv-controller', 'auv-formation')
    for exe in (*vehicle, 'auv-comms', 'auv-record'):
        if exe not in seen:                 # a process never sampled cannot pass
            out.append({'what': f'{exe}: sampled', 'ok': False, 'value': None})
    mon: dict = report.get('monitor') or {}
    out.append({'what': 'auv-mission (monitor): RSS growth over the second half <= its '
                        'stated per-step storage',
                'ok': bool(mon) and mon['rss_growth_bytes'] <= mon['allowance_bytes'],
                'value': mon['rss_growth_bytes'] if mon else None,
                'limit': mon['allowance_bytes'] if mon else None})
    out.append({'what': 'messages lost by the recorder', 'ok': report.get('messages_lost') == 0,
                'value': report.get('messages_lost')})
    return out


def sampling_hint(report: dict) -> str | None:
    """Why some processes have no growth figure and what to change, or None when all have.

    A window is a tenth of the flight; a flight shorter than ten sampling intervals leaves
    windows without a sample (the tiny mission flies in about a second of wall time)."""
    missing = report.get('undersampled') or []
    if not missing:
        return None
    wall, every = report.get('flight_wall_s'), report.get('interval_s')
    if wall is None:
        return (f'no growth figure for {", ".join(missing)}: the clock process was sampled '
                f'fewer than twice, so the flight has no bounds; fly longer (--slow) or '
                f'sample faster (--interval)')
    return (f'no growth figure for {", ".join(missing)}: the flight took {wall:.2f} s of wall '
            f'time, so a tenth of it is {wall / 10:.3f} s against a sampling interval of '
            f'{every:g} s; fly longer (--slow) or sample faster (--interval '
            f'{max(0.001, wall / 50):.3g} gives about five samples a window)')


def _mib(x: float | None) -> str:
    return '-' if x is None else f'{x / 2**20:.1f}'


def markdown(report: dict) -> str:
    """The report: RSS per process [MiB], its growth, the monitor's budget, messages, targets."""
    r = report
    rows = [f'`auv-bench soak`: {r["mission"]}, {r["vehicles"]} vehicles, '
            f'{r["sim_time_s"]:.0f} s simulated ({r["end_step"]} steps) in {r["wall_s"]:.0f} s '
            f'wall, {r["outcome"]}; RSS sampled every {r["interval_s"]:g} s '
            f'({r["samples"]} samples)', '',
            '| process | RSS first tenth MiB | RSS last tenth MiB | growth | samples | target |',
            '|---|---:|---:|---:|---:|---|']
    for label, p in r['processes'].items():
        target = ('< 10 %' if p['entry_point'] in FLAT else
                  'budget per step' if label == 'auv-mission' else '-')
        g = p.get('growth_pct')
        rows.append(f'| {label} | {_mib(p.get("rss_first"))} | {_mib(p.get("rss_last"))} | '
                    f'{"-" if g is None else f"{g:+.1f} %"} | '
                    f'{p["samples_first"]}+{p["samples_last"]} | {target} |')
    mon = r.get('monitor')
    if mon:
        rows += ['', f'Monitor (in auv-mission): its per-step storage for {mon["vehicles"]} '
                 f'vehicles is {mon["bytes_per_step"]} B per step, so between steps '
                 f'{mon["step_a"]} and {mon["step_b"]} it may grow '
                 f'{mon["allowance_bytes"] / 1024:.0f} kB (one chunk per table of slack); '
                 f'the same fill in a fresh interpreter adds {mon["fill_rss_bytes"] / 1024:.0f}'
                 f' kB of RSS ({mon["python_bytes"] / 1024:.0f} kB traced). The auv-mission '
                 f'process grew {mon["rss_growth_bytes"] / 1024:.0f} kB between the middle and '
                 f'the last tenth, {mon["rss_bytes_per_step"]:.0f} B per step; from the first '
                 f'tenth (step {mon["step_first"]}, warm-up included), '
                 f'{mon["rss_growth_from_first_bytes"] / 1024:.0f} kB, '
                 f'{mon["rss_bytes_per_step_from_first"]:.0f} B per step.']
    if 'messages' in r:
        rows += ['', '| topic | expected | in the bag | stamps | missing | twice | extra |',
                 '|---|---:|---:|---:|---:|---:|---:|']
        for topic, c in r['messages'].items():
            unit = ' verdicts' if c.get('unit') == 'verdicts' else ''
            rows.append(f'| {topic} | {c["expected"]}{unit} | {c["recorded"]} | {c["stamps"]} | '
                        f'{c["missing"]} | {c["duplicates"]} | {c["extra"]} |')
        rows.append(f'\nMessages lost by the recorder: {r["messages_lost"]}.')
    hint = sampling_hint(r)
    if hint:
        rows += ['', f'Too few samples: {hint}.']
    rows.append('')
    for t in r['targets']:
        v = t['value']
        shown = f'{v:.1f}' if isinstance(v, float) else str(v)
        limit = f' (budget {t["limit"]:.0f})' if t.get('limit') is not None else ''
        rows.append(f'- [{"x" if t["ok"] else " "}] {t["what"]}: {shown}{limit}')
    return '\n'.join(rows)


def main(argv: list[str] | None = None) -> int:
    """Fly the soak and report; exit status 0 if every target holds, else 1 (or a failed run)."""
    ap = argparse.ArgumentParser(prog='auv-bench soak', description=__doc__.split('\n\n')[0])
    ap.add_argument('--mission', default='paper-rich-same-source',
                    help='shipped mission name or mission file to derive the soak from')
    ap.add_argument('--slow', type=float, default=3.5,
                    help='speed divisor and max_time factor (default 3.5; 1: the mission as is)')
    ap.add_argument('--interval', type=float, default=0.25,
                    help='RSS sampling period, wall s (default 0.25: the default soak flies in '
                         'about 45 s, some 16 samples a tenth)')
    ap.add_argument('--until', type=float, help='stop after this many simulated seconds')
    ap.add_argument('--timeout', type=float, default=1800.0, help='wall-clock limit, s')
    ap.add_argument('--json', action='store_true', help='print one JSON object')
    ap.add_argument('--out', type=Path, default=None,
                    help='write soak.{json,md} here and keep the bag (default: a temporary '
                         'folder, removed)')
    args = ap.parse_args(argv)
    if not args.slow >= 1.0 or not args.interval > 0:
        ap.error('--slow must be >= 1 and --interval > 0')
    keep = args.out is not None
    if keep:
        args.out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix='bench-soak-', dir=args.out if keep else None))
    try:
        path = soak_mission(args.mission, work, slow=args.slow)
        mission = load_mission(path)
        bag = work / 'bag'
        print(f'[bench soak] {mission.name}: formation speed {mission.formation.speed:g} m/s, '
              f'max_time {mission.timing.max_time:g} s; flying (bag {bag})', file=sys.stderr,
              flush=True)
        run = fly(path, bag, interval=args.interval, timeout=args.timeout, until=args.until)
        run['interval_s'] = args.interval
        if run['returncode'] not in (0, 3) and not run['summary']:
            print(f'auv-bench soak: auv-mission exited {run["returncode"]}: '
                  f'{run["stderr_tail"].strip()}', file=sys.stderr)
            return 1
        print('[bench soak] reading the bag', file=sys.stderr, flush=True)
        report = analyse(run, mission, bag, until=args.until)
        hint = sampling_hint(report)
        if hint:
            print(f'auv-bench soak: {hint}', file=sys.stderr, flush=True)
    finally:
        if not keep:
            shutil.rmtree(work, ignore_errors=True)
    return bench_report.finish(report, markdown(report), name='soak',
                               out=args.out if keep else None, as_json=args.json)


if __name__ == '__main__':
    sys.exit(main())

