"""``auv-bench SUITE [options]``: benchmarks that print figures of merit.

Each suite is a module of this package with a ``main(argv) -> int``; ``auv-bench SUITE --help``
shows its options.
"""

from __future__ import annotations

import importlib
import sys

from auv_common.cli import pipe_safe

SUITES = {
    'planners': 'Table 1 again: GWO vs GA on the paper environments',
    'tracking': 'one vehicle, clock + sim + controller over DDS: tracking error, steps/s, '
                'and against plants +-0-30 % off the controller\'s model',
    'formation': 'faults x dropout x loss model sweep (twin, --graph): formation error, ablation',
    'mission': 'full-graph real-time factor with recording, unrecorded, and for 1-25 vehicles',
    'peers': 'MEALPY, PyGAD and OMPL side by side, and how plan time grows',
    'startup': 'cold-process plan time, auv-plan wall time, planner node to first path',
    'soak': 'a mission three times the paper\'s length: RSS growth per process, messages lost',
    'overhead': 'a short run\'s wall time besides the flight, against Fast DDS\'s heartbeat',
    'digests': 'every shipped mission flown and recorded: its lockstep topics as digests '
               '(--out FILE, --check FILE)',
    'league': 'every registered optimiser at equal evaluations: ranks, Wilcoxon vs GWO',
    'perception': 'sonar and world model in-process: confirmation, track errors, false tracks',
    'dynamic': 'the fleet re-plans round uncharted, pop-up and moving obstacles (twin): controls',
    'navigation': 'navigation filter on the twin against truth and dead reckoning: error, '
                  'drift, consistency, formation (--graph: beside the real graph)',
}


@pipe_safe  # every suite's output too: `auv-bench planners | head` ends quietly
def main(argv: list[str] | None = None) -> int:
    """Run the suite ``argv[0]`` on the rest of ``argv``; returns its exit status.

    2 without a suite or for an unknown one, 0 for ``--help``, 130 when interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in {'-h', '--help'}:
        print('usage: auv-bench SUITE [options]\n\nsuites:')
        for name, text in SUITES.items():
            print(f'  {name:10s} {text}')
        return 0 if argv else 2
    suite, rest = argv[0], argv[1:]
    if suite not in SUITES:
        print(f'auv-bench: unknown suite {suite!r} (choose from {", ".join(SUITES)})',
              file=sys.stderr)
        return 2
    try:
        module = importlib.import_module(f'auv_bench.{suite}')
    except ModuleNotFoundError as exc:
        if exc.name == f'auv_bench.{suite}':
            print(f'auv-bench: suite {suite!r} is not built yet', file=sys.stderr)
            return 2
        raise
    try:
        return int(module.main(rest) or 0)
    except KeyboardInterrupt:
        print(f'auv-bench {suite}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
