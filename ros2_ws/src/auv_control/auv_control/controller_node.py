"""``auv-controller``: the sliding-mode controller of one vehicle (README "Lockstep time", step 3).

When ``odom(t_k)`` arrives the controller uses ``reference(t_k)``, waiting for it up to
``reference_grace`` wall seconds (``start_grace`` before the first reference ever arrives, to
cover discovery and planning). If it has not come by then it falls back, and says why
(throttled): to the newest reference if that is at most ``reference_timeout`` sim seconds old;
else to station-keeping at the pose the vehicle had when the reference went stale; or to zero
thrust when there never was a reference. Non-finite odometry gives zero thrust; a malformed or
non-finite reference counts as missing. A valid ``reference(t_k)`` resumes tracking. Every
``odom(t_k)`` is answered by exactly one ``thrust(t_k)`` (stamp = odom stamp), so the simulator
never stalls because of the controller.
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from auv_sim.errors import ParameterError
from auv_sim.messages import LOCKSTEP_QOS, NS_PER_S
from auv_sim.params import load_vehicle_params
from auv_sim.sim_node import declare, positive, run, with_sim_time

from .errors import GainError, InputError
from .messages import ControlMessages, odom_to_state, reference_from_msg
from .smc import Reference, SlidingModeController, SmcGains

_ZERO = (0.0, 0.0, 0.0, 0.0)
_KEEP_REFERENCES = 200          # exact-stamp references kept for odometry still to come


class ControllerNode(Node):
    """SMC node (default name ``controller``; run it in the vehicle's namespace)."""

    def __init__(self, **kwargs):
        super().__init__('controller', **with_sim_time(kwargs))
        defaults = SmcGains()
        params_file = declare(self, 'params_file', '',
                              'vehicle YAML of the model (empty: auv_sim\'s shipped file)')
        gains = {}
        for name, unit in (('lam', '1/s'), ('c', '1/s'), ('k', 'm/s^2 | rad/s^2'),
                           ('phi', 'm/s | rad/s')):
            gains[name] = declare(self, name, list(getattr(defaults, name)),
                                  f'SMC gain {name} per axis [x, y, z, yaw] [{unit}], > 0')
        switching = declare(self, 'switching', 'sat',
                            "'sat' (boundary layer, default) or 'sgn' (the paper's sign)")
        self.grace = positive('reference_grace', declare(
            self, 'reference_grace', 1.0,
            'wall seconds to wait for reference(t_k) after odom(t_k) before falling back'))
        self.start_grace = positive('start_grace', declare(
            self, 'start_grace', 10.0,
            'wall seconds to wait for the very first reference (discovery, planning)'))
        self.timeout_ns = int(round(positive('reference_timeout', declare(
            self, 'reference_timeout', 1.0,
            'sim seconds a fallback reference may be old before holding position')) * NS_PER_S))
        try:
            self.gains = SmcGains(**gains, switching=switching)
        except GainError as exc:
            raise ParameterError(exc.key, str(exc).split(': ', 1)[1]) from None
        self.params = load_vehicle_params(params_file or None)
        self.law = SlidingModeController(self.params, self.gains)

        self._refs: dict[int, Reference] = {}
        self._newest: tuple[int, Reference] | None = None
        self._hold: Reference | None = None
        self._pending: tuple[int, tuple, tuple, float] | None = None
        self._last_odom_ns = -1

        self._out = ControlMessages(self.get_namespace())
        self._thrust_pub = self.create_publisher(WrenchStamped, 'thrust', LOCKSTEP_QOS)
        self._error_pub = self.create_publisher(JointState, 'control/error', LOCKSTEP_QOS)
        self._surface_pub = self.create_publisher(JointState, 'control/surface', LOCKSTEP_QOS)
        self.create_subscription(MultiDOFJointTrajectory, 'reference', self._on_reference,
                                 LOCKSTEP_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, LOCKSTEP_QOS)
        self.create_timer(min(0.05, self.grace / 4), self._check_grace,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'SMC gains {self.gains}; reference grace {self.grace} s, '
                               f'timeout {self.timeout_ns / 1e9} s')

    # ---- inputs -------------------------------------------------------------------------
    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        try:
            stamp, ref = reference_from_msg(msg)
        except InputError as exc:
            self.get_logger().warn(f'ignoring reference: {exc}', throttle_duration_sec=2.0)
            return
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
            self._control(t_ns, eta, nu, self._refs.pop(stamp))

    def _on_odom(self, msg: Odometry) -> None:
        t_ns, eta, nu = odom_to_state(msg)
        if t_ns <= self._last_odom_ns:
            return                                          # duplicate (transient-local replay)
        if self._pending is not None:                       # a newer step overtakes: settle it
            self._fallback('odometry of the next step arrived first')
        self._last_odom_ns = t_ns
        for old in [s for s in self._refs if s < t_ns]:
            del self._refs[old]
        if not all(map(math.isfinite, (*eta, *nu))):
            self.get_logger().error(f'non-finite odometry at t={t_ns / 1e9:.3f} s: zero thrust',
                                    throttle_duration_sec=2.0)
            self._thrust_pub.publish(self._out.fill_thrust(t_ns, _ZERO))
            return
        ref = self._refs.pop(t_ns, None)
        if ref is not None:
            self._control(t_ns, eta, nu, ref)
        else:
            self._pending = (t_ns, eta, nu, time.monotonic())

    def _check_grace(self) -> None:
        if self._pending is None:
            return
        grace = self.grace if self._newest is not None else self.start_grace
        if time.monotonic() - self._pending[3] > grace:
            self._fallback(f'no reference within {grace:g} s')

    # ---- decisions ----------------------------------------------------------------------
    def _fallback(self, why: str) -> None:
        t_ns, eta, nu, _ = self._pending
        self._pending = None
        log = self.get_logger()
        at = f't={t_ns / 1e9:.3f} s'
        if self._newest is not None and t_ns - self._newest[0] <= self.timeout_ns:
            log.warn(f'{at}: {why}; using the reference of t={self._newest[0] / 1e9:.3f} s',
                     throttle_duration_sec=2.0)
            self._control(t_ns, eta, nu, self._newest[1], resume=False)
        elif self._newest is not None:
            if self._hold is None:
                self._hold = Reference.hold(eta)
            log.warn(f'{at}: {why}; reference stale (newest t={self._newest[0] / 1e9:.3f} s): '
                     f'holding position at {[round(v, 2) for v in self._hold.pose]}',
                     throttle_duration_sec=2.0)
            self._control(t_ns, eta, nu, self._hold, resume=False)
        else:
            log.warn(f'{at}: {why}; never had a reference: zero thrust',
                     throttle_duration_sec=2.0)
            self._thrust_pub.publish(self._out.fill_thrust(t_ns, _ZERO))

    def _control(self, t_ns: int, eta, nu, ref: Reference, *, resume: bool = True) -> None:
        if resume and self._hold is not None:
            self.get_logger().info(f't={t_ns / 1e9:.3f} s: reference back, tracking again')
            self._hold = None
        out = self.law.compute(eta, nu, ref)      # inputs were checked finite: cannot raise
        self._thrust_pub.publish(self._out.fill_thrust(t_ns, out.tau))
        self._error_pub.publish(self._out.fill_error(t_ns, out.error, out.error_rate))
        self._surface_pub.publish(self._out.fill_surface(t_ns, out.surface))


def main(args=None) -> int:
    return run(ControllerNode, 'auv-controller', args)


if __name__ == '__main__':
    sys.exit(main())
