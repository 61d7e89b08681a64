"""Reads rosbag2 recordings (a bag folder, or one ``.mcap`` file) with rosbags' reader.

``bag_info`` describes a bag from ``metadata.yaml`` and the MCAP summaries (rosbags'
``Reader``: topics, QoS, type hashes, counts, time span; a split bag lists every file) and its
custom data (``metadata.yaml`` ``custom_data``, or a lone file's ``custom_data`` MCAP record;
empty for a bag that has none);
``read_messages`` yields raw messages in log-time order, file by file, optionally only some
topics or a log-time range (rosbags seeks there with the MCAP chunk index). Deserialising is
the caller's (rosbags' typestore, or rclpy's ``deserialize_message``).

Whatever is wrong with a bag comes out as a :class:`BagError` naming the file and the problem:
a missing or damaged metadata.yaml, a file cut short (no MCAP footer), a chunk whose CRC fails.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import zstandard
from backports import zstd
from mcap.exceptions import McapError
from mcap.reader import make_reader
from rosbags.interfaces import ConnectionExtRosbag2
from rosbags.rosbag2 import Reader, ReaderError

from auv_bag.errors import BagError
from auv_bag.metadata import METADATA, TopicInfo, listed_files, read_metadata
from auv_bag.writer import CUSTOM_DATA_RECORD

MCAP_MAGIC = b'\x89MCAP0\r\n'
# What damaged bytes raise inside rosbags' and mcap's parsers (a list checked by flipping bytes
# across whole files in the tests): struct errors, zstd (two bindings) and lz4 (RuntimeError)
# errors, asserts, ...
READ_ERRORS = (ReaderError, McapError, OSError, EOFError, ValueError, TypeError, KeyError,
               IndexError, AssertionError, AttributeError, RuntimeError, MemoryError,
               OverflowError, struct.error, zstd.ZstdError, zstandard.ZstdError)


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, log time [ns] and serialized (CDR) bytes."""
    topic: str
    type: str
    log_time: int  # [ns]
    data: bytes  # serialized (CDR)


@dataclass(frozen=True)
class BagInfo:
    """A bag's topics, per-topic counts and log-time span (integer nanoseconds)."""

    path: Path
    files: tuple[Path, ...]
    topics: tuple[TopicInfo, ...]
    counts: Mapping[str, int]
    start_ns: int  # first message (0 if none)
    end_ns: int  # last message (0 if none)
    definitions: Mapping[str, str]  # type -> ros2msg schema text, from the MCAP files
    custom_data: Mapping[str, str] = field(default_factory=dict)  # metadata.yaml custom_data

    @property
    def message_count(self) -> int:
        """Messages in the bag, over every topic."""
        return sum(self.counts.values())

    @property
    def duration_ns(self) -> int:
        """Last minus first log time [ns]; 0 for a bag without messages."""
        return self.end_ns - self.start_ns

    def topic(self, name: str) -> TopicInfo | None:
        """The topic named ``name``, or None if the bag has none."""
        return next((t for t in self.topics if t.name == name), None)


def bag_files(path: Path) -> tuple[Path, ...]:
    """The MCAP files of a bag (folder or file); BagError if ``path`` is not a bag."""
    if path.is_file():
        return (path,)
    if not path.is_dir():
        raise BagError(path, 'no such bag (neither a folder nor a file)')
    if not (path / METADATA).is_file():
        if any(path.glob('*.mcap')):
            raise BagError(path / METADATA, 'missing; `auv-bag recover` rebuilds it from the '
                           'MCAP files')
        raise BagError(path, 'not a rosbag2 bag (no metadata.yaml, no .mcap file)')
    if read_metadata(path) is None:
        raise BagError(path / METADATA, 'not rosbag2 metadata (a YAML mapping under '
                       'rosbag2_bagfile_information); `auv-bag recover` rebuilds it')
    return tuple(listed_files(path))


