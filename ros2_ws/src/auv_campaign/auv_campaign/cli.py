"""``auv-campaign CAMPAIGN.yaml --out DIR``: fly a Monte Carlo campaign of missions on Dask.

Exit status: 0 every run went as asked, 1 some runs failed (after their one retry), 2 a bad
campaign file or an output folder in use (one line on stderr), 130 interrupted (``--resume``
flies what is missing). The library entry is :func:`auv_campaign.run_campaign`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from auv_campaign.campaign import load_campaign
from auv_campaign.errors import CampaignError
from auv_campaign.execute import run_campaign
from auv_campaign.journal import final_rows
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
    ap.add_argument('--dry-run', action='store_true',
                    help='list the runs (id and parameters) and fly nothing')
    ap.add_argument('--json', action='store_true', help='print summary.json instead of the table')
    return ap.parse_args(argv)


@pipe_safe  # --help and the summary into a closed pipe end quietly
def main(argv: list[str] | None = None) -> int:
    """Run ``auv-campaign``; exit status 0, 1 some runs failed, 2 bad input, 130 interrupted."""
    args = parse_args(argv)
    if args.out is None and not args.dry_run:
        print('auv-campaign: --out DIR is required (except with --dry-run)', file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print(f'auv-campaign: --workers must be >= 1 (got {args.workers})', file=sys.stderr)
        return 2
    try:
        campaign = load_campaign(args.campaign)
        if args.dry_run:
            for spec in campaign.run_specs:
                if not emit(json.dumps({'id': spec.id, **spec.params})):
                    break
            return 0
        rows = run_campaign(campaign, args.out, scheduler=args.scheduler,
                            workers=args.workers, resume=args.resume, progress=args.progress)
    except (ScenarioError, CampaignError) as exc:
        print(f'auv-campaign: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'auv-campaign: interrupted; `auv-campaign {args.campaign} --out {args.out} '
              '--resume` flies the runs still missing', file=sys.stderr)
        return 130
    report = args.out / ('summary.json' if args.json else 'summary.md')
    emit(report.read_text().rstrip('\n'))
    results = final_rows(rows, [s.id for s in campaign.run_specs])
    return 0 if len(results) == len(campaign.run_specs) and all(r['ok'] for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())
