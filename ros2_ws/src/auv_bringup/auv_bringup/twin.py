"""The node graph in one process, without ROS: every node's core, wired as the lockstep wires it.

:func:`fly` configures each core from the very parameters the launcher writes for the nodes
(:func:`auv_bringup.graph.node_parameters`) and steps them in the order of the lockstep
protocol (ARCHITECTURE.md): the channel's word for step k, each formation agent's step, the
transmissions of step k, each controller, each simulator to k + 1, the clock's end rule. It
runs a paper mission in seconds, which is what tuning the consensus and sweeping faults on
generated missions need; the topic-level tests check that the real graph does the same.
It leaves out what only a distributed graph has: wall-clock fallbacks and unplanned deaths.

With a sonar in the simulators' parameters each vehicle pings at its sonar's steps, from its
true pose, the true world alone, as its simulator node does (a node holds only its own
vehicle's truth, so the other vehicles are not seen, and every ping draws what the node's
ping draws from the same stream); the pings are kept per vehicle in :attr:`TwinRun.pings`. Each
vehicle then runs what its formation node runs (:class:`_Onboard`, in the node's order at step
k): the frames heard (state, path changes, tracks), the world model on the ping (float32
detections, as the cloud carries them, placed on the pose the vehicle believes), the
re-planner (:class:`auv_formation.replanner.Replanner`) when a layer is on, the consensus, the
reactive layer on the reference, and a frame of the state packet, the detour to be confirmed
and the confirmed tracks within the frame budget. The re-plan events are in
:attr:`TwinRun.events`. Without a sonar none of this exists and every result is as before.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from auv_bringup.graph import GraphOptions, node_parameters
from auv_common.comms import budget_of
from auv_common.handover import Handover
from auv_common.navreadings import RANGE_FIELDS
from auv_common.reference import Reference
from auv_common.stamps import step_ns
from auv_control.smc import GAIN_PARAMETERS, SlidingModeController, SmcGains, VelocityFilter
from auv_formation import replanner as rp
from auv_formation.agent import AgentConfig, FormationAgent
from auv_formation.channel import Channel, Verdict
from auv_formation.config import (
    CHANNEL_PARAMETERS,
    FORMATION_PARAMETERS,
    budget_settings,
    channel_settings,
    formation_settings,
    hold_windows,
    replan_settings,
    schedule_settings,
    world_settings,
)
from auv_formation.packets import (
    Frame,
    Packet,
    decode_frame,
    path_changes_of,
    tracks_of,
    usable_track,
)
from auv_formation.ranging import navigation_body, ranges_of
from auv_formation.smoothing import smooth_fleet
from auv_formation.world_model import WorldModel, yaw_rotation
from auv_nav import config as nav_config
from auv_nav.ekf import Navigator
from auv_planner.fleet import plan_fleet
from auv_planner.mission import Mission
from auv_planner.planner import PlannerConfig, plan
from auv_sim.params import load_vehicle_params
from auv_sim.sonar import Ping
from auv_sim.vehicle import Vehicle, VehicleConfig


@dataclass(frozen=True)
class TwinRun:
    """What a twin flight leaves: (T,) step times [s] and, per vehicle, (V, T, 3) true
    positions, (V, T) theta (NaN once a vehicle is lost), the planned paths, why and where it
    ended, each vehicle's sonar pings in time order (empty without a sonar) and, with
    navigation, what each vehicle believed."""

    t: np.ndarray
    positions: np.ndarray
    theta: np.ndarray
    tracking: np.ndarray            # (V, T) |position - reference position| [m]
    paths: dict[str, tuple[np.ndarray, np.ndarray]]
    end: str
    end_step: int
    pings: dict[str, list[Ping]] = field(default_factory=dict)
    # with navigation: (V, T, 3) what each vehicle believed of its position and (V, T, 3, 3)
    # its filter's covariance (None while navigation is the truth)
    believed: np.ndarray | None = None
    believed_cov: np.ndarray | None = None
    # with a re-planning or reactive layer: (vehicle name, event) in step order, and (V, T)
    # whether the reactive layer replaced the reference at each step
    events: tuple[tuple[str, rp.Event], ...] = ()
    reacting: np.ndarray | None = None
    # (V, T, 4) the controller's command [X, Y, Z, N] at each step [N, N, N, N m] (NaN where
    # a vehicle did not fly the step)
    thrust: np.ndarray | None = None
    # with navigation: (V, T, 3) the position the controller and the consensus steered by
    # (the belief with its corrections handed over, auv_common.handover)
    steered: np.ndarray | None = None
    # (V, T) the true heading [rad], and with navigation (V, T, 2) the believed heading [rad]
    # and its filter's variance [rad^2]
    yaw: np.ndarray | None = None
    believed_yaw: np.ndarray | None = None


#: The kind byte of a path-change packet (as ``auv_formation.formation_node`` has it).


def _defaults(table: Mapping[str, Any]) -> dict[str, Any]:
    # a table of auv_common.paramspec.Param, or of (default, description) pairs
    return {k: p.default if hasattr(p, 'default') else p[0] for k, p in table.items()}


class _Vehicle:
    """One vehicle's simulator, navigation and controller cores, configured as the nodes
    would be: the simulator's :class:`auv_sim.vehicle.Vehicle`, the navigation filter
    (:class:`auv_nav.ekf.Navigator`, with ``nav`` parameters) and the controller's law on the
    nominal model, with the gains and velocity filter its ``controller`` parameters give."""

    def __init__(self, sim: dict[str, Any], nav: dict[str, Any] | None = None,
                 controller: Mapping[str, Any] | None = None):
        ctl = controller or {}
        self.sim = Vehicle(VehicleConfig.from_parameters(sim))
        self._dt_ns = step_ns(self.sim.config.dt)
        self.setup = None if nav is None else nav_config.from_parameters(nav)
        gains = SmcGains(**{k: ctl[k] for k in GAIN_PARAMETERS if k in ctl})
        self.law = SlidingModeController(load_vehicle_params(), gains)
        self.velocity = VelocityFilter(ctl.get('velocity_filter', 0.0),
                                       self.law.params if ctl.get('velocity_model', True)
                                       else None, ctl.get('velocity_disturbance', 0.0))
        self.nav = None if self.setup is None else Navigator(self.setup.config)
        # the controller and the consensus steer by the estimate's position with each
        # correction handed over (auv_common.handover), both the same way
        self.handover = Handover(0.0 if self.setup is None else self.setup.spec.handover)
        self.ranging = self.setup is not None and self.setup.schedule.ranging
        self.believed_eta, self.believed_nu = self.sim.eta, self.sim.nu
        self.steer = self.sim.eta[:3]                     # the position steered by [m]
        self.believed_cov: np.ndarray | None = None
        self.believed_yaw_var = math.nan                  # the filter's [rad^2]
        self.ranges = np.zeros((0, len(RANGE_FIELDS)))   # heard at the step before
        self.thrust = np.full(4, np.nan)                  # the last command [N, N, N, N m]

    @property
    def eta(self) -> np.ndarray:
        """The true pose [x, y, z, psi] held now [m, m, m, rad]."""
        return self.sim.eta

    def sense(self) -> None:
        """What the vehicle believes of the state held: its filter's estimate from the
        readings of this step (as ``auv-nav`` publishes it on ``odom``), or the truth."""
        if self.nav is None:
            self.believed_eta, self.believed_nu = self.sim.eta, self.sim.nu
            self.steer = self.sim.eta[:3]
            return
        assert self.setup is not None
        for sent, rho, bx, by, bz, sx, sy, sz in self.ranges.tolist():
            self.nav.fuse_range((bx, by, bz), np.diag([sx * sx, sy * sy, sz * sz]), rho,
                                self.setup.range_sigma(rho), at_step=int(sent))
        self.ranges = np.zeros((0, len(RANGE_FIELDS)))
        readings = self.sim.sensors()
        if readings.imu is not None:     # what the controller learns its model's error from
            self.velocity.measured(readings.imu.accel)
        self.setup.fuse_station(self.nav, readings.station)
        e = self.nav.step(self.sim.k, readings)
        self.believed_eta = np.array([*e.position, e.yaw])
        self.believed_nu = np.asarray(e.velocity, float)
        self.believed_cov = np.asarray(e.pose_cov, float)[:3, :3]
        self.believed_yaw_var = float(e.pose_cov[3, 3])
        self.steer = np.array(self.handover(e.t_ns, e.position, e.yaw, e.velocity))

    def step(self, ref: Reference) -> None:
        """The controller's thrust for ``ref`` on what the vehicle believes, then one
        simulator step."""
        nu = self.velocity(self.sim.k * self._dt_ns, self.believed_nu)
        self.thrust = self.law.compute((*self.steer, self.believed_eta[3]), nu, ref).tau
        self.velocity.commanded(self.thrust)
        self.sim.step(self.thrust)


class _Onboard:
    """What a formation node holds besides its agent with a sonar: the world model, the
    neighbours' last reported positions and, with a layer on, the re-planner; each method is
    the node's step of the same name (``auv_formation.formation_node``), in its order."""

    def __init__(self, index: int, values: Mapping[str, Any], settings, paths: dict,
                 chart: tuple[np.ndarray, np.ndarray]):
        s = self.settings = settings
        self.world = world_settings(values, s.dt)
        assert self.world is not None
        self.model = WorldModel(self.world.tracker)
        self.model.set_chart(*chart)
        self.budget = budget_settings(values)
        self.replan = replan_settings(values, s.dt)
        self.latency_s = schedule_settings(values, len(s.names)).latency_steps * s.dt
        self.reported: dict[int, tuple[tuple[float, float, float], float]] = {}
        self.replanner: rp.Replanner | None = None
        self.reacting = False
        self.events: list[rp.Event] = []
        if self.replan.active:
            self.replanner = rp.Replanner(self._config(chart, paths), paths)

    def _config(self, chart, paths) -> rp.ReplannerConfig:
        centers, radii = chart
        return rp.replanner_config(self.settings, self.replan, centers, radii,
                                   [p.points for p in paths.values()], self.latency_s)

    def take(self, frame: Frame) -> None:
        """A neighbour's frame heard at this step: its path changes, position and tracks."""
        if self.replanner is not None:
            self.replanner.hear(frame.state.sender, frame.state.flags,
                                path_changes_of(frame))
        state = frame.state
        t_sent = state.sent_step * self.settings.dt
        old = self.reported.get(state.sender)
        if old is None or old[1] <= t_sent:
            self.reported[state.sender] = (state.position, t_sent)
        self.model.hear(state.sender, t_sent, [b for b in tracks_of(frame) if usable_track(b)])

    def ping(self, k: int, ping: Ping, eta: np.ndarray) -> None:
        """The world model's ping at step k on the believed pose ``eta`` [m, m, m, rad]."""
        t = k * self.settings.dt
        reported = list(self.reported.values())
        f32 = [np.asarray(a, np.float32).astype(float)      # as the detections cloud has them
               for a in (ping.centers, ping.radii, ping.quality)]
        self.model.ping(t, f32[0].reshape(-1, 3), f32[1], f32[2],
                        tuple(float(v) for v in eta[:3]), yaw_rotation(float(eta[3])),
                        neighbours=np.array([p for p, _ in reported]).reshape(-1, 3),
                        neighbour_ages=np.array([t - ts for _, ts in reported]))

    def decide(self, k: int, agent: FormationAgent, ping: bool):
        """The re-planner's step k: (tracks or None, extra hold, state flags)."""
        if self.replanner is None:
            return None, False, 0
        t = k * self.settings.dt
        tracks = rp.path_tracks(t, self.model.tracks(t))
        decision = self.replanner.step(k, agent.theta, tracks if ping else None)
        if decision.paths is not None:
            agent.set_paths(decision.paths)
        self.events.extend(decision.events)
        return tracks, decision.holding, rp.version_flags(self.replanner.version)

    def react(self, k: int, agent: FormationAgent, pos, ref: Reference, theta: float,
              tracks) -> Reference:
        """The reference of step k after the reactive layer (FormationNode._react)."""
        if tracks is None or not self.replan.spec.reactive_enabled:
            return ref
        s = self.settings
        r = rp.react(pos, ref, agent.path.evaluate(theta).d1, tracks.centers_at(k * s.dt),
                     tracks.velocities, tracks.radii, spec=self.replan.spec,
                     l_min=s.safety_distance, latency_s=self.latency_s, dt=s.dt)
        if r.active != self.reacting:
            self.reacting = r.active
            version = self.replanner.version if self.replanner is not None else 0
            self.events.append(rp.Event(k, 'react' if r.active else 'hand-back',
                                        'reactive layer', version))
        return r.reference

    def frame(self, k: int, state: Packet, navigation=None) -> bytes:
        """The frame of step k, as the node composes it (with the navigation packet body
        ``navigation``, or None)."""
        return rp.onboard_frame(k, k * self.settings.dt, state, self.budget, model=self.model,
                                replanner=self.replanner, navigation=navigation)[0]


