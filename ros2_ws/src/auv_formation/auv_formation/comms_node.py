"""``auv-comms``: the channel node (schedule, propagation, range loss, seeded losses; stats).

For each step j in order it waits for the ``/<ns>/comms/tx`` frame of every vehicle the
schedule lets transmit at j and for every flying vehicle's truth at j
(``/<ns>/ground_truth/odom``: the channel's physics is the world's, not what a frame says;
steps between TDMA slots pass at once), runs the channel (:mod:`auv_formation.channel`) and
then publishes, to every receiver that is owed something at step j + 1, its
``comms/rx(t_{j+1})``: the verdicts and frames due then (ARCHITECTURE.md). A vehicle lost as
planned (``lost_at``) or declared gone on ``/lockstep/lost`` is not waited for; its slots count
as silent and its last true position stands. Counts per directed link and per packet kind go
to ``/comms/stats`` once per ``stats_period`` of simulated time.

Bad input (README "Bad input"): a tx frame that is not its topic's vehicle's (its state packet
of the wrong length, not finite, another sender index) or is off that vehicle's schedule (not
its slot, or a step already processed) is ignored and counted in ``/comms/stats``; the step
waits for the vehicle's real frame. A frame with a packet of an unknown kind is sent as it is
(the receivers drop what follows that kind) and counted; one over the budget is cut at a whole
packet. Unreadable truth is ignored and the step waits for readable truth. Logged once per
(topic, reason) until that topic delivers valid input again (:mod:`auv_common.badinput`).
"""

from __future__ import annotations

import sys
from functools import partial

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import UInt8MultiArray

from auv_common import cdr, convert, qos, unreadable
from auv_common.badinput import BadInput
from auv_common.errors import InputError, ParameterError
from auv_common.frames import TRUTH_TOPIC
from auv_common.lockstep import LOST_TOPIC
from auv_common.node import run
from auv_common.params import Param, declare_parameters, natural, positive
from auv_common.stamps import stamp_or_none, step_ns
from auv_formation import packets as pk
from auv_formation.channel import Channel, KindStats, LinkStats
from auv_formation.config import CHANNEL_PARAMETERS, channel_settings

PARAMETERS = {
    **CHANNEL_PARAMETERS,
    'seed': Param(0, 'seed of the loss draws', natural),
    'stats_period': Param(1.0, 'simulated seconds between /comms/stats messages', positive),
}


def stats_msg(t_ns: int, names, stats: dict[tuple[int, int], LinkStats],
              unknown: int, kinds: dict[str, KindStats] | None = None,
              unknown_kinds: int = 0) -> DiagnosticArray:
    """One status per directed link ('comms: a -> b') with the counts since start-up, one per
    packet kind ('comms: kind state', ...), then 'comms: unknown senders' and 'comms: unknown
    kinds' (frames that held a kind the table does not know)."""
    statuses = [(f'comms: {names[s]} -> {names[r]}', 0,
                 f'sent {st.sent}, delivered {st.delivered}, dropped {st.dropped} (range '
                 f'{st.range}, loss {st.loss}, burst {st.burst}, fault {st.fault}), silent '
                 f'{st.silent}',
                 {'sent': st.sent, 'delivered': st.delivered, 'dropped': st.dropped,
                  'range': st.range, 'loss': st.loss, 'burst': st.burst, 'fault': st.fault,
                  'silent': st.silent}) for (s, r), st in stats.items()]
    for name, ks in (kinds or {}).items():
        statuses.append((f'comms: kind {name}', 0,
                         f'sent {ks.sent}, delivered {ks.delivered}, dropped {ks.dropped}, '
                         f'overflow {ks.overflow}',
                         {'sent': ks.sent, 'delivered': ks.delivered, 'dropped': ks.dropped,
                          'overflow': ks.overflow}))
    level = DiagnosticStatus.WARN if unknown else DiagnosticStatus.OK
    statuses.append(('comms: unknown senders', level[0], f'{unknown} ignored',
                     {'ignored': unknown}))
    level = DiagnosticStatus.WARN if unknown_kinds else DiagnosticStatus.OK
    statuses.append(('comms: unknown kinds', level[0], f'{unknown_kinds} frames',
                     {'frames': unknown_kinds}))
    return convert.diagnostics_msg(t_ns, statuses, hardware_id='comms')


def per_vehicle(name: str, values: list[float], n: int, width: int, default: float
                ) -> list[list[float]]:
    """A flat list of ``width`` numbers per vehicle ([default] alone: all default)."""
    if values == [default] or values == []:
        return [[default] * width for _ in range(n)]
    if len(values) != n * width:
        raise ParameterError(name, f'must hold {width} number(s) per vehicle ({n * width})',
                             values)
    return [values[i * width:(i + 1) * width] for i in range(n)]


