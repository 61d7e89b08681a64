"""A stand-in for ``auv-mission`` where the subject is a campaign's orchestration, not a flight.

It takes auv-mission's arguments (``MISSION --seed S --json --timeout W [--until T]
[--algorithm NAME]``), reads the mission for its name and dropout, waits
``AUV_STAND_IN_SECONDS`` (default 0.5 s: long enough for a kill to land mid-campaign), and
prints a summary with the fields a campaign reads, its figures drawn from the seed, the dropout
and the optimiser so cells differ, and the optimiser named as auv-mission names it
(``optimizer``). ``--timeout`` below the wait ends as auv-mission's wall-clock timeout does:
exit 1, the summary says why.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import yaml


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('mission')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--timeout', type=float, default=900.0)
    ap.add_argument('--until', type=float)
    ap.add_argument('--algorithm', default='gwo')
    args = ap.parse_args()
    with open(args.mission) as f:
        mission = yaml.safe_load(f)
    dropout = float((mission.get('comms') or {}).get('dropout', 0.0))
    wait = float(os.environ.get('AUV_STAND_IN_SECONDS', '0.5'))
    time.sleep(min(wait, args.timeout))
    rng = np.random.default_rng([args.seed, round(dropout * 100), len(args.algorithm)])
    if args.timeout < wait:
        outcome, reason, code = 'failed', (f'timeout: {args.timeout:g} s of wall time passed '
                                           '(simulated t = 0.0 s)'), 1
    elif args.until is not None:
        outcome, reason, code = 'partial', f'stopped at t = {args.until:g} s as asked (--until)', 0
    else:
        outcome, reason, code = 'completed', 'every vehicle reached its goal slot at t = 60.0 s', 0
    summary = {'mission': mission['name'], 'seed': args.seed, 'dropout': dropout,
               'outcome': outcome, 'reason': reason, 'completed': outcome == 'completed',
               'sim_time_s': args.until or 60.0, 'wall_time_s': wait, 'steps': 601,
               'formation_error_rms_m': float(0.1 + dropout + 0.05 * rng.random()),
               'arrival_spread_s': float(rng.random()), 'min_separation_m': 12.0,
               'min_clearance_m': 8.0, 'vehicles': [], 'lost_vehicles': [],
               'optimizer': f'{args.algorithm} (stand-in)'}
    print('t=  10.0 s  stand-in progress', file=sys.stderr)
    print(json.dumps(summary))
    return code


if __name__ == '__main__':
    sys.exit(main())