def fly(mission: Mission, opts: GraphOptions, *, consensus: dict[str, Any] | None = None,
        controller: dict[str, Any] | None = None) -> TwinRun:
    """Fly ``mission`` in-process with the launcher's parameters for ``opts``;
    ``consensus`` overrides formation parameters (e.g. ``{'beta': 0.5}``) for tuning, and
    ``controller`` every controller's (e.g. ``{'velocity_model': False}``) for a control."""
    params = node_parameters(mission, Path('mission.yaml'), opts)
    names, dt = mission.names, mission.timing.dt
    rng = np.random.default_rng(opts.seed)
    config = PlannerConfig(algorithm=opts.algorithm)
    fleet = plan_fleet(mission, lambda sc, r: plan(sc, config, r), rng)
    paths = {p.name: (p.points, p.times) for p in fleet.paths}
    settings = [formation_settings({**_defaults(FORMATION_PARAMETERS),
                                    **params[f'/{n}/formation'], **(consensus or {})}, n)
                for n in names]
    s0 = settings[0]
    sc = mission.scenario
    curves, _ = smooth_fleet([paths[n] for n in names], sc.centers, sc.radii,
                             safety_distance=s0.safety_distance, blend_time=s0.blend_time,
                             min_blend=s0.min_blend)
    agents = [FormationAgent(AgentConfig(k, s.neighbours, s.consensus, s.theta_start),
                             {i: curves[i] for i in (k, *s.neighbours)}, dt)
              for k, s in enumerate(settings)]
    holds = [hold_windows('holds', params[f'/{n}/formation']['holds'], dt) for n in names]
    values = [{**_defaults(FORMATION_PARAMETERS), **params[f'/{n}/formation'],
               **(consensus or {})} for n in names]
    onboard = [_Onboard(k, values[k], s, {i: curves[i] for i in (k, *s.neighbours)},
                        (sc.centers, sc.radii))
               if world_settings(values[k], dt) is not None else None
               for k, s in enumerate(settings)]
    _, ccfg = channel_settings({**_defaults(CHANNEL_PARAMETERS), **params['/comms']})
    channel = Channel(ccfg, np.random.default_rng(opts.seed),
                      np.array(params['/comms']['initial_positions']).reshape(-1, 3))
    vehicles = [_Vehicle(params[f'/{n}/sim'], params.get(f'/{n}/nav'),
                         {**params[f'/{n}/controller'], **(controller or {})}) for n in names]
    clock = params['/clock']
    goals = np.array(clock['goals']).reshape(-1, 3)
    end_step = round(clock['max_time'] / dt)
    return _loop(agents, holds, channel, vehicles, goals, clock['goal_tolerance'], end_step,
                 paths, names, onboard)


