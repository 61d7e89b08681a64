"""The node graph of a mission: every process to start and every node's typed parameters.

The data path (ARCHITECTURE.md): the launcher parses the mission file once
(:func:`auv_planner.mission.load_mission`), applies the run's overrides, and hands each node its
values as ROS parameters in one params file; formation and channel nodes read parameters,
never mission files. Only the planner reads the mission file, by path, through the same schema
module (as a map server reads its map).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from auv_common.frames import BELIEF_TOPIC, TRUTH_TOPIC
from auv_common.lockstep import RECORDER_NODE
from auv_common.world import world_parameters
from auv_control.smc import SmcGains, estimate_gains
from auv_planner.mission import FaultKind, Mission
from auv_planner.optimizers import Algorithm, describe  # not .planner: no scipy here
from auv_planner.scenario import find_data_file
from auv_sim import navsensors, sonar

#: The node name of the launcher's monitor (auv_bringup.monitor_node), a reader the clock waits
#: for by name.
MONITOR_NAME = 'mission_monitor'
#: LOCALHOST discovery reaches 32 participants (processes) per host and domain (measured: of
#: 34, the last two discover nobody): above six vehicles, three processes per vehicle pass it.
PARTICIPANTS = 32
#: Participants left for a user's own tools beside a mission (a probe, a second live view).
SPARE_PARTICIPANTS = 2
#: Topics of each vehicle the launcher's monitor and the recorder must hear before the clock
#: starts (their history is 100 steps deep, but nothing should be missed on purpose).
MONITORED = ('ground_truth/odom', 'reference')
RECORDED = ('ground_truth/odom', 'odom', 'thrust', 'reference', 'control/error', 'comms/tx',
            'comms/rx')
#: Topics the live view leaves out: the layout shows none of them, and they are half its load.
LIVE_EXCLUDE = r'/(thrust|comms/tx|comms/rx)$|^/(rosout|parameter_events)$'


def frames_file() -> Path:
    """The static frames of every recording and live view (map ENU -> map_ned)."""
    return find_data_file('frames.yaml', 'foxglove', package='auv_viz')


#: The sonar parameters the formation node's world model takes (auv_formation.config).
FORMATION_SONAR = ('sonar_range', 'sonar_rate', 'sonar_fov', 'sonar_range_noise',
                   'sonar_bearing_noise')


def mission_frames_file(mission: Mission, beside: Path) -> Path:
    """The static frames of a mission's recording and live view: :func:`frames_file`, and with
    a sonar each vehicle's ``<ns>/base_link_frd -> <ns>/sonar``, written next to ``beside``
    (the run's params file)."""
    if mission.sonar is None:
        return frames_file()
    frames = yaml.safe_load(frames_file().read_text()) + sonar.static_transforms(mission.names)
    path = beside.parent / 'frames.yaml'
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(frames, sort_keys=False))
    return path


class GraphError(ValueError):
    """A run's options ask for a graph this host cannot run (one line, for the user)."""


@dataclass(frozen=True)
class Process:
    """One child process: a label for logs and messages, its entry point and arguments."""

    label: str
    executable: str
    args: tuple[str, ...]
    stop_order: int = 1     # lower stops first: the clock (0), nodes (1), the recorder (2)
    vehicles: tuple[str, ...] = ()   # the vehicles whose nodes it runs


@dataclass(frozen=True)
class GraphOptions:
    """What a run adds to a mission: seeds, planner, pacing, recording."""

    seed: int = 1
    algorithm: Algorithm = Algorithm.GWO
    realtime: float | None = None         # simulated s per wall s (None: as fast as it runs)
    bag: Path | None = None
    compose: bool = True                  # each vehicle's nodes in one process (False: three)
    per_process: int | None = None        # composed vehicles per process (None: the fewest
                                          # processes the discovery limit asks for)
    until: float | None = None            # simulated seconds, then the clock stops the run
    goal_tolerance: float = 2.0           # m: the clock ends the run when all are this close
    foxglove: int | None = None           # serve the live view on this loopback port


def vehicle_groups(names: list[str], others: int) -> list[list[str]]:
    """Composed vehicles split into as few per process as the discovery limit allows, given
    ``others`` participants besides them (the monitor, clock, channel, planner, ...)."""
    room = max(1, PARTICIPANTS - SPARE_PARTICIPANTS - others)
    per = math.ceil(len(names) / room)
    return [names[i:i + per] for i in range(0, len(names), per)]


