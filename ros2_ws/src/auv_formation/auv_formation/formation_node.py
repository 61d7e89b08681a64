"""``auv-formation``: one vehicle's formation node (consensus on theta, reference out).

Lockstep (ARCHITECTURE.md): step k runs when ``odom(t_k)`` is in and, if the schedule says the
channel owes this vehicle something at k (a verdict on a neighbour's transmission, or a packet
it announced), ``comms/rx(t_k)``; then it publishes ``reference(t_k)`` and, in its own slot,
``comms/tx(t_k)``. Before the first step it needs every vehicle's ``/<name>/path`` (the corner
blends are shared between vehicles, see :mod:`auv_formation.smoothing`) and ``/obstacles``.
Faults it applies itself: holds (it stops its own progress) and its planned loss (it stops at
that step). Parameters and topics: package README.

Bad input (README "Bad input"; logged once per reason until valid input returns,
:mod:`auv_common.badinput`): a path with no poses, a non-finite pose, the wrong frame or
stamps the smoother refuses is ignored and the last valid path kept (before the first one
the node waits, as for a missing path); bad ``/obstacles`` likewise. Odometry stamped off the
step grid is ignored; odometry with a non-finite position still runs its step (the lockstep
owes its reference) on the last valid position. A ``comms/rx`` message with broken framing is
ignored; a packet in it that is not a neighbour's (malformed, not finite, unknown sender) is
dropped and the rest of the batch used; a track packet in a neighbour's frame that is not
finite (or has a radius <= 0) is dropped and the rest of the frame used.

With ``sonar_range`` > 0 the node also holds the vehicle's world model
(:mod:`auv_formation.world_model`): at every ping step (k % ping_steps == 0) it waits for
``sonar/detections(t_k)`` (sensor_msgs/PointCloud2: x, y, z, radius, quality as float32 in
``<ns>/sonar``), places them with the pose of ``odom(t_k)`` (what the vehicle believes), drops
those at a neighbour's reported position, takes the tracks its neighbours' frames carry as
heard, publishes ``world/tracks`` (MarkerArray) and puts its confirmed tracks in its frames
after the state packet, within the frame budget. A detections message stamped off the ping
grid is ignored (the step waits for the real one); one stamped at a step already run, or a
second one for a step, is ignored; one with the wrong frame or field layout, or not finite
in every field, still answers its step, with no detections taken from it (the tracks coast).
Without a sonar nothing of this exists and every byte is as before.

With a sonar and ``replan_enabled`` or ``reactive_enabled``, the node also runs the vehicle's
re-planner and reactive layer (:mod:`auv_formation.replanner`, the onboard planner of
:mod:`auv_planner.replan` inside the step): at each ping step it validates the rest of its
path against the confirmed tracks, decides, plans and switches on the steps the module
docstring gives, holds when no path is found, carries its path version in the high nibble of
its state packet's flags, puts the last leader detour in its frames (a path-change packet,
kind 2) until every neighbour reports that version, and applies the detours it hears; the
reactive layer may replace the step's reference. Each decision, switch, hold, detour applied
and reactive episode is a status on ``replan/events`` (DiagnosticArray, stamped t_k, no wall
time) and one log line; each change of its own path is published whole on ``path/flown``
(nav_msgs/Path, latched, stamped at the step it is flown from). A path-change packet that is
not a detour of the fleet's path is dropped, logged once (``comms/rx``: a path-change packet
that is not a detour); the rest of the frame is used. Without either layer every byte is as before.
"""

from __future__ import annotations

