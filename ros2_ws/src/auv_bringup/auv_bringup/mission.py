"""``auv-mission MISSION``: fly a mission through the whole node graph and summarise it.

Exit status: 0 every vehicle at its goal slot (or a ``--until`` run that stopped as asked),
3 degraded (vehicles were lost, the survivors are at their slots), 1 a failure (the summary's
reason says which), 2 bad input (one line on stderr naming the option and the value, before
anything starts), 130 SIGINT, 143 SIGTERM. The library entry is
:func:`auv_bringup.launcher.run_mission`.

The ROS domain: ``--domain``, else ``ROS_DOMAIN_ID`` as every ROS 2 tool honours it (refused
if another run of ours holds it: :func:`auv_common.domain.claim`), else a free one leased for
the run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from auv_common.process import blas_default

blas_default()  # before numpy and scipy load, as in every child the launcher starts

from auv_bringup.graph import GraphError  # noqa: E402
from auv_bringup.launcher import RunOptions, run_mission  # noqa: E402
from auv_bringup.summary import format_summary  # noqa: E402
from auv_common import domain as domains  # noqa: E402
from auv_common.cli import ArgumentParser, emit, native_output_to_stderr, pipe_safe  # noqa: E402
from auv_common.comms import ChannelModel  # noqa: E402
from auv_common.domain import is_valid  # noqa: E402
from auv_common.process import SCHED_POLICIES, SupervisorError  # noqa: E402
from auv_planner.errors import PlannerError  # noqa: E402
from auv_planner.optimizers import Algorithm, is_registered, registered_names  # noqa: E402

#: The largest seed: numpy's legacy generators take 32 bits, and the nodes' seeds derived from
#: it (``seed * 1000 + k``) must stay a ROS integer.
MAX_SEED = 2**32 - 1


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line of ``auv-mission`` (``sys.argv`` when ``argv`` is None)."""
    ap = ArgumentParser(prog='auv-mission', description=__doc__.split('\n\n')[0])
    ap.add_argument('mission', help='mission file, or the name of a shipped mission')
    ap.add_argument('--seed', type=int, default=1,
                    help=f'seed of planner, channel and current (0-{MAX_SEED}; default 1)')
    ap.add_argument('--dropout', type=float,
                    help='override comms.dropout (0 <= p <= 1; 1 delivers nothing, the ablation)')
    ap.add_argument('--model', choices=ChannelModel.names(),
                    help='override comms.model (the channel)')
    ap.add_argument('--bag', type=Path, help='record to this rosbag2 directory (must not exist)')
    ap.add_argument('--realtime', nargs='?', type=float, const=1.0, metavar='RATE',
                    help='pace the clock with the wall clock, RATE simulated seconds per wall '
                         'second (default 1)')
    ap.add_argument('--timeout', type=float, default=900.0,
                    help='wall-clock limit, seconds (above 0; default 900)')
    ap.add_argument('--until', type=float, help='stop after this many simulated seconds, '
                    'above 0 (a partial run: exit 0 if nothing failed before)')
    ap.add_argument('--algorithm', default='gwo', metavar='NAME',
                    help='the optimiser: any registered name (gwo, ga, pso-gwo, i-gwo, '
                         'nevergrad:NAME, a plug-in; default gwo)')
    ap.add_argument('--domain', type=int,
                    help='ROS domain id, 0-101 or 215-232 (default: ROS_DOMAIN_ID if set, '
                         'else a free one)')
    ap.add_argument('--compose', action=argparse.BooleanOptionalAction, default=True,
                    help="each vehicle's three nodes in one process (the default; "
                         '--no-compose: a process per node, up to six vehicles)')
    ap.add_argument('--vehicles-per-process', type=int, metavar='N',
                    help='compose N vehicles into each process (default: as few per process '
                         'as the 32-participant discovery limit allows)')
    ap.add_argument('--foxglove', nargs='?', type=int, const=8765, metavar='PORT',
                    help='serve a live view to the Foxglove app on ws://127.0.0.1:PORT '
                         '(default 8765; 0: any free port); watch it with --realtime')
    ap.add_argument('--sched', choices=SCHED_POLICIES, default='batch',
                    help="the graph's processes' CPU scheduling policy: batch (the default: "
                         'a woken process does not preempt a busy one, faster here) or normal')
    ap.add_argument('--pin', action=argparse.BooleanOptionalAction, default=True,
                    help="pin each vehicle's process to one CPU, round-robin over the CPUs "
                         'this process may use (the default; --no-pin: the kernel places them)')
    ap.add_argument('--json', action='store_true', help='print the summary as one JSON object')
    return ap.parse_args(argv)


