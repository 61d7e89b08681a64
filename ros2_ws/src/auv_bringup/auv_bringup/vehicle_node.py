"""``auv-vehicle``: vehicles' simulator, controller and formation nodes in one process.

How ``auv-mission`` runs a vehicle by default: what the three nodes say to each other then
stays inside one DDS participant, and a step costs less than half the CPU of a process per
node (measured). DDS discovery on localhost also reaches only 32 participants (processes) per
host and domain (with 34, the last two discover nobody), which a process per node passes
above six vehicles. This entry point composes the three per-vehicle nodes on one executor, as
composable nodes share a container; they keep their names (``sim``,
``controller``, ``formation``) and take their parameters from ``--ros-args`` exactly as the
separate executables do:

    auv-vehicle --ros-args -r __ns:=/auv0 --params-file P       # one vehicle, in its namespace
    auv-vehicle --vehicles auv3 auv4 --ros-args --params-file P  # several, one namespace each
    auv-vehicle --navigation ...                                 # and a navigation filter each

With ``--navigation`` each vehicle also runs its navigation filter (``auv-nav``, node ``nav``),
whose estimate on ``odom`` is then what the controller and the formation node fly on.

A vehicle lost as planned stops its own nodes; the others in the process fly on. Without
``--vehicles`` and without a ``__ns`` remap there is no vehicle to host: one line says so and
the process ends with exit 2 before any node starts.
"""

from __future__ import annotations

import argparse
import re
import sys
from functools import partial

from auv_common.node import run
from auv_control.controller_node import ControllerNode
from auv_formation.formation_node import FormationNode
from auv_sim.sim_node import SimNode

NODES = (SimNode, ControllerNode, FormationNode)

#: A namespace remap as ``-r``/``--remap`` takes it: ``__ns:=/auv0`` (optionally ``node:__ns``).
_NS_REMAP = re.compile(r'^(?:[^:=]+:)?__ns:=(?P<ns>.*)$')


def remapped_namespace(ros_args: list[str]) -> str:
    """The namespace a ``__ns:=`` remap in the ROS arguments gives, or ``''`` if none does.

    Parameters
    ----------
    ros_args : list of str
        The command line from the first ``--ros-args`` on.

    Returns
    -------
    str
        The namespace without its slashes (``'auv0'`` for ``__ns:=/auv0``); ``''`` when no
        remap names one (``__ns:=/`` is the root namespace, which hosts no vehicle).
    """
    found = ''
    for arg in ros_args:
        m = _NS_REMAP.match(arg)
        if m:
            found = m['ns'].strip('/')
    return found


def main(args=None) -> int:
    """Entry point of ``auv-vehicle``: one or more vehicles' sim, controller and formation nodes.

    They run on one executor (module docstring); returns the exit status.
    """
    argv = list(sys.argv[1:] if args is None else args)
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    ap = argparse.ArgumentParser(prog='auv-vehicle', description=__doc__.split('\n')[0])
    ap.add_argument('--vehicles', nargs='+', metavar='NAME',
                    help='vehicles (namespaces) to host; none: the one of -r __ns:=/NAME')
    ap.add_argument('--navigation', action='store_true',
                    help="run each vehicle's navigation filter (auv-nav) too")
    opts, _ = ap.parse_known_args(own)
    rest = argv[len(own):]
    nodes: tuple = NODES
    if opts.navigation:
        from auv_nav.nav_node import NavNode
        nodes = (*NODES, NavNode)
    if not opts.vehicles:
        if not remapped_namespace(rest):
            print('auv-vehicle: no vehicle to host: pass --vehicles NAME [NAME ...] '
                  '(or --ros-args -r __ns:=/NAME for one)', file=sys.stderr)
            return 2
        return run(*nodes, prog='auv-vehicle', args=rest, process=args is None)
    factories = [partial(node, namespace=f'/{name}') for name in opts.vehicles
                 for node in nodes]
    return run(*factories, prog='auv-vehicle', args=rest, process=args is None)


if __name__ == '__main__':
    sys.exit(main())
