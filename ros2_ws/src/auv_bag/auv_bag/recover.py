"""Recovery of a damaged recording: cut short (``kill -9``, power loss, a full disk) or with
damaged chunks (flipped bytes), and of a missing or broken ``metadata.yaml``.

Written by hand because no library does it: rosbags' and mcap's indexed readers need the
summary at the end of the file, which a cut file lacks, and stop at the first bad chunk.
``recover`` reads each MCAP file front to back (mcap's ``StreamReader``, records as they come),
checks every chunk's CRC, keeps every chunk that is whole and sound and stops at the first
record that is cut or unreadable. A file with nothing wrong is left as it is; another one is
rewritten from what it kept (same schemas, channels with their QoS and type hash, messages and
times) with a summary. ``metadata.yaml`` is then rebuilt from every file's MCAP summary.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

from auv_bag.errors import BagError
from auv_bag.metadata import (
    FileStats,
    TopicInfo,
    bag_metadata,
    natural_key,
    read_metadata,
    write_metadata,
)
from auv_bag.reader import READ_ERRORS, bag_info, file_problem, reason
from auv_bag.writer import BagWriter


@dataclass
class FileRecovery:
    """What recovery found in one MCAP file; ``problems`` is empty for a sound file."""

    path: Path
    messages: int = 0  # kept
    dropped_bytes: int = 0
    dropped_chunks: int = 0
    orphans: int = 0  # messages kept in a chunk but whose channel was lost
    problems: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class RecoveryResult:
    """What ``recover`` did to a bag: each file's findings, and messages per topic afterwards."""
    path: Path
    files: tuple[FileRecovery, ...]
    counts: dict[str, int]  # per topic, after recovery

    @property
    def sound(self) -> bool:
        """True if no file had anything wrong."""
        return not any(f.problems for f in self.files)

    @property
    def message_count(self) -> int:
        """Messages kept, over every topic."""
        return sum(self.counts.values())

    @property
    def dropped_bytes(self) -> int:
        """Bytes dropped, over every file."""
        return sum(f.dropped_bytes for f in self.files)


class _Copier:
    """Schemas, channels and messages of a scanned file, into ``out`` (or only counted)."""

    def __init__(self, result: FileRecovery, out: BagWriter | None):
        self.result, self.out = result, out
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, int] = {}  # channel id in the file -> in ``out``

    def take(self, record) -> None:
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel) and record.id not in self.channels:
            schema = self.schemas.get(record.schema_id)
            name = schema.name if schema else ''
            topic = TopicInfo.from_channel(record.topic, name, record.message_encoding,
                                           record.metadata)
            out = self.out
            self.channels[record.id] = 0 if out is None else (
                out.channel(topic.name) or
                out.add_topic(topic, schema.data.decode() if schema else ''))
        elif isinstance(record, Message):
            if record.channel_id not in self.channels:
                self.result.orphans += 1
                return
            self.result.messages += 1
            if self.out is not None:
                self.out.write(self.channels[record.channel_id], record.log_time, record.data,
                               record.publish_time)


def scan(mcap: Path, out: BagWriter | None = None) -> FileRecovery:
    """Read ``mcap`` front to back; copy what is sound into ``out`` (if given). Without
    ``out``, the data-section CRC is checked too (a flipped byte between chunks)."""
    result = FileRecovery(mcap)
    copier = _Copier(result, out)
    size = mcap.stat().st_size
    good_end, footer, summary = 0, False, False
    with open(mcap, 'rb') as f:
        records = StreamReader(f, emit_chunks=True, validate_crcs=out is None,
                               record_size_limit=size).records
        while not footer:
            try:
                record = next(records)
            except StopIteration:
                break
            except EndOfFile:
                result.problems.append(f'cut short at byte {good_end}')
                break
            except READ_ERRORS as exc:
                result.problems.append(f'unreadable record at byte {good_end} ({reason(exc)})')
                break
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except READ_ERRORS as exc:
                    result.dropped_chunks += 1
                    result.dropped_bytes += f.tell() - good_end
                    why = 'CRC mismatch' if isinstance(exc, CRCValidationError) else reason(exc)
                    result.problems.append(f'damaged chunk at byte {good_end} ({why})')
                    good_end = f.tell()
                    continue
            else:
                inner = [record]
            summary = summary or isinstance(record, DataEnd)  # what follows repeats the data
            for r in [] if summary else inner:
                copier.take(r)
            footer = isinstance(record, Footer)
            good_end = f.tell()
    result.dropped_bytes += size - good_end
    if not footer and not result.problems:
        result.problems.append(f'cut short after {good_end} bytes (no footer)')
    if result.orphans:
        result.problems.append(f'{result.orphans} messages lost with their channel')
    return result


