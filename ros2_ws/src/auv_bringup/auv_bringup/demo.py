"""``make demo``: the paper's four formation missions, the rich one again with no vehicle
knowing where it is (navigation on its own sensors), and again in traffic (obstacles off the
chart, seen by sonar and re-planned around), recorded, plotted and summarised.

Each mission flies through the full graph with the default seed, records to ``bags/<mission>/``
(a previous recording of the same mission is replaced), draws its figures into
``bags/<mission>-figures/`` and adds a row to one table, printed at the end and written to
``bags/demo-summary.md`` (and ``.json``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

from auv_bringup.catalog import PAPER_MISSIONS
from auv_bringup.launcher import RunOptions, run_mission
from auv_bringup.summary import format_summary, format_table
from auv_common.cli import pipe_safe
from auv_common.process import find_executable

#: What ``make demo`` flies: the paper's missions, then a navigation twin of the rich one and
#: the rich one in traffic.
DEMO_MISSIONS = (*PAPER_MISSIONS, 'paper-rich-same-source-ins', 'paper-rich-same-source-traffic')


@pipe_safe
def main(argv: list[str] | None = None) -> int:
    """Fly, plot and summarise the named missions (:data:`DEMO_MISSIONS` by default).

    ``argv`` defaults to ``sys.argv[1:]``. Returns 0 when every mission completed, 1 otherwise.
    """
    ap = argparse.ArgumentParser(prog='auv-demo', description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', type=Path, default=Path('bags'), help='where bags and figures go')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('missions', nargs='*', default=list(DEMO_MISSIONS))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    summaries = []
    t0 = time.monotonic()
    for i, name in enumerate(args.missions, 1):
        bag = args.out / name
        figures = args.out / f'{name}-figures'
        for old in (bag, figures):
            if old.exists():
                shutil.rmtree(old)
        print(f'[{i}/{len(args.missions)}] {name}', file=sys.stderr)
        summary = run_mission(name, RunOptions(seed=args.seed, bag=bag))
        summaries.append(summary)
        print(format_summary(summary), file=sys.stderr)
        if bag.exists():
            plot = subprocess.run([find_executable('auv-plot'), str(bag), '--out', str(figures)],
                                  capture_output=True, text=True)
            if plot.returncode != 0:
                print(f'  auv-plot failed: {plot.stderr.strip()[-500:]}', file=sys.stderr)
            else:
                print(f'  figures: {figures}', file=sys.stderr)
    table = format_table(summaries)
    (args.out / 'demo-summary.md').write_text(table + '\n')
    (args.out / 'demo-summary.json').write_text(
        json.dumps([s.as_dict() for s in summaries], indent=2) + '\n')
    print(f'\n{len(summaries)} missions in {time.monotonic() - t0:.0f} s '
          f'(seed {args.seed}); bags and figures in {args.out}/\n')
    print(table)
    return 0 if all(s.completed for s in summaries) else 1


if __name__ == '__main__':
    sys.exit(main())
