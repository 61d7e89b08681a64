"""``auv-controller``: the sliding-mode controller of one vehicle (README "Lockstep time", step 3).

When ``odom(t_k)`` arrives the controller uses ``reference(t_k)``, waiting for it up to
``reference_grace`` wall seconds (``start_grace`` before the first reference ever arrives, to
cover discovery and planning). If it has not come by then it falls back, and says why
(throttled): to the newest reference if that is at most ``reference_timeout`` sim seconds old;
else to station-keeping at the pose the vehicle had when the reference went stale; or to zero
thrust when there never was a reference. A valid ``reference(t_k)`` resumes tracking. Every
``odom(t_k)`` is answered by exactly one ``thrust(t_k)`` (stamp = odom stamp), so the simulator
never stalls because of the controller. On an estimate (``handover`` > 0) the law steers by
the odometry's position with each correction of the filter handed over in ``handover`` s
(:mod:`auv_common.handover`), as the formation node does, so a fix does not jolt the thrust,
and reads its velocity through the model-aided low-pass ``velocity_filter``; with
``velocity_disturbance`` > 0 that low-pass learns what its model misses from the vehicle's own
IMU (``imu``, handed over in process by a simulator composed beside it,
:mod:`auv_common.handoff`), and a step whose IMU sample is due (every ``imu_steps`` steps)
waits for it as it waits for nothing else but its odometry.

Bad input (logged once per reason until valid input returns, :mod:`auv_common.badinput`):
non-finite odometry is answered with zero thrust for its step (there is no state to control);
odometry stamped off the ``dt`` grid is ignored (the step waits for the real one);
a reference without a point or not finite is the step's reference gone bad: the step falls
back at once, as for a missing one, without waiting for the grace. An IMU message that cannot
be read, or stamped off its schedule, is ignored (the step waits for the real one); one whose
acceleration is not finite is the step's sample gone bad: the step goes on without learning
from it.
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from auv_common import cdr, handoff, qos
from auv_common.badinput import BadInput
from auv_common.errors import ParameterError
from auv_common.frames import body_frame
from auv_common.handover import Handover
from auv_common.node import run
from auv_common.params import (
    Param,
    choice,
    declare_parameters,
    non_negative,
    positive,
    vector,
)
from auv_common.reference import Reference
from auv_common.stamps import NS_PER_S, stamp_or_none, step_ns
from auv_control.smc import (
    AXES,
    GAIN_PARAMETERS,
    SlidingModeController,
    SmcGains,
    Switching,
    VelocityFilter,
)
from auv_sim.params import load_vehicle_params

_GAINS = SmcGains()


def _steps(name: str, value) -> int:
    """An integer >= 1 (steps between samples)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ParameterError(name, 'must be an integer >= 1', value)
    return value


PARAMETERS = {
    'dt': Param(0.1, 'lockstep step [s] (must equal the simulator\'s): odometry stamped off '
                'its grid is ignored', positive),
    'params_file': Param('', "vehicle YAML of the model (empty: auv_sim's shipped file)"),
    'lam': Param(list(_GAINS.lam), 'SMC Lambda per axis [x, y, z, yaw] [1/s], > 0', vector(4)),
    'c': Param(list(_GAINS.c), 'SMC reaching rate c per axis [1/s], > 0', vector(4)),
    'k': Param(list(_GAINS.k), 'SMC switching gain K per axis [m/s^2 | rad/s^2], >= 0 (0: '
               'equivalent control alone)', vector(4)),
    'phi': Param(list(_GAINS.phi), 'boundary layer per axis [m/s | rad/s], > 0', vector(4)),
    'switching': Param('sat', "'sat' (boundary layer, default) or 'sgn' (the paper's sign)",
                       choice(Switching)),
    'velocity_filter': Param(0.0, "time constant of the model-aided low-pass of the odometry's "
                             'velocity before the law reads it [s], >= 0 (0: as received; '
                             'the launcher sets it on a navigation estimate)', non_negative),
    'velocity_model': Param(True, 'predict the filtered velocity with the vehicle model and the '
                            'commands sent (false: a plain low-pass, the control for what '
                            'the prediction does)'),
    'velocity_disturbance': Param(0.0, 'time constant over which the velocity filter learns '
                                  "from the IMU's acceleration (imu) what its model misses "
                                  '[s], >= 0 (0: the model alone; the launcher sets it on a '
                                  'navigation estimate)', non_negative),
    'imu_steps': Param(1, 'steps between two IMU samples, >= 1 (read only while the filter '
                       'learns from them)', _steps),
    'handover': Param(0.0, 'time constant over which a correction of the odometry\'s position '
                      'reaches the position the law steers by [s], >= 0 (0: at once; the '
                      'launcher sets it on a navigation estimate)', non_negative),
    'reference_grace': Param(1.0, 'wall seconds to wait for reference(t_k) after odom(t_k) '
                             'before falling back', positive),
    'start_grace': Param(10.0, 'wall seconds to wait for the very first reference '
                         '(discovery, planning)', positive),
    'reference_timeout': Param(1.0, 'sim seconds a fallback reference may be old before '
                               'holding position', positive),
    'lost_at': Param(-1.0, 'the vehicle ends at this sim time, s (< 0: never)'),
}
_ZERO = (0.0, 0.0, 0.0, 0.0)