import json
import math
import sys
import time
from functools import partial

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from auv_common import cdr, convert, handoff, qos, unreadable
from auv_common.badinput import BadInput
from auv_common.comms import KINDS, PACKET_BYTES
from auv_common.errors import InputError
from auv_common.frames import BODY_FRAME, WORLD_FRAME
from auv_common.handover import Handover
from auv_common.lockstep import CHANNEL, LOST_TOPIC
from auv_common.navreadings import RANGE_FIELDS
from auv_common.node import run
from auv_common.params import declare_parameters, positive
from auv_common.stamps import seconds_to_ns, step_ns
from auv_formation import packets as pk
from auv_formation.agent import AgentConfig, FormationAgent
from auv_formation.channel import Verdict
from auv_formation.config import (
    FORMATION_PARAMETERS,
    budget_settings,
    formation_settings,
    hold_windows,
    replan_settings,
    schedule_settings,
    world_settings,
)
from auv_formation.errors import FormationError
from auv_formation.ranging import navigation_body, ranges_of
from auv_formation.replanner import (
    Event,
    Replanner,
    ReplannerConfig,
    onboard_frame,
    path_tracks,
    react,
    replanner_config,
    version_flags,
)
from auv_formation.smoothing import SmoothPath, clean_polyline, smooth_fleet
from auv_formation.world_model import Track, WorldModel, yaw_rotation