@dataclass(frozen=True)
class Graph:
    """Processes in start order (the clock separately: it starts last) and the parameters;
    ``scene_args``: the ROS arguments of the scene node the launcher's monitor hosts (None:
    no scene)."""

    processes: tuple[Process, ...]
    clock: Process
    parameters: dict[str, dict] = field(default_factory=dict)
    scene_args: tuple[str, ...] | None = None

    @property
    def expected_nodes(self) -> set[str]:
        """Fully qualified names of every node but the clock (composed vehicles keep theirs)."""
        return {name for name in self.parameters if name != '/clock'}

    #: Processes a mission goes on without: what they give is for people to look at.
    VIEWERS = ('foxglove',)

    @property
    def process_count(self) -> int:
        """The children a run starts: every process and the clock (not the launcher)."""
        return len(self.processes) + 1

    @property
    def vehicles_per_process(self) -> int:
        """The most vehicles one process runs (a vehicle's nodes apart still count one)."""
        return max((len(p.vehicles) for p in self.processes), default=0)

    def vehicle_cpus(self, cpus: Sequence[int], offset: int = 0) -> dict[str, int]:
        """The CPU of each vehicle's process, by label: vehicles (or groups of them sharing a
        process) round-robin over ``cpus`` from ``offset``, a vehicle's nodes apart on one CPU.
        The launcher passes its own CPUs and the run's ROS domain as the offset, so concurrent
        runs whose domains differ modulo the CPU count start their rounds on different CPUs.
        One CPU or none: nothing to spread."""
        if len(cpus) < 2:
            return {}
        order: dict[tuple[str, ...], int] = {}
        for p in self.processes:
            if p.vehicles:
                order.setdefault(p.vehicles, len(order))
        return {p.label: cpus[(offset + order[p.vehicles]) % len(cpus)]
                for p in self.processes if p.vehicles}

    def vehicles_of(self, label: str) -> tuple[str, ...]:
        """The vehicles whose nodes the process ``label`` runs (none: not a vehicle's)."""
        return next((p.vehicles for p in self.processes if p.label == label), ())


def initial_yaw(mission: Mission, k: int) -> float:
    """Start facing the goal slot, so the first metres need no turn on the spot."""
    d = mission.goal_of(k) - np.array(mission.vehicles[k].start)
    return float(math.atan2(d[1], d[0]))


def plant_factors(mission: Mission, seed: int) -> list[tuple[float, float, float]]:
    """Each vehicle's [mass, added mass, damping] factors: its own ``plant``, else drawn
    uniformly within +-plant_mismatch % from the run's seed (vehicle k from [seed, k])."""
    p = mission.plant_mismatch / 100.0
    out = []
    for k, v in enumerate(mission.vehicles):
        if v.plant is not None:
            out.append((v.plant.mass, v.plant.added_mass, v.plant.damping))
        elif p > 0:
            f = np.random.default_rng([seed, k]).uniform(1.0 - p, 1.0 + p, 3)
            out.append((float(f[0]), float(f[1]), float(f[2])))
        else:
            out.append((1.0, 1.0, 1.0))
    return out


def consensus_gains(mission: Mission) -> dict[str, float]:
    """The consensus settings that follow the channel (auv_formation README, "Tuning").

    tau_info = cycle / 2 + latency is the mean age of the freshest report a vehicle holds.
    A consensus loop with a delay tau_info stays well damped for beta tau_info <= 0.5 (pi / 2
    is the stability limit), so beta = min(1, 0.5 / tau_info): 1 when every vehicle reports
    every step, about 0.3 over an acoustic TDMA cycle of 3 s. A vehicle may run max_lead =
    max(2, 3 tau_info) s ahead of any neighbour, and a report counts for age_limit = max(5,
    6 cycles) s, so a burst of lost packets does not make a slow vehicle look gone.
    """
    n, dt = len(mission.vehicles), mission.timing.dt
    schedule = mission.comms.schedule(n, dt)
    cycle = schedule.cycle_steps * dt
    tau_info = cycle / 2.0 + schedule.latency_steps * dt
    return {'beta': min(1.0, 0.5 / tau_info), 'max_lead': max(2.0, 3.0 * tau_info),
            'age_limit': max(5.0, 6.0 * cycle)}


#: Simulated seconds between two scenes (auv-scene's own default is 0.5 s).
SCENE_PERIOD_S = 1.0

