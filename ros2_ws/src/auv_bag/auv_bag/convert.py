"""``auv-bag convert``: cut, filter and merge recordings into one rosbag2 (MCAP) bag.

Messages are copied as recorded (raw bytes, log times, schemas, QoS and type hashes, the
inputs' custom data, the first input's where two hold one key); rosbags'
reader seeks to the start of the range with each file's chunk index, so a cut costs what it
keeps, not the whole bag. Inputs are merged in log-time order; a topic present in several
inputs must have one type there and becomes one channel.

Times are log times. A :class:`TimeSpec` is seconds from the start of the inputs (the earliest
first message among them), or absolute seconds on the recordings' clock when written ``@S``
(``@1700000000.5``, or ``@120`` on a sim-time bag); the range kept is ``start <= t < end``.

A cut keeps what a late transient-local subscriber would get: for each latched topic (every
offered QoS profile transient-local: ``/tf_static``, paths, obstacles), the last message logged
before the start is written first, at the start's log time (the bytes as recorded, their
header stamps too). A request that cannot give anything (``--topics`` matching no topic,
``--exclude`` leaving none, a start after the inputs' end, an end before their start) is a
:class:`~auv_bag.errors.UsageError` naming the option as ``auv-bag convert`` spells it.
"""

from __future__ import annotations

import heapq
import re
import shutil
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path

from auv_bag.errors import BagError, UsageError
from auv_bag.metadata import METADATA, TopicInfo
from auv_bag.qos import all_latched
from auv_bag.reader import BagInfo, BagMessage, bag_info, read_messages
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

    def __str__(self) -> str:
        """The bound as the command line writes it (``12.5``, ``@1700000000.25``)."""
        return f'{"@" if self.absolute else ""}{Decimal(self.ns) / 10**9}'

    def resolve(self, origin_ns: int) -> int:
        """The bound as an absolute log time [ns], given the inputs' start ``origin_ns`` [ns]."""
        return self.ns if self.absolute else origin_ns + self.ns


@dataclass(frozen=True)
class ConvertResult:
    """What ``convert`` wrote: the bag folder, messages per topic and the log-time range kept.

    ``start_ns`` and ``end_ns`` are absolute log times [ns]; ``end_ns`` None means to the end.
    ``carried`` names the latched topics whose last message from before the start was written
    at the start.
    """
    path: Path
    counts: dict[str, int]
    start_ns: int  # the range kept, resolved
    end_ns: int | None
    carried: tuple[str, ...] = ()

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


def held(names: Iterable[str], limit: int = 8) -> str:
    """``names`` for a one-line message: the first ``limit``, then how many in all."""
    ordered = sorted(names)
    if not ordered:
        return 'no topic'
    more = f', ... ({len(ordered)} in all)' if len(ordered) > limit else ''
    return ', '.join(ordered[:limit]) + more


def check_selection(infos: Sequence[BagInfo], chosen: Sequence[str], topics: Sequence[str],
                    exclude: str) -> None:
    """UsageError when the topic filters keep no topic of the inputs.

    Parameters
    ----------
    infos : Sequence[BagInfo]
        The inputs.
    chosen : Sequence[str]
        The topics the filters keep.
    topics, exclude
        The filters, as given (``--topics``, ``--exclude``).
    """
    if chosen:
        return
    every = {t.name for i in infos for t in i.topics}
    if topics and not every & set(topics):
        raise UsageError(f'--topics {" ".join(topics)}',
                         f'matches no topic of the inputs (they hold {held(every)})')
    if every:
        raise UsageError(f'--exclude {exclude}' if exclude else f'--topics {" ".join(topics)}',
                         f'leaves no topic of the inputs (they hold {held(every)})')


def check_range(infos: Sequence[BagInfo], start: TimeSpec | None, end: TimeSpec | None,
                t0: int, t1: int | None) -> None:
    """UsageError when ``[t0, t1)`` misses every message of the inputs, naming the option.

    Parameters
    ----------
    infos : Sequence[BagInfo]
        The inputs.
    start, end : TimeSpec or None
        The bounds as given (``--start``, ``--end``).
    t0, t1 : int
        The bounds resolved [ns] (``t1`` None: to the end).
    """
    filled = [i for i in infos if i.message_count]
    if not filled:
        return
    first, last = min(i.start_ns for i in filled), max(i.end_ns for i in filled)
    span = (f'the inputs span {(last - first) / 1e9:.3f} s, log times {first / 1e9:.9f} to '
            f'{last / 1e9:.9f} s')
    if start is not None and t0 > last:
        raise UsageError(f'--start {start}', f'after the last message ({span})')
    if end is not None and t1 is not None and t1 <= first:
        raise UsageError(f'--end {end}', f'not after the first message ({span})')


