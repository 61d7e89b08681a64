"""Writes a rosbag2 directory with MCAP storage, from pre-serialized (CDR) message bytes.

Layout as Jazzy's rosbag2 writes it: ``<dir>/metadata.yaml`` and ``<dir>/<dir name>_0.mcap``;
MCAP profile ``ros2``; one ``ros2msg`` schema per type (named ``pkg/msg/Type``, with its
dependencies); one ``cdr`` channel per topic with ``offered_qos_profiles`` and
``topic_type_hash`` metadata; a ``rosbag2`` metadata record; summary with Statistics, chunk and
message indexes; CRCs on chunks, the data section and the summary.

Crash safety: messages go into a chunk in memory; ``flush()`` closes the chunk, writes it and its
message indexes to the file and flushes the file (no fsync: a killed process loses nothing the OS
already has), then rewrites ``metadata.yaml`` with the counts now on disk. Calling ``flush()``
every half second bounds what a ``kill -9`` loses to that half second; ``recover`` (recover.py)
makes the cut file indexed and readable again.

Why the low-level ``mcap.writer.Writer`` and not ``rosbags.rosbag2.Writer``: rosbags writes
metadata.yaml only on close, closes chunks by size only (1 MiB) with no public call to close one
early, and refuses an existing folder; the mcap writer takes pre-serialized bytes too, and has a
public ``flush()``, so a recording written progressively stays recoverable.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from auv_bringup.bagerrors import BagError, BagExistsError
from auv_bringup.bagmeta import ROS_DISTRO, BagMetadata, TopicInfo, write_metadata
from auv_bringup.msgdefs import message_definition

LIBRARY = 'auv_bringup.bagwriter (mcap-python)'
_NO_TIME = 2**63 - 1


class Compression(Enum):
    """MCAP chunk compression (the rosbag2 metadata's compression_mode stays empty)."""

    NONE = CompressionType.NONE
    LZ4 = CompressionType.LZ4
    ZSTD = CompressionType.ZSTD


def mcap_name(bag_dir: Path) -> str:
    """The MCAP file name rosbag2 uses for the first (only) file of a bag folder."""
    return f'{Path(bag_dir).resolve().name}_0.mcap'


def is_bag_dir(path: Path) -> bool:
    path = Path(path)
    return (path / 'metadata.yaml').exists() or any(path.glob('*.mcap'))


class BagWriter:
    """A rosbag2 (MCAP) recording open for writing. Use as a context manager or call close().

    Args:
        path: the bag folder (created; must not hold a recording unless ``overwrite``).
        compression: chunk compression.
        chunk_size: bytes of uncompressed messages after which a chunk is closed anyway.
        overwrite: delete an existing recording's files (metadata.yaml, ``*.mcap``) first.
        file_name: MCAP file name inside the folder (default ``<folder>_0.mcap``).
        custom_data: string pairs stored in metadata.yaml ``custom_data``.
    """

    def __init__(self, path: Path | str, *, compression: Compression = Compression.ZSTD,
                 chunk_size: int = 1 << 20, overwrite: bool = False,
                 file_name: str | None = None, custom_data: dict[str, str] | None = None):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise BagError(f'{self.path} exists and is not a folder')
        if self.path.is_dir() and is_bag_dir(self.path):
            if not overwrite:
                raise BagExistsError(f'{self.path} already holds a recording '
                                     '(pass overwrite to replace it)')
            for old in [self.path / 'metadata.yaml', *self.path.glob('*.mcap')]:
                old.unlink()
        if chunk_size <= 0:
            raise BagError(f'chunk_size must be > 0, got {chunk_size}')
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / (file_name or mcap_name(self.path))
        self.custom_data = dict(custom_data or {})
        self._file = open(self.mcap_path, 'wb')  # noqa: SIM115 (closed in close())
        self._mcap = McapWriter(self._file, chunk_size=chunk_size,
                                compression=compression.value, enable_data_crcs=True)
        self._mcap.start(profile='ros2', library=LIBRARY)
        self._add = self._mcap.add_message
        self._schemas: dict[str, int] = {}
        self.topics: dict[int, TopicInfo] = {}
        self._channels: dict[str, int] = {}
        self._counts: dict[int, int] = {}
        self.t_min = _NO_TIME
        self.t_max = 0
        self.closed = False
        self.write_metadata()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def add_topic(self, topic: TopicInfo, msgdef: str | None = None) -> int:
        """Register a topic; returns its channel id for ``write``. ``msgdef``: the ``ros2msg``
        schema text (default: resolved from the installed ``.msg`` files)."""
        if self.closed:
            raise BagError(f'{self.path}: bag is closed')
        if topic.name in self._channels:
            raise BagError(f'{self.path}: topic {topic.name} added twice')
        schema = self._schemas.get(topic.type)
        if schema is None:
            text = msgdef if msgdef is not None else message_definition(topic.type)
            schema = self._mcap.register_schema(topic.type, 'ros2msg', text.encode())
            self._schemas[topic.type] = schema
        cid = self._mcap.register_channel(topic.name, topic.serialization_format, schema,
                                          topic.channel_metadata())
        self.topics[cid] = topic
        self._channels[topic.name] = cid
        self._counts[cid] = 0
        return cid

    def channel(self, topic_name: str) -> int | None:
        return self._channels.get(topic_name)

    def write(self, channel: int, log_time: int, data: bytes,
              publish_time: int | None = None) -> None:
        """Append one serialized message; times in integer nanoseconds (publish defaults to log).

        The hot path of the recorder: no copies, no validation beyond the channel lookup.
        """
        self._add(channel, log_time, data, log_time if publish_time is None else publish_time)
        self._counts[channel] += 1
        if log_time < self.t_min:
            self.t_min = log_time
        if log_time > self.t_max:
            self.t_max = log_time

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic name."""
        return {self.topics[c].name: n for c, n in self._counts.items()}

    @property
    def message_count(self) -> int:
        return sum(self._counts.values())

    def metadata(self) -> BagMetadata:
        start = 0 if self.t_min == _NO_TIME else self.t_min
        return BagMetadata(topics=tuple(self.topics.values()), counts=self.counts,
                           starting_time_ns=start, duration_ns=max(0, self.t_max - start),
                           relative_file_paths=(self.mcap_path.name,),
                           custom_data=self.custom_data)

    def write_metadata(self) -> None:
        write_metadata(self.path, self.metadata())

    def flush(self, *, metadata: bool = True) -> None:
        """Close the chunk in progress, write it to the file, flush; refresh metadata.yaml."""
        if self.closed:
            return
        self._mcap.flush()
        if metadata:
            self.write_metadata()

    def close(self) -> BagMetadata:
        """Finish the MCAP (rosbag2 metadata record, summary, statistics) and metadata.yaml."""
        meta = self.metadata()
        if self.closed:
            return meta
        self.closed = True
        info = yaml.safe_dump(meta.to_dict(), sort_keys=False)
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': info,
                                            'ROS_DISTRO': ROS_DISTRO})
        self._mcap.finish()
        self._file.close()
        write_metadata(self.path, meta)
        return meta

    def abort(self) -> None:
        """Close the file without a summary (what a crash leaves; for tests)."""
        self.closed = True
        self._file.close()