def _loop(agents, holds, channel, vehicles, goals, tolerance, end_step, paths, names,
          onboard) -> TwinRun:
    V = len(vehicles)
    pos: list[list[np.ndarray]] = []
    yaw: list[list[float]] = []
    theta: list[list[float]] = []
    track: list[list[float]] = []
    reacting: list[list[bool]] = []
    thrust: list[list[np.ndarray]] = []
    pings: dict[str, list[Ping]] = {n: [] for n in names}
    alive = [True] * V
    end, k = 'max_time', 0
    navigating = any(v.nav is not None for v in vehicles)
    share = any(v.ranging for v in vehicles)
    budget = budget_of(channel.config)
    belief: list[list[np.ndarray]] = []
    steer: list[list[np.ndarray]] = []
    cov: list[list[np.ndarray]] = []
    heading: list[list[tuple[float, float]]] = []

    def sense(which) -> None:
        # the readings of the state each vehicle holds, through its filter, once a step
        for i in which:
            vehicles[i].sense()
        if navigating:
            belief.append([v.believed_eta[:3].copy() for v in vehicles])
            steer.append([np.array(v.steer, float) for v in vehicles])
            cov.append([np.full((3, 3), np.nan) if v.believed_cov is None else v.believed_cov
                        for v in vehicles])
            heading.append([(float(v.believed_eta[3]), v.believed_yaw_var) for v in vehicles])

    def fleet_seen(i: int, k: int) -> np.ndarray | None:
        # the others' true positions at k - 1 (none at the first ping), unless gone by then
        if k < 1:
            return None
        rows = [pos[-2][j] for j in range(V) if j != i
                and (vehicles[j].sim.lost_step is None or k - 1 < vehicles[j].sim.lost_step)]
        return np.array(rows) if rows else None

    sense(range(V))
    while True:
        pos.append([v.eta[:3].copy() for v in vehicles])
        yaw.append([float(v.eta[3]) for v in vehicles])
        records = channel.deliver(k)
        th, tr = [math.nan] * V, [math.nan] * V
        acting = [False] * V
        command = [np.full(4, np.nan)] * V
        packets = {}
        for i, (agent, vehicle) in enumerate(zip(agents, vehicles, strict=True)):
            if not alive[i]:
                continue
            if vehicle.sim.lost:
                alive[i] = False           # odom(t_L) was its last: no step at or after L
                continue
            ping = None
            if vehicle.sim.pings_now:
                # the fleet where it was at k - 1, as the simulator node sees it
                ping = vehicle.sim.ping(fleet_seen(i, k))
                if ping is not None:
                    pings[names[i]].append(ping)
            heard = [r for r in records[i] if r.verdict is Verdict.PACKET]
            board = onboard[i]
            for r in heard:
                frame = decode_frame(r.payload)
                agent.receive(frame.state)
                if board is not None:
                    board.take(frame)
            if vehicle.ranging:
                assert vehicle.setup is not None
                vehicle.ranges = ranges_of([(r.sent_step, r.travel_ns, r.payload)
                                            for r in heard], channel.config.bitrate,
                                           vehicle.setup.spec.sound_speed, decode_frame)
            holding, flags, tracks = any(a <= k < b for a, b in holds[i]), 0, None
            if board is not None:
                if ping is not None:
                    board.ping(k, ping, vehicle.believed_eta)
                tracks, hold, flags = board.decide(k, agent, ping is not None)
                holding = holding or hold
            out = agent.step(k, vehicle.steer, holding=holding, flags=flags,
                             covariance=vehicle.believed_cov, report=vehicle.believed_eta[:3])
            th[i] = out.theta
            ref = out.reference
            if board is not None:
                ref = board.react(k, agent, vehicle.believed_eta[:3], ref, out.theta, tracks)
                acting[i] = board.reacting
            # the tracking error is to the consensus's reference: the path's slot at theta
            tr[i] = float(np.linalg.norm(vehicle.eta[:3] - np.array(out.reference.pose[:3])))
            if channel.schedule.sends(i, k):
                # with ranging in the fleet, every navigating vehicle says how sure it is
                navigation = (navigation_body(vehicle.believed_cov)
                              if share and vehicle.believed_cov is not None else None)
                packets[i] = (board.frame(k, out.packet, navigation) if board is not None else
                              rp.onboard_frame(k, k * vehicle.sim.dt, out.packet, budget,
                                               navigation=navigation)[0])
            vehicle.step(ref)
            command[i] = vehicle.thrust
        theta.append(th)
        thrust.append(command)
        track.append(tr)
        reacting.append(acting)
        silent = [i for i in range(V) if not alive[i]]
        # the channel's physics from the truth at k (pos[-1]: every vehicle's state at k)
        channel.transmit(k, packets, dict(enumerate(pos[-1])), silent=silent)
        k += 1
        flying = [i for i in range(V) if alive[i]]
        if not flying:
            end = 'no vehicle left'
            break
        sense(flying)
        # the clock's end rule, on what the vehicles believe (the truth without navigation)
        here = np.array([vehicles[i].believed_eta[:3] for i in flying])
        if tolerance > 0 and np.all(np.linalg.norm(here - goals[flying], axis=1) <= tolerance):
            end = 'arrived'
            break
        if end_step and k >= end_step:
            break
    pos.append([v.eta[:3].copy() for v in vehicles])
    yaw.append([float(v.eta[3]) for v in vehicles])
    P = np.array(pos).transpose(1, 0, 2)
    dt = vehicles[0].sim.dt
    pad = [[math.nan] * V]
    believed = believed_cov = steered = believed_yaw = None
    if navigating:
        while len(belief) < len(pos):          # no vehicle left: its last state not sensed
            belief.append([np.full(3, np.nan)] * V)
            steer.append([np.full(3, np.nan)] * V)
            cov.append([np.full((3, 3), np.nan)] * V)
            heading.append([(math.nan, math.nan)] * V)
        believed = np.array(belief).transpose(1, 0, 2)
        steered = np.array(steer).transpose(1, 0, 2)
        believed_cov = np.array(cov).transpose(1, 0, 2, 3)
        believed_yaw = np.array(heading).transpose(1, 0, 2)
    events = tuple(sorted(((names[i], e) for i, b in enumerate(onboard) if b is not None
                           for e in b.events), key=lambda x: x[1].step))
    layers = any(b is not None and b.replan.active for b in onboard)
    return TwinRun(np.arange(len(pos)) * dt, P, np.array(theta + pad).T,
                   np.array(track + pad).T, paths, end, k,
                   {n: p for n, p in pings.items() if p}, believed, believed_cov, events,
                   np.array(reacting + [[False] * V]).T if layers else None,
                   np.array(thrust + [[np.full(4, np.nan)] * V]).transpose(1, 0, 2), steered,
                   yaw=np.array(yaw).T, believed_yaw=believed_yaw)


def with_faults(mission: Mission, faults) -> Mission:
    """The mission with ``faults`` (auv_planner.mission.Fault objects) instead of its own."""
    return replace(mission, faults=tuple(faults))
