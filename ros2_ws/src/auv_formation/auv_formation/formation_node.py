"""``auv-formation``: one vehicle's formation node (consensus on theta, reference out).

Lockstep (ARCHITECTURE.md): step k runs when ``odom(t_k)`` is in and, if the schedule says the
channel owes this vehicle something at k (a verdict on a neighbour's transmission, or a packet
it announced), ``comms/rx(t_k)``; then it publishes ``reference(t_k)`` and, in its own slot,
``comms/tx(t_k)``. Before the first step it needs every vehicle's ``/<name>/path`` (the corner
blends are shared between vehicles, see :mod:`auv_formation.smoothing`) and ``/obstacles``.
Faults it applies itself: holds (it stops its own progress) and its planned loss (it stops at
that step). Parameters and topics: package README.
"""

from __future__ import annotations

import sys
from functools import partial

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from auv_common import convert, qos
from auv_common.errors import InputError
from auv_common.lockstep import CHANNEL, LOST_TOPIC
from auv_common.node import run
from auv_common.params import Param, declare_parameters
from auv_common.stamps import seconds_to_ns, step_ns
from auv_formation import packets as pk
from auv_formation.agent import AgentConfig, FormationAgent
from auv_formation.channel import Verdict
from auv_formation.config import (
    FORMATION_PARAMETERS,
    formation_settings,
    hold_windows,
    schedule_settings,
)
from auv_formation.errors import FormationError
from auv_formation.smoothing import smooth_fleet

PARAMETERS = {name: Param(default, text)
              for name, (default, text) in FORMATION_PARAMETERS.items()}