def check_args(args: argparse.Namespace) -> str | None:
    """The first problem with the arguments, as one line, or None."""
    if not 0 <= args.seed <= MAX_SEED:
        return f'--seed must be in 0-{MAX_SEED} (got {args.seed})'
    if args.realtime is not None and not args.realtime > 0.0:
        return f'--realtime RATE must be above 0 (got {args.realtime:g})'
    if args.realtime is not None and not math.isfinite(args.realtime):
        return f'--realtime RATE must be finite (got {args.realtime:g})'
    if not (math.isfinite(args.timeout) and args.timeout > 0.0):
        return f'--timeout must be a finite number of seconds above 0 (got {args.timeout:g})'
    if args.until is not None and not (math.isfinite(args.until) and args.until > 0.0):
        return f'--until must be a finite number of seconds above 0 (got {args.until:g})'
    if not is_registered(args.algorithm):
        return (f'--algorithm {args.algorithm!r} is not a registered optimizer (registered: '
                f'{", ".join(registered_names())})')
    if args.dropout is not None and not 0.0 <= args.dropout <= 1.0:
        return f'--dropout must be in [0, 1] (got {args.dropout})'
    if args.vehicles_per_process is not None and args.vehicles_per_process < 1:
        return f'--vehicles-per-process must be at least 1 (got {args.vehicles_per_process})'
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        return f'--foxglove port must be in 0-65535 (got {args.foxglove})'
    if args.domain is not None and not is_valid(args.domain):
        return f'--domain must be in 0-101 or 215-232 (got {args.domain})'
    if args.bag is not None and args.bag.exists():
        return f'--bag {args.bag} exists already; choose a new directory'
    if args.domain is None:
        try:
            domains.from_environment()
        except ValueError as exc:
            return str(exc)
    return None


@pipe_safe
def main(argv: list[str] | None = None) -> int:
    """Run ``auv-mission``; its exit status (module docstring)."""
    args = parse_args(argv)
    problem = check_args(args)
    if problem:
        print(f'auv-mission: {problem}', file=sys.stderr)
        return 2
    # --domain wins; else ROS_DOMAIN_ID, held for the run (refused if another run holds it)
    domain_id = args.domain if args.domain is not None else domains.from_environment()
    try:
        lease = (domains.claim(domain_id) if args.domain is None and domain_id is not None
                 else None)
    except domains.DomainInUseError as exc:
        print(f'auv-mission: ROS_DOMAIN_ID={domain_id}: {exc}; unset ROS_DOMAIN_ID to lease '
              f'a free domain, or choose another', file=sys.stderr)
        return 2
    try:
        return fly(args, domain_id)
    finally:
        if lease is not None:
            lease.release()


def fly(args: argparse.Namespace, domain_id: int | None) -> int:
    """Fly the checked ``args`` on ``domain_id`` (None: lease one); the exit status."""
    opts = RunOptions(seed=args.seed, dropout=args.dropout, model=args.model, bag=args.bag,
                      realtime=args.realtime, timeout=args.timeout,
                      algorithm=Algorithm(args.algorithm), compose=args.compose,
                      per_process=args.vehicles_per_process,
                      domain=domain_id, until=args.until, foxglove=args.foxglove,
                      sched=args.sched, pin=args.pin)
    try:
        with native_output_to_stderr():  # Fast DDS's errors: stdout is for the summary
            summary = run_mission(args.mission, opts)
    except (PlannerError, SupervisorError, GraphError) as exc:
        print(f'auv-mission: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:              # the bag's folder (or the run's logs) cannot be made
        print(f'auv-mission: cannot write {exc.filename or args.bag}: {exc.strerror or exc}',
              file=sys.stderr)
        return 1
    emit(json.dumps(summary.as_dict()) if args.json else format_summary(summary))
    return summary.exit_code


if __name__ == '__main__':
    sys.exit(main())
