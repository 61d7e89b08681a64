"""``auv-plan SCENARIO``: plan one path with any registered optimiser and print it (or JSON).

Exit codes: 0 a feasible path, 1 none found or the optimiser broke its contract (message on
stderr), 2 bad input (one line on stderr naming the option or the scenario key and the value;
nothing on stdout), checked before the planner starts.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from auv_common.process import blas_default

blas_default()  # before numpy and scipy load (auv_common.process.BLAS_THREADS)

from auv_common.cli import ArgumentParser, pipe_safe  # noqa: E402
from auv_common.stop import interruptible  # noqa: E402
from auv_planner.cost import CostMode  # noqa: E402
from auv_planner.encoding import Encoding  # noqa: E402
from auv_planner.errors import PlannerError  # noqa: E402
from auv_planner.optimizers import OptimizerError  # noqa: E402
from auv_planner.planner import (  # noqa: E402
    PlannerConfig,
    PlannerConfigError,
    plan,
)
from auv_planner.scenario import load_scenario, shipped_files  # noqa: E402

DEFAULTS = PlannerConfig()
#: The largest seed (as ``auv-mission --seed``): 32 bits.
MAX_SEED = 2**32 - 1
#: The option that sets each PlannerConfig field, as the user types it.
OPTION_OF = {'algorithm': '--algorithm', 'population': '--population',
             'iterations': '--iterations', 'n_waypoints': '--waypoints',
             'cost_mode': '--cost-mode', 'encoding': '--encoding'}


def _epilog() -> str:
    names = [f.stem for f in shipped_files('scenarios', package='auv_planner')]
    return ('shipped scenarios (give the name instead of a file):\n  '
            + (', '.join(names) if names else 'none found (is the package installed?)')
            + '\n\nexit status: 0 a feasible path, 1 none found (the best path is still '
              'printed), 2 bad input')


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog='auv-plan', description='Plan a path through a scenario file (paper eqs. 33-52).',
        epilog=_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('scenario', help='scenario file, or the name of a shipped one (listed below)')
    p.add_argument('--algorithm', default='gwo', metavar='NAME',
                   help='the optimiser, any registered name: gwo, ga, pso-gwo, i-gwo, '
                        'nevergrad:NAME (with the optimizers extra) or a plug-in '
                        '(default %(default)s)')
    p.add_argument('--seed', type=int, default=0,
                   help=f'random seed, 0-{MAX_SEED} (default %(default)s)')
    p.add_argument('--json', action='store_true',
                   help='print one JSON object instead of text')
    p.add_argument('--plot', metavar='FILE.png',
                   help='also draw the path and obstacles into this image (PNG); its folder '
                        'must exist')
    p.add_argument('--population', type=int, default=DEFAULTS.population,
                   help='wolves (or GA individuals, an even number) per iteration, 4-100000 '
                        '(default %(default)s)')
    p.add_argument('--iterations', type=int, default=DEFAULTS.iterations,
                   help='iterations of the search, 2-1000000 (default %(default)s)')
    p.add_argument('--waypoints', type=int, default=DEFAULTS.n_waypoints,
                   help='interior waypoints I of the path, 1-1000 (default %(default)s)')
    p.add_argument('--cost-mode', choices=[m.value for m in CostMode],
                   default=DEFAULTS.cost_mode.value,
                   help='the cost minimised: eq. 38 as printed (paper) or the well-posed '
                        'default (default %(default)s)')
    p.add_argument('--encoding', choices=[e.value for e in Encoding],
                   default=DEFAULTS.encoding.value,
                   help="how a candidate places its waypoints: free (the paper's: the "
                        'points themselves) or line (stations along the start-goal line, '
                        'displaced across it) (default %(default)s)')
    return p


def check_args(args: argparse.Namespace) -> str | None:
    """The first problem with the options that are not planner settings (one line), or None.

    The planner settings are :class:`PlannerConfig`'s to check (:func:`main` names the option).
    """
    if not 0 <= args.seed <= MAX_SEED:
        return f'--seed must be in 0-{MAX_SEED} (got {args.seed})'
    if args.plot:
        out = Path(args.plot)
        folder = out.parent
        if out.is_dir():
            return f'--plot {args.plot}: is a folder; give an image file'
        if not folder.is_dir():
            return f'--plot {args.plot}: no folder {str(folder)!r} to write it in'
        if not os.access(folder, os.W_OK):
            return f'--plot {args.plot}: cannot write in {str(folder)!r}'
    return None


def _fail(message: object, code: int) -> int:
    print('auv-plan: ' + ' '.join(str(message).split()), file=sys.stderr)
    return code


@pipe_safe  # `auv-plan ... --json | head -c 300` ends quietly, with the usual status
@interruptible('auv-plan')  # Ctrl-C or SIGTERM: one line, 130 or 143
def main(argv: list[str] | None = None) -> int:
    """Run ``auv-plan`` on ``argv`` (``sys.argv[1:]`` when None) and return the exit code.

    0: a feasible path was found and printed; 1: the best path found is infeasible (it is
    still printed, and plotted with ``--plot``); 2: bad input, one line on stderr.
    """
    args = _parser().parse_args(argv)
    problem = check_args(args)
    if problem:
        return _fail(problem, 2)
    try:
        config = PlannerConfig(algorithm=args.algorithm, population=args.population,
                               iterations=args.iterations, n_waypoints=args.waypoints,
                               cost_mode=args.cost_mode, encoding=args.encoding)
    except PlannerConfigError as exc:
        return _fail(f'{OPTION_OF.get(exc.key, exc.key)} {exc.problem} '
                     f'(got {exc.value!r})', 2)
    try:
        scenario = load_scenario(args.scenario)
    except PlannerError as exc:
        return _fail(exc, 2)
    try:
        result = plan(scenario, config, seed=args.seed)
    except OptimizerError as exc:
        return _fail(exc, 1)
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
