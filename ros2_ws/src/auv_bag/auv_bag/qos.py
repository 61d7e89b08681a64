"""QoS profiles as rosbag2 stores them, in rosbags' types (``rosbags.interfaces.Qos``).

A topic's offered profiles (one per publisher) go into ``metadata.yaml`` (a list, version 9) and
into its MCAP channel's ``offered_qos_profiles`` metadata (the same list as a YAML string);
``rosbags.rosbag2.metadata`` writes and parses both. This module adds what a recorder and a
player decide from them: rosbag2's adaptation rule (reliable only if every publisher is,
transient-local only if every publisher is) and the depth a player gives a republished topic.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import yaml
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

__all__ = ['INFINITE', 'Qos', 'QosDurability', 'QosHistory', 'QosLiveliness', 'QosReliability',
           'all_latched', 'all_reliable', 'from_channel_text', 'make_qos', 'qos_time',
           'replay_depth', 'to_channel_text']

#: rosbag2's "infinite" duration: 2**63 - 1 ns as {sec, nsec}.
INFINITE = QosTime(9223372036, 854775807)
#: Depth for a republished topic whose recording does not know its publishers' depth.
LATCHED_DEPTH = 100
VOLATILE_DEPTH = 1000


def qos_time(ns: int) -> QosTime:
    """A duration of ``ns`` nanoseconds as a QosTime (seconds, nanoseconds)."""
    return QosTime(*divmod(int(ns), 1_000_000_000))


def make_qos(reliability: QosReliability = QosReliability.RELIABLE,
             durability: QosDurability = QosDurability.VOLATILE,
             history: QosHistory = QosHistory.KEEP_LAST, depth: int = 0) -> Qos:
    """A profile with rosbag2's defaults for what a publisher rarely sets (infinite durations,
    automatic liveliness)."""
    return Qos(history, depth, reliability, durability, INFINITE, INFINITE,
               QosLiveliness.AUTOMATIC, INFINITE, False)


#: libyaml's emitter when PyYAML has it (the same text): a recorder of a 50-vehicle graph adds
#: about 450 topics, and the pure-Python dump was half of what adding one cost.
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def to_channel_text(profiles: Sequence[Qos]) -> str:
    """The string an MCAP channel's ``offered_qos_profiles`` metadata holds."""
    return _channel_text(tuple(profiles)) if profiles else ''


@functools.lru_cache(maxsize=256)
def _channel_text(profiles: tuple[Qos, ...]) -> str:
    # a graph's topics share a few profiles: each text is made once
    return yaml.dump(dump_qos_v9(list(profiles)), Dumper=_DUMPER, sort_keys=False).strip()


def from_channel_text(text: str | None) -> tuple[Qos, ...]:
    """The profiles in an MCAP channel's ``offered_qos_profiles`` text (none for an empty text)."""
    return tuple(parse_qos(text or ''))


def all_reliable(profiles: Sequence[Qos], *, default: bool) -> bool:
    """True if every profile is reliable; ``default`` when there is none."""
    if not profiles:
        return default
    return all(p.reliability == QosReliability.RELIABLE for p in profiles)


def all_latched(profiles: Sequence[Qos]) -> bool:
    """True if there is a profile and every one is transient-local."""
    return bool(profiles) and all(p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)


def replay_depth(profiles: Sequence[Qos]) -> int:
    """The recorded keep-last depth, else 100 for transient-local topics (the lockstep depth)
    and 1000 for volatile ones."""
    depths = [p.depth for p in profiles if p.history == QosHistory.KEEP_LAST and p.depth > 0]
    if depths:
        return max(depths)
    return LATCHED_DEPTH if all_latched(profiles) else VOLATILE_DEPTH
