"""Measures the live view beside a mission: what auv-foxglove relays and thins, what a client
subscribed to every channel receives, the bridge's CPU, and the mission's real-time factor.

    python -m auv_bench.measure_live MISSION [--realtime] [--until S] [--no-bridge]
                                     [--max-rate HZ] [--exclude REGEX]

Starts ``auv-scene`` and ``auv-foxglove --use-sim-time --static-tf frames.yaml
--tf-from-odometry`` (port 0; auv_viz's ``foxglove/frames.yaml``, as the launcher hands it) in
a free ROS domain, connects a Foxglove WebSocket client that subscribes to every channel it is
offered, flies ``auv-mission MISSION --bag`` in that domain, and prints one JSON object.
``--no-bridge`` flies the same mission with the scene only, for the real-time factor without
the live view.

(It was ``auv_viz/foxglove/measure_live.py``: it reads missions and finds them by name, which
auv_viz may not import, so it lives with the other benchmarks.)
"""

from __future__ import annotations

import argparse
import json
import re
import struct
import tempfile
import threading
import time
from pathlib import Path

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect
from websockets.typing import Subprotocol

from auv_common.dds import dds_defaults
from auv_common.domain import allocate
from auv_common.process import Supervisor
from auv_planner.mission import load_mission


class Counter(threading.Thread):
    """A client on the bridge that subscribes to every advertised channel and counts frames."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.port, self.bytes = port, 0
        self.frames: dict[str, int] = {}
        self.stop = threading.Event()

    def run(self) -> None:
        """Subscribe to each channel as it is advertised; count frames until ``stop`` is set."""
        protocols = [Subprotocol('foxglove.sdk.v1')]
        with connect(f'ws://127.0.0.1:{self.port}', subprotocols=protocols) as ws:
            topics: dict[int, str] = {}
            while not self.stop.is_set():
                try:
                    msg = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                except ConnectionClosed:
                    return
                if isinstance(msg, str):
                    op = json.loads(msg)
                    if op['op'] == 'advertise':
                        subs = []
                        for c in op['channels']:
                            topics[c['id']] = c['topic']
                            subs.append({'id': c['id'], 'channelId': c['id']})
                        ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))
                elif msg[0] == 1:
                    sub = struct.unpack_from('<I', msg, 1)[0]
                    topic = topics.get(sub, '?')
                    self.frames[topic] = self.frames.get(topic, 0) + 1
                    self.bytes += len(msg)


def scene_args(mission: Path) -> list[str]:
    """The ``--ros-args`` that give ``auv-scene`` the mission's fleet, offsets (m) and goal."""
    m = load_mission(mission)
    offsets = [float(x) for v in m.vehicles for x in v.offset]
    return ['--ros-args', '-p', f'vehicles:={m.names}', '-p', f'offsets:={offsets}',
            '-p', f'goal:={[float(x) for x in m.goal_of(0)]}',
            '-p', f'safety_distance:={float(m.scenario.safety_distance)}']


def measure(mission: str, *, realtime: bool, until: float | None, bridge: bool,
            max_rate: float, exclude: str = '') -> dict:
    """Fly the shipped mission named ``mission`` in a ROS domain of its own; the JSON record.

    ``until`` is in sim seconds, ``max_rate`` in Hz (the bridge's per-channel cap); see
    :func:`fly` for the fields.
    """
    from auv_bringup.catalog import find_mission

    path = find_mission(mission)
    with allocate() as lease:
        return fly(path, mission, lease.id, realtime=realtime, until=until, bridge=bridge,
                   max_rate=max_rate, exclude=exclude)