PARAMETERS = FORMATION_PARAMETERS
_KEEP_PATH = 'ignored, the last valid path kept (before the first: waiting for one)'
_KEEP_OBSTACLES = 'ignored, the last valid obstacles kept (before the first: waiting for them)'
_OFF_GRID = 'ignored (the step waits for odometry on the grid)'
_NO_DETECTIONS = 'the step runs with no detections from it (the tracks coast)'
#: The fields of a detections cloud, in order: float32 each.
DETECTION_FIELDS = ('x', 'y', 'z', 'radius', 'quality')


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
        # step -> position (None: not finite, the step runs on the last valid one)
        self._odom: dict[int, tuple[float, float, float] | None] = {}
        self._yaw: dict[int, float] = {}                          # step -> believed yaw
        self._nu: dict[int, tuple[float, ...]] = {}        # step -> believed body velocity
        self._last_position: tuple[float, float, float] | None = None
        self._last_yaw = 0.0                 # believed yaw of the last odometry with one, rad
        self._rx: dict[int, list] = {}                          # step -> records
        self._announced: set[int] = set()                       # steps a packet will arrive
        self._channel_gone = False
        self.bad = BadInput(self.get_logger().warning, self.get_logger().info)
        self.k = 0                                               # the next step to run
        self.done = Future()
        self.exit_code = 0
        self.budget = budget_settings(values)
        self.world = world_settings(values, s.dt)
        self.model = WorldModel(self.world.tracker) if self.world is not None else None
        # step -> (centres, radii, qualities) of its ping; None: a bad one, nothing taken
        self._pings: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray] | None] = {}
        self._reported: dict[int, tuple[tuple[float, float, float], float]] = {}
        self.track_overflow = 0                  # own tracks that waited for a later frame
        self.replan = replan_settings(values, s.dt)
        # both layers act on the world model's tracks: without a sonar they do not exist
        self._replan_on = self.model is not None and self.replan.active
        self.replanner: Replanner | None = None
        self._reacting = False
        self.replan_log: list[Event] = []        # every event, with its CPU time (summary)
        self._report = values['replan_report']
        self._share = bool(values['share_navigation'])
        self._ranging = bool(values['ranging'])
        self._sound_speed = positive('ranging_sound_speed', values['ranging_sound_speed'])
        self._bitrate = float(values['bitrate'])
        # step -> the believed position's covariance (3, 3), for the navigation packet
        self._cov: dict[int, tuple[tuple[float, ...], ...]] = {}
        self._last_cov: tuple[tuple[float, ...], ...] | None = None
        # what the consensus steers by: odom's position with each correction handed over
        # as the controller hands it over (the packets report odom's own)
        self.handover = Handover(values['handover'])

        self._write_ref = cdr.ReferenceWriter(s.frame_id, BODY_FRAME)
        self._pub_ref = self.create_publisher(MultiDOFJointTrajectory, 'reference',
                                              qos.LOCKSTEP)
        self._pub_tx = self.create_publisher(UInt8MultiArray, 'comms/tx', qos.LOCKSTEP)
        for i, n in enumerate(s.names):
            topic = 'path' if i == s.index else f'/{n}/path'
            self.create_subscription(Path, topic, partial(self._on_path, i), qos.LATCHED)
        self.create_subscription(MarkerArray, '/obstacles', self._on_obstacles, qos.LATCHED)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos.LOCKSTEP,
                                 raw=True)                # the position, read from its bytes
        self.create_subscription(UInt8MultiArray, 'comms/rx', self._on_rx, qos.LOCKSTEP)
        self.create_subscription(DiagnosticArray, LOST_TOPIC, self._on_lost, qos.HISTORY)
        if self._ranging:
            # handed to a navigation filter composed in this process too (auv_common.handoff)
            self._pub_ranges = handoff.publisher(self, PointCloud2, 'nav/ranges', qos.LOCKSTEP)
        if self.world is not None:
            self._sonar_frame = f'{name}/sonar'
            self._pub_tracks = self.create_publisher(MarkerArray, 'world/tracks', qos.LOCKSTEP)
            # handed over by a simulator composed in this process (auv_common.handoff)
            handed = handoff.subscribe(self, PointCloud2, 'sonar/detections',
                                       self._on_detections, qos.LOCKSTEP)
            room = (self.budget - PACKET_BYTES) // KINDS[pk.TRACK].size
            self.get_logger().info(
                f'world model: a ping every {self.world.ping_steps} steps, frames up to '
                f'{self.budget} bytes ({room} track packets after the state packet), '
                + ('detections handed over by the simulator in this process' if handed
                   else 'detections from DDS'))
        if self._replan_on:
            spec = self.replan.spec
            self._pub_events = self.create_publisher(DiagnosticArray, 'replan/events',
                                                     qos.LOCKSTEP)
            # the path flown since the last change (stamped at the step it was taken up):
            # what the scene and a live view draw in place of the start-up plan
            self._pub_flown = self.create_publisher(Path, 'path/flown', qos.LATCHED)
            self.get_logger().info(
                f're-planning {"on" if spec.replan_enabled else "off"} (budget '
                f'{spec.budget_s:g} s), reactive layer '
                f'{"on" if spec.reactive_enabled else "off"}, seed {self.replan.seed}')
        self.get_logger().info(
            f'{name}: vehicle {s.index} of {list(s.names)}, neighbours '
            f'{[s.names[n] for n in s.neighbours]}; {values["model"]} schedule '
            f'(slot {self.schedule.slot_steps} steps, verdicts {self.schedule.latency_steps} '
            f'steps after sending); waiting for paths and /obstacles')

    # ----------------------------------------------------------------- inputs

    def _on_path(self, i: int, msg: Path) -> None:
        source = f'/{self.settings.names[i]}/path'
        frame = self.settings.frame_id
        pts, times = convert.path_of(msg)
        frames = {msg.header.frame_id} | ({p.header.frame_id for p in msg.poses} - {''})
        if len(pts) == 0:
            self.bad.bad(source, 'no poses', _KEEP_PATH)
            return
        if frames != {frame}:
            self.bad.bad(source, 'wrong frame', _KEEP_PATH,
                         f'{sorted(frames)}, expected {frame!r}')
            return
        if not all(math.isfinite(v) for v in pts.flat):
            self.bad.bad(source, 'non-finite pose', _KEEP_PATH)
            return
        try:
            clean_polyline(pts, times)
        except FormationError as exc:
            self.bad.bad(source, 'refused by the smoother', _KEEP_PATH, str(exc))
            return
        previous = self._paths.get(i)
        self._paths[i] = (pts, times)
        error = self._rebuild()
        if error is not None:                  # it does not fit with the others: undo
            if previous is None:
                del self._paths[i]
            else:
                self._paths[i] = previous
            self.bad.bad(source, 'refused by the smoother', _KEEP_PATH, error)
            return
        self.bad.valid(source)

    def _on_obstacles(self, msg: MarkerArray) -> None:
        frame = self.settings.frame_id
        spheres = [m for m in msg.markers if m.type == m.SPHERE and m.action == m.ADD]
        frames = {m.header.frame_id for m in spheres}
        centers, radii = convert.spheres_of(msg)
        if frames - {frame}:
            self.bad.bad('/obstacles', 'wrong frame', _KEEP_OBSTACLES,
                         f'{sorted(frames)}, expected {frame!r}')
            return
        if not (all(math.isfinite(v) for v in centers.flat)
                and all(math.isfinite(r) and r >= 0 for r in radii)):
            self.bad.bad('/obstacles', 'non-finite sphere or negative radius', _KEEP_OBSTACLES)
            return
        previous = self._obstacles
        self._obstacles = (centers, radii)
        error = self._rebuild()
        if error is not None:
            self._obstacles = previous
            self.bad.bad('/obstacles', 'refused by the smoother', _KEEP_OBSTACLES, error)
            return
        if self.model is not None:      # the sonar's returns of a charted sphere are the chart
            self.model.set_chart(centers, radii)
        self.bad.valid('/obstacles')

    def _rebuild(self) -> str | None:
        """Smooth the paths when all are in; the smoother's complaint if it refuses them."""
        s = self.settings
        if self._obstacles is None or len(self._paths) < len(s.names):
            return None
        try:
            curves, report = smooth_fleet([self._paths[i] for i in range(len(s.names))],
                                          *self._obstacles, safety_distance=s.safety_distance,
                                          blend_time=s.blend_time, min_blend=s.min_blend)
        except FormationError as exc:
            return str(exc)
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
        if self._replan_on:
            self.replanner = Replanner(self._replanner_config(), paths)
        self._try_step()
        return None

    def _on_odom(self, data: bytes) -> None:
        belief = unreadable.read(self.bad, 'odom', cdr.odometry_estimate, data, 'odometry',
                                 'odometry')
        if belief is None:
            return
        t_ns, eta, (xx, xy, xz, yy, yz, zz), nu = belief
        k = t_ns // self._dt_ns
        if t_ns != k * self._dt_ns:
            self.bad.bad('odom', 'stamp off the step grid', _OFF_GRID,
                         f'{t_ns} ns, dt {self._dt_ns} ns')
            return
        if k < self.k:
            return                                          # a replay of a step done
        position = (eta[0], eta[1], eta[2])
        # the belief's spread (zero on the truth): the lag it cannot tell from its noise, and
        # the navigation packet's sigmas
        if all(map(math.isfinite, (xx, xy, xz, yy, yz, zz))):
            self._cov[k] = ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))
        if all(map(math.isfinite, position)):
            self.bad.valid('odom')
            self._odom[k] = position
            if math.isfinite(eta[3]):
                self._yaw[k] = eta[3]
                if all(map(math.isfinite, nu)):
                    self._nu[k] = nu
        else:
            self.bad.bad('odom', 'non-finite position', 'the step runs on the last valid '
                         'position (before any: its reference position)',
                         f't={t_ns / 1e9:.3f} s: {list(position)}')
            self._odom[k] = None
        self._try_step()

    def _on_rx(self, msg: UInt8MultiArray) -> None:
        try:
            k, records = pk.decode_rx(convert.bytes_of(msg))
        except InputError as exc:
            self.bad.bad('comms/rx', 'broken framing', 'comms/rx ignored (the step waits for '
                         'a well-framed one)', str(exc))
            return
        if k < self.k:
            return                                          # a replay of a step done
        kept, why, unknown, tracks, changes = [], [], [], [], []
        for r in records:
            problem = self._unusable(r)
            if problem:
                why.append(problem)
            else:
                kept.append(r)
                if r.verdict is not Verdict.PACKET:
                    continue
                frame = pk.decode_frame(r.payload)
                if frame.problem:
                    unknown.append(f'from {self.settings.names[r.sender]}: {frame.problem}')
                if any(not pk.usable_track(b) for b in pk.tracks_of(frame)):
                    tracks.append(f'from {self.settings.names[r.sender]}')
                changes += [f'from {self.settings.names[r.sender]}: {p}'
                            for p in self._change_problems(frame)]
        at = f't={k * self.settings.dt:.3f} s: '
        if why:
            names = [self.settings.names[n] for n in self.settings.neighbours]
            self.bad.bad('comms/rx', "not a neighbour's packet", 'ignored a packet, the rest '
                         f'of the batch used (neighbours are {names})', at + '; '.join(why))
        if unknown:
            self.bad.bad('comms/rx', 'a packet of an unknown kind', 'the rest of that frame '
                         'dropped, its state packet and the packets before used',
                         at + '; '.join(unknown))
        if tracks:
            self.bad.bad('comms/rx', 'a track packet not finite or of radius <= 0', 'that '
                         'track dropped, the rest of the frame used', at + '; '.join(tracks))
        if changes:
            self.bad.bad('comms/rx', 'a path-change packet that is not a detour', 'that '
                         'packet dropped, the rest of the frame used', at + '; '.join(changes))
        if not why and not unknown and not tracks and not changes:
            self.bad.valid('comms/rx')
        self._rx.setdefault(k, []).extend(kept)
        self._try_step()

    def _unusable(self, record) -> str:
        """Why a record cannot be used ('' if it can): a packet must be a neighbour's."""
        if record.verdict is not Verdict.PACKET:
            return ''
        try:
            packet = pk.decode_frame(record.payload).state
        except InputError as exc:
            return str(exc)
        if packet.sender not in self.settings.neighbours:
            return f'sender {packet.sender} is not a neighbour'
        return ''

    def _on_detections(self, data: bytes) -> None:
        source = 'sonar/detections'
        assert self.world is not None           # subscribed only with a sonar
        msg = unreadable.read(self.bad, source, cdr.cloud, data, 'cloud', 'real ping')
        if msg is None:
            return
        t_ns = msg.t_ns
        grid = self._dt_ns * self.world.ping_steps
        k = t_ns // self._dt_ns
        if t_ns % grid:
            self.bad.bad(source, 'stamp off the ping grid', 'ignored (the step waits for the '
                         'ping on the grid)', f'{t_ns} ns, pings every {grid} ns')
            return
        if k < self.k or k in self._pings:
            self.bad.bad(source, 'stamp out of order', 'ignored (a step already answered '
                         'or a second ping for one step)', f'{t_ns} ns, next step {self.k}')
            return
        problem: tuple[str, str] | None = None
        if msg.frame_id != self._sonar_frame:
            problem = ('wrong frame', f'{msg.frame_id!r}, expected '
                       f'{self._sonar_frame!r}')
        else:
            try:
                detections = detections_of(msg)
            except InputError as exc:
                problem = ('wrong field layout', str(exc))
            else:
                if not all(np.isfinite(a).all() for a in detections):
                    problem = ('non-finite field', f't={t_ns / 1e9:.3f} s')
        if problem is not None:
            self.bad.bad(source, problem[0], _NO_DETECTIONS, problem[1])
            self._pings[k] = None
        else:
            self.bad.valid(source)
            self._pings[k] = detections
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
            ping = self.world is not None and k % self.world.ping_steps == 0
            if ping and k not in self._pings:
                return
            pos = self._odom.pop(k)
            if pos is None:                    # not finite: where it was last seen
                pos = self._last_position or _point(agent.path.evaluate(agent.theta).position)
            self._last_position = pos
            yaw = self._yaw.pop(k, None)
            if yaw is not None:
                self._last_yaw = yaw
            nu = self._nu.pop(k, None)
            # a step without a usable velocity holds the offset (none with tau 0)
            steer = (self.handover(k * self._dt_ns, pos, self._last_yaw, nu)
                     if nu is not None else self.handover.held(pos))
            records = self._rx.pop(k, [])
            self._take(agent, k, records)
            if self._ranging:
                self._publish_ranges(k, records)
            cov = self._cov.pop(k, None)
            if cov is not None:
                self._last_cov = cov
            if ping:
                self._ping(k, pos, self._pings.pop(k))
            holding = any(a <= k < b for a, b in self.holds)
            flags = 0
            tracks = None
            if self.replanner is not None and self.model is not None:
                t = k * self.settings.dt
                tracks = path_tracks(t, self.model.tracks(t))
                w0 = time.perf_counter()
                decision = self.replanner.step(k, agent.theta, tracks if ping else None)
                self._write_report(decision.events, time.perf_counter() - w0)
                if decision.paths is not None:
                    agent.set_paths(decision.paths)
                    self._publish_flown(k, decision.paths[self.settings.index])
                holding = holding or decision.holding
                flags = version_flags(self.replanner.version)
                self._events(k, decision.events)
            out = agent.step(k, steer, holding=holding, flags=flags, covariance=self._last_cov,
                             report=pos)
            t_ns = k * self._dt_ns
            ref = out.reference
            if tracks is not None and self.replan.spec.reactive_enabled:
                ref = self._react(k, pos, ref, out.theta, tracks)
            self._pub_ref.publish(self._write_ref(t_ns, ref.pose, ref.velocity,
                                                  ref.acceleration, seconds_to_ns(out.theta)))
            if self.schedule.sends(self.settings.index, k):
                self._pub_tx.publish(convert.bytes_msg(self._frame(k, out.packet)))
            self._announced.discard(k)
            self.k = k + 1

    def _take(self, agent: FormationAgent, k: int, records) -> None:
        """Records of rx(t_k), already checked by :meth:`_unusable`."""
        for r in records:
            if r.verdict is Verdict.PENDING:
                self._announced.add(r.due_step)
            elif r.verdict is Verdict.PACKET:
                frame = pk.decode_frame(r.payload)
                agent.receive(frame.state)
                self._hear_detours(k, frame)
                if self.model is not None:
                    state = frame.state
                    t_sent = state.sent_step * self.settings.dt
                    old = self._reported.get(state.sender)
                    if old is None or old[1] <= t_sent:
                        self._reported[state.sender] = (state.position, t_sent)
                    self.model.hear(state.sender, t_sent,
                                    [b for b in pk.tracks_of(frame) if pk.usable_track(b)])

    def _ping(self, k: int, pos: tuple[float, float, float], detections) -> None:
        """The world model's ping at step k, on the believed pose; then ``world/tracks``."""
        model = self.model
        assert model is not None
        t = k * self.settings.dt
        if detections is not None:
            reported = list(self._reported.values())
            centers, radii, quality = detections
            model.ping(t, centers, radii, quality, pos, yaw_rotation(self._last_yaw),
                       neighbours=np.array([p for p, _ in reported]).reshape(-1, 3),
                       neighbour_ages=np.array([t - ts for _, ts in reported]))
        self._pub_tracks.publish(tracks_msg(model.tracks(t), k * self._dt_ns,
                                            self.settings.frame_id, self.settings.names))

    def _frame(self, k: int, state: pk.Packet) -> bytes:
        """The frame of step k (:func:`auv_formation.replanner.onboard_frame`)."""
        navigation = (navigation_body(self._last_cov)
                      if self._share and self._last_cov is not None else None)
        data, overflow = onboard_frame(k, k * self.settings.dt, state, self.budget,
                                       model=self.model, replanner=self.replanner,
                                       navigation=navigation)
        self.track_overflow += overflow
        return data

    def _publish_ranges(self, k: int, records) -> None:
        """``nav/ranges(t_k)``: the ranges of the frames heard at k (an empty cloud when
        none, so the filter knows the step is done)."""
        heard = [(r.sent_step, r.travel_ns, r.payload) for r in records
                 if r.verdict is Verdict.PACKET]
        rows = ranges_of(heard, self._bitrate, self._sound_speed, pk.decode_frame)
        self._pub_ranges.publish(cdr.cloud_bytes(k * self._dt_ns, WORLD_FRAME, rows,
                                                 RANGE_FIELDS, double=True))

    # ----------------------------------------------------------------- re-planning

    def _replanner_config(self) -> ReplannerConfig:
        """The re-planner of this vehicle: the chart of ``/obstacles`` in the bounds."""
        assert self._obstacles is not None
        centers, radii = self._obstacles
        return replanner_config(self.settings, self.replan, centers, radii,
                                [p for p, _ in self._paths.values()],
                                self.schedule.latency_steps * self.settings.dt)

    def _change_problems(self, frame: pk.Frame) -> list[str]:
        """Why each path-change packet of a frame cannot be used (checked as it arrives)."""
        bodies = pk.path_changes_of(frame)
        if self.replanner is None:
            return ['re-planning is off'] * len(bodies)
        return [p for p in map(self.replanner.problem, bodies) if p]

    def _hear_detours(self, k: int, frame: pk.Frame) -> None:
        """The path-change packets of a neighbour's frame (those :meth:`_change_problems`
        refused are dropped again here), and its path version."""
        if self.replanner is not None:
            bodies = pk.path_changes_of(frame)
            self.replanner.hear(frame.state.sender, frame.state.flags, bodies)

    def _react(self, k: int, pos, ref, theta: float, tracks):
        """The reference of step k after the reactive layer; an event when it starts or ends."""
        agent = self._agent
        assert agent is not None
        tangent = agent.path.evaluate(theta).d1
        t = k * self.settings.dt
        r = react(pos, ref, tangent, tracks.centers_at(t), tracks.velocities, tracks.radii,
                  spec=self.replan.spec, l_min=self.settings.safety_distance,
                  latency_s=self.schedule.latency_steps * self.settings.dt,
                  dt=self.settings.dt)
        if r.active != self._reacting:
            self._reacting = r.active
            version = self.replanner.version if self.replanner is not None else 0
            what = 'react' if r.active else 'hand-back'
            why = ('a track closes sooner than the reaction time' if r.active
                   else 'no track closes sooner than the reaction time: back to the path')
            if r.active and not r.free:
                why += ' (no velocity outside every collision cone: the least violating)'
            self._events(k, [Event(k, what, why, version)])
        return r.reference

    def _write_report(self, events: list[Event], wall_s: float) -> None:
        """One JSON line per re-plan decided to ``replan_report`` (CPU and wall time: kept
        out of every topic so that no recorded byte depends on the machine)."""
        if not self._report:
            return
        rows = [{'at_s': round(e.step * self.settings.dt, 9), 'vehicle': self.name,
                 'reason': e.reason, 'version': e.version, 'cpu_s': e.cpu_s, 'wall_s': wall_s}
                for e in events if e.what == 'decided']
        if rows:
            with open(self._report, 'a', encoding='utf-8') as f:
                f.writelines(json.dumps(r) + '\n' for r in rows)

    def _publish_flown(self, k: int, path: SmoothPath) -> None:
        """The own path as flown from step k on ``path/flown`` (pose stamps: nominal times)."""
        msg = convert.path_msg(path.points, path.times, frame_id=self.settings.frame_id)
        msg.header.stamp = convert.time_msg(k * self._dt_ns)
        self._pub_flown.publish(msg)

    def _events(self, k: int, events: list[Event]) -> None:
        """Publish events on ``replan/events`` (stamped t_k) and log each once."""
        if not events:
            return
        self.replan_log.extend(events)
        statuses = []
        for e in events:
            level = 1 if e.what == 'no-path' else 0
            values = {'step': e.step, 'time': f'{e.step * self.settings.dt:.3f}',
                      'why': e.reason, 'version': e.version, 'detour': _detour_text(e.detour)}
            statuses.append((self.name, level, e.what, values))
            text = (f'{e.what} at t={e.step * self.settings.dt:.1f} s (path version '
                    f'{e.version}): {e.reason}')
            if level:          # rclpy ties one severity to each call site
                self.get_logger().warning(text)
            else:
                self.get_logger().info(text)
        self._pub_events.publish(convert.diagnostics_msg(k * self._dt_ns, statuses))


