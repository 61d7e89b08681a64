"""Writes a rosbag2 folder with MCAP storage from serialized (CDR) message bytes, as it goes.

Layout as Jazzy's rosbag2 writes it: ``<dir>/metadata.yaml`` and ``<dir>/<dir name>_<i>.mcap``;
MCAP profile ``ros2``; one ``ros2msg`` schema per type; one ``cdr`` channel per topic with
``offered_qos_profiles`` and ``topic_type_hash`` metadata; a ``rosbag2`` metadata record;
summary with statistics, chunk and message indexes; CRCs on chunks and the data section.
A recording's ``custom_data`` (string pairs, as ``ros2 bag record --custom-data`` takes them:
the planner's optimiser of a mission, say) is in ``metadata.yaml``, inside each file's
``rosbag2`` record, and in a ``custom_data`` metadata record of its own at the start of each
file, which MCAP viewers list as key-value pairs.

Crash safety: ``flush()`` closes the chunk in progress, writes it with its message indexes and
flushes the file (no fsync: a killed process loses nothing the OS already has), then rewrites
``metadata.yaml`` with what is on disk. A recorder that flushes every half second loses at most
that to a ``kill -9``; ``recover`` makes the cut file indexed and readable again.

Splits (``Split``): the file in progress is finished and the next one begun when its log-time
span reaches ``max_duration_ns`` or its size ``max_size`` bytes (its size on disk plus the
uncompressed messages of the chunk in memory), so each file is a finished MCAP on its own.

Why the low-level ``mcap.writer.Writer`` and not ``rosbags.rosbag2.Writer``: rosbags writes
metadata.yaml only on close and closes chunks only by size, with no call to close one early, so
a killed recorder would leave neither an index nor a metadata.yaml; mcap's writer takes
pre-serialized bytes and has a public ``flush()``.
"""

from __future__ import annotations

import contextlib
import struct
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import NoReturn

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.rosbag2.metadata import Metadata

from auv_bag.errors import BagExistsError, BagWriteError
from auv_bag.metadata import (
    METADATA,
    ROS_DISTRO,
    FileStats,
    TopicInfo,
    bag_metadata,
    metadata_text,
    write_metadata,
)
from auv_bag.msgdefs import message_definition, type_hash

LIBRARY = 'auv_bag (mcap-python)'
#: Record overhead of an MCAP message (opcode, length, channel, sequence, two times) and its
#: message-index entry [bytes], counted towards a split's size.
MESSAGE_OVERHEAD = 31 + 16
NEVER = float('inf')


#: The name of the MCAP metadata record that holds a recording's custom data.
CUSTOM_DATA_RECORD = 'custom_data'

#: An MCAP message record's head: opcode, record length, channel, sequence, log and publish time.
_MESSAGE = struct.Struct('<BQHIQQ')


