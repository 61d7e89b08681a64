"""``auv-bag``: inspect, repair and convert rosbag2 (MCAP) recordings, without ROS.

    auv-bag info BAG [--json] [--quick]  topics, types, counts, QoS, time span
    auv-bag recover BAG [--keep]         make a cut or damaged recording readable again
    auv-bag convert IN [IN ...] -o OUT [--topics T ...] [--exclude REGEX] [--start S] [--end S]

``info`` reads every message (CRCs checked) unless ``--quick`` (the summaries only). Exit
status 0, or 2 with one line naming the file and the problem (a bag that is missing,
damaged or not a bag; a bad option; an output that holds a recording without ``--overwrite``;
``--topics`` matching no topic, ``--start`` after the end: the option, its value and what the
bag holds), 130 on SIGINT and 143 on SIGTERM (one line; ``convert`` leaves no output behind).
``convert`` times are in seconds from the inputs' start, or absolute as ``@S``; latched topics
keep their last message from before ``--start``, at the start (see ``auv_bag.convert``).
Output cut short by a closed pipe (``auv-bag info BAG | head``) ends quietly.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys

from auv_bag.convert import TimeSpec, convert
from auv_bag.errors import BagError, report
from auv_bag.reader import BagInfo, bag_info, checked_info
from auv_bag.recover import RecoveryResult, recover
from auv_bag.writer import Compression
from auv_common.cli import ArgumentParser, pipe_safe
from auv_common.stop import Terminated, raise_on_sigterm, signal_status

PROG = 'auv-bag'


def format_info(info: BagInfo) -> str:
    """The ``auv-bag info`` text: files, count and time span [s], the custom data (a line per
    key, when the bag has any), then a line per topic.

    Each topic line gives its message count, type and the distinct reliability/durability pairs
    its publishers offered.
    """
    lines = [f'bag:       {info.path}',
             f'files:     {", ".join(f.name for f in info.files)}',
             f'messages:  {info.message_count}',
             f'start:     {info.start_ns / 1e9:.9f} s',
             f'duration:  {info.duration_ns / 1e9:.3f} s']
    if info.custom_data:
        lines.append('custom:')
        lines += [f'  {k}: {v}' for k, v in info.custom_data.items()]
    lines.append('topics:')
    width = max((len(t.name) for t in info.topics), default=0)
    for t in info.topics:
        q = ', '.join(sorted({f'{p.reliability.name.lower()}/{p.durability.name.lower()}'
                              for p in t.qos}))
        lines.append(f'  {t.name:<{width}}  {info.counts.get(t.name, 0):>8}  {t.type}  [{q}]')
    return '\n'.join(lines)


def info_dict(info: BagInfo) -> dict:
    """The ``auv-bag info --json`` object: files, counts, times [ns], the custom data, each
    topic's QoS."""
    return {'path': str(info.path), 'files': [f.name for f in info.files],
            'message_count': info.message_count, 'start_ns': info.start_ns,
            'end_ns': info.end_ns, 'duration_ns': info.duration_ns,
            'custom_data': dict(info.custom_data),
            'topics': [{'name': t.name, 'type': t.type, 'count': info.counts.get(t.name, 0),
                        'type_hash': t.type_hash,
                        'qos': [{'reliability': p.reliability.name.lower(),
                                 'durability': p.durability.name.lower(),
                                 'history': p.history.name.lower(), 'depth': p.depth}
                                for p in t.qos]} for t in info.topics]}


def format_recovery(r: RecoveryResult) -> str:
    """The one-line report of ``auv-bag recover``: messages kept, and what was dropped and why."""
    n = len(r.files)
    if r.sound:
        return (f'{r.path}: nothing to recover ({r.message_count} messages in {n} '
                f'file{"s" * (n > 1)}); metadata.yaml rebuilt')
    damage = '; '.join(f'{f.path.name}: {", ".join(f.problems)}' for f in r.files if f.problems)
    return (f'{r.path}: recovered: kept {r.message_count} messages, dropped {r.dropped_bytes} '
            f'bytes ({damage})')


def time_spec(text: str) -> TimeSpec:
    """Parse a ``--start``/``--end`` value (``S`` or ``@S``); an argparse error if not."""
    try:
        return TimeSpec.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parser() -> argparse.ArgumentParser:
    """The ``auv-bag`` command line, with its ``info``, ``recover`` and ``convert`` subcommands."""
    ap = ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    p = sub.add_parser('info', help='describe a bag')
    p.add_argument('bag')
    p.add_argument('--json', action='store_true', help='one JSON object on stdout')
    p.add_argument('--quick', action='store_true',
                   help='read only the summaries, not every message (no CRC check)')
    p = sub.add_parser('recover', help='make a cut or damaged recording readable again')
    p.add_argument('bag')
    p.add_argument('--keep', action='store_true', help='keep rewritten files as *.mcap.cut')
    p = sub.add_parser('convert', help='cut, filter and merge bags into one')
    p.add_argument('inputs', nargs='+', metavar='IN')
    p.add_argument('-o', '--output', required=True, metavar='OUT', help='bag folder to write')
    p.add_argument('--topics', nargs='+', default=[], metavar='T', help='keep only these')
    p.add_argument('--exclude', default='', metavar='REGEX', help='drop matching topics')
    p.add_argument('--start', type=time_spec, metavar='S', help='from S s (or @S absolute)')
    p.add_argument('--end', type=time_spec, metavar='S', help='until S s, excluded (or @S)')
    p.add_argument('--compression', choices=[c.value for c in Compression], default='zstd')
    p.add_argument('--overwrite', action='store_true', help='replace a recording in OUT')
    return ap


def run(opts: argparse.Namespace) -> str:
    """Do the command; returns what to print."""
    if opts.command == 'info':
        info = bag_info(opts.bag) if opts.quick else checked_info(opts.bag)
        return json.dumps(info_dict(info)) if opts.json else format_info(info)
    if opts.command == 'recover':
        return format_recovery(recover(opts.bag, keep_original=opts.keep))
    r = convert(opts.inputs, opts.output, topics=opts.topics, exclude=opts.exclude,
                start=opts.start, end=opts.end, compression=Compression(opts.compression),
                overwrite=opts.overwrite)
    line = f'{r.path}: {r.message_count} messages on {len(r.counts)} topics'
    if r.carried:
        line += (f' ({len(r.carried)} latched from before the start, at the start: '
                 f'{", ".join(r.carried)})')
    return line


@pipe_safe  # a reader that goes away (``| head``) ends the output quietly
def main(args=None) -> int:
    """Run ``auv-bag`` on ``args`` (default ``sys.argv[1:]``).

    Exit status 0, 2 on a BagError (one line), 130 on SIGINT, 143 on SIGTERM.
    """
    opts = parser().parse_args(args)
    raise_on_sigterm()
    try:
        print(run(opts))
    except BagError as exc:
        return report(PROG, exc, 2)
    except (KeyboardInterrupt, Terminated) as exc:
        signum = getattr(exc, 'signum', signal.SIGINT)
        left = f'; {opts.output} not written' if opts.command == 'convert' else ''
        print(f'{PROG} {opts.command}: interrupted ({signal.Signals(signum).name}){left}',
              file=sys.stderr)
        return signal_status(signum)
    return 0


if __name__ == '__main__':
    sys.exit(main())
