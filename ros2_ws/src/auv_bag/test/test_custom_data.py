"""A recording's custom data (the planner's optimiser of a mission, say): in metadata.yaml, in
each MCAP file's records (read back with the mcap library and rosbags), printed by ``auv-bag
info``, carried by ``convert`` and ``recover``; a bag without it reads as before."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from auv_bag import BagWriter, QosDurability, TopicInfo, bag_info, make_qos
from auv_bag.convert import convert
from auv_bag.recover import recover
from auv_bag.writer import CUSTOM_DATA_RECORD, Split

OPTIMIZER = {'optimizer': 'i-gwo (auv_planner 0.1.0)'}
ODOM = 'nav_msgs/msg/Odometry'
DT = 100_000_000  # 0.1 s steps [ns]
LOCKSTEP = make_qos(durability=QosDurability.TRANSIENT_LOCAL, depth=100)


@pytest.fixture
def write_bag(odom):
    """``write_bag(path, n=20, custom=OPTIMIZER, **writer_options)``: n odometry messages."""
    def write(path: Path, n: int = 20, custom: dict | None = OPTIMIZER, **kwargs) -> Path:
        with BagWriter(path, custom_data=custom, **kwargs) as w:
            ch = w.add_topic(TopicInfo('/auv0/odom', ODOM, (LOCKSTEP,)))
            for k in range(n):
                w.write(ch, k * DT, odom(k))
        return path
    return write


@pytest.fixture
def auv_bag(monkeypatch, capfd):
    """``auv_bag(*args)``: ``auv-bag args`` in this process, as its console script runs it
    (``entrypoints.run_here``; test_bag_damage runs it as a process)."""
    from entrypoints import run_here

    def call(*args):
        return run_here('auv-bag', [str(a) for a in args], monkeypatch=monkeypatch, capfd=capfd)
    return call


def records(mcap: Path) -> dict[str, dict]:
    with open(mcap, 'rb') as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


def test_custom_data_is_in_metadata_yaml_and_every_files_records(tmp_path, write_bag):
    bag = write_bag(tmp_path / 'run', split=Split(max_duration_ns=5 * DT))
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['custom_data'] == OPTIMIZER
    files = sorted(bag.glob('*.mcap'))
    assert len(files) > 1
    for f in files:                      # each file of a split bag says it on its own
        recs = records(f)
        assert recs[CUSTOM_DATA_RECORD] == OPTIMIZER
        inner = yaml.safe_load(recs['rosbag2']['serialized_metadata'])
        assert inner['rosbag2_bagfile_information']['custom_data'] == OPTIMIZER
    with Reader(bag) as reader:          # an independent reader still reads the bag
        assert reader.message_count == 20
    assert bag_info(bag).custom_data == OPTIMIZER
    assert bag_info(files[0]).custom_data == OPTIMIZER   # a lone file, from its record


def test_auv_bag_info_prints_the_custom_data(tmp_path, write_bag, auv_bag):
    bag = write_bag(tmp_path / 'run')
    text = auv_bag('info', bag)
    assert text.returncode == 0, text.stderr
    lines = text.stdout.splitlines()
    at = lines.index('custom:')
    assert lines[at + 1] == '  optimizer: i-gwo (auv_planner 0.1.0)'
    assert lines[at + 2] == 'topics:'
    js = auv_bag('info', bag, '--json')
    assert js.returncode == 0, js.stderr
    assert json.loads(js.stdout)['custom_data'] == OPTIMIZER


def test_a_bag_without_custom_data_reads_as_before(tmp_path, write_bag, auv_bag):
    bag = write_bag(tmp_path / 'plain', custom=None)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['custom_data'] is None
    assert CUSTOM_DATA_RECORD not in records(next(bag.glob('*.mcap')))
    info = bag_info(bag)
    assert info.custom_data == {} and info.message_count == 20
    text = auv_bag('info', bag)
    assert text.returncode == 0 and 'custom:' not in text.stdout


def test_convert_and_recover_keep_the_custom_data(tmp_path, write_bag):
    bag = write_bag(tmp_path / 'run')
    other = write_bag(tmp_path / 'other', custom={'optimizer': 'ga (x 1)', 'site': 'tank'})
    merged = convert([bag, other], tmp_path / 'merged')
    # the first input's value for a key both hold, the others' keys beside it
    assert bag_info(merged.path).custom_data == {**OPTIMIZER, 'site': 'tank'}
    cut = tmp_path / 'cut'
    write_bag(cut, n=200)
    mcap = next(cut.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:-200])       # a recording killed before its summary
    recover(cut)
    assert bag_info(cut).custom_data == OPTIMIZER
    assert records(mcap)[CUSTOM_DATA_RECORD] == OPTIMIZER