# Wall-clock patience. The clock declares a vehicle lost when it takes longer than these for a
# step; a controller waits for its reference longer still, so in a mission its wall-time
# fallback never decides a step: a slow machine must not change the messages (with the
# controller's own 1 s default, a reference more than 1 s late on a loaded machine would), and
# a vehicle whose formation node hangs is lost, as one whose process dies.
STEP_TIMEOUT = 10.0
START_TIMEOUT = 120.0
CONTROLLER_PATIENCE = {'reference_grace': 2.0 * STEP_TIMEOUT, 'start_grace': 2.0 * START_TIMEOUT}


def comms_faults(mission: Mission) -> list[float]:
    """The channel's ``comms_faults`` parameter: at, duration (-1: to the end), dropout and
    vehicle index (-1: every link) of each comms fault; [-1.0] for none."""
    out: list[float] = []
    for f in mission.faults:
        if f.kind is FaultKind.COMMS:
            out += [f.at, -1.0 if math.isinf(f.duration) else f.duration, f.dropout,
                    float(mission.names.index(f.vehicle)) if f.vehicle else -1.0]
    return out or [-1.0]


def navigates(mission: Mission) -> bool:
    """Whether the mission's vehicles navigate on their sensors (a filter aboard each, its
    estimate on ``odom``) rather than knowing the truth."""
    return mission.navigation is not None and mission.navigation.active


def ranges(mission: Mission) -> bool:
    """Whether any vehicle of the mission fuses acoustic ranges (``ranging`` in its fixes)."""
    return navigates(mission) and any(
        'ranging' in (mission.navigation_of(k) or ()).fixes  # type: ignore[union-attr]
        for k in range(len(mission.vehicles)))


