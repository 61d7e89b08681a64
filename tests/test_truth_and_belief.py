"""Truth and belief: who may read the simulator's truth, and what a recorded flight shows of it.

1. In the sources: only the modules ARCHITECTURE.md's truth-readers list names mention the
   truth topic (a planted reader elsewhere is caught).
2. In a running graph (one short acoustic flight, recorded: the shipped wide-area mission,
   whose vehicles start 600 m and more apart, the followers 850 m, beyond the modem's
   ``critical_range`` of 500 m): the nodes subscribed to the truth are the listed ones; the
   truth and the belief carry the same bytes while navigation is the truth; both are on /tf
   under names nobody mistakes; every delivered record's travel time is airtime + true
   distance / sound speed, to the nanosecond; and the channel's range loss, from the true
   distances, fires from the first TDMA cycle on: a packet is lost with a probability growing
   from 0 at 500 m to 1 at ``max_range`` (1000 m), so ``/comms/stats`` (the channel node's
   counts per directed link since start-up) shows range drops, more on the far links, and the
   run ends as ``--until`` documents it: outcome ``partial``, exit 0.
"""

from __future__ import annotations

import json
import math
import re
import struct
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rostools import bag_messages

from auv_bringup.catalog import find_mission
from auv_planner.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'ros2_ws' / 'src'
BIN = Path(sys.executable).parent
#: What marks a module as a reader of the truth.
TRUTH_MARKS = re.compile(r'ground_truth|TRUTH_TOPIC|is_truth_topic')
#: Modules that name the truth without reading it: the names' one definition.
DEFINES = {'auv_common.frames'}


def truth_readers() -> set[str]:
    """Module or package names of ARCHITECTURE.md's truth-readers list."""
    text = (ROOT / 'ARCHITECTURE.md').read_text()
    block = text.split('<!-- truth-readers: the test parses this list -->', 1)[1]
    block = block.split('\n\n', 1)[0]
    return set(re.findall(r'`(auv_[a-z_.]+)`', block))


def module_of(path: Path) -> str:
    """``auv_sim.clock_node`` for ros2_ws/src/auv_sim/auv_sim/clock_node.py."""
    rel = path.relative_to(SRC).with_suffix('')
    return '.'.join(rel.parts[1:])


def offenders(sources: dict[str, str], allowed: set[str]) -> list[str]:
    """Modules among ``sources`` (module name -> text) that mention the truth and are neither
    listed nor in a listed package, nor the names' definition."""
    return sorted(mod for mod, text in sources.items()
                  if mod not in DEFINES and TRUTH_MARKS.search(text)
                  and not any(mod == a or mod.startswith(a + '.') for a in allowed))


def installed_sources() -> dict[str, str]:
    """Every installed .py file of every package, by module (tests excluded: they read what
    they check)."""
    return {module_of(f): f.read_text(errors='replace')
            for pkg in sorted(SRC.glob('auv_*')) for f in (pkg / pkg.name).rglob('*.py')}


def test_only_the_listed_modules_read_the_truth():
    allowed = truth_readers()
    assert {'auv_sim.sim_node', 'auv_sim.clock_node', 'auv_formation.comms_node'} <= allowed
    assert not any(a.startswith(('auv_control', 'auv_formation.formation_node',
                                 'auv_formation.agent')) for a in allowed)
    assert offenders(installed_sources(), allowed) == []


def test_a_planted_reader_of_the_truth_is_caught():
    sources = installed_sources()
    sources['auv_control.planted'] = "TOPIC = '/auv0/ground_truth/odom'\n"
    sources['auv_formation.formation_node'] += '\nfrom auv_common.frames import TRUTH_TOPIC\n'
    assert offenders(sources, truth_readers()) == ['auv_control.planted',
                                                    'auv_formation.formation_node']


# ---------------------------------------------------------------------------- one flight

