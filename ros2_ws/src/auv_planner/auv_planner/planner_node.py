"""``auv-planner``: plans once at start-up and latches the result for the whole graph.

Publishes ``/obstacles`` (visualization_msgs/MarkerArray) and ``/<vehicle>/path`` (nav_msgs/Path,
poses stamped with nominal times) for every vehicle, reliable + transient-local so nodes that
start later still get them. ``~/replan`` (std_srvs/Trigger) plans again with the current
parameters and republishes.

Parameters: ``mission`` (file or shipped name) or ``scenario`` (single vehicle, published for
``vehicle``), ``algorithm`` (gwo | ga), ``seed``, and budget overrides ``population``,
``iterations``, ``waypoints`` (0 keeps the planner's default). With ``exit_on_failure`` (default
true) a failed start-up plan ends the process with exit code 1, so a launcher sees it.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import rclpy
from nav_msgs.msg import Path
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from auv_planner.errors import PlannerError
from auv_planner.fleet import FleetPlan, VehiclePath, plan_fleet, timing
from auv_planner.messages import localhost_only, obstacles_to_msg, path_to_msg
from auv_planner.mission import Mission, load_mission
from auv_planner.planner import Algorithm, PlannerConfig, plan
from auv_planner.scenario import Scenario, load_scenario

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class StartupError(Exception):
    """A parameter is unusable; the message names it and its value."""


class PlannerNode(Node):
    def __init__(self, **kwargs):
        super().__init__('planner', **kwargs)
        self.declare_parameter('mission', '', _desc('mission file or shipped mission name'))
        self.declare_parameter('scenario', '', _desc('scenario file (single vehicle)'))
        self.declare_parameter('vehicle', 'auv0', _desc('namespace for a scenario\'s path'))
        self.declare_parameter('algorithm', 'gwo', _desc('gwo or ga'))
        self.declare_parameter('seed', 1, _desc('random seed; the same seed gives the same paths'))
        self.declare_parameter('population', 0, _desc('population size (0: planner default)'))
        self.declare_parameter('iterations', 0, _desc('iterations (0: planner default)'))
        self.declare_parameter('waypoints', 0, _desc('interior waypoints (0: planner default)'))
        self.declare_parameter('exit_on_failure', True, _desc('exit 1 if start-up planning fails'))
        self._obstacles_pub = self.create_publisher(MarkerArray, '/obstacles', LATCHED)
        self._path_pubs: dict[str, object] = {}
        self.create_service(Trigger, '~/replan', self._on_replan)
        try:
            self.plan_and_publish()
        except PlannerError as exc:
            if self.get_parameter('exit_on_failure').value:
                raise
            self.get_logger().error(f'planning failed: {exc}; call ~/replan to try again')

    # ------------------------------------------------------------------ configuration

    def _config(self) -> tuple[PlannerConfig, int]:
        p = self.get_parameter
        name = p('algorithm').value
        try:
            algorithm = Algorithm(str(name).lower())
        except ValueError:
            raise StartupError(f'parameter algorithm: must be gwo or ga (got {name!r})') from None
        changes = {'algorithm': algorithm}
        for param, field in (('population', 'population'), ('iterations', 'iterations'),
                             ('waypoints', 'n_waypoints')):
            value = p(param).value
            if not isinstance(value, int) or value < 0:
                raise StartupError(f'parameter {param}: must be a whole number >= 0 '
                                   f'(got {value!r})')
            if value:
                changes[field] = value
        try:
            config = dataclasses.replace(PlannerConfig(), **changes)
        except (ValueError, TypeError) as exc:
            raise StartupError(f'planner configuration: {exc}') from None
        seed = p('seed').value
        if not isinstance(seed, int) or seed < 0:
            raise StartupError(f'parameter seed: must be a whole number >= 0 (got {seed!r})')
        return config, seed

    def _problem(self) -> tuple[Scenario, Mission | None]:
        mission, scenario = self.get_parameter('mission').value, self.get_parameter(
            'scenario').value
        if bool(mission) == bool(scenario):
            raise StartupError('set exactly one of the parameters mission and scenario '
                               f'(got mission={mission!r}, scenario={scenario!r})')
        try:
            if mission:
                m = load_mission(mission)
                return m.scenario, m
            return load_scenario(scenario), None
        except PlannerError as exc:
            raise StartupError(str(exc)) from None

    # ------------------------------------------------------------------ planning

    def plan_and_publish(self) -> FleetPlan:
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
            fleet = FleetPlan((VehiclePath(self.get_parameter('vehicle').value, pts, times, 0),),
                              result.time_s)
        self._obstacles_pub.publish(obstacles_to_msg(scenario))
        for vp in fleet.paths:
            self._publisher_for(vp.name).publish(path_to_msg(vp.points, vp.times))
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
            self._path_pubs[name] = self.create_publisher(Path, f'/{name}/path', LATCHED)
        return self._path_pubs[name]

    def _on_replan(self, request, response):
        try:
            fleet = self.plan_and_publish()
        except (PlannerError, StartupError) as exc:
            self.get_logger().error(f'replan failed: {exc}')
            response.success, response.message = False, str(exc)
            return response
        response.success = True
        response.message = ', '.join(f'{p.name}: {p.length:.1f} m' for p in fleet.paths)
        return response


def _desc(text: str):
    from rcl_interfaces.msg import ParameterDescriptor
    return ParameterDescriptor(description=text)


def main(args=None) -> int:
    localhost_only()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = PlannerNode()
        rclpy.spin(node)
    except StartupError as exc:
        print(f'auv-planner: {exc}', file=sys.stderr)
        code = 2
    except PlannerError as exc:
        print(f'auv-planner: planning failed: {exc}', file=sys.stderr)
        code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
