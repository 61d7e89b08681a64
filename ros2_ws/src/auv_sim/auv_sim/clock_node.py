"""``auv-clock``: lockstep simulated time on ``/clock``, who is still flying, and the end.

Publishes ``/clock = t_0`` at start, then ``t_{k+1}`` as soon as every vehicle still flying has
delivered ``ground_truth/odom(t_{k+1})`` (and, with ``realtime``, the wall clock has caught up
with ``t_{k+1} / rate``). With a navigation filter (``odometry: odom``) the clock waits for
``odom``, what each vehicle believes, instead, and arrival is judged on it.
ARCHITECTURE.md, "Lockstep protocol", has the whole protocol.

A vehicle stops being waited for from the step at which it is lost: as planned (``lost_at``),
when the launcher declares it on ``/lockstep/lost`` (its process died), or when it does not
deliver within ``timeout`` wall seconds (``start_timeout`` for the first step, while planning):
the clock then declares it lost at that step on ``/lockstep/lost``, names it in one error line,
and goes on with the survivors.

The run ends, decided from the lockstep data alone so the same seed ends at the same step: at
the first step m at which every surviving vehicle's odometry is within ``goal_tolerance`` of
its goal (``/clock`` stays at t_{m-1}, so nothing integrates past m), at ``max_time`` (the same:
the step m = max_time / dt is the last state), or when
no vehicle is left. The clock then publishes ``/lockstep/end`` (the reason and the step) and
finishes: exit 0, or 1 when no vehicle is left.

Bad input (README "Bad input"; logged once per reason until valid input returns,
:mod:`auv_common.badinput`): odometry stamped off the step grid is ignored (the step waits for
the vehicle's real one); odometry whose position is not finite still delivers its step (the
vehicle's simulator did step) but never counts as arrived at the goal.

The clock runs on wall time (never use_sim_time: it is the source of sim time).
"""

from __future__ import annotations

import math
import sys
import time
from functools import partial

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg

from auv_common import cdr, convert, qos, unreadable
from auv_common.badinput import BadInput
from auv_common.checks import all_of, name_list, natural, non_negative, one_of, positive, strings
from auv_common.errors import ParameterError
from auv_common.frames import BELIEF_TOPIC, TRUTH_TOPIC
from auv_common.lockstep import END_TOPIC, LOST_TOPIC, Lost
from auv_common.node import run
from auv_common.params import Param, declare_parameters, with_sim_time
from auv_common.stamps import NS_PER_S, stamp_from_cdr, step_ns

#: Wall seconds the first tick may wait for its named readers before the clock says so.
LISTENER_NOTICE_S = 5.0


def node_names(name: str, value) -> tuple[str, ...]:
    """Fully qualified ROS node names, ``/ns/name`` (a bare ``name`` means ``/name``)."""
    out = []
    for v in value:
        tokens = v.strip('/').split('/')
        if not all(t.isidentifier() for t in tokens):
            raise ParameterError(name, 'node names must be /ns/name of letters, digits, _', v)
        out.append('/' + '/'.join(tokens))
    return tuple(out)


def full_name(namespace: str, node: str) -> str:
    """The fully qualified name ``/ns/node`` of ``node`` in ``namespace`` (no doubled slash)."""
    return f'{namespace.rstrip("/")}/{node}'


