"""Reads the rosbag2 (MCAP) recordings bagwriter writes, as raw bytes, with the ``mcap`` library.

``bag_info`` describes a bag from its MCAP summary (the truth; metadata.yaml is only a copy);
``read_messages`` yields messages in log-time order. Both accept the bag folder or the ``.mcap``.
Deserialising is left to the caller (rosbags' typestore, or rclpy's ``deserialize_message``).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

from auv_bringup.bagerrors import BagError
from auv_bringup.bagmeta import TopicInfo


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes


@dataclass(frozen=True)
class BagInfo:
    """A bag's topics, per-topic counts and time span (log times, integer nanoseconds)."""

    path: Path
    mcap_path: Path
    topics: tuple[TopicInfo, ...]
    counts: dict[str, int]
    start_ns: int
    end_ns: int
    chunk_count: int

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    def topic(self, name: str) -> TopicInfo | None:
        return next((t for t in self.topics if t.name == name), None)


def mcap_file(path: Path | str) -> Path:
    """The single ``.mcap`` of a bag folder (or ``path`` itself if it is a file)."""
    path = Path(path)
    if path.is_file():
        return path
    if not path.is_dir():
        raise BagError(f'{path}: no such bag')
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'{path}: expected one .mcap file, found {[f.name for f in files]}')
    return files[0]


def bag_info(path: Path | str) -> BagInfo:
    """Topics, counts and times from the MCAP summary; BagError if the file has none (cut)."""
    mcap = mcap_file(path)
    with open(mcap, 'rb') as f:
        try:
            summary = make_reader(f).get_summary()
        except (McapError, ValueError, EOFError) as exc:
            raise BagError(f'{mcap}: unreadable ({exc}); try `auv-bag recover`') from None
        if summary is None or summary.statistics is None:
            raise BagError(f'{mcap}: no summary (recording cut short?); '
                           'run `auv-bag recover` on it')
        topics, counts = [], {}
        for cid, ch in sorted(summary.channels.items()):
            schema = summary.schemas.get(ch.schema_id)
            topics.append(TopicInfo.from_channel(ch.topic, schema.name if schema else '',
                                                 ch.message_encoding, ch.metadata))
            counts[ch.topic] = summary.statistics.channel_message_counts.get(cid, 0)
        st = summary.statistics
        return BagInfo(path=Path(path), mcap_path=mcap, topics=tuple(topics), counts=counts,
                       start_ns=st.message_start_time, end_ns=st.message_end_time,
                       chunk_count=st.chunk_count)


def read_messages(path: Path | str, *, topics: Iterable[str] | None = None,
                  validate_crcs: bool = True) -> Iterator[BagMessage]:
    """Messages of a finished bag in log-time order (ties keep file order)."""
    mcap = mcap_file(path)
    wanted = None if topics is None else list(topics)
    with open(mcap, 'rb') as f:
        reader = make_reader(f, validate_crcs=validate_crcs)
        try:
            for schema, channel, msg in reader.iter_messages(topics=wanted,
                                                             log_time_order=True):
                yield BagMessage(channel.topic, schema.name if schema else '', msg.log_time,
                                 msg.publish_time, msg.data)
        except (McapError, ValueError, EOFError) as exc:
            raise BagError(f'{mcap}: read failed ({exc}); try `auv-bag recover`') from None