_KEEP_REFERENCES = 200          # exact-stamp references kept for odometry still to come
_REFERENCE_RESPONSE = ('the step falls back at once as for a missing reference (the last valid '
                       'one while at most reference_timeout old, then station keeping; zero '
                       'thrust before any)')


class ControllerNode(Node):
    """SMC node (default name ``controller``; run it in the vehicle's namespace)."""

    def __init__(self, **kwargs):
        # data, not time, paces it (its stamps come from the step counter): no /clock
        # subscription, which every use_sim_time node would add on every step
        super().__init__('controller', **kwargs)
        v = declare_parameters(self, PARAMETERS)
        self.dt_ns = step_ns(v['dt'])
        self.grace = v['reference_grace']
        self.start_grace = v['start_grace']
        self.timeout_ns = int(round(v['reference_timeout'] * NS_PER_S))
        self.gains = SmcGains(**{k: v[k] for k in GAIN_PARAMETERS})
        self.params = load_vehicle_params(v['params_file'] or None)
        self.law = SlidingModeController(self.params, self.gains)
        self.velocity = VelocityFilter(v['velocity_filter'],
                                       self.params if v['velocity_model'] else None,
                                       v['velocity_disturbance'])
        self.imu_steps = v['imu_steps']
        self.handover = Handover(v['handover'])
        self.lost_ns = (int(round(v['lost_at'] * NS_PER_S)) if v['lost_at'] >= 0 else None)
        self.done = Future()
        self.exit_code = 0

        self._refs: dict[int, Reference | None] = {}   # None: that step's reference was bad
        self._newest: tuple[int, Reference] | None = None
        self._hold: Reference | None = None
        self._pending: tuple[int, tuple, tuple, float] | None = None
        self._last_odom_ns = -1
        # with a filter that learns from the IMU: each sample by its stamp (None: a bad one),
        # and the odometry of a step whose sample has not come yet
        self._accel: dict[int, tuple[float, float, float] | None] = {}
        self._waiting: tuple[int, tuple, tuple, float] | None = None
        self.bad = BadInput(self.get_logger().warning, self.get_logger().info)

        self._write_thrust = cdr.WrenchWriter(body_frame(self.get_namespace()))
        self._write_error = cdr.JointStateWriter(AXES)
        self._thrust_pub = self.create_publisher(WrenchStamped, 'thrust', qos.LOCKSTEP)
        self._error_pub = self.create_publisher(JointState, 'control/error', qos.LOCKSTEP)
        # both read raw, straight from their bytes (auv_common.cdr: a tenth of the cost of
        # deserialising the messages, every step)
        self.create_subscription(MultiDOFJointTrajectory, 'reference', self._on_reference,
                                 qos.LOCKSTEP, raw=True)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos.LOCKSTEP, raw=True)
        if self.velocity.learns:           # the simulator's bytes, handed over when composed
            handoff.subscribe(self, Imu, 'imu', self._on_imu, qos.LOCKSTEP)
        self.create_timer(min(0.05, self.grace / 4), self._check_grace,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        learns = (f', learning from the IMU over {self.velocity.disturbance:g} s'
                  if self.velocity.learns else '')
        self.get_logger().info(f'SMC gains {self.gains}; velocity filter '
                               f'{self.velocity.tau:g} s{learns}; reference grace {self.grace} s, '
                               f'timeout {self.timeout_ns / 1e9} s')

    # ---- inputs -------------------------------------------------------------------------
    def _on_reference(self, data: bytes) -> None:
        try:
            point = cdr.reference_full(data)
        except cdr.CdrError as exc:
            self._bad_reference(data, 'unreadable reference', str(exc))
            return
        if point is None:
            self._bad_reference(data, 'no point with a transform', '')
            return
        stamp, _, pose, velocity, acceleration = point
        ref = Reference(pose, velocity, acceleration)
        if not ref.is_finite():
            self._bad_reference(data, 'non-finite reference', f'reference is not finite: {ref}')
            return
        self.bad.valid('reference')
        if stamp < self._last_odom_ns and (self._pending is None or stamp != self._pending[0]):
            return                                          # late: that step is done
        self._refs[stamp] = ref
        if len(self._refs) > _KEEP_REFERENCES:
            for old in sorted(self._refs)[: len(self._refs) - _KEEP_REFERENCES]:
                del self._refs[old]
        if self._newest is None or stamp >= self._newest[0]:
            self._newest = (stamp, ref)
        if self._pending is not None and self._pending[0] == stamp:
            t_ns, eta, nu, _ = self._pending
            self._pending = None
            del self._refs[stamp]
            self._control(t_ns, eta, nu, ref)

    def _bad_reference(self, data: bytes, reason: str, detail: str) -> None:
        stamp = stamp_or_none(data)
        if stamp is None:
            stamp = -1                                      # bytes without a step
        self.bad.bad('reference', reason, _REFERENCE_RESPONSE, f't={stamp / 1e9:.3f} s: {detail}')
        if self._pending is not None and self._pending[0] == stamp:
            self._fallback('reference(t_k) is bad', quiet=True)
        elif stamp > self._last_odom_ns:
            self._refs[stamp] = None                        # its odometry falls back at once

    def _on_odom(self, data: bytes) -> None:
        try:
            t_ns, eta, nu = cdr.odometry_state(data)
        except cdr.CdrError as exc:
            self.bad.bad('odom', 'unreadable odometry', 'ignored (the step waits for it)',
                         str(exc))
            return
        if t_ns <= self._last_odom_ns or self.done.done():
            return                                          # duplicate (transient-local replay)
        if t_ns % self.dt_ns:
            # answered, it would stand for a step: the real odom(t_k) after it would then look
            # like a replay, and the simulator would wait for thrust(t_k) forever
            self.bad.bad('odom', 'stamp off the step grid', 'ignored (the step waits for the '
                         'real one)', f't={t_ns} ns, steps of {self.dt_ns} ns')
            return
        if self.lost_ns is not None and t_ns >= self.lost_ns:
            self.get_logger().info(f'lost as planned at t={t_ns / 1e9:.1f} s')
            self.done.set_result(0)
            return
        if self._waiting is not None:                       # a newer step overtakes the one
            self._settle_waiting('odometry of the next step arrived first')   # its IMU owes
        if self._pending is not None:                       # a newer step overtakes: settle it
            self._fallback('odometry of the next step arrived first')
        self._last_odom_ns = t_ns
        for old in [s for s in self._refs if s < t_ns]:
            del self._refs[old]
        for old in [s for s in self._accel if s < t_ns]:
            del self._accel[old]
        if not all(map(math.isfinite, (*eta, *nu))):
            self.bad.bad('odom', 'non-finite odometry', 'zero thrust for the step (no state to '
                         'control from)', f't={t_ns / 1e9:.3f} s: eta={list(eta)}, '
                         f'nu={list(nu)}')
            self._publish_thrust(t_ns, _ZERO)
            return
        self.bad.valid('odom')
        if self.velocity.learns and (t_ns // self.dt_ns) % self.imu_steps == 0 \
                and t_ns not in self._accel:
            self._waiting = (t_ns, eta, nu, time.monotonic())   # its IMU sample is to come
            return
        self._take_odom(t_ns, eta, nu)

    def _on_imu(self, data: bytes) -> None:
        try:
            t_ns, accel = cdr.imu_acceleration(data)
        except cdr.CdrError as exc:
            self.bad.bad('imu', 'unreadable IMU message', 'ignored (the step waits for the real '
                         'one)', str(exc))
            return
        if t_ns <= self._last_odom_ns and (self._waiting is None or self._waiting[0] != t_ns):
            return                                          # that step is done (a replay)
        step, off = divmod(t_ns, self.dt_ns)
        if off or step % self.imu_steps:
            self.bad.bad('imu', 'stamp off its schedule', 'ignored (the step waits for the '
                         'real one)', f't={t_ns} ns, a sample every {self.imu_steps} steps of '
                         f'{self.dt_ns} ns')
            return
        if all(map(math.isfinite, accel)):
            self.bad.valid('imu')
            self._accel[t_ns] = accel
        else:
            self.bad.bad('imu', 'non-finite acceleration', 'the step goes on without learning '
                         'from it', f't={t_ns / 1e9:.3f} s: {list(accel)}')
            self._accel[t_ns] = None
        if self._waiting is not None and self._waiting[0] == t_ns:
            waiting, self._waiting = self._waiting, None
            self._take_odom(*waiting[:3])

    def _settle_waiting(self, why: str) -> None:
        """Answer the step waiting for its IMU sample without learning from it."""
        assert self._waiting is not None
        t_ns, eta, nu, _ = self._waiting
        self._waiting = None
        self.get_logger().warn(f't={t_ns / 1e9:.3f} s: {why}; the step goes on without '
                               'learning from the IMU', throttle_duration_sec=2.0)
        self._take_odom(t_ns, eta, nu)

    def _take_odom(self, t_ns: int, eta, nu) -> None:
        """Odometry of step t_ns, checked, with its IMU sample here if one is due."""
        accel = self._accel.pop(t_ns, None)          # older samples went in _on_odom
        if accel is not None:
            self.velocity.measured(accel)
        eta = (*self.handover(t_ns, eta, eta[3], nu), eta[3])      # as it is with tau 0
        nu = self.velocity(t_ns, nu)
        if t_ns not in self._refs:
            self._pending = (t_ns, eta, nu, time.monotonic())
            return
        ref = self._refs.pop(t_ns)
        if ref is not None:
            self._control(t_ns, eta, nu, ref)
        else:
            self._pending = (t_ns, eta, nu, time.monotonic())
            self._fallback('reference(t_k) was bad', quiet=True)

    def _check_grace(self) -> None:
        # a sample that never comes (its publisher gone): the safety net, with the grace of
        # discovery, as the sample's stamp decides the flight and its arrival time must not
        if (self._waiting is not None
                and time.monotonic() - self._waiting[3] > self.start_grace):
            self._settle_waiting(f'no IMU sample within {self.start_grace:g} s')
        if self._pending is None:
            return
        grace = self.grace if self._newest is not None else self.start_grace
        if time.monotonic() - self._pending[3] > grace:
            self._fallback(f'no reference within {grace:g} s')

    # ---- decisions ----------------------------------------------------------------------
    def _fallback(self, why: str, *, quiet: bool = False) -> None:
        """Answer the pending step without its reference. ``quiet``: the reason was logged
        already (a bad reference, :attr:`bad`), so the per-step lines are left out."""
        assert self._pending is not None
        t_ns, eta, nu, _ = self._pending
        self._pending = None
        log = self.get_logger()
        at = f't={t_ns / 1e9:.3f} s'
        if self._newest is not None and t_ns - self._newest[0] <= self.timeout_ns:
            if not quiet:
                log.warn(f'{at}: {why}; using the reference of t={self._newest[0] / 1e9:.3f} s',
                         throttle_duration_sec=2.0)
            self._control(t_ns, eta, nu, self._newest[1], resume=False)
        elif self._newest is not None:
            if self._hold is None:
                self._hold = Reference.hold(eta)
            if not quiet:
                log.warn(f'{at}: {why}; reference stale (newest t={self._newest[0] / 1e9:.3f} '
                         f's): holding position at {[round(v, 2) for v in self._hold.pose]}',
                         throttle_duration_sec=2.0)
            self._control(t_ns, eta, nu, self._hold, resume=False)
        else:
            if not quiet:
                log.warn(f'{at}: {why}; never had a reference: zero thrust',
                         throttle_duration_sec=2.0)
            self._publish_thrust(t_ns, _ZERO)

    def _control(self, t_ns: int, eta, nu, ref: Reference, *, resume: bool = True) -> None:
        if resume and self._hold is not None:
            self.get_logger().info(f't={t_ns / 1e9:.3f} s: reference back, tracking again')
            self._hold = None
        out = self.law.compute(eta, nu, ref)      # inputs were checked finite: cannot raise
        self._publish_thrust(t_ns, out.tau)
        # one message for the record: error e (position), its rate (velocity), the sliding
        # surface s (effort), per axis x, y, z, yaw
        self._error_pub.publish(self._write_error(t_ns, out.error, out.error_rate, out.surface))

    def _publish_thrust(self, t_ns: int, tau) -> None:
        self._thrust_pub.publish(self._write_thrust(t_ns, tau))
        self.velocity.commanded(tau, t_ns)


def main(args=None) -> int:
    """Entry point of ``auv-controller``: run one vehicle's controller node, return its status."""
    return run(ControllerNode, prog='auv-controller', args=args)


if __name__ == '__main__':
    sys.exit(main())
