"""``auv-bench formation``: the formation missions through the real graph under message dropout.

For each dropout probability p (default 0, 0.3, 0.6) the mission (default the rich
different-sources one) flies through the full node graph, and the figures of merit come from
the launcher's summary: formation error (RMS deviation of the followers' positions relative to
the leader from their offsets, once every follower has joined its slot), synchronisation error
(RMS spread of the path parameters theta, seconds of nominal time), arrival spread, smallest
separation between two vehicles and smallest clearance to an obstacle surface.

Targets (issue 4): p = 0: formation error <= 1 m; p = 0.3: <= 2 m; p = 0.6: the mission
completes; always separation >= 2 l_min and clearance >= l_min.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from auv_bringup.catalog import find_mission
from auv_bringup.launcher import RunOptions, run_mission
from auv_planner.mission import load_mission

TARGETS = {0.0: 1.0, 0.3: 2.0}


def run(mission: str, dropouts: list[float], seed: int, bag_dir: Path | None = None) -> dict:
    m = load_mission(find_mission(mission))
    l_min = m.scenario.safety_distance
    runs = []
    for i, p in enumerate(dropouts, 1):
        print(f'[{i}/{len(dropouts)}] {m.name}, dropout {p:g}', file=sys.stderr)
        bag = None if bag_dir is None else bag_dir / f'{m.name}-p{p:g}'
        s = run_mission(mission, RunOptions(seed=seed, dropout=p, bag=bag))
        worst = max((v.rms_tracking_error_m for v in s.vehicles), default=math.nan)
        runs.append({
            'dropout': p, 'completed': s.completed, 'reason': s.reason,
            'formation_error_rms_m': s.formation_error_rms_m,
            'sync_error_rms': s.sync_error_rms_s,
            'arrival_spread_s': s.arrival_spread_s,
            'min_separation_m': s.min_separation_m, 'min_clearance_m': s.min_clearance_m,
            'worst_tracking_rms_m': worst, 'sim_time_s': s.sim_time_s,
            'wall_time_s': s.wall_time_s, 'real_time_factor': s.real_time_factor})
    return {'mission': m.name, 'seed': seed, 'safety_distance': l_min, 'runs': runs}


def verdicts(result: dict) -> list[tuple[str, bool]]:
    l_min = result['safety_distance']
    out = []
    for r in result['runs']:
        p = r['dropout']
        if p in TARGETS:
            out.append((f'p={p:g}: formation error {r["formation_error_rms_m"]:.2f} m <= '
                        f'{TARGETS[p]:g} m', r['completed'] and
                        r['formation_error_rms_m'] <= TARGETS[p]))
        out.append((f'p={p:g}: completed', r['completed']))
        out.append((f'p={p:g}: separation {r["min_separation_m"]:.1f} m >= 2 l_min',
                    r['min_separation_m'] >= 2 * l_min))
        out.append((f'p={p:g}: clearance {r["min_clearance_m"]:.1f} m >= l_min',
                    r['min_clearance_m'] >= l_min))
    return out


def markdown(result: dict) -> str:
    rows = [f'`auv-bench formation`: {result["mission"]}, seed {result["seed"]}, '
            f'l_min = {result["safety_distance"]:g} m', '',
            '| dropout | completed | formation RMS m | sync RMS s | arrival spread s | '
            'min separation m | min clearance m | worst tracking RMS m | real-time factor |',
            '|' + '---|' * 9]
    for r in result['runs']:
        rows.append(f'| {r["dropout"]:g} | {"yes" if r["completed"] else "no"} | '
                    f'{r["formation_error_rms_m"]:.2f} | {r["sync_error_rms"]:.3f} | '
                    f'{r["arrival_spread_s"]:.1f} | {r["min_separation_m"]:.1f} | '
                    f'{r["min_clearance_m"]:.1f} | {r["worst_tracking_rms_m"]:.2f} | '
                    f'{r["real_time_factor"]:.1f} |')
    rows.append('')
    rows += [f'- [{"x" if ok else " "}] {text}' for text, ok in verdicts(result)]
    return '\n'.join(rows)


def _clean(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='auv-bench formation', description=__doc__.split('\n\n')[0])
    ap.add_argument('--mission', default='paper-rich-different-sources')
    ap.add_argument('--dropouts', default='0,0.3,0.6', help='comma-separated probabilities')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--out', type=Path, help='also write formation.json and formation.md here')
    ap.add_argument('--bags', type=Path, help='record every run into this folder')
    args = ap.parse_args(argv)
    try:
        dropouts = [float(x) for x in args.dropouts.split(',') if x.strip()]
    except ValueError:
        print(f'auv-bench formation: --dropouts: not numbers ({args.dropouts!r})',
              file=sys.stderr)
        return 2
    if not dropouts or any(not 0 <= p < 1 for p in dropouts):
        print(f'auv-bench formation: --dropouts must be in [0, 1) (got {args.dropouts!r})',
              file=sys.stderr)
        return 2
    result = run(args.mission, dropouts, args.seed, args.bags)
    text = markdown(result)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'formation.json').write_text(json.dumps(_clean(result), indent=2) + '\n')
        (args.out / 'formation.md').write_text(text + '\n')
    print(json.dumps(_clean(result)) if args.json else text)
    return 0 if all(ok for _, ok in verdicts(result)) else 1


if __name__ == '__main__':
    sys.exit(main())
