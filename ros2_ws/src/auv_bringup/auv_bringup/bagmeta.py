"""The rosbag2 metadata model: QoS profiles, topics and ``metadata.yaml`` (version 9, Jazzy).

QoS profiles are kept as rosbag2 writes them in version 9: policy names in lower case
(``reliable``, ``transient_local``, ``keep_last``), durations as ``{sec, nsec}`` with the
"infinite" duration stored as 2**63 - 1 ns. The same YAML list goes into ``metadata.yaml`` (as a
list) and into each MCAP channel's ``offered_qos_profiles`` metadata (as a string).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from auv_bringup.bagerrors import BagError

VERSION = 9
ROS_DISTRO = 'jazzy'
INFINITE_NS = 2**63 - 1
RELIABILITY = ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available')
DURABILITY = ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available')
HISTORY = ('system_default', 'keep_last', 'keep_all', 'unknown')
LIVELINESS = ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic', 'unknown',
              'best_available')


def _duration(ns: int) -> dict[str, int]:
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def _ns(d: Mapping) -> int:
    return int(d['sec']) * 1_000_000_000 + int(d['nsec'])


def _policy(value, names: tuple[str, ...], what: str) -> str:
    if isinstance(value, int):  # version 8 stored enum numbers
        if 0 <= value < len(names):
            return names[value]
    elif isinstance(value, str) and value.lower() in names:
        return value.lower()
    raise BagError(f'QoS {what}: unknown value {value!r} (expected one of {names})')


@dataclass(frozen=True)
class Qos:
    """One offered QoS profile (what a publisher offered; history/depth are often unknown)."""

    reliability: str = 'reliable'
    durability: str = 'volatile'
    history: str = 'unknown'
    depth: int = 0
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = 'automatic'
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self):
        _policy(self.reliability, RELIABILITY, 'reliability')
        _policy(self.durability, DURABILITY, 'durability')
        _policy(self.history, HISTORY, 'history')
        _policy(self.liveliness, LIVELINESS, 'liveliness')
        if self.depth < 0:
            raise BagError(f'QoS depth: {self.depth} < 0')

    def to_dict(self) -> dict:
        return {
            'history': self.history,
            'depth': self.depth,
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': _duration(self.deadline_ns),
            'lifespan': _duration(self.lifespan_ns),
            'liveliness': self.liveliness,
            'liveliness_lease_duration': _duration(self.liveliness_lease_duration_ns),
            'avoid_ros_namespace_conventions': self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> Qos:
        try:
            return cls(
                reliability=_policy(d['reliability'], RELIABILITY, 'reliability'),
                durability=_policy(d['durability'], DURABILITY, 'durability'),
                history=_policy(d['history'], HISTORY, 'history'),
                depth=int(d['depth']),
                deadline_ns=_ns(d['deadline']),
                lifespan_ns=_ns(d['lifespan']),
                liveliness=_policy(d['liveliness'], LIVELINESS, 'liveliness'),
                liveliness_lease_duration_ns=_ns(d['liveliness_lease_duration']),
                avoid_ros_namespace_conventions=bool(d['avoid_ros_namespace_conventions']),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise BagError(f'malformed QoS profile {dict(d)!r}: {exc!r}') from None


def qos_to_yaml(profiles: Iterable[Qos]) -> str:
    """The string stored in an MCAP channel's ``offered_qos_profiles`` metadata."""
    return yaml.safe_dump([q.to_dict() for q in profiles], sort_keys=False).strip()


