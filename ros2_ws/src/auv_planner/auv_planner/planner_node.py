"""``auv-planner``: plans once at start-up and latches the result for the whole graph.

Publishes ``/obstacles`` (visualization_msgs/MarkerArray) and ``/<vehicle>/path`` (nav_msgs/Path,
poses stamped with nominal times) for every vehicle, reliable + transient-local so nodes that
start later still get them. ``~/replan`` (std_srvs/Trigger) plans again with the current
parameters and republishes.

Parameters: ``mission`` (a mission file's path, or the name of a mission shipped in
auv_bringup's ``share/missions``, as ``auv-mission`` takes it) or ``scenario`` (single vehicle,
published for ``vehicle``), ``algorithm`` (any registered optimiser name), ``seed``, and
budget overrides ``population``, ``iterations``, ``waypoints`` (0 keeps the planner's
default). With ``exit_on_failure`` (default true) a failed start-up plan ends the process with
exit code 1, so a launcher sees it.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

import numpy as np
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.task import Future
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from auv_common import convert, qos
from auv_common.errors import ParameterError
from auv_common.node import run
from auv_common.params import Param, declare_parameters, natural, read_parameters
from auv_planner.errors import PlannerError
from auv_planner.fleet import FleetPlan, VehiclePath, plan_fleet, timing
from auv_planner.mission import Mission, load_mission
from auv_planner.optimizers import is_registered, registered_names
from auv_planner.planner import PlannerConfig, PlannerConfigError, plan
from auv_planner.scenario import Scenario, find_data_file, load_scenario


def registered(name: str, value: str) -> str:
    """A parameter check: ``value`` must be a registered optimiser's name.

    Returns
    -------
    str
        ``value``; a :class:`ParameterError` listing the registered names otherwise.
    """
    if not is_registered(value):
        raise ParameterError(name, 'is not a registered optimizer (registered: '
                             f'{", ".join(registered_names())})', value)
    return value


PARAMETERS = {
    'mission': Param('', 'mission file or shipped mission name'),
    'scenario': Param('', 'scenario file or shipped scenario name (single vehicle)'),
    'vehicle': Param('auv0', "namespace for a scenario's path"),
    'algorithm': Param('gwo', 'the optimiser: any registered name (gwo, ga, pso-gwo, i-gwo, '
                              'nevergrad:NAME, a plug-in)', registered),
    'seed': Param(1, 'random seed; the same seed gives the same paths', natural),
    'population': Param(0, 'population size (0: planner default)', natural),
    'iterations': Param(0, 'iterations (0: planner default)', natural),
    'waypoints': Param(0, 'interior waypoints (0: planner default)', natural),
    'exit_on_failure': Param(True, 'exit 1 if start-up planning fails'),
}


class PlannerNode(Node):
    """Plans at start-up and on ``~/replan``; ``done`` completes (exit 1) if the start-up plan
    fails and ``exit_on_failure`` is set, so a launcher sees it."""

    def __init__(self, **kwargs):
        super().__init__('planner', **kwargs)
        declare_parameters(self, PARAMETERS)
        self._obstacles_pub = self.create_publisher(MarkerArray, '/obstacles', qos.LATCHED)
        self._path_pubs: dict[str, object] = {}
        self.create_service(Trigger, '~/replan', self._on_replan)
        self.done = Future()
        self.exit_code = 0
        self._config(), self._problem()         # bad input stops start-up (exit 2) here
        try:
            self.plan_and_publish()
        except PlannerError as exc:
            self.get_logger().error(f'planning failed: {exc}')
            if read_parameters(self, PARAMETERS)['exit_on_failure']:
                self.exit_code = 1
                self.done.set_result(1)
            else:
                self.get_logger().info('call ~/replan to try again')

    # ------------------------------------------------------------------ configuration

    def _config(self) -> tuple[PlannerConfig, int]:
        v = read_parameters(self, PARAMETERS)
        changes: dict[str, Any] = {'algorithm': v['algorithm']}
        for param, field in (('population', 'population'), ('iterations', 'iterations'),
                             ('waypoints', 'n_waypoints')):
            if v[param]:
                changes[field] = v[param]
        try:
            config = dataclasses.replace(PlannerConfig(), **changes)
        except PlannerConfigError as exc:
            raise ParameterError(exc.key, exc.problem, exc.value) from None
        return config, v['seed']

    def _problem(self) -> tuple[Scenario, Mission | None]:
        v = read_parameters(self, PARAMETERS)
        mission, scenario = v['mission'], v['scenario']
        if bool(mission) == bool(scenario):
            raise ParameterError('mission', 'set exactly one of mission and scenario '
                                 f'(scenario={scenario!r})', mission)
        try:
            if mission:
                # a shipped name is found in auv_bringup's share/missions without importing it
                m = load_mission(find_data_file(mission, 'missions', package='auv_bringup'))
                return m.scenario, m
            return load_scenario(scenario), None
        except PlannerError as exc:
            raise ParameterError('mission' if mission else 'scenario', str(exc)) from None

    # ------------------------------------------------------------------ planning

    def plan_and_publish(self) -> FleetPlan:
        """Plan with the current parameters; publish ``/obstacles`` and every ``/<vehicle>/path``.

        Returns the :class:`FleetPlan`; raises :class:`PlannerError` when no collision-free path is
        found (nothing is published then) and :class:`ParameterError` for bad parameters.
        """
        config, seed = self._config()
        scenario, mission = self._problem()
        rng = np.random.default_rng(seed)
        self.get_logger().info(
            f'planning {scenario.name!r} with {config.algorithm.value} (seed {seed}, '
            f'{scenario.n_obstacles} obstacles, '
            f'{len(mission.vehicles) if mission else 1} vehicle(s))')

        def leg(sc, leg_rng):
            return plan(sc, config, leg_rng)

        if mission is not None:
            fleet = plan_fleet(mission, leg, rng)
        else:
            result = leg(scenario, rng)
            if not result.feasible:
                raise PlannerError(f'{scenario.name}: no collision-free path found '
                                   f'(clearance {result.clearance:.2f} m)')
            pts = np.asarray(result.waypoints, dtype=float)
            times = timing(pts, 1.5, 0.8)  # the fleet planner's defaults, m/s
            name = read_parameters(self, PARAMETERS)['vehicle']
            fleet = FleetPlan((VehiclePath(name, pts, times, 0),), result.time_s)
        self._obstacles_pub.publish(convert.spheres_msg(scenario.centers, scenario.radii))
        for vp in fleet.paths:
            self._publisher_for(vp.name).publish(convert.path_msg(vp.points, vp.times))
            if vp.join_index == 0:
                join = ''
            elif vp.join_index < 0:
                join = ', own path'
            else:
                join = f', joins the formation at t={vp.join_time:.0f} s'
            self.get_logger().info(
                f'/{vp.name}/path: {len(vp.points)} waypoints, {vp.length:.1f} m, '
                f'nominal duration {vp.times[-1]:.0f} s{join}')
        self.get_logger().info(f'planned {len(fleet.paths)} path(s) in {fleet.time_s:.2f} s')
        return fleet

    def _publisher_for(self, name: str):
        if name not in self._path_pubs:
            self._path_pubs[name] = self.create_publisher(Path, f'/{name}/path', qos.LATCHED)
        return self._path_pubs[name]

    def _on_replan(self, request, response):
        try:
            fleet = self.plan_and_publish()
        except (PlannerError, ParameterError) as exc:
            self.get_logger().error(f'replan failed: {exc}')
            response.success, response.message = False, str(exc)
            return response
        response.success = True
        response.message = ', '.join(f'{p.name}: {p.length:.1f} m' for p in fleet.paths)
        return response


def main(args=None) -> int:
    """Entry point of ``auv-planner``: run the node and return its exit status."""
    return run(PlannerNode, prog='auv-planner', args=args)


if __name__ == '__main__':
    sys.exit(main())