class CommsNode(Node):
    """The channel between the fleet's formation nodes (composable: kwargs go to ``Node``)."""

    def __init__(self, **kwargs):
        # data, not time, paces it (its stamps come from the step counter): no /clock
        # subscription, which every use_sim_time node would add on every step
        super().__init__('comms', **kwargs)
        values = declare_parameters(self, PARAMETERS)
        self.names, self.config = channel_settings(values)
        n = len(self.names)
        starts = per_vehicle('initial_positions', values['initial_positions'], n, 3, 0.0)
        lost_at = [v[0] for v in per_vehicle('lost_at', values['lost_at'], n, 1, -1.0)]
        self.channel = Channel(self.config, np.random.default_rng(values['seed']),
                               np.array(starts))
        self.schedule = self.channel.schedule
        self._gone_step: dict[int, int] = {i: round(t / self.config.dt)
                                           for i, t in enumerate(lost_at) if t >= 0}
        self._dt_ns = step_ns(self.config.dt)
        self._stats_steps = round(values['stats_period'] / self.config.dt)
        self._j = 0                                               # the next step to process
        self._tx: dict[int, dict[int, bytes]] = {}                # step -> sender -> frame
        self._truth: dict[int, dict[int, tuple[float, float, float]]] = {}  # sending steps
        self.unknown = 0
        self.bad = BadInput(self.get_logger().warning, self.get_logger().info)
        self._pub_rx = [self.create_publisher(UInt8MultiArray, f'/{name}/comms/rx', qos.LOCKSTEP)
                        for name in self.names]
        self._pub_stats = self.create_publisher(DiagnosticArray, '/comms/stats', qos.HISTORY)
        for i, name in enumerate(self.names):
            self.create_subscription(UInt8MultiArray, f'/{name}/comms/tx',
                                     partial(self._on_tx, i), qos.LOCKSTEP)
            self.create_subscription(Odometry, f'/{name}/{TRUTH_TOPIC}',
                                     partial(self._on_truth, i), qos.LOCKSTEP, raw=True)
        self.create_subscription(DiagnosticArray, LOST_TOPIC, self._on_lost, qos.HISTORY)
        cfg = self.config
        self.get_logger().info(
            f'channel for {list(self.names)}: {len(cfg.edges)} edges, {cfg.model.value}, '
            f'{cfg.loss_law.value} p={cfg.dropout:g}, a packet every '
            f'{self.schedule.cycle_steps} step(s), verdicts {self.schedule.latency_steps} '
            f'step(s) later, frames up to {cfg.budget} bytes, {len(cfg.faults)} comms '
            f'fault(s), seed {values["seed"]}')
        self._advance()

    # ------------------------------------------------------------------ inputs

    def _on_tx(self, i: int, msg: UInt8MultiArray) -> None:
        source = f'/{self.names[i]}/comms/tx'
        data = convert.bytes_of(msg)
        try:
            frame = pk.decode_frame(data)
        except InputError as exc:
            self._ignore(source, str(exc))
            return
        packet = frame.state
        j = packet.sent_step
        if packet.sender != i:
            self._ignore(source, f'sender {packet.sender}, expected {i}')
        elif j < self._j or not self.schedule.sends(i, j):
            self.unknown += 1
            self.bad.bad(source, 'off its schedule', 'ignored as a stray, counted in '
                         '/comms/stats', f'sent at step {j}, which is not its slot or is past')
        else:
            if frame.problem:
                self.bad.bad(source, 'a packet of an unknown kind', 'the frame goes as sent; '
                             'receivers drop the rest after that kind', frame.problem)
            else:
                self.bad.valid(source)
            self._tx.setdefault(j, {}).setdefault(i, data)
            self._advance()

    def _on_truth(self, i: int, data: bytes) -> None:
        # every step's truth arrives; only a sending step's is read past its stamp
        t_ns = stamp_or_none(data)
        if t_ns is not None:
            j = t_ns // self._dt_ns
            if j < self._j or t_ns != j * self._dt_ns or not self.schedule.senders(j):
                return                   # a replay, off the grid, or no one sends at j
        pose = unreadable.read(self.bad, f'/{self.names[i]}/{TRUTH_TOPIC}', cdr.odometry_pose,
                               data, 'odometry', 'readable truth')
        if pose is None:
            return
        t_ns, (x, y, z, _) = pose
        j = t_ns // self._dt_ns
        self._truth.setdefault(j, {})[i] = (x, y, z)
        self._advance()

    def _ignore(self, source: str, why: str) -> None:
        self.unknown += 1
        self.bad.bad(source, "not this vehicle's packet", 'ignored a tx packet, counted in '
                     '/comms/stats', why)

    def _on_lost(self, msg: DiagnosticArray) -> None:
        for e in convert.lost_of(msg):
            if e.name in self.names:
                i = self.names.index(e.name)
                step = e.step if e.step >= 0 else self._j
                self._gone_step[i] = min(self._gone_step.get(i, step), step)
        self._advance()

    # ------------------------------------------------------------------ the channel

    def _silent(self, j: int) -> list[int]:
        return [i for i, g in self._gone_step.items() if j >= g]

    def _advance(self) -> None:
        """Process every step whose transmissions are all in; publish what falls due."""
        while True:
            j = self._j
            silent = self._silent(j)
            live = [s for s in self.schedule.senders(j) if s not in silent]
            if len(silent) == len(self.names):
                return                                       # nobody left to serve
            got = self._tx.get(j, {})
            if any(s not in got for s in live):
                return
            truth = self._truth.get(j, {}) if live else {}
            if live and any(i not in truth for i in range(len(self.names)) if i not in silent):
                return
            frames = {s: got[s] for s in live}
            self.channel.transmit(j, frames, truth, silent=silent)
            self._tx.pop(j, None)
            self._truth.pop(j, None)
            self._publish_due(j + 1)
            if (j + 1) % self._stats_steps == 0:
                ch = self.channel
                self._pub_stats.publish(stats_msg((j + 1) * self._dt_ns, self.names, ch.stats,
                                                  self.unknown, ch.kinds, ch.unknown_kinds))
            self._j = j + 1

    def _publish_due(self, k: int) -> None:
        for r, records in enumerate(self.channel.deliver(k)):
            if records:
                self._pub_rx[r].publish(convert.bytes_msg(pk.encode_rx(k, records)))


def main(args=None) -> int:
    """Entry point of ``auv-comms``: run the channel node and return its exit status."""
    return run(CommsNode, prog='auv-comms', args=args)


if __name__ == '__main__':
    sys.exit(main())