def qos_from_yaml(text: str | list | None) -> tuple[Qos, ...]:
    """Parse ``offered_qos_profiles`` (a YAML string, or the list metadata.yaml holds)."""
    if not text:
        return ()
    items = yaml.safe_load(text) if isinstance(text, str) else text
    if not isinstance(items, list):
        raise BagError(f'offered_qos_profiles is not a list: {items!r}')
    return tuple(Qos.from_dict(d) for d in items)


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic: name, type (``pkg/msg/Type``), offered QoS, RIHS01 type hash."""

    name: str
    type: str
    qos_profiles: tuple[Qos, ...] = ()
    type_hash: str = ''
    serialization_format: str = 'cdr'

    def channel_metadata(self) -> dict[str, str]:
        return {'offered_qos_profiles': qos_to_yaml(self.qos_profiles),
                'topic_type_hash': self.type_hash}

    @classmethod
    def from_channel(cls, topic: str, msgtype: str, encoding: str,
                     metadata: Mapping[str, str]) -> TopicInfo:
        return cls(name=topic, type=msgtype,
                   qos_profiles=qos_from_yaml(metadata.get('offered_qos_profiles')),
                   type_hash=metadata.get('topic_type_hash', ''), serialization_format=encoding)


@dataclass(frozen=True)
class BagMetadata:
    """What ``metadata.yaml`` says: per-topic counts, time span, files."""

    topics: tuple[TopicInfo, ...]
    counts: Mapping[str, int]
    starting_time_ns: int
    duration_ns: int
    relative_file_paths: tuple[str, ...]
    storage_identifier: str = 'mcap'
    ros_distro: str = ROS_DISTRO
    custom_data: Mapping[str, str] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        return sum(self.counts.get(t.name, 0) for t in self.topics)

    def to_dict(self) -> dict:
        """The ``rosbag2_bagfile_information`` mapping, with every key Jazzy writes."""
        start = {'nanoseconds_since_epoch': self.starting_time_ns}
        duration = {'nanoseconds': self.duration_ns}
        return {
            'version': VERSION,
            'storage_identifier': self.storage_identifier,
            'duration': duration,
            'starting_time': start,
            'message_count': self.message_count,
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': t.name,
                    'type': t.type,
                    'serialization_format': t.serialization_format,
                    'offered_qos_profiles': [q.to_dict() for q in t.qos_profiles],
                    'type_description_hash': t.type_hash,
                 },
                 'message_count': self.counts.get(t.name, 0)}
                for t in self.topics
            ],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': list(self.relative_file_paths),
            'files': [{'path': p, 'starting_time': start, 'duration': duration,
                       'message_count': self.message_count} for p in self.relative_file_paths],
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': self.ros_distro,
        }

    def to_yaml(self) -> str:
        return yaml.safe_dump({'rosbag2_bagfile_information': self.to_dict()}, sort_keys=False)


def write_metadata(bag_dir: Path, meta: BagMetadata) -> Path:
    """Write ``bag_dir/metadata.yaml`` atomically (write a temporary file, then rename)."""
    path = Path(bag_dir) / 'metadata.yaml'
    tmp = path.with_name('.metadata.yaml.tmp')
    tmp.write_text(meta.to_yaml())
    os.replace(tmp, path)
    return path


def read_metadata(bag_dir: Path) -> BagMetadata:
    """Parse ``bag_dir/metadata.yaml``; BagError if missing or not rosbag2 metadata."""
    path = Path(bag_dir) / 'metadata.yaml'
    try:
        info = yaml.safe_load(path.read_text())['rosbag2_bagfile_information']
        topics, counts = [], {}
        for entry in info['topics_with_message_count']:
            tm = entry['topic_metadata']
            topics.append(TopicInfo(name=tm['name'], type=tm['type'],
                                    qos_profiles=qos_from_yaml(tm.get('offered_qos_profiles')),
                                    type_hash=tm.get('type_description_hash', ''),
                                    serialization_format=tm['serialization_format']))
            counts[tm['name']] = int(entry['message_count'])
        return BagMetadata(topics=tuple(topics), counts=counts,
                           starting_time_ns=int(info['starting_time']['nanoseconds_since_epoch']),
                           duration_ns=int(info['duration']['nanoseconds']),
                           relative_file_paths=tuple(info['relative_file_paths']),
                           storage_identifier=info['storage_identifier'],
                           ros_distro=info.get('ros_distro', ''),
                           custom_data=info.get('custom_data') or {})
    except FileNotFoundError:
        raise BagError(f'{path}: no such file') from None
    except (KeyError, TypeError, yaml.YAMLError) as exc:
        raise BagError(f'{path}: not rosbag2 metadata ({exc!r})') from None