def fly(path: Path, mission: str, domain: int, *, realtime: bool, until: float | None,
        bridge: bool, max_rate: float, exclude: str) -> dict:
    """Fly the mission file ``path`` in ``domain`` beside the scene (and the bridge).

    Returns
    -------
    dict
        The mission's sim and wall seconds and real-time factor, and with the bridge its
        counts (heard, relayed, thinned, what the client received), rates per wall second of
        the flight and CPU seconds.
    """
    from auv_bringup.graph import frames_file

    env = {'ROS_DOMAIN_ID': str(domain)}          # the Supervisor adds the DDS settings
    with tempfile.TemporaryDirectory() as tmp:
        sup = Supervisor(Path(tmp) / 'logs', env=env)
        try:
            sup.start('scene', 'auv-scene', scene_args(path))
            counter = None
            if bridge:
                fox = sup.start('foxglove', 'auv-foxglove', [
                    '--port', '0', '--use-sim-time', '--static-tf', str(frames_file()),
                    '--tf-from-odometry', '--max-rate', str(max_rate),
                    *(['--exclude', exclude] if exclude else [])])
                port = None
                while port is None:
                    found = re.search(r'serving ws://127\.0\.0\.1:(\d+)', fox.log())
                    port = int(found.group(1)) if found else None
                    if fox.returncode is not None:
                        raise RuntimeError(fox.log())
                    time.sleep(0.05)
                counter = Counter(port)
                counter.start()
            args = [str(path), '--domain', str(domain), '--json', '--bag',
                    str(Path(tmp) / 'bag')]
            args += ['--realtime'] if realtime else []
            args += ['--until', str(until)] if until else []
            t0 = time.monotonic()
            fly = sup.start('mission', 'auv-mission', args)
            fly.proc.wait()
            wall = time.monotonic() - t0
            summary = json.loads(fly.log().strip().splitlines()[-1])
            flight = summary['sim_time_s'] / summary['real_time_factor']
            out = {'mission': mission, 'realtime': realtime, 'bridge': bridge,
                   'max_rate': max_rate, 'exclude': exclude, 'sim_s': summary['sim_time_s'],
                   'wall_s': round(wall, 1), 'flight_wall_s': round(flight, 1),
                   'real_time_factor': round(summary['real_time_factor'], 2),
                   'completed': summary['completed'], 'outcome': summary['outcome']}
        finally:
            sup.stop()
        if bridge:
            line = next(ln for ln in sup.child('foxglove').log().splitlines()
                        if ln.startswith('auv-foxglove:') and 'heard' in ln)
            n = [int(x) for x in re.findall(r'(\d+) (?:messages heard|relayed|thinned|'
                                            r'unwatched|replayed)', line)]
            most = re.search(r'\(most: ([^)]*)\)', line)
            cpu = float(found_in(r'CPU ([\d.]+) s', line))
            bridge_wall = float(found_in(r'channels in ([\d.]+) s', line))
            assert counter is not None
            counter.stop.set()
            got = sum(counter.frames.values())
            out |= {'heard': n[0], 'relayed': n[1], 'thinned': n[2], 'unwatched': n[3],
                    'replayed': n[4], 'client_received': got,
                    'lost_to_client': n[1] + n[4] - got,
                    'client_bytes': counter.bytes,
                    # rates over the flight (sim time / real-time factor), not the start-up
                    'relayed_per_s': round(n[1] / flight, 1),
                    'heard_per_s': round(n[0] / flight, 1),
                    'thinned_per_s': round(n[2] / flight, 1),
                    'bridge_cpu_s': cpu, 'bridge_wall_s': bridge_wall,
                    'bridge_cpu_percent_of_flight': round(100 * cpu / flight),
                    'most_thinned': most.group(1) if most else '',
                    'busiest': sorted(counter.frames.items(), key=lambda kv: -kv[1])[:4]}
    return out


def found_in(pattern: str, line: str) -> str:
    """The first group of ``pattern`` in the bridge's summary line."""
    found = re.search(pattern, line)
    if found is None:
        raise RuntimeError(f'no {pattern!r} in the bridge\'s summary: {line}')
    return found.group(1)


def main(argv: list[str] | None = None) -> int:
    """``python -m auv_bench.measure_live MISSION ...``: print one JSON object; exit 0."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('mission')
    ap.add_argument('--realtime', action='store_true')
    ap.add_argument('--until', type=float)
    ap.add_argument('--no-bridge', action='store_true')
    ap.add_argument('--max-rate', type=float, default=30.0)
    ap.add_argument('--exclude', default='', help="the bridge's --exclude")
    opts = ap.parse_args(argv)
    dds_defaults()
    print(json.dumps(measure(opts.mission, realtime=opts.realtime, until=opts.until,
                             bridge=not opts.no_bridge, max_rate=opts.max_rate,
                             exclude=opts.exclude)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
