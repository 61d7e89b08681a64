"""``auv-clock``: lockstep simulated time on ``/clock`` (README "Lockstep time", step 6).

Publishes ``/clock = t_0`` at start, then ``t_{k+1}`` as soon as every vehicle's
``odom(t_{k+1})`` has arrived (and, with ``realtime``, the wall clock has caught up with
``t_{k+1} / rate``). A vehicle that does not deliver within ``timeout`` wall seconds
(``start_timeout`` for the first step, when planning is still going on) is named in an error
line and the process exits with status 1; ``max_time`` > 0 ends the run with status 0.

The clock runs on wall time (never use_sim_time: it is the source of sim time). It reads only
the header stamp of each odometry message, straight from the serialized bytes.
"""

from __future__ import annotations

import sys
import time

from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg

from auv_common import convert, qos
from auv_common.node import run
from auv_common.params import (
    Param,
    declare_parameters,
    name_list,
    non_negative,
    positive,
    with_sim_time,
)
from auv_common.stamps import NS_PER_S, stamp_from_cdr, step_ns

PARAMETERS = {
    'vehicles': Param(['auv0'], 'vehicle namespaces whose odom gates each step', name_list),
    'dt': Param(0.1, 'lockstep period [s]', positive),
    'realtime': Param(False, 'pace sim time with the wall clock'),
    'rate': Param(1.0, 'sim seconds per wall second when realtime', positive),
    'timeout': Param(10.0, 'wall seconds a vehicle may take for one step', positive),
    'start_timeout': Param(120.0, 'wall seconds allowed for the first step (planning)', positive),
    'max_time': Param(0.0, 'stop after this sim time [s]; 0: never', non_negative),
    'report_period': Param(10.0, 'wall seconds between steps/s log lines', positive),
}


class ClockNode(Node):
    """Lockstep clock (default name ``clock``); one instance for the whole fleet.

    ``done`` (a Future) completes when the run is over: its result and ``exit_code`` are 0 at
    ``max_time`` and 1 after a step timeout (the error line names the late vehicles). A host
    process spins until ``done``; the clock stops advancing either way.
    """

    def __init__(self, **kwargs):
        # the clock is the source of sim time: it never runs on it
        super().__init__('clock', **with_sim_time(kwargs, value=False, force=True))
        v = declare_parameters(self, PARAMETERS)
        names = ['/' + n for n in v['vehicles']]
        self.dt = v['dt']
        self.rate = v['rate']
        self.timeout = v['timeout']
        self.start_timeout = v['start_timeout']
        realtime, max_time, report = v['realtime'], v['max_time'], v['report_period']

        self.vehicles = names
        self.realtime = realtime
        self.dt_ns = step_ns(self.dt)
        self.max_ns = int(round(max_time * NS_PER_S))
        self.k = 0
        self.done = Future()
        self.exit_code = 0
        self._last = [-1] * len(names)                 # newest odom stamp per vehicle [ns]
        self._waiting = len(names)                     # vehicles yet to deliver odom(t_{k+1})
        self._pub = self.create_publisher(ClockMsg, '/clock', qos.CLOCK_PUBLISHER)
        for i, ns in enumerate(names):
            self.create_subscription(Odometry, f'{ns}/odom', self._make_callback(i),
                                     qos.LOCKSTEP, raw=True)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._wall0 = time.monotonic()
        self._step_wall = self._wall0
        self._report_wall, self._report_k = self._wall0, 0
        self._report_period = report
        self._pace_timer = None
        self.create_timer(min(0.1, self.timeout / 4), self._watchdog, clock=self._steady)
        self._pub.publish(convert.clock_msg(0))
        self.get_logger().info(
            f'lockstep clock for {", ".join(names)}: dt={self.dt} s'
            + (f', realtime x{self.rate}' if realtime else ', as fast as the graph runs')
            + (f', until {max_time} s' if self.max_ns else ''))

    @property
    def t_ns(self) -> int:
        """The sim time published last [ns]."""
        return self.k * self.dt_ns

    def _make_callback(self, index: int):
        def on_odom(data: bytes) -> None:
            stamp = stamp_from_cdr(data)
            target = self.t_ns + self.dt_ns
            if self._last[index] < target <= stamp:
                self._waiting -= 1
            if stamp > self._last[index]:
                self._last[index] = stamp
            if self._waiting == 0:
                self._advance()
        return on_odom

    def _finish(self, code: int) -> None:
        self.exit_code = code
        if not self.done.done():
            self.done.set_result(code)

    def _advance(self) -> None:
        if self.done.done():
            return
        if self.realtime:
            due = self._wall0 + (self.k + 1) * self.dt / self.rate
            ahead = due - time.monotonic()
            if ahead > 0:
                if self._pace_timer is None:
                    self._pace_timer = self.create_timer(ahead, self._paced, clock=self._steady)
                return
        self.k += 1
        self._pub.publish(convert.clock_msg(self.t_ns))
        self._step_wall = time.monotonic()
        target = self.t_ns + self.dt_ns
        self._waiting = sum(1 for last in self._last if last < target)
        if self.max_ns and self.t_ns >= self.max_ns:
            self.get_logger().info(f'max_time reached at step {self.k} '
                                   f'(t={self.t_ns / 1e9:.3f} s): stopping')
            self._finish(0)
            return
        if self._step_wall - self._report_wall >= self._report_period:
            rate = (self.k - self._report_k) / (self._step_wall - self._report_wall)
            self.get_logger().info(f't={self.t_ns / 1e9:.1f} s, {rate:.0f} steps/s')
            self._report_wall, self._report_k = self._step_wall, self.k
        if self._waiting == 0:        # every vehicle is already ahead (cannot happen in lockstep)
            self._advance()

    def _paced(self) -> None:
        if self._pace_timer is not None:
            self.destroy_timer(self._pace_timer)
        self._pace_timer = None
        if self._waiting == 0:
            self._advance()

    def _watchdog(self) -> None:
        limit = self.start_timeout if self.k == 0 else self.timeout
        waited = time.monotonic() - self._step_wall
        if self._waiting == 0 or waited <= limit or self.done.done():
            return
        target = self.t_ns + self.dt_ns
        late = [f'{ns} (last odom: ' + ('never' if last < 0 else f't={last / 1e9:.3f} s') + ')'
                for ns, last in zip(self.vehicles, self._last, strict=True) if last < target]
        message = (f'step {self.k + 1} (t={target / 1e9:.3f} s): no odometry within '
                   f'{limit:g} s from {", ".join(late)}')
        self.get_logger().error(message)
        self._finish(1)


def main(args=None) -> int:
    return run(ClockNode, prog='auv-clock', args=args)


if __name__ == '__main__':
    sys.exit(main())
