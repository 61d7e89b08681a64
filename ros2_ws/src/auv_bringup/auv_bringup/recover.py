"""Recovery of a recording that was cut short (``kill -9``, power loss, full disk).

A cut MCAP has its header and every chunk flushed before the cut, but no summary, so indexed
readers (rosbags, ``ros2 bag``) refuse it. ``recover`` reads the file front to back with CRC
checks, keeps every record up to the first one that is truncated or fails its CRC (a chunk is kept
whole or not at all), and rewrites the bag with bagwriter: same schemas, channels (QoS, type
hash), messages and times, plus summary, statistics and a rebuilt ``metadata.yaml``. A finished
bag is left as it is; only its ``metadata.yaml`` is rebuilt from the MCAP summary.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

import zstandard
from mcap.exceptions import McapError
from mcap.records import Channel, DataEnd, Footer, Message, Schema
from mcap.stream_reader import StreamReader

from auv_bringup.bagerrors import BagError
from auv_bringup.bagmeta import BagMetadata, TopicInfo, read_metadata, write_metadata
from auv_bringup.bagreader import bag_info, mcap_file
from auv_bringup.bagwriter import BagWriter, Compression

# What a truncated or corrupt record raises inside the mcap stream reader.
_CUT_ERRORS = (McapError, ValueError, EOFError, struct.error, zstandard.ZstdError, KeyError,
               MemoryError)


@dataclass(frozen=True)
class RecoveryResult:
    path: Path
    was_finished: bool
    counts: dict[str, int]
    end_ns: int
    lost_bytes: int
    reason: str

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


def is_finished(mcap: Path) -> bool:
    """True if the MCAP has its footer and summary (a clean close)."""
    try:
        bag_info(mcap)
    except BagError:
        return False
    return True


def rebuild_metadata(bag_dir: Path) -> BagMetadata:
    """Rewrite ``metadata.yaml`` of a finished bag from its MCAP summary."""
    info = bag_info(bag_dir)
    custom = _old_custom_data(bag_dir)
    meta = BagMetadata(topics=info.topics, counts=info.counts,
                       starting_time_ns=info.start_ns if info.message_count else 0,
                       duration_ns=info.duration_ns if info.message_count else 0,
                       relative_file_paths=(info.mcap_path.name,), custom_data=custom)
    write_metadata(Path(bag_dir), meta)
    return meta


def recover(bag_dir: Path | str, *, keep_original: bool = False,
            compression: Compression = Compression.ZSTD) -> RecoveryResult:
    """Make the bag in ``bag_dir`` readable again; see the module docstring.

    ``keep_original`` keeps the cut file next to the new one as ``<name>.mcap.cut``.
    """
    bag_dir = Path(bag_dir)
    mcap = mcap_file(bag_dir)
    if is_finished(mcap):
        meta = rebuild_metadata(bag_dir)
        return RecoveryResult(bag_dir, True, dict(meta.counts),
                              meta.starting_time_ns + meta.duration_ns, 0, 'finished')
    custom = _old_custom_data(bag_dir)
    cut = mcap.with_name(mcap.name + '.cut')
    os.replace(mcap, cut)
    size = cut.stat().st_size
    good_end, reason = 0, 'end of file'
    with open(cut, 'rb') as f, BagWriter(bag_dir, overwrite=True, file_name=mcap.name,
                                         compression=compression,
                                         custom_data=custom) as writer:
        schemas: dict[int, Schema] = {}
        channels: dict[int, int] = {}  # cut file channel id -> new channel id
        records = StreamReader(f, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except _CUT_ERRORS as exc:
                reason = f'{type(exc).__name__}: {exc}'
                break
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                if record.id not in channels:
                    schema = schemas.get(record.schema_id)
                    if schema is None:
                        raise BagError(f'{cut}: channel {record.topic} before its schema')
                    topic = TopicInfo.from_channel(record.topic, schema.name,
                                                   record.message_encoding, record.metadata)
                    channels[record.id] = writer.add_topic(topic, schema.data.decode())
            elif isinstance(record, Message):
                writer.write(channels[record.channel_id], record.log_time, record.data,
                             record.publish_time)
            elif isinstance(record, (DataEnd, Footer)):
                reason = 'finished data section'
            good_end = f.tell()
        counts, end = writer.counts, writer.t_max
    if not keep_original:
        cut.unlink()
    return RecoveryResult(bag_dir, False, counts, end, max(0, size - good_end), reason)


def _old_custom_data(bag_dir: Path) -> dict[str, str]:
    try:
        return dict(read_metadata(bag_dir).custom_data)
    except BagError:
        return {}
