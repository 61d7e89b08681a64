"""``auv-campaign CAMPAIGN.yaml --out DIR``: fly a Monte Carlo campaign of missions on Dask.

Exit status: 0 every run went as asked, 1 some runs failed (after their one retry), 2 a bad
campaign file or an output folder in use (one line on stderr), 130 interrupted by SIGINT, 143
by SIGTERM: one line says how many runs finished and the command that flies the rest
(``--resume``); the reports are written from what finished. The library entry is
:func:`auv_campaign.run_campaign`.
"""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import sys
from pathlib import Path

from auv_campaign.campaign import Campaign, load_campaign
from auv_campaign.errors import CampaignError
from auv_campaign.execute import run_campaign
from auv_campaign.journal import Journal, attempts, final_rows, is_settled
from auv_common.cli import emit, pipe_safe
from auv_planner.errors import ScenarioError


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The ``auv-campaign`` options of ``argv`` (None: ``sys.argv[1:]``)."""
    ap = argparse.ArgumentParser(prog='auv-campaign', description=__doc__.split('\n\n')[0])
    ap.add_argument('campaign', type=Path, help='campaign file (see the package README)')
    ap.add_argument('--out', type=Path,
                    help='output folder: runs.jsonl, summary.json, summary.md, the figure')
    ap.add_argument('--resume', action='store_true',
                    help='finish the campaign already in --out (skip runs that are done)')
    where = ap.add_mutually_exclusive_group()
    where.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                       help='an existing Dask scheduler (default: a LocalCluster on 127.0.0.1)')
    where.add_argument('--workers', type=int, help='LocalCluster workers (default: one per core)')
    ap.add_argument('--no-progress', dest='progress', action='store_false',
                    help='no progress line on stderr')
    ap.add_argument('--algorithm', metavar='NAME',
                    help='the optimiser every run plans with when the campaign file has no '
                         '`algorithm` axis (any registered name; default: auv-mission\'s, gwo)')
    ap.add_argument('--dry-run', action='store_true',
                    help='list the runs (id and parameters) and fly nothing')
    ap.add_argument('--json', action='store_true', help='print summary.json instead of the table')
    return ap.parse_args(argv)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the campaign is so that it stops as on Ctrl-C (reports written,
    tasks cancelled, the cluster closed)."""

    signum = signal.SIGTERM


def _terminated(signum, frame):
    raise Terminated()


def interrupted_line(campaign: Campaign, args: argparse.Namespace) -> str:
    """The one line of an interrupted campaign: the runs finished so far and how to go on.

    Parameters
    ----------
    campaign : Campaign
        The campaign flown.
    args : argparse.Namespace
        The command line (``campaign``, ``out``).

    Returns
    -------
    str
        ``auv-campaign: interrupted: 3 of 20 runs finished (3 ok, 0 failed); `...` flies the 17
        still missing``.
    """
    ids = [s.id for s in campaign.run_specs]
    history = attempts(Journal(args.out / 'runs.jsonl').read())
    settled = [history[i] for i in ids if i in history and is_settled(history[i])]
    ok = sum(1 for h in settled if h[-1]['ok'])
    resume = shlex.join(['auv-campaign', str(args.campaign), '--out', str(args.out),
                         '--resume'])
    return (f'auv-campaign: interrupted: {len(settled)} of {len(ids)} runs finished ({ok} ok, '
            f'{len(settled) - ok} failed; summary in {args.out / "summary.md"}); `{resume}` '
            f'flies the {len(ids) - len(settled)} still missing')


@pipe_safe  # --help and the summary into a closed pipe end quietly
def main(argv: list[str] | None = None) -> int:
    """Run ``auv-campaign``; exit status 0, 1 some runs failed, 2 bad input, 130 interrupted
    (SIGINT), 143 terminated (SIGTERM)."""
    args = parse_args(argv)
    if args.out is None and not args.dry_run:
        print('auv-campaign: --out DIR is required (except with --dry-run)', file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print(f'auv-campaign: --workers must be >= 1 (got {args.workers})', file=sys.stderr)
        return 2
    campaign: Campaign | None = None
    try:
        campaign = load_campaign(args.campaign, algorithm=args.algorithm)
        if args.dry_run:
            for spec in campaign.run_specs:
                if not emit(json.dumps({'id': spec.id, **spec.params})):
                    break
            return 0
        previous = signal.signal(signal.SIGTERM, _terminated)
        try:
            rows = run_campaign(campaign, args.out, scheduler=args.scheduler,
                                workers=args.workers, resume=args.resume,
                                progress=args.progress)
        finally:
            signal.signal(signal.SIGTERM, previous)
    except (ScenarioError, CampaignError) as exc:
        print(f'auv-campaign: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        if campaign is None or args.out is None or not args.out.is_dir():
            print('auv-campaign: interrupted before any run flew', file=sys.stderr)
        else:
            print(interrupted_line(campaign, args), file=sys.stderr)
        return 128 + int(getattr(exc, 'signum', signal.SIGINT))
    report = args.out / ('summary.json' if args.json else 'summary.md')
    emit(report.read_text().rstrip('\n'))
    results = final_rows(rows, [s.id for s in campaign.run_specs])
    return 0 if len(results) == len(campaign.run_specs) and all(r['ok'] for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())