PARAMETERS = {
    'vehicles': Param(['auv0'], 'vehicle namespaces whose true odometry gates each step',
                      name_list),
    'dt': Param(0.1, 'lockstep period [s]', positive),
    'realtime': Param(False, 'pace sim time with the wall clock'),
    'rate': Param(1.0, 'sim seconds per wall second when realtime', positive),
    'timeout': Param(10.0, 'wall seconds a vehicle may take for one step', positive),
    'start_timeout': Param(120.0, 'wall seconds allowed for the first step (planning)', positive),
    'max_time': Param(0.0, 'stop after this sim time [s]; 0: never', non_negative),
    'goals': Param([0.0], 'goal of every vehicle, [x, y, z, ...] m ([0.0]: no goal check)'),
    'goal_tolerance': Param(0.0, 'the run ends when every survivor is this close to its goal '
                            '[m]; 0: never', non_negative),
    'lost_at': Param([-1.0], 'planned loss per vehicle [s] (< 0: never; [-1.0]: none)'),
    'report_period': Param(10.0, 'wall seconds between steps/s log lines', positive),
    'listeners': Param(0, 'readers of /lockstep/end to see before the first tick (a launcher: '
                       'its own), so a short run cannot end before its verdict can reach them',
                       natural),
    'odometry': Param(TRUTH_TOPIC, 'the odometry each step waits for and arrival is judged '
                      f'on: {TRUTH_TOPIC} (the truth) or {BELIEF_TOPIC} (what a navigation '
                      'filter believes: the run ends when the vehicles believe they arrived)',
                      one_of(TRUTH_TOPIC, BELIEF_TOPIC)),
    'listener_nodes': Param([], 'fully qualified names of nodes that must be among those '
                            'readers (empty: any): a count alone can be met by a stranger (a '
                            'second recorder) while the launcher is still unmatched',
                            all_of(strings, node_names)),
}


class End:
    """Why a run ended, as the clock announces it on ``/lockstep/end``."""
    ARRIVED = 'arrived'          # every survivor within goal_tolerance of its goal
    MAX_TIME = 'max_time'
    NO_VEHICLE = 'no vehicle left'


def per_vehicle(name: str, values: list[float], n: int, width: int) -> list[list[float]]:
    """Split a flat per-vehicle parameter into ``n`` lists of ``width`` numbers each.

    Raises ParameterError naming ``name`` unless ``values`` holds exactly ``n * width`` numbers.
    """
    if len(values) != n * width:
        raise ParameterError(name, f'must hold {width} number(s) per vehicle ({n * width})',
                             values)
    return [values[i * width:(i + 1) * width] for i in range(n)]


