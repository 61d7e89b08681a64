"""``auv-mission MISSION``: fly a mission through the whole node graph and summarise it.

Exit status: 0 every vehicle at its goal slot (or a ``--until`` run that stopped as asked),
3 degraded (vehicles were lost, the survivors are at their slots), 1 a failure (the summary's
reason says which), 2 bad input (one line on stderr), 130 an interrupt. The library entry is
:func:`auv_bringup.launcher.run_mission`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from auv_bringup.graph import GraphError
from auv_bringup.launcher import RunOptions, run_mission
from auv_bringup.summary import format_summary
from auv_common.cli import emit, native_output_to_stderr, pipe_safe
from auv_common.comms import ChannelModel
from auv_common.domain import is_valid
from auv_common.process import SCHED_POLICIES, SupervisorError
from auv_planner.errors import PlannerError
from auv_planner.planner import Algorithm


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The command line of ``auv-mission`` (``sys.argv`` when ``argv`` is None)."""
    ap = argparse.ArgumentParser(prog='auv-mission', description=__doc__.split('\n\n')[0])
    ap.add_argument('mission', help='mission file, or the name of a shipped mission')
    ap.add_argument('--seed', type=int, default=1, help='seed of planner, channel and current')
    ap.add_argument('--dropout', type=float,
                    help='override comms.dropout (0 <= p <= 1; 1 delivers nothing, the ablation)')
    ap.add_argument('--model', choices=ChannelModel.names(),
                    help='override comms.model (the channel)')
    ap.add_argument('--bag', type=Path, help='record to this rosbag2 directory (must not exist)')
    ap.add_argument('--realtime', nargs='?', type=float, const=1.0, metavar='RATE',
                    help='pace the clock with the wall clock, RATE simulated seconds per wall '
                         'second (default 1)')
    ap.add_argument('--timeout', type=float, default=900.0, help='wall-clock limit, seconds')
    ap.add_argument('--until', type=float, help='stop after this many simulated seconds '
                    '(a partial run: exit 0 if nothing failed before)')
    ap.add_argument('--algorithm', choices=[a.value for a in Algorithm], default='gwo')
    ap.add_argument('--domain', type=int, help='ROS domain id (default: a free one)')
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
    if args.realtime is not None and not args.realtime > 0.0:
        return f'--realtime RATE must be above 0 (got {args.realtime:g})'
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
    return None


@pipe_safe
def main(argv: list[str] | None = None) -> int:
    """Run ``auv-mission``; its exit status (module docstring)."""
    args = parse_args(argv)
    problem = check_args(args)
    if problem:
        print(f'auv-mission: {problem}', file=sys.stderr)
        return 2
    opts = RunOptions(seed=args.seed, dropout=args.dropout, model=args.model, bag=args.bag,
                      realtime=args.realtime, timeout=args.timeout,
                      algorithm=Algorithm(args.algorithm), compose=args.compose,
                      per_process=args.vehicles_per_process,
                      domain=args.domain, until=args.until, foxglove=args.foxglove,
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
    return summary.outcome.exit_code


if __name__ == '__main__':
    sys.exit(main())