def last_before(infos: Sequence[BagInfo], topics: Sequence[str], cut_ns: int,
                window_ns: int = 1_000_000_000) -> dict[str, BagMessage]:
    """The last message of each of ``topics`` logged before ``cut_ns`` [ns], over the inputs.

    Each input is read backwards from the cut in windows that double (1 s, 2 s, 4 s, ...),
    each for the topics not found yet: a topic heard often costs the first window, one heard
    once at the start (``/tf_static``) only the chunks that hold it (rosbags' reader skips a
    chunk without the wanted channels).

    Parameters
    ----------
    infos : Sequence[BagInfo]
        The inputs.
    topics : Sequence[str]
        The topics to look for.
    cut_ns : int
        The cut [ns]; messages logged at or after it are not looked at.
    window_ns : int
        The first window [ns].

    Returns
    -------
    dict[str, BagMessage]
        Per topic found, its latest message (over every input) before the cut.
    """
    found: dict[str, BagMessage] = {}
    for info in infos:
        wanted = {t.name for t in info.topics if t.name in set(topics)}
        hi, width = cut_ns, window_ns
        while wanted and info.message_count and hi > info.start_ns:
            lo = max(info.start_ns, hi - width)
            last: dict[str, BagMessage] = {}
            for m in read_messages(info.path, topics=sorted(wanted), start_ns=lo, end_ns=hi,
                                   info=info):
                last[m.topic] = m
            for name, m in last.items():
                if name not in found or m.log_time > found[name].log_time:
                    found[name] = m
            wanted -= set(last)
            hi, width = lo, 2 * width
    return found


def merged_custom_data(infos: Sequence[BagInfo]) -> dict[str, str]:
    """The inputs' custom data in one mapping (a key several inputs hold keeps the first's)."""
    out: dict[str, str] = {}
    for info in infos:
        for key, value in info.custom_data.items():
            out.setdefault(key, value)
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
    if start is not None and end is not None and t1 is not None and t1 <= t0:
        raise UsageError(f'--end {end}', f'not after --start {start} (empty time range: end '
                         f'{t1 / 1e9:.9f} s <= start {t0 / 1e9:.9f} s)')
    check_range(infos, start, end, t0, t1)
    chosen = output_topics(infos, keep)
    check_selection(infos, list(chosen), topics, exclude)
    latched = [name for name, (t, _) in chosen.items() if all_latched(t.qos)]
    carried = last_before(infos, latched, t0) if t0 > origin else {}
    existed = output.exists()
    writer = None
    try:
        writer = BagWriter(output, compression=compression, overwrite=overwrite, split=split,
                           custom_data=merged_custom_data(infos))
        channels = {name: writer.add_topic(t, msgdef or None) for name, (t, msgdef)
                    in chosen.items()}
        for name in sorted(carried):  # what a late transient-local subscriber gets first
            writer.write(channels[name], t0, carried[name].data)
        streams = [read_messages(i.path, topics=[t.name for t in i.topics if t.name in chosen],
                                 start_ns=t0, end_ns=t1, info=i) for i in infos]
        for m in heapq.merge(*streams, key=lambda m: m.log_time):
            writer.write(channels[m.topic], m.log_time, m.data)
    except BaseException:  # a BagError, or SIGINT/SIGTERM: no half-written bag is left
        if writer is not None:
            writer.abort()
        if not existed:
            shutil.rmtree(output, ignore_errors=True)
        elif writer is not None:  # the folder stays, without the half-written recording
            for p in (output / METADATA, *(output / f.path for f in writer.files)):
                p.unlink(missing_ok=True)
        raise
    writer.close()
    return ConvertResult(output, writer.counts, t0, t1, tuple(sorted(carried)))
