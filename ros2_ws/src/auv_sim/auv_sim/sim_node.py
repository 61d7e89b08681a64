"""``auv-sim``: one vehicle's dynamics in lockstep (ARCHITECTURE.md "Lockstep protocol").

Publishes the state at t_0 at start-up; then, for each step k, waits for ``thrust`` stamped t_k
and for ``/clock >= t_k``, saturates the thrust, integrates one dt with RK4 (with the ocean
current) and publishes the state at t_{k+1}: the truth on ``ground_truth/odom``, then, while
navigation is the truth (``nav_model: truth``, the default), what the vehicle believes on
``odom`` (the same bytes; with another model the navigation node publishes it). A thrust whose
stamp is not the awaited one is ignored (with a throttled warning). Stamps come from the step
counter only.

Bad input (README "Bad input"; logged once per reason until valid input returns,
:mod:`auv_common.badinput`): a non-finite thrust is replaced by zero for its step, one beyond
the actuator limits is saturated (as every thrust is), and a ``/clock`` older than the newest
one is ignored, so the vehicle never integrates backwards or twice.

The vehicle simulated may differ from the model the controller inverts (``plant``: mass,
added-mass and damping factors), and faults strike at simulated times: from ``thrust_fault_at``
the actuators deliver ``thrust_fault_scale`` of the (saturated) command; at ``lost_at`` the
vehicle ends (its last odometry is stamped then, and the node finishes).

The simulator holds the true world (``world``: :func:`auv_common.world.world_parameters`).
With a sonar (``sonar_range`` > 0, :class:`auv_common.sonarspec.SonarSpec`) it pings every
``round(1 / (sonar_rate dt))`` steps from step 0, from the true pose (:mod:`auv_sim.sonar`),
and publishes, before the odometry of that step: the returns on ``sonar``
(sensor_msgs/PointCloud2, fields x, y, z float32) and the detections on ``sonar/detections``
(PointCloud2, fields x, y, z, radius, quality float32, one point per detection; an empty cloud
when nothing is detected, so a listener knows the ping happened), both in the frame
``<ns>/sonar`` and stamped with the ping's time. The vehicles named in ``sonar_fleet`` are
seen too, each as a sphere of the hull's size at its true position of the step before the ping
(a ping step waits for it): the step of the ping itself would deadlock, as each simulator
publishes a step's truth after its ping. A simulator that sees the fleet publishes, on the
step before each ping, its truth again on the hidden ``/_ground_truth/fleet`` (the same bytes;
the body frame names the vehicle), and reads the others' from there. A vehicle is not seen from
the step it is gone (its planned loss, ``sonar_fleet_lost_at``, or ``/lockstep/lost``); the
first ping, at step 0, sees no vehicle.

With ``nav_model: ins-dvl`` (the ``nav_*`` parameters of
:meth:`auv_common.navspec.NavigationSpec.to_parameters`, plus ``nav_usbl_dropout`` and
``nav_water_sound_speed``, :func:`auv_sim.navsensors.sim_parameters`) it publishes, at each
step before ``ground_truth/odom`` (the step of a planned loss included), the readings due
then (:meth:`auv_sim.vehicle.Vehicle.sensors`), drawn from the true state, stamped t_k,
lockstep QoS:

- ``imu`` (sensor_msgs/Imu, frame ``<ns>/base_link_frd``): orientation the yaw quaternion of
  the AHRS heading (roll = pitch = 0), orientation covariance diag [1e-6, 1e-6, heading
  variance]; angular velocity [0, 0, yaw rate], covariance diag [1e-6, 1e-6, rate variance];
  linear acceleration the body-frame acceleration over the last step, covariance diag;
- ``dvl`` (geometry_msgs/TwistWithCovarianceStamped, frame ``<ns>/base_link_frd``):
  twist.linear the body velocity; twist.angular.x the status, 1.0 bottom lock (over the
  ground), 0.0 water-track (through the water); covariance linear diag the noise variance,
  angular diag -1 (not measured);
- ``depth`` (geometry_msgs/PoseWithCovarianceStamped, frame ``map_ned``): position.z the
  depth, covariance[14] its variance, covariance[0] = covariance[7] = -1 and the rotation
  diagonal -1 (not measured), orientation identity;
- ``usbl/fix`` (PoseWithCovarianceStamped, ``map_ned``, with ``usbl`` among ``nav_fixes``),
  at the delivery step m + L of each measurement step m, stamped with the measurement time
  t_m: the measured position, covariance diag its variance (rotation diagonal -1); no fix
  (out of range, or lost): position 0 and covariance[0] = -1;
- ``usbl/range`` (sensor_msgs/Range, frame ``<ns>/base_link_frd``, with ``ranging`` among
  ``nav_fixes``), at the same delivery steps, stamped with the station's sending time t_m:
  the range to the station its broadcast gave (:func:`auv_sim.navsensors.station_range`),
  +inf when nothing was heard.

It then does not publish ``odom``.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, PointCloud2, Range

from auv_common import cdr, convert, handoff, navspec, qos, unreadable
from auv_common.badinput import BadInput
from auv_common.errors import ParameterError
from auv_common.frames import FLEET_TRUTH_TOPIC, TRUTH_TOPIC, WORLD_FRAME, body_frame
from auv_common.lockstep import LOST_TOPIC
from auv_common.navreadings import DepthReading, DvlReading, ImuReading, UsblFix
from auv_common.node import run
from auv_common.params import (
    Param,
    declare_parameters,
    natural,
    non_negative,
    positive,
    strings,
    vector,
)
from auv_common.stamps import stamp_from_cdr, step_ns
from auv_sim import navsensors, sonar
from auv_sim.vehicle import Vehicle, VehicleConfig

PARAMETERS = {
    'dt': Param(0.1, 'lockstep period [s]', positive),
    'initial_pose': Param([0.0, 0.0, 0.0, 0.0], 'initial [x, y, z, psi] in map_ned '
                          '[m, m, m, rad]', vector(4)),
    'initial_velocity': Param([0.0, 0.0, 0.0, 0.0], 'initial body velocity [u, v, w, r] '
                              '[m/s, m/s, m/s, rad/s]', vector(4)),
    'params_file': Param('', 'vehicle YAML (empty: the shipped auv_sim/config/vehicle.yaml)'),
    'current_mean': Param([0.0, 0.0, 0.0], 'mean ocean current in map_ned [m/s]', vector(3)),
    'current_sigma': Param([0.0, 0.0, 0.0], 'stationary std of the Gauss-Markov current per '
                           'axis [m/s]', vector(3)),
    'current_time_constant': Param(60.0, 'Gauss-Markov time constant [s]', positive),
    'seed': Param(0, 'seed of the current process (int >= 0)', natural),
    'plant': Param([1.0, 1.0, 1.0], 'the real vehicle against the model: [mass, added mass, '
                   'damping] factors', vector(3)),
    'thrust_fault_at': Param(-1.0, 'from this sim time the actuators are weak, s (< 0: never)'),
    'thrust_fault_scale': Param(1.0, 'share of the commanded force and moment delivered then',
                                positive),
    'lost_at': Param(-1.0, 'the vehicle ends at this sim time, s (< 0: never)'),
    'world': Param([0.0], 'the true world as auv_common.world.world_parameters encodes it '
                   '([0.0]: no obstacles)'),
    'sonar_range': Param(0.0, 'sonar range [m] (0: no sonar)', non_negative),
    'sonar_fov': Param([130.0, 20.0], 'sonar cone, horizontal and vertical [deg]', vector(2)),
    'sonar_rate': Param(2.0, 'pings per second (a whole number of steps apart)', positive),
    'sonar_range_noise': Param(0.5, 'range noise, 1 sigma [m]', non_negative),
    'sonar_bearing_noise': Param(0.5, 'bearing noise, 1 sigma [deg]', non_negative),
    'sonar_detection_probability': Param(0.9, 'chance a sphere in view is detected',
                                         non_negative),
    'sonar_false_alarm_rate': Param(0.05, 'spurious detections per ping (Poisson mean)',
                                    non_negative),
    'sonar_fleet': Param([], 'the other vehicles the sonar sees, by name (from their truths '
                         'on /_ground_truth/fleet; empty: none)', strings),
    'sonar_fleet_lost_at': Param([], 'the planned loss of each sonar_fleet vehicle, sim s (< 0: '
                                 'none; empty: none planned)'),
    # the navigation sensors; the defaults say nav_model truth (no sensor, odom the truth)
    **navspec.parameter_table(),
    **navsensors.SIM_PARAMETERS,
}
#: A covariance entry that says "not measured" (the REP 145 convention).
NOT_MEASURED = cdr.NOT_MEASURED


def imu_bytes(write, r: ImuReading) -> bytes:
    """sensor_msgs/Imu of an IMU reading, through ``write`` (a
    :class:`auv_common.cdr.StampedDoublesWriter` of the body frame; module docstring)."""
    return write(r.t_ns, cdr.imu_values(r))


def dvl_bytes(write, r: DvlReading) -> bytes:
    """geometry_msgs/TwistWithCovarianceStamped of a DVL reading (module docstring)."""
    return write(r.t_ns, cdr.dvl_values(r))


def depth_bytes(write, r: DepthReading) -> bytes:
    """geometry_msgs/PoseWithCovarianceStamped of a depth reading in map_ned: z alone."""
    return write(r.t_ns, cdr.pose_values((0.0, 0.0, r.z),
                                         (NOT_MEASURED, NOT_MEASURED, r.var)))


def fix_bytes(write, r: UsblFix) -> bytes:
    """geometry_msgs/PoseWithCovarianceStamped of a USBL fix, stamped with its measurement
    time; no fix: position 0 and covariance[0] = -1."""
    if r.position is None:
        return write(r.t_measured_ns, cdr.pose_values((0.0, 0.0, 0.0),
                                                      (NOT_MEASURED, 0.0, 0.0)))
    return write(r.t_measured_ns, cdr.pose_values(r.position, r.variance))


class SimNode(Node):
    """Vehicle simulator node (default name ``sim``; run it in the vehicle's namespace)."""

    def __init__(self, **kwargs):
        # its own raw /clock subscription gates the steps; use_sim_time would add a second
        # one, on every step, for nothing (its stamps come from the step counter)
        super().__init__('sim', **kwargs)
        v = declare_parameters(self, PARAMETERS)
        self.vehicle = Vehicle(VehicleConfig.from_parameters(v))
        self.params = self.vehicle.params
        self.dt = v['dt']
        self.dt_ns = step_ns(self.dt)
        self.done = Future()
        self.exit_code = 0
        self._clock_ns = -1
        self._tau: tuple[float, float, float, float] | None = None
        self._limits = self.vehicle.limits
        self.bad = BadInput(self.get_logger().warning, self.get_logger().info)

        self._write_odom = cdr.OdometryWriter(WORLD_FRAME, body_frame(self.get_namespace()))
        # the truth, and what the vehicle believes: the same bytes while navigation is the truth
        self._truth_pub = self.create_publisher(Odometry, TRUTH_TOPIC, qos.LOCKSTEP)
        # with a navigation model the vehicle believes its filter, whose node publishes odom
        self._navigates = self.vehicle.navigation is not None
        self._odom_pub = (None if self._navigates else
                          self.create_publisher(Odometry, 'odom', qos.LOCKSTEP))
        if self._navigates:
            body = body_frame(self.get_namespace())
            self._write_body = {n: cdr.StampedDoublesWriter(body, n)
                                for n in (cdr.IMU_DOUBLES, cdr.TWIST_COV_DOUBLES)}
            self._write_pose = cdr.StampedDoublesWriter(WORLD_FRAME, cdr.POSE_COV_DOUBLES)
            # handed to a navigation filter composed in this process as well (auv_common.handoff)
            self._imu_pub = handoff.publisher(self, Imu, 'imu', qos.LOCKSTEP)
            self._dvl_pub = handoff.publisher(self, TwistWithCovarianceStamped, 'dvl',
                                              qos.LOCKSTEP)
            self._depth_pub = handoff.publisher(self, PoseWithCovarianceStamped, 'depth',
                                                qos.LOCKSTEP)
            self._fix_pub = handoff.publisher(self, PoseWithCovarianceStamped, 'usbl/fix',
                                              qos.LOCKSTEP)
            self._range_pub = self.create_publisher(Range, 'usbl/range', qos.LOCKSTEP)
            self._range_frame = body
        self.create_subscription(WrenchStamped, 'thrust', self._on_thrust, qos.LOCKSTEP,
                                 raw=True)                # read from its bytes
        self.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK, raw=True)
        self._sonar_frame = sonar.sonar_frame(self.get_namespace())
        if self.vehicle.sonar is not None:
            self._returns_pub = self.create_publisher(PointCloud2, 'sonar', qos.LOCKSTEP)
            # handed to the world model of a formation node composed in this process too
            self._detections_pub = handoff.publisher(self, PointCloud2, 'sonar/detections',
                                                     qos.LOCKSTEP)
        self._see_fleet(v['sonar_fleet'], v['sonar_fleet_lost_at'])
        self._publish_odom()
        self.get_logger().info(
            f'vehicle {self.get_namespace()}: dt={self.dt} s, pose={list(v["initial_pose"])}, '
            f'current mean {list(v["current_mean"])} m/s sigma {list(v["current_sigma"])} m/s, '
            f'limits {list(self.params.max_thrust)}')

    @property
    def k(self) -> int:
        """The step of the state held now."""
        return self.vehicle.k

    @property
    def eta(self):
        """The pose held now, [x, y, z, psi] in map_ned [m, m, m, rad] (a (4,) array)."""
        return self.vehicle.eta

    @property
    def t_ns(self) -> int:
        """Simulated time of the state held now [ns]."""
        return self.vehicle.k * self.dt_ns

    def _publish_odom(self) -> None:
        v = self.vehicle
        if not v.lost:
            self._publish_ping()
        if self._navigates:         # the lost step too: the filter may publish its last odom
            self._publish_sensors()
        data = self._write_odom(self.t_ns, v.eta, v.nu)
        self._truth_pub.publish(data)
        if self._fleet and (v.k + 1) % v.ping_every == 0:
            self._fleet_pub.publish(data)
        if self._odom_pub is not None:
            self._odom_pub.publish(data)
        if v.lost:
            self.get_logger().info(f'lost as planned at t={self.t_ns / 1e9:.1f} s')
            self.done.set_result(0)

    def _see_fleet(self, names, lost_at) -> None:
        """Watch the true poses of the vehicles the sonar sees (none without a sonar)."""
        names = tuple(n.strip('/') for n in names if n.strip('/'))
        lost_at = list(lost_at)
        if lost_at and len(lost_at) != len(names):
            raise ParameterError('sonar_fleet_lost_at', f'must hold one time per sonar_fleet '
                                 f'name ({len(names)}) or none', lost_at)
        self._fleet = names if self.vehicle.sonar is not None else ()
        self._fleet_gone = {n: round(t / self.dt) for n, t in zip(names, lost_at, strict=False)
                            if t >= 0}
        self._fleet_at: dict[int, dict[str, tuple[float, float, float]]] = {}
        self._fleet_frames = {body_frame(n).encode(): n for n in self._fleet}
        # seeing is mutual: the launcher gives the mission's sonar to every hull and the
        # others as its fleet, so a simulator that sees the fleet is seen by it and sends it
        # its truth (a hull in another's sonar_fleet that sent nothing would stall its pings)
        if self._fleet:
            self._fleet_pub = self.create_publisher(Odometry, FLEET_TRUTH_TOPIC, qos.LOCKSTEP)
            self.create_subscription(Odometry, FLEET_TRUTH_TOPIC, self._on_fleet, qos.LOCKSTEP,
                                     raw=True)
            self.create_subscription(DiagnosticArray, LOST_TOPIC, self._on_lost, qos.HISTORY)

    def _gone(self, name: str, k: int) -> bool:
        return k >= self._fleet_gone.get(name, k + 1)

    def _on_fleet(self, data: bytes) -> None:
        # only the step before a ping counts: the ping sees the fleet where it was then
        read = unreadable.read(self.bad, FLEET_TRUTH_TOPIC, cdr.odometry_frames_pose, data,
                               'odometry', 'readable truth')
        if read is None:
            return
        self.bad.valid(FLEET_TRUTH_TOPIC)
        sec, nsec, _, child, (x, y, z, *_) = read
        name = self._fleet_frames.get(child)       # None: this vehicle's own, or a stranger
        t_ns = sec * 1_000_000_000 + nsec
        k = t_ns // self.dt_ns
        if (name is None or k < self.k - 1 or t_ns != k * self.dt_ns
                or (k + 1) % self.vehicle.ping_every):
            return
        self._fleet_at.setdefault(k, {})[name] = (x, y, z)
        self._try_step()

    def _on_lost(self, msg: DiagnosticArray) -> None:
        for e in convert.lost_of(msg):
            if e.name in self._fleet:
                step = e.step if e.step >= 0 else self.k
                self._fleet_gone[e.name] = min(self._fleet_gone.get(e.name, step), step)
        self._try_step()

    def _fleet_ready(self) -> bool:
        """Whether the step from k may be taken: a ping at k + 1 needs the fleet at k."""
        if not self._fleet or (self.k + 1) % self.vehicle.ping_every:
            return True
        seen = self._fleet_at.get(self.k, {})
        return all(n in seen or self._gone(n, self.k) for n in self._fleet)

    def _fleet_seen(self) -> np.ndarray | None:
        """(M, 3) true positions at k - 1 of the vehicles the ping at k sees, or None."""
        k = self.k - 1
        seen = self._fleet_at.pop(k, {})
        for old in [j for j in self._fleet_at if j < k]:
            del self._fleet_at[old]
        rows = [seen[n] for n in self._fleet if n in seen and not self._gone(n, k)]
        return np.array(rows) if rows else None

    def _publish_ping(self) -> None:
        if not self.vehicle.pings_now:
            return
        result = self.vehicle.ping(self._fleet_seen() if self._fleet else None)
        if result is None:
            return
        self._returns_pub.publish(cdr.cloud_bytes(self.t_ns, self._sonar_frame, result.returns,
                                                  sonar.RETURN_FIELDS))
        self._detections_pub.publish(cdr.cloud_bytes(self.t_ns, self._sonar_frame,
                                                     sonar.detections_rows(result),
                                                     sonar.DETECTION_FIELDS))

    def _publish_sensors(self) -> None:
        r = self.vehicle.sensors()
        if r.imu is not None:
            self._imu_pub.publish(imu_bytes(self._write_body[cdr.IMU_DOUBLES], r.imu))
        if r.dvl is not None:
            self._dvl_pub.publish(dvl_bytes(self._write_body[cdr.TWIST_COV_DOUBLES], r.dvl))
        if r.depth is not None:
            self._depth_pub.publish(depth_bytes(self._write_pose, r.depth))
        if r.fix is not None:
            self._fix_pub.publish(fix_bytes(self._write_pose, r.fix))
        if r.station is not None:
            assert self.vehicle.navigation is not None
            self._range_pub.publish(convert.station_range_msg(
                r.station.t_sent_ns, self._range_frame, r.station,
                self.vehicle.navigation.usbl.max_range))

    def _on_clock(self, data: bytes) -> None:
        stamp = unreadable.read(self.bad, '/clock', stamp_from_cdr, data, 'clock',
                                'next tick')          # rosgraph_msgs/Clock: a bare Time
        if stamp is None:
            return
        if stamp < self._clock_ns:
            self.bad.bad('/clock', 'went backwards', 'ignored, the newest time kept (the '
                         'simulator never steps back or twice)',
                         f'{stamp / 1e9:.3f} s after {self._clock_ns / 1e9:.3f} s')
            return
        self.bad.valid('/clock')
        self._clock_ns = stamp
        self._try_step()

    def _on_thrust(self, data: bytes) -> None:
        wrench = unreadable.read(self.bad, 'thrust', cdr.wrench, data, 'wrench', 'thrust')
        if wrench is None:
            return
        stamp, tau = wrench
        if stamp != self.t_ns:
            self.get_logger().warn(f'ignoring thrust stamped {stamp / 1e9:.3f} s: '
                                   f'waiting for {self.t_ns / 1e9:.3f} s',
                                   throttle_duration_sec=2.0)
            return
        if not all(math.isfinite(v) for v in tau):
            self.bad.bad('thrust', 'non-finite wrench', 'zero thrust for the step',
                         f'{list(tau)} at t={stamp / 1e9:.3f} s')
            tau = (0.0, 0.0, 0.0, 0.0)
        elif any(abs(v) > m for v, m in zip(tau, self._limits, strict=True)):
            self.bad.bad('thrust', 'beyond the actuator limits', 'saturated to the limits',
                         f'{list(tau)} at t={stamp / 1e9:.3f} s, limits {list(self._limits)}')
        else:
            self.bad.valid('thrust')
        self._tau = tau
        self._try_step()

    def _try_step(self) -> None:
        if (self._tau is None or self._clock_ns < self.t_ns or self.done.done()
                or not self._fleet_ready()):
            return
        tau, self._tau = self._tau, None
        self.vehicle.step(tau)
        self._publish_odom()


def main(args=None) -> int:
    """Run ``auv-sim``; its exit status (:func:`auv_common.node.run`)."""
    return run(SimNode, prog='auv-sim', args=args)


if __name__ == '__main__':
    sys.exit(main())