def node_parameters(mission: Mission, mission_file: Path, opts: GraphOptions) -> dict[str, dict]:
    """ROS parameters of every node, keyed by fully qualified node name."""
    m = mission
    dt, c = m.timing.dt, m.comms
    lost = [m.lost_at(n) for n in m.names]
    lost_at = [-1.0 if t is None else t for t in lost]
    schedule = {'model': c.model.value, 'delay': c.delay, 'period': c.period,
                'bitrate': c.bitrate, 'slot': c.slot}
    fleet = {'vehicles': m.names, 'edges': [f'{a}-{b}' for a, b in m.formation.edges],
             'range': m.formation.range, 'dt': dt}
    end = m.timing.max_time if opts.until is None else min(opts.until, m.timing.max_time)
    params: dict[str, dict] = {
        '/planner': {'mission': str(mission_file), 'seed': opts.seed,
                     'algorithm': opts.algorithm.value},
        '/clock': {'vehicles': m.names, 'dt': dt, 'realtime': opts.realtime is not None,
                   'rate': opts.realtime or 1.0,
                   'max_time': end,
                   'timeout': STEP_TIMEOUT, 'start_timeout': START_TIMEOUT,
                   'goals': [float(x) for k in range(len(m.names)) for x in m.goal_of(k)],
                   'goal_tolerance': opts.goal_tolerance, 'lost_at': lost_at,
                   # the verdict's readers to see first, by name (the clock counts them
                   # too): the launcher's monitor and the recorder. A count alone could be
                   # met by a recorder, ours or one beside the graph, while the monitor was
                   # still unmatched: a 1-vehicle run once ended before the monitor heard a
                   # tick, and a short run beside a second recorder ended and its clock
                   # exited before the monitor had the verdict.
                   'listener_nodes': [f'/{MONITOR_NAME}', *([f'/{RECORDER_NODE}']
                                                            if opts.bag is not None else [])],
                   # with a navigation filter a step waits for what the vehicles believe,
                   # and the run ends when they believe they are at their slots
                   'odometry': BELIEF_TOPIC if navigates(m) else TRUTH_TOPIC},
        '/comms': {**fleet, **schedule, 'dropout': c.dropout, 'burst_length': c.burst_length,
                   'loss': c.loss.value, 'sound_speed': c.sound_speed,
                   'critical_range': c.critical_range, 'max_range': c.max_range,
                   'initial_positions': [float(x) for v in m.vehicles for x in v.start],
                   'lost_at': lost_at, 'seed': opts.seed, 'frame_bytes': c.frame_bytes,
                   'comms_faults': comms_faults(m)},
    }
    if opts.bag is not None or opts.foxglove is not None:
        params['/scene'] = {'vehicles': m.names,
                            'offsets': [float(x) for v in m.vehicles for x in v.offset],
                            'goal': [float(x) for x in m.goal_of(0)],
                            'safety_distance': m.scenario.safety_distance,
                            'goal_tolerance': opts.goal_tolerance,
                            # a scene a simulated second: the hulls move with /tf at every
                            # step anyway; rebuilding every marker twice a second was 9 % of
                            # the graph's CPU
                            'period': SCENE_PERIOD_S,
                            # the true world: moving, pop-up and uncharted obstacles drawn
                            # where they are, and latched on /scene/world for the plots
                            'world': world_parameters(m.world)}
        if navigates(m):
            # the believed hulls and their covariance beside the true ones, and the station
            assert m.navigation is not None
            params['/scene']['navigation'] = True
            if any('usbl' in (m.navigation_of(k) or m.navigation).fixes
                   for k in range(len(m.vehicles))):
                params['/scene'].update(
                    usbl_position=[float(x) for x in m.navigation.usbl.position],
                    usbl_max_range=float(m.navigation.usbl.max_range))
        if m.sonar is not None:
            cone = m.sonar.to_parameters()
            params['/scene'].update(sonar_range=cone['sonar_range'],
                                    sonar_fov=cone['sonar_fov'])
    plants = plant_factors(m, opts.seed)
    for k, v in enumerate(m.vehicles):
        ns = f'/{v.name}'
        thrust = m.faults_of(v.name, FaultKind.THRUST)
        holds = m.faults_of(v.name, FaultKind.HOLD)
        params[f'{ns}/sim'] = {
            'dt': dt, 'seed': opts.seed * 1000 + k,
            'initial_pose': [*v.start, initial_yaw(m, k)],
            'current_mean': list(m.current.mean), 'current_sigma': list(m.current.sigma),
            'current_time_constant': m.current.time_constant, 'plant': list(plants[k]),
            'thrust_fault_at': thrust[0].at if thrust else -1.0,
            'thrust_fault_scale': thrust[0].scale if thrust else 1.0,
            'lost_at': lost_at[k]}
        params[f'{ns}/controller'] = {'dt': dt, 'lost_at': lost_at[k], **CONTROLLER_PATIENCE}
        params[f'{ns}/formation'] = {
            **fleet, **schedule, **consensus_gains(m),
            'safety_distance': m.scenario.safety_distance, 'lost_at': lost_at[k],
            'holds': [x for h in holds for x in (h.at, h.duration)] or [0.0]}
        nav = m.navigation_of(k)
        if navigates(m) and nav is not None:
            # the simulator measures the truth with the sensors; the filter aboard turns
            # what they say into the odometry everything flying the vehicle reads
            params[f'{ns}/sim'].update(navsensors.sim_parameters(nav, c.dropout,
                                                                 c.sound_speed))
            params[f'{ns}/nav'] = {
                'dt': dt, 'initial_pose': params[f'{ns}/sim']['initial_pose'],
                'lost_at': lost_at[k], **nav.to_parameters(),
                'nav_water_sound_speed': c.sound_speed}
            # the controller reads an estimate: its velocity smoothed, its boundary layer as
            # wide as that velocity's noise (auv_common.navspec: velocity_filter); it and the
            # consensus steer by the estimate's position with each correction handed over
            # and learns what the velocity filter's model misses from the vehicle's own IMU
            params[f'{ns}/controller'].update(
                velocity_filter=nav.velocity_filter, handover=nav.handover,
                velocity_disturbance=nav.velocity_disturbance,
                imu_steps=nav.steps_between(dt, 'imu'),
                phi=list(estimate_gains(SmcGains(), nav.boundary_layer).phi))
            params[f'{ns}/formation']['handover'] = nav.handover
            if ranges(m):
                # every navigating vehicle says how sure it is; a ranging one hands its
                # filter the ranges of the frames it hears
                params[f'{ns}/formation'].update(
                    share_navigation=True, ranging='ranging' in nav.fixes,
                    ranging_sound_speed=nav.sound_speed)
        if m.replan.replan_enabled or m.replan.reactive_enabled:
            # the onboard planner and the reactive layer, in the formation node's step; a
            # re-plan draws from (seed, vehicle, step)
            params[f'{ns}/formation'].update(
                m.replan.to_parameters(), seed=opts.seed,
                bounds=[float(x) for x in (*m.scenario.lower, *m.scenario.upper)])
        if m.sonar is not None:
            # the simulator pings the truth; the world model of the formation node waits
            # for those pings and shares tracks in frames of the channel's budget
            params[f'{ns}/sim'].update(sonar.sim_parameters(m.sonar, m.world))
            # the sonar sees the rest of the fleet too, from their truth
            params[f'{ns}/sim'].update(
                sonar_fleet=[n for n in m.names if n != v.name],
                sonar_fleet_lost_at=[t for n, t in zip(m.names, lost_at, strict=True)
                                     if n != v.name])
            params[f'{ns}/formation'].update(
                {k: v for k, v in m.sonar.to_parameters().items() if k in FORMATION_SONAR},
                frame_bytes=c.frame_bytes, max_range=c.max_range, sound_speed=c.sound_speed)
    return params