def _detour_text(d) -> str:
    """A detour in words for an event ('' for none): its stretch, rejoin and via points."""
    if d is None:
        return ''
    vias = '; '.join(f'{t:.2f} s +[{o[0]:.1f}, {o[1]:.1f}, {o[2]:.1f}] m'
                     for o, t in zip(d.offsets.tolist(), d.via_times.tolist(), strict=True))
    return (f'seq {d.seq}: theta {d.theta_from:.2f}..{d.theta_to:.2f} s, rejoin '
            f'{d.rejoin:.2f} s, via {vias}')


def detections_of(msg: cdr.Cloud) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The detections of a cloud: (K, 3) centres [m, sonar frame], (K,) radii [m] and (K,)
    qualities; InputError unless its fields are x, y, z, radius and quality as little-endian
    float32 and its data holds width x height points."""
    fields = {name: (offset, datatype, count) for name, offset, datatype, count in msg.fields}
    missing = [n for n in DETECTION_FIELDS if n not in fields]
    if missing or msg.is_bigendian:
        raise InputError(f'fields {[f[0] for f in msg.fields]}, big endian '
                         f'{msg.is_bigendian}: needs {list(DETECTION_FIELDS)} little endian')
    bad = [n for n in DETECTION_FIELDS
           if fields[n][1] != PointField.FLOAT32 or fields[n][2] != 1
           or fields[n][0] + 4 > msg.point_step]
    n = msg.width * msg.height
    if bad:
        raise InputError(f'fields {bad} are not one float32 within point_step '
                         f'{msg.point_step}')
    if msg.point_step * msg.width > msg.row_step or len(msg.data) != msg.row_step * msg.height:
        raise InputError(f'{len(msg.data)} bytes for {msg.width} x {msg.height} points of '
                         f'{msg.point_step} bytes (row_step {msg.row_step})')
    if n == 0:                    # no points, whatever the other side says (no row loop)
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    dtype = np.dtype({'names': list(DETECTION_FIELDS), 'formats': ['<f4'] * 5,
                      'offsets': [fields[n][0] for n in DETECTION_FIELDS],
                      'itemsize': msg.point_step})
    rows = [np.frombuffer(msg.data, dtype, count=msg.width, offset=r * msg.row_step)
            for r in range(msg.height)]
    pts = np.concatenate(rows)
    centers = np.stack([pts['x'], pts['y'], pts['z']], axis=1).astype(float).reshape(n, 3)
    return centers, pts['radius'].astype(float), pts['quality'].astype(float)


def tracks_msg(tracks: list[Track], t_ns: int, frame_id: str, names) -> bytes:
    """The tracks as a serialized visualization_msgs/MarkerArray: a DELETEALL, then a SPHERE
    per track (id = track id, scale = diameter, pose in ``frame_id``); ``ns`` says
    own/confirmed, own/tentative or heard/<sender>, ``text`` the velocity [m/s] and quality.
    Written straight to CDR (:func:`auv_common.cdr.marker_array_bytes`): one every ping."""
    markers = [cdr.PlainMarker(action=Marker.DELETEALL)]
    for tr in tracks:
        if tr.heard:
            ns, rgba = f'heard/{names[tr.sender]}', (0.6, 0.4, 0.9, 0.5)
        elif tr.confirmed:
            ns, rgba = 'own/confirmed', (0.9, 0.6, 0.1, 0.6)
        else:
            ns, rgba = 'own/tentative', (0.9, 0.9, 0.2, 0.3)
        v, d = tr.velocity, 2.0 * tr.radius
        markers.append(cdr.PlainMarker(
            ns, tr.track_id, Marker.SPHERE, Marker.ADD, _point(tr.center), scale=(d, d, d),
            rgba=rgba, text=f'v=[{v[0]:.2f}, {v[1]:.2f}, {v[2]:.2f}] m/s q={tr.quality:.2f}'))
    return cdr.marker_array_bytes(t_ns, frame_id, markers)


def _point(p) -> tuple[float, float, float]:
    return float(p[0]), float(p[1]), float(p[2])


def main(args=None) -> int:
    """Entry point of ``auv-formation``: run one vehicle's formation node, return its status."""
    return run(FormationNode, prog='auv-formation', args=args)


if __name__ == '__main__':
    sys.exit(main())
