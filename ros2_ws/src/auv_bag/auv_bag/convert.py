"""``auv-bag convert``: cut, filter and merge recordings into one rosbag2 (MCAP) bag.

Messages are copied as recorded (raw bytes, log times, schemas, QoS and type hashes); rosbags'
reader seeks to the start of the range with each file's chunk index, so a cut costs what it
keeps, not the whole bag. Inputs are merged in log-time order; a topic present in several
inputs must have one type there and becomes one channel.

Times are log times. A :class:`TimeSpec` is seconds from the start of the inputs (the earliest
first message among them), or absolute seconds on the recordings' clock when written ``@S``
(``@1700000000.5``, or ``@120`` on a sim-time bag); the range kept is ``start <= t < end``.
"""

from __future__ import annotations

import heapq
import re
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path

from auv_bag.errors import BagError
from auv_bag.metadata import TopicInfo
from auv_bag.reader import BagInfo, bag_info, read_messages
from auv_bag.recording import TopicFilter
from auv_bag.writer import ONE_FILE, BagWriter, Compression, Split


@dataclass(frozen=True)
class TimeSpec:
    """A time bound [ns]: from the inputs' start, or absolute (``@S`` on the command line)."""

    ns: int
    absolute: bool = False

    @classmethod
    def parse(cls, text: str) -> TimeSpec:
        """``'12.5'`` or ``'@1700000000.25'`` (decimal seconds, exact to the nanosecond)."""
        absolute = text.startswith('@')
        try:
            seconds = Decimal(text[1:] if absolute else text)
        except InvalidOperation:
            seconds = Decimal('nan')
        if not seconds.is_finite():
            raise ValueError(f'not a time in seconds: {text!r} (S, or @S for absolute)')
        return cls(int(seconds * 10**9), absolute)

    def resolve(self, origin_ns: int) -> int:
        """The bound as an absolute log time [ns], given the inputs' start ``origin_ns`` [ns]."""
        return self.ns if self.absolute else origin_ns + self.ns


@dataclass(frozen=True)
class ConvertResult:
    """What ``convert`` wrote: the bag folder, messages per topic and the log-time range kept.

    ``start_ns`` and ``end_ns`` are absolute log times [ns]; ``end_ns`` None means to the end.
    """
    path: Path
    counts: dict[str, int]
    start_ns: int  # the range kept, resolved
    end_ns: int | None

    @property
    def message_count(self) -> int:
        """Messages written, over every topic."""
        return sum(self.counts.values())


def output_topics(infos: Sequence[BagInfo], keep: TopicFilter) -> dict[str, tuple[TopicInfo,
                                                                                  str]]:
    """The kept topics of every input, each once, with its schema text; BagError when two
    inputs disagree on a topic's type."""
    out: dict[str, tuple[TopicInfo, str]] = {}
    first: dict[str, Path] = {}
    for info in infos:
        for t in info.topics:
            if not keep.wanted(t.name):
                continue
            if t.name in out and out[t.name][0].type != t.type:
                raise BagError(info.path, f'topic {t.name} is {t.type} here but '
                               f'{out[t.name][0].type} in {first[t.name]}')
            out.setdefault(t.name, (t, info.definitions.get(t.type, '')))
            first.setdefault(t.name, info.path)
    return out


def convert(inputs: Sequence[Path | str], output: Path | str, *, topics: Sequence[str] = (),
            exclude: str = '', start: TimeSpec | None = None, end: TimeSpec | None = None,
            compression: Compression = Compression.ZSTD, overwrite: bool = False,
            split: Split = ONE_FILE) -> ConvertResult:
    """Write ``output`` from ``inputs`` (see the module docstring); BagError on a bad input, an
    empty range or an output that is one of the inputs."""
    output = Path(output)
    infos = [bag_info(p) for p in inputs]
    if output.resolve() in {i.path.resolve() for i in infos}:
        raise BagError(output, 'is one of the inputs: write the result elsewhere')
    try:
        keep = TopicFilter(topics, exclude, include_hidden=True)
    except re.error as exc:
        raise BagError(exclude, f'not a regular expression ({exc})') from None
    origin = min((i.start_ns for i in infos if i.message_count), default=0)
    t0 = start.resolve(origin) if start else origin
    t1 = end.resolve(origin) if end else None
    if t1 is not None and t1 <= t0:
        raise BagError(output, f'empty time range: end {t1 / 1e9:.9f} s <= start '
                       f'{t0 / 1e9:.9f} s')
    chosen = output_topics(infos, keep)
    existed = output.exists()
    writer = BagWriter(output, compression=compression, overwrite=overwrite, split=split)
    try:
        channels = {name: writer.add_topic(t, msgdef or None) for name, (t, msgdef)
                    in chosen.items()}
        streams = [read_messages(i.path, topics=[t.name for t in i.topics if t.name in chosen],
                                 start_ns=t0, end_ns=t1, info=i) for i in infos]
        for m in heapq.merge(*streams, key=lambda m: m.log_time):
            writer.write(channels[m.topic], m.log_time, m.data)
    except BagError:
        writer.abort()
        if not existed:
            shutil.rmtree(output)
        raise
    writer.close()
    return ConvertResult(output, writer.counts, t0, t1)
