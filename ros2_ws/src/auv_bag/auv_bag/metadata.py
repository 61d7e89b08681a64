"""The rosbag2 bag folder: its topics and ``metadata.yaml`` (version 9, as Jazzy writes it).

The mapping follows ``rosbags.rosbag2.metadata.Metadata`` (the TypedDicts rosbags reads with);
QoS lists are dumped by rosbags (``dump_qos_v9``). ``files`` lists every MCAP file of a split
recording with its own start, duration and count; the top-level values cover them all.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml
from rosbags.rosbag2.metadata import FileInformation, Metadata, TopicWithMessageCount, dump_qos_v9

from auv_bag.qos import Qos, from_channel_text, to_channel_text

VERSION = 9
ROS_DISTRO = 'jazzy'
METADATA = 'metadata.yaml'


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic: name, type (``pkg/msg/Type``), offered QoS, RIHS01 type hash."""

    name: str
    type: str
    qos: tuple[Qos, ...] = ()
    type_hash: str = ''
    serialization_format: str = 'cdr'

    def channel_metadata(self) -> dict[str, str]:
        """The metadata of the topic's MCAP channel, as rosbag2 writes it."""
        return {'offered_qos_profiles': to_channel_text(self.qos),
                'topic_type_hash': self.type_hash}

    @classmethod
    def from_channel(cls, topic: str, msgtype: str, encoding: str,
                     metadata: Mapping[str, str]) -> TopicInfo:
        """The topic of an MCAP channel, its QoS and type hash read from the channel's metadata."""
        return cls(topic, msgtype, from_channel_text(metadata.get('offered_qos_profiles')),
                   metadata.get('topic_type_hash', ''), encoding)


@dataclass
class FileStats:
    """One MCAP file of a bag: its name in the folder, messages and log-time span [ns]."""

    path: str
    message_count: int = 0
    start_ns: int = 2**63 - 1
    end_ns: int = 0

    def add(self, log_time: int) -> None:
        """Count one message logged at ``log_time`` [ns], widening the file's span to it."""
        self.message_count += 1
        if log_time < self.start_ns:
            self.start_ns = log_time
        if log_time > self.end_ns:
            self.end_ns = log_time

    def span(self) -> tuple[int, int]:
        """(start, duration) [ns]; (0, 0) for a file without messages."""
        if not self.message_count:
            return 0, 0
        return self.start_ns, self.end_ns - self.start_ns


def bag_metadata(topics: Sequence[TopicInfo], counts: Mapping[str, int],
                 files: Sequence[FileStats], *,
                 custom_data: Mapping[str, str] | None = None) -> Metadata:
    """The ``rosbag2_bagfile_information`` mapping, with every key Jazzy writes."""
    spans = [f.span() for f in files if f.message_count]
    start = min((s for s, _ in spans), default=0)
    end = max((s + d for s, d in spans), default=0)
    entries: list[TopicWithMessageCount] = [
        {'topic_metadata': {'name': t.name, 'type': t.type,
                            'serialization_format': t.serialization_format,
                            'offered_qos_profiles': dump_qos_v9(list(t.qos)),
                            'type_description_hash': t.type_hash},
         'message_count': counts.get(t.name, 0)}
        for t in topics]
    infos: list[FileInformation] = [
        {'path': f.path, 'starting_time': {'nanoseconds_since_epoch': f.span()[0]},
         'duration': {'nanoseconds': f.span()[1]}, 'message_count': f.message_count}
        for f in files]
    return {
        'version': VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f.message_count for f in files),
        'topics_with_message_count': entries,
        # MCAP compresses chunks inside the file: rosbag2's file/message compression is off
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': infos,
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }


#: libyaml's emitter when PyYAML has it: the same text, a third of the time (a live recorder
#: rewrites metadata.yaml every 2 s, and the pure-Python dump was 145 ms of a trio's file).
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def metadata_text(meta: Metadata) -> str:
    """The ``metadata.yaml`` text of ``meta`` (under ``rosbag2_bagfile_information``)."""
    return yaml.dump({'rosbag2_bagfile_information': meta}, Dumper=_DUMPER, sort_keys=False)


def write_metadata(bag_dir: Path, meta: Metadata) -> Path:
    """Write ``bag_dir/metadata.yaml`` atomically (a temporary file, then a rename)."""
    path = Path(bag_dir) / METADATA
    tmp = path.with_name(f'.{METADATA}.tmp')
    tmp.write_text(metadata_text(meta))
    os.replace(tmp, path)
    return path


#: libyaml's safe loader where PyYAML has it: a long recording's metadata in a tenth of the time.
_SAFE_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def read_metadata(bag_dir: Path) -> dict | None:
    """The ``rosbag2_bagfile_information`` mapping, or None if missing or not a mapping (a
    damaged file is for rosbags' reader to explain; recovery only wants what it can keep)."""
    try:
        info = yaml.load((Path(bag_dir) / METADATA).read_text(),  # noqa: S506 (a safe loader)
                         Loader=_SAFE_LOADER)
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None
    info = info.get('rosbag2_bagfile_information') if isinstance(info, dict) else None
    return info if isinstance(info, dict) else None


def metadata_counts(bag_dir: Path) -> dict[str, int]:
    """Messages per topic as ``metadata.yaml`` counts them (a live recorder refreshes it, so
    this is its progress); empty if there is no readable metadata yet."""
    entries = (read_metadata(bag_dir) or {}).get('topics_with_message_count')
    try:
        return {e['topic_metadata']['name']: int(e['message_count']) for e in entries or ()}
    except (KeyError, TypeError, ValueError):
        return {}


def natural_key(name: str) -> list:
    """``x_2.mcap`` before ``x_10.mcap``."""
    return [int(p) if p.isdigit() else p for p in re.split(r'(\d+)', name)]


def listed_files(bag_dir: Path) -> list[Path]:
    """The MCAP files ``metadata.yaml`` lists (in order), else those in the folder."""
    info = read_metadata(bag_dir) or {}
    names = info.get('relative_file_paths')
    if isinstance(names, list) and names and all(isinstance(n, str) for n in names):
        return [Path(bag_dir) / Path(n).name for n in names]
    return sorted(Path(bag_dir).glob('*.mcap'), key=lambda p: natural_key(p.name))