class FormationNode(Node):
    """Formation node of one vehicle (composable: kwargs go to ``Node``)."""

    def __init__(self, **kwargs):
        # data, not time, paces it (its stamps come from the step counter): no /clock
        # subscription, which every use_sim_time node would add on every step
        super().__init__('formation', **kwargs)
        values = declare_parameters(self, PARAMETERS)
        name = values['name'] or self.get_namespace().rstrip('/').split('/')[-1]
        self.settings = s = formation_settings(values, name)
        self.schedule = schedule_settings(values, len(s.names))
        self.name = name
        self.holds = hold_windows('holds', values['holds'], s.dt)
        lost_at = values['lost_at']
        self.lost_step = round(lost_at / s.dt) if lost_at >= 0 else None
        self._dt_ns = step_ns(s.dt)
        self._paths: dict[int, tuple] = {}
        self._obstacles = None
        self._agent: FormationAgent | None = None
        self._odom: dict[int, tuple[float, float, float]] = {}  # step -> position
        self._rx: dict[int, list] = {}                          # step -> records
        self._announced: set[int] = set()                       # steps a packet will arrive
        self._channel_gone = False
        self._warned_unknown = False
        self.k = 0                                               # the next step to run
        self.done = Future()
        self.exit_code = 0

        self._ref = convert.new_reference()
        self._ref.header.frame_id = s.frame_id
        self._pub_ref = self.create_publisher(MultiDOFJointTrajectory, 'reference',
                                              qos.LOCKSTEP)
        self._pub_tx = self.create_publisher(UInt8MultiArray, 'comms/tx', qos.LOCKSTEP)
        for i, n in enumerate(s.names):
            topic = 'path' if i == s.index else f'/{n}/path'
            self.create_subscription(Path, topic, partial(self._on_path, i), qos.LATCHED)
        self.create_subscription(MarkerArray, '/obstacles', self._on_obstacles, qos.LATCHED)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos.LOCKSTEP)
        self.create_subscription(UInt8MultiArray, 'comms/rx', self._on_rx, qos.LOCKSTEP)
        self.create_subscription(DiagnosticArray, LOST_TOPIC, self._on_lost, qos.HISTORY)
        self.get_logger().info(
            f'{name}: vehicle {s.index} of {list(s.names)}, neighbours '
            f'{[s.names[n] for n in s.neighbours]}; {values["model"]} schedule '
            f'(slot {self.schedule.slot_steps} steps, verdicts {self.schedule.latency_steps} '
            f'steps after sending); waiting for paths and /obstacles')

    # ----------------------------------------------------------------- inputs

    def _on_path(self, i: int, msg: Path) -> None:
        pts, times = convert.path_of(msg)
        if len(pts) == 0:
            self.get_logger().warning(f'empty path for {self.settings.names[i]}: ignored')
            return
        self._paths[i] = (pts, times)
        self._rebuild()

    def _on_obstacles(self, msg: MarkerArray) -> None:
        self._obstacles = convert.spheres_of(msg)
        self._rebuild()

    def _rebuild(self) -> None:
        s = self.settings
        if self._obstacles is None or len(self._paths) < len(s.names):
            return
        try:
            curves, report = smooth_fleet([self._paths[i] for i in range(len(s.names))],
                                          *self._obstacles, safety_distance=s.safety_distance,
                                          blend_time=s.blend_time, min_blend=s.min_blend)
        except FormationError as exc:
            self.get_logger().error(f'cannot use the paths: {exc}')
            return
        curve = curves[s.index]
        k = s.index
        self.get_logger().info(
            f'reference ready: {curve.length:.1f} m, theta {curve.theta_start:.1f}..'
            f'{curve.theta_end:.1f} s, clearance {report.min_clearance[k]:.2f} m (polyline '
            f'{report.polyline_clearance[k]:.2f} m), smallest blend '
            f'{report.min_half_width[k]:.2f} s')
        if report.min_clearance[k] < s.safety_distance:
            self.get_logger().warning(
                f'smoothed path clearance {report.min_clearance[k]:.3f} m is below '
                f'safety_distance {s.safety_distance:g} m')
        paths = {i: curves[i] for i in (k, *s.neighbours)}
        if self._agent is None:
            self._agent = FormationAgent(AgentConfig(k, s.neighbours, s.consensus,
                                                     s.theta_start), paths, s.dt)
        else:
            self._agent.set_paths(paths)
        self._try_step()

    def _on_odom(self, msg: Odometry) -> None:
        t_ns, eta, _ = convert.odometry_of(msg)
        k = t_ns // self._dt_ns
        if k >= self.k and t_ns == k * self._dt_ns:
            self._odom[k] = (eta[0], eta[1], eta[2])
            self._try_step()

    def _on_rx(self, msg: UInt8MultiArray) -> None:
        try:
            k, records = pk.decode_rx(convert.bytes_of(msg))
        except InputError as exc:
            self.get_logger().warning(f'comms/rx ignored: {exc}', once=True)
            return
        if k >= self.k:
            self._rx.setdefault(k, []).extend(records)
            self._try_step()

    def _on_lost(self, msg: DiagnosticArray) -> None:
        if not self._channel_gone and any(e.name == CHANNEL for e in convert.lost_of(msg)):
            self._channel_gone = True
            self.get_logger().warning('the channel is gone: going on with what was heard')
            self._try_step()

    # ----------------------------------------------------------------- the step

    def _rx_due(self, k: int) -> bool:
        """Does the channel owe this vehicle an rx message at step k?"""
        if self._channel_gone:
            return False
        neighbours = self.settings.neighbours
        return k in self._announced or any(
            s in neighbours for s in self.schedule.verdict_senders(k))

    def _try_step(self) -> None:
        agent = self._agent
        while agent is not None and not self.done.done():
            k = self.k
            if self.lost_step is not None and k >= self.lost_step:
                self.get_logger().info(f'lost as planned at t={k * self.settings.dt:.1f} s')
                self.done.set_result(0)
                return
            if k not in self._odom or (self._rx_due(k) and k not in self._rx):
                return
            pos = self._odom.pop(k)
            self._take(agent, k, self._rx.pop(k, []))
            holding = any(a <= k < b for a, b in self.holds)
            out = agent.step(k, pos, holding=holding)
            t_ns = k * self._dt_ns
            self._pub_ref.publish(convert.fill_reference(self._ref, t_ns, out.reference,
                                                         seconds_to_ns(out.theta)))
            if self.schedule.sends(self.settings.index, k):
                self._pub_tx.publish(convert.bytes_msg(pk.encode(out.packet)))
            self._announced.discard(k)
            self.k = k + 1

    def _take(self, agent: FormationAgent, k: int, records) -> None:
        for r in records:
            if r.verdict is Verdict.PENDING:
                self._announced.add(r.due_step)
            elif r.verdict is Verdict.PACKET:
                try:
                    packet = pk.decode(r.payload)
                except InputError as exc:
                    self._warn_unknown(k, str(exc))
                    continue
                if not agent.receive(packet):
                    self._warn_unknown(k, f'sender {packet.sender} is not a neighbour')

    def _warn_unknown(self, k: int, why: str) -> None:
        if not self._warned_unknown:
            self._warned_unknown = True
            self.get_logger().warning(
                f'ignored a packet at t={k * self.settings.dt:.3f} s: {why} (logged once; '
                f'neighbours are {[self.settings.names[n] for n in self.settings.neighbours]})')


def main(args=None) -> int:
    return run(FormationNode, prog='auv-formation', args=args)


if __name__ == '__main__':
    sys.exit(main())