def file_problem(mcap: Path) -> str | None:
    """What is visibly wrong with an MCAP file (missing, empty, not MCAP, cut short), or None."""
    try:
        size = mcap.stat().st_size
        with open(mcap, 'rb') as f:
            head = f.read(len(MCAP_MAGIC))
            f.seek(max(0, size - len(MCAP_MAGIC)))
            tail = f.read()
    except OSError as exc:
        return f'cannot be read ({exc.strerror})'
    if size == 0:
        return 'empty file'
    if head != MCAP_MAGIC:
        return 'not an MCAP file (bad magic)'
    if tail != MCAP_MAGIC:
        return (f'cut short: no MCAP footer after {size} bytes (a recording killed or out of '
                f'space?); `auv-bag recover {mcap.parent}` keeps what was flushed')
    return None


def reason(exc: BaseException) -> str:
    """What a library's exception says, or its type when it says nothing."""
    return str(exc).strip().rstrip('.') or type(exc).__name__


def damaged(path: Path, files: Iterable[Path], exc: BaseException) -> BagError:
    """The BagError for a bag a reader refused: the first visibly damaged file, else what the
    reader said."""
    for f in files:
        if (problem := file_problem(f)) is not None:
            return BagError(f, problem)
    return BagError(path, f'unreadable: {reason(exc)}')


def bag_info(path: Path | str) -> BagInfo:
    """Topics, counts and times of a bag; BagError if it is not a readable bag."""
    path = Path(path)
    files = bag_files(path)
    try:
        with Reader(path) as reader:
            topics: list[TopicInfo] = []
            counts: dict[str, int] = {}
            for c in reader.connections:
                assert isinstance(c.ext, ConnectionExtRosbag2)
                topics.append(TopicInfo(c.topic, c.msgtype, tuple(c.ext.offered_qos_profiles),
                                        c.digest, c.ext.serialization_format))
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
            definitions = {c.msgtype: c.msgdef.data for c in reader.connections}
            n = reader.message_count
            start, end = (reader.start_time, reader.end_time - 1) if n else (0, 0)
    except READ_ERRORS as exc:
        raise damaged(path, files, exc) from None
    return BagInfo(path, files, tuple(topics), counts, start, end, definitions,
                   custom_data(path))


def custom_data(path: Path) -> dict[str, str]:
    """A bag's custom data: ``metadata.yaml``'s ``custom_data`` for a folder, the ``custom_data``
    MCAP record for a lone file; empty when there is none (or it is not string pairs)."""
    if path.is_dir():
        found = (read_metadata(path) or {}).get('custom_data')
    else:
        try:
            with open(path, 'rb') as f:
                found = next((m.metadata for m in make_reader(f).iter_metadata()
                              if m.name == CUSTOM_DATA_RECORD), None)
        except READ_ERRORS:
            found = None        # rosbags read the file: only this record is unreadable
    if not isinstance(found, Mapping):
        return {}
    return {str(k): str(v) for k, v in found.items()}


def checked_info(path: Path | str) -> BagInfo:
    """``bag_info`` after reading every message (each chunk's CRC checked) and counting them
    against what the metadata says."""
    info = bag_info(path)
    n = sum(1 for _ in read_messages(path, info=info))
    if n != info.message_count:
        where = info.path / METADATA if info.path.is_dir() else info.path
        raise BagError(where, f'counts {info.message_count} messages but the files hold {n}; '
                       '`auv-bag recover` rebuilds it')
    return info


def read_messages(path: Path | str, *, topics: Iterable[str] | None = None,
                  start_ns: int | None = None, end_ns: int | None = None,
                  info: BagInfo | None = None) -> Iterator[BagMessage]:
    """Messages of a bag in log-time order (per file; a split bag's files follow each other),
    with ``start_ns <= log_time < end_ns`` when given. ``info``: the bag's, if already read."""
    info = info or bag_info(path)
    wanted = None if topics is None else set(topics)
    for f in info.files:
        try:
            with Reader(f) as reader:
                conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
                if not conns:  # rosbags reads every connection when given none
                    continue
                for c, t, data in reader.messages(conns, start_ns, end_ns):
                    yield BagMessage(c.topic, c.msgtype, t, data)
        except READ_ERRORS as exc:
            problem = file_problem(f) or (f'damaged: {reason(exc)}; `auv-bag recover '
                                          f'{f.parent}` keeps the sound chunks')
            raise BagError(f, problem) from None
