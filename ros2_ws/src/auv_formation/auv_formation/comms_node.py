"""``auv-comms``: the channel node (graph, range, seeded losses and delay; stats).

At start-up it publishes the empty ``/<ns>/comms/rx(t_0)`` batch of every vehicle. Then, for each
step k in order, it waits for every vehicle's ``/<ns>/comms/tx(t_k)``, runs the channel
(:mod:`auv_formation.channel`) and publishes every vehicle's ``comms/rx(t_{k+1})`` batch. Counts
per directed link go to ``/comms/stats`` once per ``stats_period`` of simulated time. A tx packet
whose sender_index is not the index of the vehicle whose topic carried it is ignored (counted,
logged once).
"""

from __future__ import annotations

import sys
from functools import partial

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from auv_common import convert, qos
from auv_common.errors import InputError
from auv_common.node import run
from auv_common.params import Param, declare_parameters, natural, positive, with_sim_time
from auv_common.stamps import seconds_to_ns
from auv_formation import packets as pk
from auv_formation.channel import Channel, LinkStats
from auv_formation.config import channel_settings

PARAMETERS: dict[str, Param] = {
    'vehicles': Param(['auv0'], 'fleet names (ROS namespaces), leader first'),
    'edges': Param([], "undirected communication graph as 'a-b' strings; empty: complete "
                   'graph'),
    'range': Param(250.0, 'communication range H, m'),
    'dropout': Param(0.0, 'loss probability p (stationary rate for gilbert-elliott)'),
    'delay': Param(0.2, 'one-way delay, s (rounded up to whole steps, at least one)'),
    'model': Param('bernoulli', "loss model: 'bernoulli' or 'gilbert-elliott'"),
    'burst_length': Param(5.0, 'gilbert-elliott: mean loss burst length, packets'),
    'seed': Param(0, 'seed of the loss draws', natural),
    'dt': Param(0.1, 'lockstep step, s'),
    'stats_period': Param(1.0, 'simulated seconds between /comms/stats messages', positive),
}


def stats_msg(t_ns: int, names, stats: dict[tuple[int, int], LinkStats],
              unknown: int) -> DiagnosticArray:
    """One status per directed link ('comms: a -> b') with the counts since start-up, plus
    'comms: unknown senders'."""
    statuses = [(f'comms: {names[s]} -> {names[r]}', 0,
                 f'delivered {st.delivered}, dropped {st.dropped}, out of range '
                 f'{st.out_of_range}',
                 {'delivered': st.delivered, 'dropped': st.dropped,
                  'out_of_range': st.out_of_range}) for (s, r), st in stats.items()]
    level = DiagnosticStatus.WARN if unknown else DiagnosticStatus.OK
    statuses.append(('comms: unknown senders', level[0], f'{unknown} ignored',
                     {'ignored': unknown}))
    return convert.diagnostics_msg(t_ns, statuses, hardware_id='comms')


class CommsNode(Node):
    """The channel between the fleet's formation nodes (composable: kwargs go to ``Node``)."""

    def __init__(self, **kwargs):
        super().__init__('comms', **with_sim_time(kwargs))
        values = declare_parameters(self, PARAMETERS)
        self.names, self.config = channel_settings(values)
        self.channel = Channel(self.config, np.random.default_rng(values['seed']))
        n = len(self.names)
        self._dt_ns = seconds_to_ns(self.config.dt)
        self._stats_ns = seconds_to_ns(values['stats_period'])
        self._next_ns = 0
        self._step = 0
        self._tx: dict[int, list] = {}
        self._positions = np.zeros((n, 3))
        self.unknown = 0
        self._warned = False
        self._pub_rx = [self.create_publisher(Float64MultiArray, f'/{name}/comms/rx',
                                              qos.LOCKSTEP) for name in self.names]
        self._pub_stats = self.create_publisher(DiagnosticArray, '/comms/stats', qos.HISTORY)
        for i, name in enumerate(self.names):
            self.create_subscription(Float64MultiArray, f'/{name}/comms/tx',
                                     partial(self._on_tx, i), qos.LOCKSTEP)
        for pub in self._pub_rx:
            pub.publish(convert.float_array_msg(*pk.rx_payload(0, [])))
        cfg = self.config
        self.get_logger().info(
            f'channel for {list(self.names)}: {len(cfg.edges)} edges, H={cfg.comm_range:g} m, '
            f'{cfg.model.value} p={cfg.dropout:g}, delay {cfg.delay_steps} step(s), '
            f'seed {values["seed"]}')

    def _ignore(self, why: str) -> None:
        self.unknown += 1
        if not self._warned:
            self._warned = True
            self.get_logger().warning(f'ignored a tx packet: {why} (logged once; counted in '
                                      f'/comms/stats)')

    def _on_tx(self, i: int, msg: Float64MultiArray) -> None:
        try:
            packet = pk.parse_tx(*convert.float_array_of(msg))
        except InputError as exc:
            self._ignore(f'on {self.names[i]}: {exc}')
            return
        if packet[pk.SENDER] != i:
            self._ignore(f'sender_index {packet[pk.SENDER]!r} on /{self.names[i]}/comms/tx '
                         f'(expected {i})')
            return
        t_ns = seconds_to_ns(packet[pk.SENT_TIME])
        if t_ns < self._next_ns or t_ns % self._dt_ns:
            self.get_logger().warning(f'tx from {self.names[i]} at t={t_ns * 1e-9:.9g} s is '
                                      f'old or off the step grid: ignored', once=True)
            return
        slot = self._tx.setdefault(t_ns, [None] * len(self.names))
        if slot[i] is None:
            slot[i] = packet
        self._advance()

    def _advance(self) -> None:
        while True:
            slot = self._tx.get(self._next_ns)
            if slot is None or any(p is None for p in slot):
                return
            del self._tx[self._next_ns]
            for i, p in enumerate(slot):
                self._positions[i] = p[pk.POS]
            self.channel.transmit(self._step, slot, self._positions)
            self._step += 1
            t_next = self._next_ns + self._dt_ns
            for pub, batch in zip(self._pub_rx, self.channel.deliver(self._step), strict=True):
                pub.publish(convert.float_array_msg(*pk.rx_payload(t_next, batch)))  # type: ignore[arg-type]
            if t_next // self._stats_ns > self._next_ns // self._stats_ns:
                self._pub_stats.publish(stats_msg(t_next, self.names, self.channel.stats,
                                                       self.unknown))
            self._next_ns = t_next


def main(args=None) -> int:
    return run(CommsNode, prog='auv-comms', args=args)


if __name__ == '__main__':
    sys.exit(main())