def indexed(mcap: Path, messages: int) -> bool:
    """True if rosbags' indexed reader opens ``mcap`` and counts what the scan counted."""
    try:
        return bag_info(mcap).message_count == messages
    except BagError:
        return False


def recover_file(mcap: Path, *, keep_original: bool = False) -> FileRecovery:
    """Leave a sound file alone; rewrite another from what it kept (see module docstring)."""
    problem = file_problem(mcap)
    if problem is not None and not problem.startswith('cut short'):
        raise BagError(mcap, f'{problem}: nothing to recover')
    check = scan(mcap)
    if not check.problems and indexed(mcap, check.messages):
        return check
    with tempfile.TemporaryDirectory(dir=mcap.parent, prefix='.recover-') as tmp:
        staging = Path(tmp) / 'bag'
        custom = (read_metadata(mcap.parent) or {}).get('custom_data')
        with BagWriter(staging, first_file=mcap.name,
                       custom_data=custom if isinstance(custom, dict) else None) as out:
            result = scan(mcap, out)
        if not result.problems:  # sound data, damaged index: the rewrite fixed the index
            result.problems.append('summary unreadable; rebuilt')
        if keep_original:
            os.replace(mcap, mcap.with_name(mcap.name + '.cut'))
        os.replace(staging / mcap.name, mcap)
    return result


def rebuild_metadata(bag_dir: Path, files: list[Path]) -> dict[str, int]:
    """Write ``metadata.yaml`` from the files' MCAP summaries; returns counts per topic."""
    topics: dict[str, TopicInfo] = {}
    counts: dict[str, int] = {}
    stats = []
    for path in files:
        try:
            with open(path, 'rb') as f:
                summary = make_reader(f).get_summary()
        except READ_ERRORS as exc:
            raise BagError(path, f'summary unreadable after recovery ({exc})') from None
        if summary is None or summary.statistics is None:
            raise BagError(path, 'no summary after recovery')
        st = summary.statistics
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            topic = TopicInfo.from_channel(ch.topic, schema.name if schema else '',
                                           ch.message_encoding, ch.metadata)
            topics.setdefault(topic.name, topic)
            counts[topic.name] = counts.get(topic.name, 0) + st.channel_message_counts.get(cid, 0)
        stats.append(FileStats(path.name, st.message_count, st.message_start_time,
                               st.message_end_time))
    custom = (read_metadata(bag_dir) or {}).get('custom_data')
    custom = custom if isinstance(custom, dict) else None
    write_metadata(bag_dir, bag_metadata(list(topics.values()), counts, stats,
                                         custom_data=custom))
    return counts


def recover(bag_dir: Path | str, *, keep_original: bool = False) -> RecoveryResult:
    """Make the bag in ``bag_dir`` readable again; see the module docstring.

    ``keep_original`` keeps each rewritten file's original next to it as ``<name>.mcap.cut``.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(bag_dir, 'not a bag folder')
    files = sorted(bag_dir.glob('*.mcap'), key=lambda p: natural_key(p.name))
    if not files:
        raise BagError(bag_dir, 'no .mcap file to recover')
    results = tuple(recover_file(f, keep_original=keep_original) for f in files)
    try:
        counts = rebuild_metadata(bag_dir, files)
    except OSError as exc:
        raise BagError(bag_dir, f'cannot write metadata.yaml ({exc.strerror})') from None
    return RecoveryResult(bag_dir, results, counts)
