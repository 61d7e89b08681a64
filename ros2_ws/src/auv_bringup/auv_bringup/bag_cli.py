"""``auv-bag``: inspect and repair rosbag2 (MCAP) recordings without ROS.

    auv-bag info DIR [--json]       topics, types, counts, QoS, time span (from the MCAP summary)
    auv-bag recover DIR [--keep]    make a recording cut short (kill -9) readable again
"""

from __future__ import annotations

import argparse
import json
import sys

from auv_bringup.bag import BagError, bag_info, recover


def format_info(info) -> str:
    lines = [f'bag:       {info.path}',
             f'file:      {info.mcap_path.name}',
             f'messages:  {info.message_count} in {info.chunk_count} chunks',
             f'start:     {info.start_ns / 1e9:.9f} s',
             f'duration:  {info.duration_ns / 1e9:.3f} s',
             'topics:']
    width = max((len(t.name) for t in info.topics), default=0)
    for t in info.topics:
        q = ', '.join(sorted({f'{p.reliability}/{p.durability}' for p in t.qos_profiles}))
        lines.append(f'  {t.name:<{width}}  {info.counts.get(t.name, 0):>8}  {t.type}  [{q}]')
    return '\n'.join(lines)


def info_dict(info) -> dict:
    return {'path': str(info.path), 'file': info.mcap_path.name,
            'message_count': info.message_count, 'start_ns': info.start_ns,
            'duration_ns': info.duration_ns,
            'topics': [{'name': t.name, 'type': t.type, 'count': info.counts.get(t.name, 0),
                        'type_hash': t.type_hash,
                        'qos': [p.to_dict() for p in t.qos_profiles]} for t in info.topics]}


def main(args=None) -> int:
    ap = argparse.ArgumentParser(prog='auv-bag', description=__doc__.split('\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    p_info = sub.add_parser('info', help='describe a bag')
    p_info.add_argument('bag')
    p_info.add_argument('--json', action='store_true', help='one JSON object on stdout')
    p_rec = sub.add_parser('recover', help='rewrite a cut recording with summary and metadata')
    p_rec.add_argument('bag')
    p_rec.add_argument('--keep', action='store_true', help='keep the cut file as *.mcap.cut')
    opts = ap.parse_args(args)
    try:
        if opts.command == 'info':
            info = bag_info(opts.bag)
            print(json.dumps(info_dict(info)) if opts.json else format_info(info))
        else:
            r = recover(opts.bag, keep_original=opts.keep)
            state = 'was finished; metadata.yaml rebuilt' if r.was_finished else (
                f'recovered; {r.lost_bytes} bytes after the last whole record dropped '
                f'({r.reason})')
            print(f'{r.path}: {r.message_count} messages, {state}')
    except BagError as exc:
        print(f'auv-bag: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
