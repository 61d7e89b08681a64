"""``auv-plan SCENARIO``: plan one path with GWO or GA and print it (or one JSON object).

Exit codes: 0 a feasible path, 1 none found (message on stderr), 2 bad input (one line on
stderr naming the key and the value; nothing on stdout).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

# Before numpy and scipy load: each brings its own OpenBLAS, which starts a thread per core
# when it loads; on 2 cores those threads cost ~0.25 s of CPU and ~0.1 s of wall time
# at start-up, and a plan's small arrays never use them. A caller's own setting is kept.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from auv_common.cli import pipe_safe  # noqa: E402
from auv_planner.cost import CostMode  # noqa: E402
from auv_planner.encoding import Encoding  # noqa: E402
from auv_planner.errors import PlannerError  # noqa: E402
from auv_planner.planner import Algorithm, PlannerConfig, plan  # noqa: E402
from auv_planner.scenario import load_scenario  # noqa: E402

DEFAULTS = PlannerConfig()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='auv-plan', description='Plan a path through a scenario file (paper eqs. 33-52).')
    p.add_argument('scenario', help='scenario file, or the name of a shipped one (paper-rich)')
    p.add_argument('--algorithm', choices=[a.value for a in Algorithm], default='gwo')
    p.add_argument('--seed', type=int, default=0, help='random seed (default 0)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.add_argument('--plot', metavar='FILE.png', help='draw the path and obstacles (PNG)')
    p.add_argument('--population', type=int, default=DEFAULTS.population)
    p.add_argument('--iterations', type=int, default=DEFAULTS.iterations)
    p.add_argument('--waypoints', type=int, default=DEFAULTS.n_waypoints,
                   help='interior waypoints I (default %(default)s)')
    p.add_argument('--cost-mode', choices=[m.value for m in CostMode],
                   default=DEFAULTS.cost_mode.value)
    p.add_argument('--encoding', choices=[e.value for e in Encoding],
                   default=DEFAULTS.encoding.value)
    return p


def _fail(message: object, code: int) -> int:
    print('auv-plan: ' + ' '.join(str(message).split()), file=sys.stderr)
    return code


@pipe_safe  # `auv-plan ... --json | head -c 300` ends quietly, with the usual status
def main(argv: list[str] | None = None) -> int:
    """Run ``auv-plan`` on ``argv`` (``sys.argv[1:]`` when None) and return the exit code.

    0: a feasible path was found and printed; 1: the best path found is infeasible (it is
    still printed, and plotted with ``--plot``); 2: bad input, one line on stderr.
    """
    args = _parser().parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
        config = PlannerConfig(algorithm=args.algorithm, population=args.population,
                               iterations=args.iterations, n_waypoints=args.waypoints,
                               cost_mode=args.cost_mode, encoding=args.encoding)
    except PlannerError as exc:
        return _fail(exc, 2)
    result = plan(scenario, config, seed=args.seed)
    if args.plot:
        from auv_planner.plot import plot_paths
        try:
            plot_paths(scenario, [(config.algorithm.value.upper(), result.waypoints)], args.plot,
                       title=f'{scenario.name}: {config.algorithm.value.upper()}, '
                             f'L = {result.length:.1f} m')
        except OSError as exc:
            return _fail(f'--plot: cannot write {args.plot!r} ({exc.strerror or exc})', 2)
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        print(f'{scenario.name}: {config.algorithm.value} seed {args.seed}: '
              f'{"feasible" if result.feasible else "INFEASIBLE"}, length {result.length:.3f} m, '
              f'cost {result.cost:.3f}, clearance {result.clearance:.3f} m, '
              f'{result.evaluations} evaluations in {result.time_s:.3f} s')
        for p in result.waypoints:
            print(f'  [{p[0]:9.3f}, {p[1]:9.3f}, {p[2]:9.3f}]')
    if not result.feasible:
        return _fail(f'no feasible path found: clearance {result.clearance:.3f} m is below the '
                     f'safety distance {scenario.safety_distance:g} m', 1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