class _ChunkedWriter(McapWriter):
    """mcap's writer with a message's record written in one ``struct.pack``.

    mcap-python builds a ``Message`` object per message and writes its six fields one call each
    (half of a recorder's CPU, profiled). This writes the same bytes, message index and
    statistics (tested byte for byte against mcap's own path) into the chunk in progress. It
    reaches mcap's private chunk builder and statistics, so ``mcap`` is pinned.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._chunk = self._Writer__chunk_builder          # type: ignore[attr-defined]
        self._statistics = self._Writer__statistics        # type: ignore[attr-defined]
        self._finalize_if_full = self._Writer__maybe_finalize_chunk  # type: ignore[attr-defined]

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        chunk = self._chunk
        if chunk is None:                                   # an unchunked file: mcap's way
            return super().add_message(channel_id, log_time, data, publish_time, sequence)
        st = self._statistics
        if st.message_count == 0 or log_time < st.message_start_time:
            st.message_start_time = log_time
        if log_time > st.message_end_time:
            st.message_end_time = log_time
        st.channel_message_counts[channel_id] += 1
        st.message_count += 1
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        buf = chunk.record_writer._buffer                   # a new one after each chunk
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = MessageIndex(channel_id=channel_id,
                                                                     records=[])
        index.records.append((log_time, buf.tell()))
        chunk.num_messages += 1
        buf.write(_MESSAGE.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time,
                                publish_time))
        buf.write(data)
        self._finalize_if_full()
        return None


class Compression(Enum):
    """MCAP chunk compression (rosbag2's own compression_mode stays empty)."""

    NONE = 'none'
    LZ4 = 'lz4'
    ZSTD = 'zstd'

    @property
    def mcap(self) -> CompressionType:
        """The mcap library's name for this compression."""
        return CompressionType[self.name]


@dataclass(frozen=True)
class Split:
    """When a recording moves on to its next file; 0 means never."""

    max_duration_ns: int = 0
    max_size: int = 0


ONE_FILE = Split()


def file_name(bag_dir: Path, index: int) -> str:
    """The name rosbag2 gives file ``index`` of a bag folder."""
    return f'{Path(bag_dir).resolve().name}_{index}.mcap'


def prepare_folder(path: Path, overwrite: bool) -> None:
    """Create ``path`` (or empty it of a recording if ``overwrite``); typed errors otherwise."""
    blocker = next((p for p in (path, *path.parents) if p.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise BagWriteError(path, f'cannot create the bag folder: {blocker} is not a folder')
    old = [p for p in (path / METADATA, *path.glob('*.mcap')) if p.exists()] if path.is_dir() \
        else []
    if old and not overwrite:
        raise BagExistsError(path, 'already holds a recording (overwrite=True replaces it)')
    try:
        for p in old:
            p.unlink()
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BagWriteError(path, f'cannot create the bag folder: {exc.strerror}') from None


class BagWriter:
    """A rosbag2 (MCAP) recording open for writing; a context manager, or call ``close()``.

    Args:
        path: the bag folder (created; must not hold a recording unless ``overwrite``).
        compression: chunk compression.
        chunk_size: bytes of messages after which a chunk is closed anyway.
        overwrite: delete a recording's files (metadata.yaml, ``*.mcap``) in ``path`` first.
        split: when to begin the next file (default: one file).
        custom_data: string pairs stored in metadata.yaml ``custom_data``.
        first_file: name of the first MCAP file (default ``<folder>_0.mcap``).

    A write the file system refuses raises :class:`BagWriteError` (naming the file); the writer
    is then broken: later writes raise it again and ``close()`` only closes the file, which
    ``recover`` makes readable up to the last whole chunk.
    """

    def __init__(self, path: Path | str, *, compression: Compression = Compression.ZSTD,
                 chunk_size: int = 1 << 20, overwrite: bool = False, split: Split = ONE_FILE,
                 custom_data: dict[str, str] | None = None, first_file: str | None = None):
        self.path = Path(path)
        if chunk_size <= 0:
            raise BagWriteError(self.path, f'chunk_size must be > 0 (got {chunk_size})')
        prepare_folder(self.path, overwrite)
        self.compression, self.chunk_size, self.split = compression, chunk_size, split
        self.custom_data = dict(custom_data or {})
        self.topics: list[TopicInfo] = []  # channel id - 1
        self.schemas: dict[str, str] = {}  # type -> ros2msg text
        self._counts: list[int] = []
        self.files: list[FileStats] = []
        self.closed = False
        self.error: BagWriteError | None = None
        self._max_size = split.max_size or NEVER
        self._open_file(first_file or file_name(self.path, 0))
        self._guard(self.write_metadata)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ files

    def _open_file(self, name: str) -> None:
        self.mcap_path = self.path / name
        try:
            self._file = open(self.mcap_path, 'wb')  # noqa: SIM115 (closed in _finish_file)
            self._mcap = _ChunkedWriter(self._file, chunk_size=self.chunk_size,
                                    compression=self.compression.mcap, enable_data_crcs=True)
            self._mcap.start(profile='ros2', library=LIBRARY)
            if self.custom_data:
                self._mcap.add_metadata(CUSTOM_DATA_RECORD, self.custom_data)
        except OSError as exc:
            self._fail(exc)
        self._add: Callable[..., None] = self._mcap.add_message
        self._stats = FileStats(name)
        self.files.append(self._stats)
        self._split_at: float = -1  # the first message of the file sets it
        self._size = 0
        self._schema_ids: dict[str, int] = {}
        for topic in self.topics:
            self._register(topic)

    def _finish_file(self) -> None:
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': metadata_text(self.metadata()),
                                            'ROS_DISTRO': ROS_DISTRO})
        self._mcap.finish()
        self._file.close()

    def _next_file(self, log_time: int) -> None:
        """Start the file's clock on its first message, or move on to the next file."""
        if self._stats.message_count:
            self._finish_file()
            self._open_file(file_name(self.path, len(self.files)))
            self.write_metadata()
        dur = self.split.max_duration_ns
        self._split_at = log_time + dur if dur else NEVER

    # ------------------------------------------------------------------ topics and messages

    def _register(self, topic: TopicInfo) -> int:
        schema = self._schema_ids.get(topic.type)
        if schema is None:
            schema = self._mcap.register_schema(topic.type, 'ros2msg',
                                                self.schemas[topic.type].encode())
            self._schema_ids[topic.type] = schema
        return self._mcap.register_channel(topic.name, topic.serialization_format, schema,
                                           topic.channel_metadata())

    def add_topic(self, topic: TopicInfo, msgdef: str | None = None) -> int:
        """Register a topic; returns its channel id for ``write``. ``msgdef``: the ``ros2msg``
        schema text (default: from the typestore, which also fills an empty type hash)."""
        if self.closed or self.error:
            raise self.error or BagWriteError(self.path, 'the bag is closed')
        if any(t.name == topic.name for t in self.topics):
            raise BagWriteError(self.path, f'topic {topic.name} added twice')
        if msgdef is None:
            msgdef = self.schemas.get(topic.type) or message_definition(topic.type)
            if not topic.type_hash:
                topic = TopicInfo(topic.name, topic.type, topic.qos, type_hash(topic.type),
                                  topic.serialization_format)
        self.schemas.setdefault(topic.type, msgdef)
        self.topics.append(topic)
        self._counts.append(0)
        channel = self._guard(self._register, topic)
        assert channel == len(self.topics), 'MCAP channel ids are 1, 2, ... in order'
        return channel

    def channel(self, topic_name: str) -> int | None:
        """The channel id of ``topic_name`` (None: no such topic added yet)."""
        return next((i + 1 for i, t in enumerate(self.topics) if t.name == topic_name), None)

    def write(self, channel: int, log_time: int, data: bytes,
              publish_time: int | None = None) -> None:
        """Append one serialized message; times in integer nanoseconds (publish defaults to log).

        The recorder's hot path: two comparisons decide a split, no copies, no validation.
        """
        try:
            if log_time >= self._split_at or self._size >= self._max_size:
                self._next_file(log_time)
            self._add(channel, log_time, data, log_time if publish_time is None else publish_time)
        except OSError as exc:
            self._fail(exc)
        self._size += len(data) + MESSAGE_OVERHEAD
        self._counts[channel - 1] += 1
        self._stats.add(log_time)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic name."""
        return {t.name: n for t, n in zip(self.topics, self._counts, strict=True)}

    @property
    def message_count(self) -> int:
        """Messages written so far, every topic."""
        return sum(self._counts)

    # ------------------------------------------------------------------ metadata, flush, close

    def metadata(self) -> Metadata:
        """The rosbag2 metadata of what the bag holds so far (topics, counts, files)."""
        return bag_metadata(self.topics, self.counts, self.files, custom_data=self.custom_data)

    def write_metadata(self) -> None:
        """Rewrite ``metadata.yaml`` from what the bag holds so far."""
        write_metadata(self.path, self.metadata())

    def flush(self, *, metadata: bool = True) -> None:
        """Close the chunk in progress, write it to the file, flush; refresh metadata.yaml."""
        if self.closed or self.error:
            return
        self._guard(self._flush, metadata)

    def _flush(self, metadata: bool) -> None:
        self._mcap.flush()
        self._size = self._file.tell()
        if metadata:
            self.write_metadata()

    def close(self) -> Metadata:
        """Finish the MCAP file (metadata record, summary, statistics) and metadata.yaml.

        A broken writer (see the class docstring) only closes its file and returns."""
        meta = self.metadata()
        if self.closed:
            return meta
        self.closed = True
        if self.error:
            self.abort()
            return meta
        self._guard(self._finish_file)
        self._guard(self.write_metadata)
        return meta

    def abort(self) -> None:
        """Close the file without a summary (what a crash leaves; for tests and failures)."""
        self.closed = True
        with contextlib.suppress(OSError):  # what could not be written is what a crash loses
            self._file.close()

    def _guard(self, fn, *args):
        try:
            return fn(*args)
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> NoReturn:
        where = exc.filename or getattr(self, 'mcap_path', self.path)
        error = self.error = BagWriteError(where, f'cannot write: {exc.strerror or exc}')

        def broken(*_args) -> NoReturn:
            raise error

        self._add = broken
        raise error from None