def replan_report(params_file: Path, name: str) -> Path:
    """The file vehicle ``name``'s formation node appends a JSON line to per re-plan,
    beside the run's params file."""
    return params_file.parent / f'replans-{name}.jsonl'


class _NoAliases(yaml.SafeDumper):
    """rcl's params-file parser refuses YAML aliases, which PyYAML writes for shared lists."""

    def ignore_aliases(self, data) -> bool:
        return True


def write_params_file(params: dict[str, dict], path: Path) -> Path:
    """The ``--params-file`` of every node: fully qualified names (ROS2-NOTES)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {name: {'ros__parameters': p} for name, p in params.items() if p}
    path.write_text(yaml.dump(doc, Dumper=_NoAliases, sort_keys=False))
    return path


def build_graph(mission: Mission, mission_file: Path, params_file: Path,
                opts: GraphOptions) -> Graph:
    """The processes of a mission: recorder, channel, the vehicles, the planner; the clock."""
    params = node_parameters(mission, mission_file, opts)
    for name in mission.names:
        if 'replan_enabled' in params[f'/{name}/formation']:
            # each re-plan's CPU and wall time: for the summary, never on a topic
            params[f'/{name}/formation']['replan_report'] = str(replan_report(params_file, name))
    ros = ('--ros-args', '--params-file', str(params_file))
    procs: list[Process] = []
    frames = ('--static-tf', str(mission_frames_file(mission, params_file)),
              '--tf-from-odometry')
    if opts.bag is not None:
        procs.append(Process('recorder', 'auv-record',
                             ('--output', str(opts.bag), '--use-sim-time', *frames,
                              '--custom-data', f'optimizer={describe(opts.algorithm.value)}'),
                             stop_order=2))
    # the scene rides in the launcher's process, fed by the monitor (auv_bringup.monitor_node)
    scene = (*ros, '-r', '__node:=scene') if '/scene' in params else None
    if opts.foxglove is not None:
        procs.append(Process('foxglove', 'auv-foxglove',
                             ('--use-sim-time', *frames, '--port', str(opts.foxglove),
                              '--exclude', LIVE_EXCLUDE), stop_order=2))
    procs.append(Process('comms', 'auv-comms', (*ros, '-r', '__node:=comms')))
    planner = Process('planner', 'auv-planner', (*ros, '-r', '__node:=planner'))
    clock = Process('clock', 'auv-clock', (*ros, '-r', '__node:=clock'), stop_order=0)
    others = len(procs) + 3                              # + planner, clock, the monitor
    if opts.compose:
        names = mission.names
        groups = (vehicle_groups(names, others) if opts.per_process is None else
                  [names[i:i + opts.per_process] for i in range(0, len(names), opts.per_process)])
        nav = ('--navigation',) if navigates(mission) else ()
        for group in groups:
            args = (*nav, *ros, '-r', f'__ns:=/{group[0]}') if len(group) == 1 else (
                *nav, '--vehicles', *group, *ros)
            procs.append(Process(f'{"+".join(group)}/vehicle', 'auv-vehicle', args,
                                 vehicles=tuple(group)))
    else:
        nodes = (('sim', 'auv-sim'), ('controller', 'auv-controller'),
                 ('formation', 'auv-formation'), *((('nav', 'auv-nav'),)
                                                   if navigates(mission) else ()))
        needed = others + len(nodes) * len(mission.names)
        if needed > PARTICIPANTS - SPARE_PARTICIPANTS:
            raise GraphError(f'--no-compose: {len(mission.names)} vehicles need {needed} '
                             f'processes, beyond the {PARTICIPANTS - SPARE_PARTICIPANTS} '
                             'that discovery on one host reaches; compose them (the default)')
        for v in mission.vehicles:
            ns = ('-r', f'__ns:=/{v.name}')
            for node, exe in nodes:
                procs.append(Process(f'{v.name}/{node}', exe,
                                     (*ros, *ns, '-r', f'__node:={node}'), vehicles=(v.name,)))
    procs.append(planner)
    return Graph(tuple(procs), clock, params, scene)
