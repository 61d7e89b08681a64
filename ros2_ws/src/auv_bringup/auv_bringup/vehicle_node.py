"""``auv-vehicle``: one vehicle's simulator, controller and formation nodes in one process.

DDS discovery on localhost reaches about 32 participants per host, so a fleet of more than a
handful of vehicles cannot give every node its own process. This entry point composes the three
per-vehicle nodes on one executor, as composable nodes share a container; they keep their names
(``sim``, ``controller``, ``formation``) and take the namespace and parameters given with
``--ros-args`` exactly as the separate executables do.
"""

from __future__ import annotations

import sys

from auv_common.node import run
from auv_control.controller_node import ControllerNode
from auv_formation.formation_node import FormationNode
from auv_sim.sim_node import SimNode


def main(args=None) -> int:
    return run(SimNode, ControllerNode, FormationNode, prog='auv-vehicle', args=args)


if __name__ == '__main__':
    sys.exit(main())
