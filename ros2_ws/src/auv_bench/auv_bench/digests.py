"""``auv-bench digests``: what every shipped mission says on its lockstep topics, as digests.

Each shipped mission (``auv_bringup/missions``) is flown whole through the graph with
recording (``auv-mission NAME --bag DIR --json --seed 1``); the recording is read back with
the mcap library and every topic is reduced to its message count and the SHA-256 of its
messages' bytes, in the order the recorder wrote them. A change that must keep the shipped
missions' behaviour (a refactoring, a new optional feature) keeps these digests:
``auv-bench digests --check FILE`` flies them again and names every topic that differs.

Topics compared are the lockstep ones (per vehicle: odometry, believed and true, reference,
thrust, control error, comms tx and rx; the clock and the lockstep verdicts) and the latched
plan (paths, obstacles); the recorder's own frames and the scene, which are drawn from them,
are left out. ``comms/rx`` is digested in the record layout without travel times (what it was
before its records carried them), and again whole under ``<topic>#travel``; a digest file
without the truth topic stands for it with the odometry that carried the truth then.

Every mission flies with numpy's AVX-512 loops off (:mod:`auv_common.portable`), so a digest
file recorded on one x86-64 host holds on any other with AVX2.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import struct
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

#: Topic suffixes compared (a topic ending with one of them, after a slash).
LOCKSTEP = ('odom', 'ground_truth/odom', 'reference', 'thrust', 'control/error', 'comms/tx',
            'comms/rx', 'path')
GLOBAL = ('/clock', '/lockstep/lost', '/lockstep/end', '/obstacles')


def compared(topic: str) -> bool:
    """Whether ``topic`` is one whose bytes a behaviour-keeping change must keep."""
    return topic in GLOBAL or any(topic.endswith('/' + s) for s in LOCKSTEP)


#: std_msgs/UInt8MultiArray in CDR with an empty layout: the 4-byte encapsulation, the layout's
#: dimension count and data offset (u32 each), then the data's length (u32) and its bytes.
_RX_DATA = 16


def without_travel(cdr: bytes) -> bytes:
    """A ``comms/rx`` message (std_msgs/UInt8MultiArray CDR) with each record's travel time
    taken out: the record layout ``<BBIIBB`` it had before records carried one."""
    from auv_formation.packets import decode_rx

    (length,) = struct.unpack_from('<I', cdr, _RX_DATA - 4)
    step, records = decode_rx(cdr[_RX_DATA:_RX_DATA + length])
    out = [struct.pack('<I', step)]
    for r in records:
        out += [struct.pack('<BBIIBB', r.verdict.value, r.sender, r.sent_step, r.due_step,
                            r.reason.value, len(r.payload)), r.payload]
    body = b''.join(out)
    return (cdr[:_RX_DATA - 4] + struct.pack('<I', len(body)) + body
            + cdr[_RX_DATA + length:])


def digest_bag(bag: Path) -> dict[str, dict[str, object]]:
    """{topic: {count, sha256}} of the compared topics of a recording (one .mcap file)."""
    from mcap.reader import make_reader

    hashes: dict[str, Any] = {}
    counts: dict[str, int] = {}

    def add(topic: str, data: bytes) -> None:
        hashes.setdefault(topic, hashlib.sha256()).update(data)
        counts[topic] = counts.get(topic, 0) + 1

    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as f:
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
                if not compared(channel.topic):
                    continue
                if channel.topic.endswith('/comms/rx'):
                    add(channel.topic, without_travel(message.data))
                    add(channel.topic + '#travel', message.data)
                else:
                    add(channel.topic, message.data)
    return {t: {'count': counts[t], 'sha256': hashes[t].hexdigest()} for t in sorted(hashes)}


def stand_ins(before: dict[str, dict], after: dict[str, dict]) -> dict[str, dict]:
    """``before``'s topics, with ``/<ns>/ground_truth/odom`` of ``after`` standing for the
    ``/<ns>/odom`` that carried the truth in a digest file older than the truth topic."""
    out = dict(before)
    for topic, digest in before.items():
        truth = topic[:-len('odom')] + 'ground_truth/odom'
        if topic.endswith('/odom') and truth in after and truth not in before:
            out[truth] = digest
    return out


def fly(name: str, bag: Path, seed: int) -> dict:
    """Fly shipped mission ``name`` with recording; its summary (exit status must be 0)."""
    from auv_common.portable import portable_environment

    exe = Path(sys.executable).parent / 'auv-mission'
    out = subprocess.run([str(exe), name, '--bag', str(bag), '--json', '--seed', str(seed)],
                         capture_output=True, text=True, timeout=1800,
                         env={**os.environ, **portable_environment(os.environ)})
    if out.returncode != 0:
        raise RuntimeError(f'{name}: auv-mission exited {out.returncode}: '
                           f'{out.stderr.strip().splitlines()[-1:]}')
    return json.loads(out.stdout)


def shipped_names() -> list[str]:
    """The shipped missions' names, sorted."""
    from auv_bringup.catalog import shipped_missions

    return [p.stem for p in shipped_missions()]


def digests(names: list[str], seed: int, log=print) -> dict[str, dict]:
    """{mission: {end step, topics}} for each of ``names`` flown once."""
    result = {}
    with tempfile.TemporaryDirectory(prefix='auv-digests-') as tmp:
        for name in names:
            summary = fly(name, Path(tmp) / name, seed)
            result[name] = {'steps': summary['steps'],
                            'topics': digest_bag(Path(tmp) / name)}
            log(f'{name}: {summary["steps"]} steps, {len(result[name]["topics"])} topics')
    return result


def differences(before: dict[str, dict], after: dict[str, dict]) -> list[str]:
    """One line per mission or topic whose digest or count differs (topics missing or new
    included); empty when the two agree."""
    out = []
    for name in sorted(set(before) | set(after)):
        a, b = before.get(name), after.get(name)
        if a is None or b is None:
            out.append(f'{name}: only in {"after" if a is None else "before"}')
            continue
        if a['steps'] != b['steps']:
            out.append(f'{name}: ends at step {b["steps"]}, was {a["steps"]}')
        ref = stand_ins(a['topics'], b['topics'])
        for topic in sorted(set(ref) | set(b['topics'])):
            ta, tb = ref.get(topic), b['topics'].get(topic)
            if topic.endswith('#travel') and ta is None:
                continue                       # the reference predates travel times
            if ta != tb:
                out.append(f'{name} {topic}: {tb} was {ta}')
    return out


def main(argv: list[str] | None = None) -> int:
    """``auv-bench digests [--out FILE | --check FILE]``; exit 1 if a check finds a change."""
    ap = argparse.ArgumentParser(prog='auv-bench digests', description=__doc__.split('\n\n')[0])
    ap.add_argument('--missions', nargs='+', help='shipped mission names (default: all)')
    ap.add_argument('--seed', type=int, default=1)
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument('--out', type=Path, help='write the digests to this JSON file')
    group.add_argument('--check', type=Path, help='compare with the digests in this JSON file')
    args = ap.parse_args(argv)
    names = args.missions or shipped_names()
    found = digests(names, args.seed, log=lambda text: print(text, file=sys.stderr))
    if args.out is not None:
        args.out.write_text(json.dumps({'seed': args.seed, 'missions': found}, indent=1) + '\n')
        return 0
    reference = json.loads(args.check.read_text())['missions']
    changed = differences({n: reference[n] for n in names if n in reference}, found)
    for line in changed:
        print(line)
    print(f'{len(names)} missions, {len(changed)} differences')
    return 1 if changed else 0


if __name__ == '__main__':
    sys.exit(main())
