"""Truth and belief: who may read the simulator's truth, and what a recorded flight shows of it.

1. In the sources: only the modules ARCHITECTURE.md's truth-readers list names mention the
   truth topic (a planted reader elsewhere is caught).
2. In a running graph (one short acoustic flight, recorded): the nodes subscribed to the
   truth are the listed ones; the truth and the belief carry the same bytes while navigation
   is the truth; both are on /tf under names nobody mistakes; every delivered record's travel
   time is airtime + true distance / sound speed, to the nanosecond.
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
from rostools import bag_messages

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

MISSION = 'paper-moderate-same-source-acoustic'
UNTIL = 25.0
STATE_BYTES, BITRATE, SOUND_SPEED = 24, 1200.0, 1500.0


@pytest.fixture(scope='module')
def flight(tmp_path_factory):
    bag = tmp_path_factory.mktemp('truth') / 'bag'
    out = subprocess.run([str(BIN / 'auv-mission'), MISSION, '--until', str(UNTIL), '--bag',
                          str(bag), '--json'], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout), bag



@pytest.fixture(scope='module')
def recorded(flight):
    return bag_messages(flight[1])


@pytest.mark.ros
def test_the_running_graph_reads_the_truth_only_where_listed(flight):
    from auv_bringup.monitor_node import NAME

    summary, _ = flight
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
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    children = {t.child_frame_id for data in recorded['/tf'][:200]
                for t in store.deserialize_cdr(data, 'tf2_msgs/msg/TFMessage').transforms}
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
    assert checked >= 3 * 2 * int(UNTIL / 3.0) - 6
