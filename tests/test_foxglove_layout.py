"""The shipped Foxglove layouts against real recordings: each parses, is what make_layouts.py
writes, and names only topics a recording of its fleet contains; every plotted series resolves
to a number there, the 3D panel's frames are in the recorded frame tree, and through that tree
depth is drawn downward.

The recording is the first seconds of a mission (``auv-mission --until``) of the layout's fleet
with ``auv-scene`` and ``auv-record --static-tf frames.yaml --tf-from-odometry`` beside it in
the test's ROS domain, as the launcher will start them; read back with rosbags."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from auv_planner.mission import Mission, load_mission

ROOT = Path(__file__).resolve().parents[1]
FOXGLOVE = ROOT / 'ros2_ws' / 'src' / 'auv_viz' / 'foxglove'
DATA = Path(__file__).parent / 'data'
TS = get_typestore(Stores.ROS2_JAZZY)
#: Simulated seconds flown: past the first ``/comms/stats`` (1 s), so ``/scene/links`` is there,
#: and the scene's first periods.
UNTIL = 3.0
#: Layout file, the mission whose recording it is checked against (a small fleet of the
#: layout's size: the layout depends on the vehicles' names alone).
CASES = [('fleet-2.json', DATA / 'layout-fleet-2.yaml'),
         ('fleet-3.json', DATA / 'layout-fleet-3.yaml')]


def load_generator():
    spec = importlib.util.spec_from_file_location('make_layouts', FOXGLOVE / 'make_layouts.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def panels(layout: dict, kind: str) -> list[dict]:
    return [c for pid, c in layout['configById'].items() if pid.startswith(f'{kind}!')]


def series(layout: dict) -> list[str]:
    return [p['value'] for plot in panels(layout, 'Plot') for p in plot['paths']]


def topic_of(path: str) -> str:
    return path.split('.', 1)[0]


def named_topics(layout: dict) -> set[str]:
    topics = {topic_of(v) for v in series(layout)}
    for scene in panels(layout, '3D'):
        topics |= set(scene['topics'])
    return topics


def resolve(message, path: str) -> float:
    """The number a message path (``/topic.field[i].field``) names in ``message``."""
    value = message
    for name, index in re.findall(r'\.(\w+)(?:\[(\d+)\])?', path[len(topic_of(path)):]):
        value = getattr(value, name)
        if index:
            value = value[int(index)]
    return float(value)


@pytest.mark.parametrize('name, mission', CASES)
def test_a_layout_parses_and_is_what_the_generator_writes(name, mission):
    layout = json.loads((FOXGLOVE / name).read_text())
    names = tuple(load_mission(mission).names)
    assert (FOXGLOVE / name).read_text() == load_generator().text(names)
    ids = set(layout['configById'])
    placed = set(re.findall(r'"(\w+![\w-]+)"', json.dumps(layout['layout'])))
    for tabs in panels(layout, 'Tab'):
        placed |= set(re.findall(r'"(\w+![\w-]+)"', json.dumps(tabs['tabs'])))
    assert placed == ids                                        # every panel shown, once
    (scene,) = panels(layout, '3D')
    assert scene['fixedFrame'] == 'map'
    assert scene['followTf'] == f'{names[0]}/ground_truth/base_link_frd'
    assert scene['topics']['/scene']['visible']
    errors = [v for v in series(layout) if '/control/error' in v]
    assert len(errors) == 3 * len(names)                        # x, y, z of every vehicle


def scene_parameters(m: Mission) -> list[str]:
    """auv-scene's parameters for a mission (what the launcher will pass)."""
    offsets = [float(x) for v in m.vehicles for x in v.offset]
    return ['--ros-args', '-p', f'vehicles:={m.names}', '-p', f'offsets:={offsets}',
            '-p', f'goal:={[float(x) for x in m.goal_of(0)]}',
            '-p', f'safety_distance:={float(m.scenario.safety_distance)}']


