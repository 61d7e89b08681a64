"""``auv-vehicle``: one vehicle's simulator, controller and formation nodes in one process.

DDS discovery on localhost reaches about 32 participants per host, so a fleet of more than a
handful of vehicles cannot give every node its own process. This entry point composes the three
per-vehicle nodes on one executor; they keep their names (``sim``, ``controller``,
``formation``) and take the namespace and parameters given with ``--ros-args`` exactly as the
separate executables do.
"""

from __future__ import annotations

import os
import sys

import rclpy
from rclpy.executors import ExternalShutdownException


def main(args=None) -> int:
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    from auv_control.controller_node import ControllerNode
    from auv_formation.formation_node import FormationNode
    from auv_sim.sim_node import SimNode, make_executor, spin_node

    rclpy.init(args=args)
    executor = make_executor()
    nodes = []
    code = 0
    try:
        for cls in (SimNode, ControllerNode, FormationNode):
            node = cls()
            nodes.append(node)
            executor.add_node(node)
        spin_node(executor, nodes[0])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:  # a bad parameter: the node's message names it
        print(f'auv-vehicle: {exc}', file=sys.stderr)
        code = 2
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