MISSION = 'wide-area-acoustic'
UNTIL = 30.0
STATE_BYTES, BITRATE, SOUND_SPEED = 24, 1200.0, 1500.0
TYPES = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='module')
def flight(tmp_path_factory):
    """``auv-mission wide-area-acoustic --until 30 --bag DIR --json``, once, the three vehicles
    in one process (the subject is the channel and who reads the truth, not the process
    layout): the summary, the recording and the exit code."""
    bag = tmp_path_factory.mktemp('truth') / 'bag'
    out = subprocess.run([str(BIN / 'auv-mission'), MISSION, '--until', f'{UNTIL:g}', '--bag',
                          str(bag), '--json', '--vehicles-per-process', '3'],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip(), out.stderr[-3000:]
    return json.loads(out.stdout), bag, out.returncode


@pytest.fixture(scope='module')
def recorded(flight):
    return bag_messages(flight[1])


@pytest.mark.ros
def test_the_running_graph_reads_the_truth_only_where_listed(flight):
    from auv_bringup.monitor_node import NAME

    summary = flight[0]
    readers = set(summary['truth_readers'])
    assert {'/clock', '/comms', '/recorder', f'/{NAME}'} == readers, readers
    assert not any(r.endswith(('/controller', '/formation')) for r in readers)


@pytest.mark.ros
def test_truth_and_belief_carry_the_same_bytes_while_navigation_is_the_truth(flight, recorded):
    names = [v['name'] for v in flight[0]['vehicles']]
    assert len(names) == 3
    for n in names:
        truth, belief = recorded[f'/{n}/ground_truth/odom'], recorded[f'/{n}/odom']
        assert len(truth) == round(UNTIL / 0.1) + 1 and truth == belief, n


@pytest.mark.ros
def test_both_frames_are_on_tf_under_names_nobody_mistakes(flight, recorded):
    children = {t.child_frame_id for data in recorded['/tf'][:200]
                for t in TYPES.deserialize_cdr(data, 'tf2_msgs/msg/TFMessage').transforms}
    for v in flight[0]['vehicles']:
        n = v['name']
        assert {f'{n}/base_link_frd', f'{n}/ground_truth/base_link_frd'} <= children, children


def truth_positions(recorded, names) -> dict[int, np.ndarray]:
    """step -> (V, 3) true positions, read from the recording's truth."""
    from auv_common import cdr

    by_step: dict[int, list] = defaultdict(lambda: [None] * len(names))
    for i, n in enumerate(names):
        for data in recorded[f'/{n}/ground_truth/odom']:
            t_ns, (x, y, z, _) = cdr.odometry_pose(data)
            by_step[round(t_ns / 1e8)][i] = (x, y, z)
    return {k: np.array(v) for k, v in by_step.items() if all(p is not None for p in v)}


@pytest.mark.ros
def test_every_delivered_record_carries_the_exact_travel_time_of_the_truth(flight, recorded):
    names = [v['name'] for v in flight[0]['vehicles']]
    truth = truth_positions(recorded, names)
    record = struct.Struct('<BBIIQBB')
    checked = 0
    for r, name in enumerate(names):
        for msg in recorded[f'/{name}/comms/rx']:
            (length,) = struct.unpack_from('<I', msg, 12)
            data = msg[16:16 + length]
            at = 4
            while at < len(data):
                verdict, sender, sent, due, travel, _, n = record.unpack_from(data, at)
                at += record.size + n
                if verdict != 0:
                    continue
                d = float(np.linalg.norm(truth[sent][sender] - truth[sent][r]))
                airtime = 8.0 * n / BITRATE
                assert n == STATE_BYTES
                assert travel == round((airtime + d / SOUND_SPEED) * 1e9), (name, sent)
                assert due == math.ceil((sent * 0.1 + airtime + d / SOUND_SPEED) / 0.1 - 1e-9) \
                    or due == sent + 2
                checked += 1
    # every frame sent (each vehicle once a 3 s cycle, to two neighbours) and not lost to
    # range, bar the last cycle's, still on its way
    lost = sum(int(v['range']) for v in last_stats(flight[1]).values())
    assert checked >= 3 * 2 * int(UNTIL / 3.0) - 6 - lost


def last_stats(bag) -> dict[str, dict[str, str]]:
    """The recording's last ``/comms/stats``, per directed link: {link name: {key: value}}."""
    last = None
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/comms/stats']
        for conn, _, raw in reader.messages(connections=conns):
            last = TYPES.deserialize_cdr(raw, conn.msgtype)
    assert last is not None, 'no /comms/stats in the recording'
    return {s.name: {kv.key: kv.value for kv in s.values} for s in last.status
            if '->' in s.name}


def test_the_wide_area_mission_starts_beyond_the_critical_range():
    m = load_mission(find_mission(MISSION))
    starts = np.array([v.start for v in m.vehicles])
    gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1)[np.triu_indices(3, 1)]
    assert m.comms.model.value == 'acoustic'
    assert m.comms.critical_range < gaps.min() and gaps.max() < m.comms.max_range


@pytest.mark.ros
def test_range_loss_fires_and_the_run_ends_as_until_says(flight):
    summary, bag, code = flight
    assert code == 0 and summary['outcome'] == 'partial', summary.get('reason')
    assert summary['sim_time_s'] == pytest.approx(UNTIL, abs=0.2)
    links = last_stats(bag)
    assert len(links) == 6                                      # three vehicles, both ways
    dropped = {name: int(v['range']) for name, v in links.items()}
    assert sum(dropped.values()) > 0, dropped
    # the followers, 850 m apart, lose more to range than the leader-follower links at 600 m
    far = dropped['comms: auv1 -> auv2'] + dropped['comms: auv2 -> auv1']
    near = dropped['comms: auv0 -> auv1'] + dropped['comms: auv1 -> auv0']
    assert far > near
    # every range drop is a packet that was sent and not delivered
    for name, v in links.items():
        assert int(v['sent']) >= int(v['delivered']) + int(v['range']), name