def record(processes, tmp_path: Path, mission: Path, until: float) -> Path:
    """A recording of ``mission`` with the scene and the frames, flown ``until`` simulated
    seconds."""
    bag = tmp_path / 'bag'
    rec = processes.start('auv-record', '--output', str(bag), '--use-sim-time',
                          '--static-tf', str(FOXGLOVE / 'frames.yaml'), '--tf-from-odometry',
                          '--exclude', '^/(rosout|parameter_events)$', label='recorder')
    processes.start('auv-scene', *scene_parameters(load_mission(mission)), label='scene')
    deadline = time.monotonic() + 30.0
    while 'recording /scene ' not in processes.log('recorder'):  # it hears the scene node
        assert rec.poll() is None and time.monotonic() < deadline, processes.log('recorder')
        time.sleep(0.05)
    # every vehicle in one process: the subject is what is recorded, not the process layout
    fly = processes.start('auv-mission', str(mission), '--domain', os.environ['ROS_DOMAIN_ID'],
                          '--json', '--until', str(until), '--vehicles-per-process',
                          str(len(load_mission(mission).names)), label='mission')
    assert fly.wait(240) == 0, processes.log('mission')[-3000:]
    processes.supervisor.stop_child(processes.supervisor.child('recorder'))
    assert rec.wait(30) == 130, processes.log('recorder')     # stopped by SIGINT, as asked
    return bag


def read(bag: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with Reader(bag) as reader:
        for c, _, raw in reader.messages():
            out.setdefault(c.topic, []).append(TS.deserialize_cdr(raw, c.msgtype))
    return out


@pytest.mark.ros
@pytest.mark.parametrize('name, mission', CASES)
def test_a_recording_has_everything_the_layout_names(processes, tmp_path, name, mission):
    layout = json.loads((FOXGLOVE / name).read_text())
    messages = read(record(processes, tmp_path, mission, UNTIL))

    missing = named_topics(layout) - set(messages)
    assert not missing, f'{name} names topics the recording lacks: {sorted(missing)}'
    for path in series(layout):                                 # each plots numbers
        values = [resolve(m, path) for m in messages[topic_of(path)]]
        assert any(math.isfinite(v) for v in values), path

    # the 3D panel's frames: map (fixed) -> map_ned (/tf_static) -> the leader (/tf)
    (scene,) = panels(layout, '3D')
    (static,) = [t for m in messages['/tf_static'] for t in m.transforms]
    assert (static.header.frame_id, static.child_frame_id) == (scene['fixedFrame'], 'map_ned')
    bodies = {t.child_frame_id for m in messages['/tf'] for t in m.transforms
              if t.header.frame_id == 'map_ned'}
    assert scene['followTf'] in bodies

    # the hulls hang on the vehicles' true frames (the scene draws the truth), everything else
    # on map_ned; what each vehicle believes has its own frame beside it
    markers = [mk for m in messages['/scene'] for mk in m.markers if mk.ns]
    hulls = {mk.header.frame_id for mk in markers if mk.ns == 'hulls'}
    assert hulls == {b for b in bodies if '/ground_truth/' in b}
    assert {b.replace('/ground_truth/', '/') for b in hulls} <= bodies
    assert all(mk.frame_locked for mk in markers if mk.ns == 'hulls')
    assert {mk.header.frame_id for mk in markers if mk.ns not in ('hulls', 'labels')} == {
        'map_ned'}

    # right side up: a goal slot at depth z (map_ned, down) is at height -z in map (up)
    q = static.transform.rotation
    rotation = quaternion_matrix(q.x, q.y, q.z, q.w)
    slot = next(mk for mk in markers if mk.ns == 'goal_slots')
    p = np.array([slot.pose.position.x, slot.pose.position.y, slot.pose.position.z])
    assert p[2] > 0                                             # the goals are below 0
    up = rotation @ p
    assert up[2] == pytest.approx(-p[2]) and (up[0], up[1]) == pytest.approx((p[1], p[0]))


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
