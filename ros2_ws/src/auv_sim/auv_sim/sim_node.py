"""``auv-sim``: one vehicle's dynamics in lockstep (README "Lockstep time", step 4).

Publishes ``odom(t_0)`` at start-up; then, for each step k, waits for ``thrust`` stamped t_k and
for ``/clock >= t_k``, saturates the thrust, integrates one dt with RK4 (with the ocean current)
and publishes ``odom(t_{k+1})``. A thrust whose stamp is not the awaited one is ignored (with a
throttled warning). Stamps come from the step counter only.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from .current import CurrentParams, OceanCurrent
from .dynamics import saturate
from .errors import ParameterError
from .integrator import vehicle_step
from .kinematics import wrap_angle
from .messages import (
    CLOCK_QOS,
    LOCKSTEP_QOS,
    fill_odometry,
    new_odometry,
    stamp_from_cdr,
    step_ns,
    wrench_to_tau,
)
from .params import load_vehicle_params


def with_sim_time(kwargs: dict) -> dict:
    """kwargs for Node with use_sim_time defaulting to True (a caller's override wins)."""
    overrides = list(kwargs.get('parameter_overrides') or [])
    if not any(p.name == 'use_sim_time' for p in overrides):
        overrides.append(Parameter('use_sim_time', Parameter.Type.BOOL, True))
    return {**kwargs, 'parameter_overrides': overrides}


def declare(node: Node, name: str, default, description: str):
    # dynamic_typing: [0, 0, 5, 0] and [0.0, 0.0, 5.0, 0.0] are both fine; the node validates.
    return node.declare_parameter(
        name, default, ParameterDescriptor(description=description, dynamic_typing=True)).value


def finite_vector(name: str, value, n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterError(name, f'must be {n} numbers', value) from None
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ParameterError(name, f'must be {n} finite numbers', list(value))
    return out


def positive(name: str, value) -> float:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ParameterError(name, 'must be a positive number', value)
    return float(value)


class SimNode(Node):
    """Vehicle simulator node (default name ``sim``; run it in the vehicle's namespace)."""

    def __init__(self, **kwargs):
        super().__init__('sim', **with_sim_time(kwargs))
        dt = positive('dt', declare(self, 'dt', 0.1, 'lockstep period [s]'))
        pose = finite_vector('initial_pose', declare(
            self, 'initial_pose', [0.0, 0.0, 0.0, 0.0],
            'initial [x, y, z, psi] in map_ned [m, m, m, rad]'), 4)
        velocity = finite_vector('initial_velocity', declare(
            self, 'initial_velocity', [0.0, 0.0, 0.0, 0.0],
            'initial body velocity [u, v, w, r] [m/s, m/s, m/s, rad/s]'), 4)
        params_file = declare(self, 'params_file', '',
                              'vehicle YAML (empty: the shipped auv_sim/config/vehicle.yaml)')
        mean = finite_vector('current_mean', declare(
            self, 'current_mean', [0.0, 0.0, 0.0], 'mean ocean current in map_ned [m/s]'), 3)
        sigma = finite_vector('current_sigma', declare(
            self, 'current_sigma', [0.0, 0.0, 0.0],
            'stationary std of the Gauss-Markov current per axis [m/s]'), 3)
        tc = declare(self, 'current_time_constant', 60.0, 'Gauss-Markov time constant [s]')
        seed = declare(self, 'seed', 0, 'seed of the current process (int >= 0)')
        if not isinstance(seed, int) or seed < 0:
            raise ParameterError('seed', 'must be an integer >= 0', seed)

        self.params = load_vehicle_params(params_file or None)
        self.current = OceanCurrent(CurrentParams(mean=mean, sigma=sigma, time_constant=tc),
                                    np.random.default_rng(seed))
        self.dt = dt
        self.dt_ns = step_ns(dt)
        self.k = 0
        self.eta = np.array(pose)
        self.eta[3] = wrap_angle(float(self.eta[3]))
        self.nu = np.array(velocity)
        self._clock_ns = -1
        self._tau: tuple[float, float, float, float] | None = None

        self._odom = new_odometry(self.get_namespace())
        self._odom_pub = self.create_publisher(Odometry, 'odom', LOCKSTEP_QOS)
        self.create_subscription(WrenchStamped, 'thrust', self._on_thrust, LOCKSTEP_QOS)
        self.create_subscription(Clock, '/clock', self._on_clock, CLOCK_QOS, raw=True)
        self._publish_odom()
        self.get_logger().info(
            f'vehicle {self.get_namespace()}: dt={dt} s, pose={list(pose)}, current mean '
            f'{list(mean)} m/s sigma {list(sigma)} m/s, limits {list(self.params.max_thrust)}')

    @property
    def t_ns(self) -> int:
        """Simulated time of the state held now [ns]."""
        return self.k * self.dt_ns

    def _publish_odom(self) -> None:
        self._odom_pub.publish(fill_odometry(self._odom, self.t_ns, self.eta, self.nu))

    def _on_clock(self, data: bytes) -> None:
        # rosgraph_msgs/Clock is a bare builtin_interfaces/Time: the same CDR layout as a
        # header stamp at offset 4.
        self._clock_ns = stamp_from_cdr(data)
        self._try_step()

    def _on_thrust(self, msg: WrenchStamped) -> None:
        stamp, tau = wrench_to_tau(msg)
        if stamp != self.t_ns:
            self.get_logger().warn(f'ignoring thrust stamped {stamp / 1e9:.3f} s: '
                                   f'waiting for {self.t_ns / 1e9:.3f} s',
                                   throttle_duration_sec=2.0)
            return
        if not all(math.isfinite(v) for v in tau):
            self.get_logger().warn(f'non-finite thrust {tau} at {stamp / 1e9:.3f} s: using zero',
                                   throttle_duration_sec=2.0)
            tau = (0.0, 0.0, 0.0, 0.0)
        self._tau = tau
        self._try_step()

    def _try_step(self) -> None:
        if self._tau is None or self._clock_ns < self.t_ns:
            return
        tau = saturate(self.params, self._tau)
        self._tau = None
        state = vehicle_step(self.params, self.eta, self.nu, tau, self.dt, self.current.velocity)
        self.current.step(self.dt)
        self.eta, self.nu = state.eta, state.nu
        self.k += 1
        self._publish_odom()


def localhost_only() -> None:
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def make_executor(context=None):
    """rclpy's EventsExecutor (about twice the message rate of the single-threaded one here).

    Its ``spin()`` and ``spin_until_future_complete()`` without a timeout never run a callback
    in rclpy 7.1.6 (checked here), so `spin_node` spins it in bounded slices. The
    multi-threaded executor is much slower (ROS2-NOTES). ``AUV_EXECUTOR=single`` selects
    rclpy's SingleThreadedExecutor instead (for comparison).
    """
    if os.environ.get('AUV_EXECUTOR', 'events') != 'single':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
        except ImportError:     # pragma: no cover - an rclpy without it
            pass
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def spin_node(executor, node: Node) -> None:
    """Spin until ``node.done`` (a Future, when the node has one) completes or rclpy shuts down."""
    done = getattr(node, 'done', None) or Future()
    while not done.done():
        executor.spin_until_future_complete(done, timeout_sec=1.0)


def run(node_factory, prog: str, args=None) -> int:
    """The shared main(): LOCALHOST, init, build, spin.

    Exit status 2 with one line on a bad parameter; otherwise the node's ``exit_code`` when it
    finished by itself (e.g. the clock after a step timeout), 0 on Ctrl-C / SIGTERM.
    """
    localhost_only()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_factory()
        executor = make_executor()
        executor.add_node(node)
        spin_node(executor, node)
        code = int(getattr(node, 'exit_code', 0))
    except ParameterError as exc:
        print(f'{prog}: bad parameter {exc}', file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def main(args=None) -> int:
    return run(SimNode, 'auv-sim', args)


if __name__ == '__main__':
    sys.exit(main())