class ClockNode(Node):
    """Lockstep clock (default name ``clock``); one instance for the whole fleet.

    ``done`` (a Future) completes when the run is over (module docstring); ``end`` says why.
    """

    def __init__(self, **kwargs):
        # the clock is the source of sim time: it never runs on it
        super().__init__('clock', **with_sim_time(kwargs, value=False, force=True))
        v = declare_parameters(self, PARAMETERS)
        self.names = list(v['vehicles'])
        n = len(self.names)
        self.dt = v['dt']
        self.dt_ns = step_ns(self.dt)
        self.rate = v['rate']
        self.timeout = v['timeout']
        self.start_timeout = v['start_timeout']
        self.listener_nodes = frozenset(v['listener_nodes'])
        self.listeners = max(v['listeners'], len(self.listener_nodes))
        self._waiting_noted = False
        self.realtime = v['realtime']
        self.max_ns = int(round(v['max_time'] * NS_PER_S))
        self.tolerance = v['goal_tolerance']
        self.goals = (per_vehicle('goals', v['goals'], n, 3) if self.tolerance > 0 else None)
        lost_at = [-1.0] * n if v['lost_at'] == [-1.0] else [
            x[0] for x in per_vehicle('lost_at', v['lost_at'], n, 1)]
        self._planned = {i: round(t / self.dt) for i, t in enumerate(lost_at) if t >= 0}
        self.lost: dict[int, Lost] = {}
        self.k = 0
        self.done = Future()
        self.exit_code = 0
        self.end = ''
        self.end_step = -1
        # step -> vehicle -> its position (None: not read, no goal check; or not finite)
        self._got: dict[int, dict[int, tuple[float, float, float] | None]] = {}
        self.bad = BadInput(self.get_logger().warning, self.get_logger().info)
        self._pub = self.create_publisher(ClockMsg, '/clock', qos.CLOCK_PUBLISHER)
        self._pub_lost = self.create_publisher(DiagnosticArray, LOST_TOPIC, qos.HISTORY)
        self._pub_end = self.create_publisher(DiagnosticArray, END_TOPIC, qos.HISTORY)
        self.odometry = v['odometry']
        for i, name in enumerate(self.names):
            self.create_subscription(Odometry, f'/{name}/{self.odometry}',
                                     partial(self._on_odom, i), qos.LOCKSTEP, raw=True)
        self.create_subscription(DiagnosticArray, LOST_TOPIC, self._on_lost, qos.HISTORY)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._wall0 = time.monotonic()
        self._step_wall = self._wall0
        self._report = (self._wall0, 0, v['report_period'])
        self._pace_timer = None
        self._pace0: float | None = None   # wall time of the first tick: pacing counts from it
        self.create_timer(min(0.1, self.timeout / 4), self._watchdog, clock=self._steady)
        self._pub.publish(convert.clock_msg(0))
        self.get_logger().info(
            f'lockstep clock for {", ".join(self.names)}: dt={self.dt} s'
            + (f', realtime x{self.rate}' if self.realtime else ', as fast as the graph runs')
            + (f', until {v["max_time"]:g} s' if self.max_ns else '')
            + (f', ends at the goals (+-{self.tolerance:g} m)' if self.goals else ''))

    @property
    def t_ns(self) -> int:
        """The sim time published last [ns]."""
        return self.k * self.dt_ns

    # ------------------------------------------------------------------ who is flying

    def flying(self, step: int) -> list[int]:
        """Vehicles that owe odometry at ``step``. A vehicle lost from step m (the first step
        it no longer delivers; a planned loss at t_L delivers odom(t_L), its last: m = L + 1)
        is not waited for from m on."""
        out = []
        for i in range(len(self.names)):
            planned = self._planned.get(i)
            gone = self.lost[i].step if i in self.lost else None
            if (planned is not None and step > planned) or (gone is not None and step >= gone):
                continue
            out.append(i)
        return out

    def _declare(self, i: int, step: int, reason: str) -> None:
        if i in self.lost:
            return
        self.lost[i] = Lost(self.names[i], step, reason)
        self._pub_lost.publish(convert.lost_msg(self.t_ns, self.lost.values()))

    def _on_lost(self, msg: DiagnosticArray) -> None:
        for e in convert.lost_of(msg):
            if e.name in self.names and self.names.index(e.name) not in self.lost:
                step = e.step if e.step >= 0 else self.k + 1
                self.get_logger().error(f'{e.name} lost from step {step}: {e.reason}')
                self._declare(self.names.index(e.name), step, e.reason)
        self._try_advance()

    def _on_odom(self, i: int, data: bytes) -> None:
        source = f'/{self.names[i]}/{self.odometry}'
        stamp = unreadable.read(self.bad, source, stamp_from_cdr, data, 'odometry',
                                'odometry on the grid')
        if stamp is None:
            return
        step = stamp // self.dt_ns
        if stamp != step * self.dt_ns:
            self.bad.bad(source, 'stamp off the step grid', 'ignored (the step waits for '
                         'odometry on the grid)', f'{stamp} ns, dt {self.dt_ns} ns')
            return
        if step <= self.k:
            return                                      # a replay of a step already ticked
        position = None
        if self.goals is not None:
            try:
                _, (x, y, z, _) = cdr.odometry_pose(data)
            except cdr.CdrError:
                x = y = z = math.nan
            position = (x, y, z)
            if not all(map(math.isfinite, position)):
                self.bad.bad(source, 'non-finite position', 'the step counts as delivered, '
                             'never as arrived at the goal', f't={stamp / 1e9:.3f} s: '
                             f'{list(position)}')
                position = None
        if position is not None or self.goals is None:
            self.bad.valid(source)
        self._got.setdefault(step, {})[i] = position
        self._try_advance()

    # ------------------------------------------------------------------ stepping

    def _try_advance(self) -> None:
        while not self.done.done():
            target = self.k + 1
            flying = self.flying(target)
            if not flying:
                self._finish(End.NO_VEHICLE, target, 1)
                return
            got = self._got.get(target, {})
            if any(i not in got for i in flying):
                return
            if target == 1 and not self._heard_by_listeners():
                return                                   # the watchdog looks again
            for i, planned in self._planned.items():
                if planned == target - 1:
                    self._declare(i, target, 'planned loss')
            if self.goals is not None and self._arrived(got, flying):
                self._finish(End.ARRIVED, target, 0)
                return
            if self.realtime and not self._wall_caught_up(target):
                return
            if self.max_ns and target * self.dt_ns >= self.max_ns:
                self._finish(End.MAX_TIME, target, 0)    # t_target is the last state, as
                return                                   # for an arrival: nothing passes it
            self._tick(target)

    def _heard_by_listeners(self) -> bool:
        """Whether the verdict's readers are matched: at least ``listeners`` of them, and
        the named ones among them. Names come from discovery, matching from the writer, so
        every reader discovery knows of must be matched too (else a discovered, unmatched
        monitor and two matched strangers would pass)."""
        matched = self._pub_end.get_subscription_count()
        if matched < self.listeners:
            return False
        if not self.listener_nodes:
            return True
        known = self.get_subscriptions_info_by_topic(END_TOPIC)
        missing = self.listener_nodes - {full_name(i.node_namespace, i.node_name)
                                         for i in known}
        if missing or matched < len(known):
            if not self._waiting_noted and time.monotonic() - self._wall0 > LISTENER_NOTICE_S:
                self._waiting_noted = True
                self.get_logger().info(
                    'the first step waits for ' + ', '.join(sorted(missing) or ['matching'])
                    + f' to read {END_TOPIC}')
            return False
        return True

    def _arrived(self, got: dict[int, tuple[float, float, float] | None],
                 flying: list[int]) -> bool:
        assert self.goals is not None
        for i in flying:
            position = got[i]
            if position is None or math.dist(position, self.goals[i]) > self.tolerance:
                return False
        return True

    def _wall_caught_up(self, target: int) -> bool:
        """Whether the wall clock allows tick ``target``. Paced from the first tick: counted
        from the clock's start, the seconds it waited for the graph (planning, discovery)
        were owed back at full speed, and a paced run began with a burst."""
        now = time.monotonic()
        if self._pace0 is None:
            self._pace0 = now - (target - 1) * self.dt / self.rate
        ahead = self._pace0 + (target - 1) * self.dt / self.rate - now
        if ahead <= 0:
            return True
        if self._pace_timer is None:
            self._pace_timer = self.create_timer(ahead, self._paced, clock=self._steady)
        return False

    def _paced(self) -> None:
        if self._pace_timer is not None:
            self.destroy_timer(self._pace_timer)
        self._pace_timer = None
        self._try_advance()

    def _tick(self, target: int) -> None:
        self._got.pop(target - 1, None)
        self.k = target
        self._pub.publish(cdr.clock_bytes(self.t_ns))
        self._step_wall = now = time.monotonic()
        wall0, k0, period = self._report
        if now - wall0 >= period:
            self.get_logger().info(f't={self.t_ns / 1e9:.1f} s, '
                                   f'{(self.k - k0) / (now - wall0):.0f} steps/s')
            self._report = (now, self.k, period)

    def _finish(self, reason: str, step: int, code: int) -> None:
        self.end = reason
        self.end_step = step
        self.exit_code = code
        self._pub_end.publish(convert.diagnostics_msg(
            self.t_ns, [('end', 0 if code == 0 else 2, reason, {'step': step})],
            hardware_id='lockstep'))
        self.get_logger().info(f'run over at step {step} (t={step * self.dt:.1f} s): {reason}')
        # the node goes when done completes: let every listener have the verdict first
        self._pub_end.wait_for_all_acked(Duration(seconds=5.0))
        self.done.set_result(code)

    def _watchdog(self) -> None:
        if self.done.done():
            return
        if self.k == 0:
            self._try_advance()                          # waiting for the listeners, maybe
            if self.done.done():
                return
        limit = self.start_timeout if self.k == 0 else self.timeout
        if time.monotonic() - self._step_wall <= limit:
            return
        target = self.k + 1
        got = self._got.get(target, {})
        late = [i for i in self.flying(target) if i not in got]
        if not late:
            return
        message = (f'step {target} (t={target * self.dt:.3f} s): no odometry within '
                   f'{limit:g} s from ' + ', '.join(f'/{self.names[i]}' for i in late)
                   + ': going on without')
        self.get_logger().error(message)
        for i in late:
            self._declare(i, target, f'no odometry within {limit:g} s')
        self._step_wall = time.monotonic()
        self._try_advance()


def main(args=None) -> int:
    """Entry point of ``auv-clock``: run the lockstep clock and return its exit status."""
    return run(ClockNode, prog='auv-clock', args=args)


if __name__ == '__main__':
    sys.exit(main())
