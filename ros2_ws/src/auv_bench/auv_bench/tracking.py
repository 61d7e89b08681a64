"""``auv-bench tracking``: one vehicle's clock + simulator + controller over real DDS, and the
same controller against vehicles that differ from its model.

Starts ``auv-clock``, ``auv-sim`` and ``auv-controller`` as separate processes on localhost in a
ROS domain of their own, and itself plays the formation layer: on each ``odom(t_k)`` it publishes
``reference(t_k)`` of a fixed manoeuvre (speed-up, straight run at 1.5 m/s, a 90 degree turn, a
10 m depth change, slow-down) flown through an ocean current. It records odometry, thrust and the
sliding surface, and prints:

* ``rms_position_m``, ``rms_yaw_rad``: RMS tracking error after the transient (t >= 30 s);
* ``max_thrust_N`` (largest |X|, |Y|, |Z|) and ``max_moment_Nm`` (|N|);
* ``steps_per_s``: lockstep steps per wall second, first to last step;
* ``reaching_time_s``: the time from which every component of s stays in its boundary layer
  |s_i| <= phi_i (:func:`reaching_time`); ``reaching_bound_s``: eq. 32 for the components
  that start outside it, from s(t_0);
* chattering: ``thrust_step_rms`` = RMS of the step-to-step change of each thrust component
  after the transient, in N (N m for yaw), and the same for the paper's sgn law flown on the same
  model in-process (``thrust_step_rms_sgn``), which chatters; ``thrust_reversals_per_s`` = sign
  changes of that change per second (a chattering signal reverses every step: 10/s at dt = 0.1);
* ``core_max_pose_diff_m``: largest difference between the DDS run and the same run integrated
  in-process with the same seed (the lockstep graph is deterministic: expect ~1e-9 or less).

Plant mismatch (``mismatch``, one row per percent X in 0, 10, 20, 30 and law): the simulated
vehicle's mass, added mass and damping are scaled by factors in [1 - X, 1 + X] while the
controller keeps its nominal model. The vehicle is flown at all 8 corners of that box (the
model error of the equivalent control is linear-fractional in each factor, so its extremes are
at corners; which corner is worst differs per figure: heavier ones reach slower, lighter
damping and heavier added mass track worse in the turn) and each row reports the worst corner
per figure: ``rms_position_m``, ``rms_yaw_rad``, ``reaching_time_s`` as above,
``reaching_bound_s`` (eq. 32 for every plant in the box, ``auv_control.uncertainty``; null when
the gains do not cover that mismatch) and ``thrust_step_rms_n``, the RMS over steps after the
transient of the norm of the force change (X, Y, Z) from one step to the next, in N. Controls:
0 % is the baseline; ``mismatch_ablation`` flies 20 % with the switching term off (K = 0; the
reaching law's linear -c s stays), which shows what K buys; sgn against the boundary layer shows
the chattering the layer saves; ``mismatch_dds`` flies the worst 20 % boundary-layer corner
through the real nodes (``auv-sim -p plant:=...``), which must match the in-process run.
"""

from __future__ import annotations

import argparse
import enum
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from auv_common import domain as domains
from auv_common.process import Supervisor
from auv_common.stamps import step_ns

DT = 0.1
SPEED = 1.5                                   # nominal speed [m/s]
START = (0.0, 0.0, 10.0, 0.0)                 # reference start [x, y, z, psi]
OFFSET = (1.0, -1.0, 0.5, 0.1)                # vehicle start minus reference start
CURRENT: dict[str, Any] = {'mean': (0.1, 0.1, 0.0), 'sigma': (0.03, 0.03, 0.0),
                           'time_constant': 60.0}
SEED = 7
TRANSIENT_S = 30.0
PERCENTS = (0, 10, 20, 30)                    # plant mismatch of the sweep [%]
TARGET_PERCENT = 20                           # the mismatch row the targets judge
ROW_KEYS = ('percent', 'law', 'rms_position_m', 'rms_yaw_rad', 'reaching_time_s',
            'reaching_bound_s', 'thrust_step_rms_n')
NOMINAL = (1.0, 1.0, 1.0)


class Law(enum.Enum):
    """The switching function as the mismatch rows name it, and the controller's setting."""

    BOUNDARY_LAYER = 'boundary-layer'
    SGN = 'sgn'

    @property
    def switching(self) -> str:
        """The controller's ``switching`` setting for this law: ``sat`` or ``sgn``."""
        return 'sat' if self is Law.BOUNDARY_LAYER else 'sgn'


@dataclass(frozen=True)
class Flight:
    """One flight of the manoeuvre on the step grid (K steps).

    pose (K+1, 4): [x, y, z, psi] at t_0..t_K [m, rad]; thrust (K, 4): the command at
    t_0..t_{K-1} [N, N, N, N m]; surface (K, 4): s at t_0..t_{K-1} [m/s, rad/s].
    """

    pose: np.ndarray
    thrust: np.ndarray
    surface: np.ndarray


# ---- the manoeuvre ------------------------------------------------------------------------
def _quintic(x):
    """Smooth step 0 -> 1 on [0, 1] with zero 1st and 2nd derivatives at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return (x ** 3 * (10 - 15 * x + 6 * x * x), 30 * x * x * (1 - x) ** 2,
            60 * x * (1 - 3 * x + 2 * x * x))


def _plateau(t, t0, t1, ramp):
    """0 -> 1 on [t0, t0 + ramp], 1 until t1 - ramp, -> 0 at t1: value, d/dt."""
    a, da, _ = _quintic((t - t0) / ramp)
    b, db, _ = _quintic((t - (t1 - ramp)) / ramp)
    return a - b, (da - db) / ramp


def manoeuvre(dt: float = DT, *, duration: float = 260.0, oversample: int = 8):
    """Reference on the step grid: t (K,), pose, velocity, acceleration (K, 4) in map_ned.

    Speed 0 -> 1.5 m/s over 60 s from t = 10 s; a 90 degree turn to starboard at 0.05 rad/s
    from t = 100 s; a 10 m dive over 40 s from t = 170 s; slow-down to rest at the end.
    Positions integrate the velocity on a grid ``oversample`` times finer than dt.
    """
    h = dt / oversample
    tf = np.arange(0.0, duration + h / 2, h)
    speed, dspeed = _plateau(tf, 10.0, duration - 5.0, 60.0)
    speed, dspeed = SPEED * speed, SPEED * dspeed
    r_max, ramp = 0.05, 10.0
    r, dr = _plateau(tf, 100.0, 100.0 + (math.pi / 2) / r_max + ramp, ramp)
    r, dr = r_max * r, r_max * dr
    z, dz, ddz = _quintic((tf - 170.0) / 40.0)
    z, dz, ddz = START[2] + 10.0 * z, 10.0 * dz / 40.0, 10.0 * ddz / 40.0 ** 2

    def integral(f):
        out = np.zeros_like(f)
        out[1:] = np.cumsum(0.5 * (f[1:] + f[:-1]) * h)
        return out

    psi = START[3] + integral(r)
    vx, vy = speed * np.cos(psi), speed * np.sin(psi)
    x, y = START[0] + integral(vx), START[1] + integral(vy)
    ax = dspeed * np.cos(psi) - speed * r * np.sin(psi)
    ay = dspeed * np.sin(psi) + speed * r * np.cos(psi)
    pick = slice(None, None, oversample)
    return (tf[pick], np.stack([x, y, z, psi], 1)[pick], np.stack([vx, vy, dz, r], 1)[pick],
            np.stack([ax, ay, ddz, dr], 1)[pick])


# ---- the in-process twin (same model, same seed) -------------------------------------------
def core_run(switching: str, ref, initial, *, plant=NOMINAL, gains=None) -> Flight:
    """The manoeuvre flown in-process: the controller on the nominal model (``gains``, default
    ``SmcGains()``, with ``switching``), the vehicle scaled by ``plant`` = (mass, added mass,
    damping) factors, the bench's current and seed: what ``dds_run`` does through the nodes."""
    from auv_common.reference import Reference
    from auv_control.smc import SlidingModeController, SmcGains, Switching
    from auv_sim.current import CurrentParams, OceanCurrent
    from auv_sim.dynamics import saturate
    from auv_sim.integrator import vehicle_step
    from auv_sim.params import load_vehicle_params, scaled

    model = load_vehicle_params()
    vehicle = scaled(model, mass=plant[0], added_mass=plant[1], damping=plant[2])
    gains = replace(gains or SmcGains(), switching=Switching(switching))
    law = SlidingModeController(model, gains)
    current = OceanCurrent(CurrentParams(**CURRENT), np.random.default_rng(SEED))
    _, pose, vel, acc = ref
    eta, nu = np.array(initial, float), np.zeros(4)
    poses, taus, surfaces = [eta.copy()], [], []
    for k in range(len(pose) - 1):
        out = law.compute(eta, nu, Reference(tuple(pose[k]), tuple(vel[k]), tuple(acc[k])))
        taus.append(out.tau)
        surfaces.append(out.surface)
        s = vehicle_step(vehicle, eta, nu, saturate(vehicle, out.tau), DT, current.velocity)
        current.step(DT)
        eta, nu = s.eta, s.nu
        poses.append(eta.copy())
    return Flight(np.array(poses), np.array(taus), np.array(surfaces))


# ---- the DDS run --------------------------------------------------------------------------
def _cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process so far (Linux /proc)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _cpu_snapshot(sup: Supervisor) -> dict:
    snap = {c.label: _cpu_seconds(c.pid) for c in sup.children}
    snap['auv-bench'] = time.process_time()
    return snap


def start_vehicle(sup: Supervisor, ns: str, initial, plant=NOMINAL) -> None:
    """auv-clock, auv-sim and auv-controller for one vehicle, as separate processes; the
    simulated vehicle is scaled by ``plant`` (mass, added mass, damping), the controller keeps
    its nominal model and default gains."""
    c = CURRENT
    sup.start('auv-clock', 'auv-clock', ['--ros-args', '-p', f"vehicles:=['{ns.strip('/')}']",
                                         '-p', f'dt:={DT}', '-p', 'start_timeout:=60.0'])
    sup.start('auv-sim', 'auv-sim', [
        '--ros-args', '-r', f'__ns:={ns}', '-p', f'dt:={DT}',
        '-p', f'initial_pose:={list(map(float, initial))}',
        '-p', f'current_mean:={list(c["mean"])}', '-p', f'current_sigma:={list(c["sigma"])}',
        '-p', f'current_time_constant:={c["time_constant"]}', '-p', f'seed:={SEED}',
        '-p', f'plant:={[float(f) for f in plant]}'])
    sup.start('auv-controller', 'auv-controller', ['--ros-args', '-r', f'__ns:={ns}',
                                                   '-p', f'dt:={DT}'])


def dds_run(domain: int, ref, initial, logdir: Path, *, timeout: float = 120.0,
            plant=NOMINAL) -> dict:
    """Fly the manoeuvre over DDS; returns the recorded arrays, the `Flight` they make, wall
    times and CPU per step."""
    from auv_bench.tracking_node import Harness

    sup = Supervisor(logdir, {'ROS_DOMAIN_ID': str(domain)})
    bench = Harness(domain, '/auv1', ref, step_ns(DT))
    node = bench.node
    start_vehicle(sup, '/auv1', initial, plant)
    deadline = time.monotonic() + timeout
    cpu0 = cpu1 = None
    k0 = k1 = 0
    try:
        while not node.finished and time.monotonic() < deadline:
            bench.spin(0.1)
            if cpu0 is None and node.reached > 1:
                cpu0, k0 = _cpu_snapshot(sup), node.reached
            dead = sup.dead()
            if dead:
                raise RuntimeError(f'{", ".join(c.label for c in dead)} exited early '
                                   f'(logs in {logdir})')
        cpu1, k1 = _cpu_snapshot(sup), node.reached
        end = time.monotonic() + 1.0   # the thrust and surface of the last steps may still fly
        while np.isnan(node.surface[node.steps - 1]).any() and time.monotonic() < end:
            bench.spin(0.05)
    finally:
        sup.stop(grace=5.0)
        bench.close()
    if not node.finished or cpu0 is None:
        raise RuntimeError(f'timed out after {timeout:g} s with {node.reached} of '
                           f'{node.steps + 1} steps (logs in {logdir})')
    cpu = {name: 1e3 * (cpu1[name] - cpu0[name]) / max(1, k1 - k0) for name in cpu0}
    return {'odom': node.odom, 'thrust': node.thrust, 'surface': node.surface,
            'wall': node.wall, 'cpu': cpu,
            'flight': Flight(node.odom[:, :4], node.thrust[:-1], node.surface[:-1])}


# ---- figures of one flight ----------------------------------------------------------------
def reaching_time(t, surface, phi) -> float:
    """Time [s] from which every |s_i| stays within phi_i to the end of the flight: t_0 when it
    never leaves, inf when a component is still outside at the last step. ``t`` (K,) and
    ``surface`` (K, 4) on one grid; a missing sample (NaN) counts as outside. The same band is
    used for sgn, whose sampled s chatters inside it once sliding."""
    inside = np.abs(np.asarray(surface)) <= np.asarray(phi)
    if inside.ndim == 1:
        inside = inside[:, None]
    outside = np.flatnonzero(~inside.all(axis=1))
    if len(outside) == 0:
        return float(t[0])
    return math.inf if outside[-1] + 1 >= len(t) else float(t[outside[-1] + 1])


def flight_figures(ref, flight: Flight, gains) -> dict[str, float]:
    """rms_position_m and rms_yaw_rad after the transient, reaching_time_s (with ``gains``'
    layer), thrust_step_rms_n: RMS of |(dX, dY, dZ)| from step to step after the transient."""
    from auv_sim.kinematics import wrap_angle
    from auv_viz.metrics import thrust_step_rms

    t, pose, _, _ = ref
    after = t >= TRANSIENT_S
    err = flight.pose - pose
    err[:, 3] = wrap_angle(err[:, 3])
    return {
        'rms_position_m': float(np.sqrt(np.mean(np.sum(err[after, :3] ** 2, axis=1)))),
        'rms_yaw_rad': float(np.sqrt(np.mean(err[after, 3] ** 2))),
        'reaching_time_s': reaching_time(t[:-1], flight.surface, gains.phi),
        'thrust_step_rms_n': thrust_step_rms(flight.thrust[after[:-1]]),
    }


def reaching_bound(gains, percent: float, s0) -> float:
    """Eq. 32 [s] for every plant within +-``percent`` % of the model (the uncertainty bound the
    gains are chosen by, ``auv_control.uncertainty``), latest over the components that start
    outside their layer; inf when the gains do not cover that mismatch; 0 if none is outside."""
    from auv_control.uncertainty import model_error_bound, robust_reaching_time
    from auv_sim.params import load_vehicle_params

    s0 = np.abs(np.asarray(s0, dtype=float))
    outside = s0 > np.asarray(gains.phi)
    if not outside.any():
        return 0.0
    bound = model_error_bound(load_vehicle_params(), percent / 100.0)
    return float(np.max(robust_reaching_time(gains, bound, s0)[outside]))


def _json_number(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


# ---- the plant-mismatch sweep -------------------------------------------------------------
@dataclass(frozen=True)
class MismatchRow:
    """One mismatch and law over the box's corners: every figure the worst corner's (s, m,
    rad, N); ``worst_corner`` (mass, added mass, damping) is the corner of the largest RMS
    position error. Infinite times mean never (reaching) or no guarantee (bound)."""

    percent: int
    law: Law
    rms_position_m: float
    rms_yaw_rad: float
    reaching_time_s: float
    reaching_bound_s: float
    thrust_step_rms_n: float
    worst_corner: tuple[float, float, float]

    def as_json(self) -> dict[str, Any]:
        """Exactly `ROW_KEYS`; infinite times are null."""
        return {'percent': self.percent, 'law': self.law.value,
                'rms_position_m': self.rms_position_m, 'rms_yaw_rad': self.rms_yaw_rad,
                'reaching_time_s': _json_number(self.reaching_time_s),
                'reaching_bound_s': _json_number(self.reaching_bound_s),
                'thrust_step_rms_n': self.thrust_step_rms_n}


def mismatch_row(ref, initial, percent: int, law: Law, *, gains=None) -> MismatchRow:
    """Fly the manoeuvre at every corner of the +-``percent`` % box (the model itself at 0)."""
    from auv_control.smc import SmcGains
    from auv_control.uncertainty import corners

    gains = replace(gains or SmcGains(), switching=law.switching)
    figures, s0 = {}, None
    for corner in corners(percent / 100.0):
        flight = core_run(law.switching, ref, initial, plant=corner, gains=gains)
        figures[corner] = flight_figures(ref, flight, gains)
        s0 = flight.surface[0]          # s(t_0) depends on the start, not on the plant
    worst = max(figures, key=lambda c: figures[c]['rms_position_m'])
    top = {key: max(f[key] for f in figures.values()) for key in figures[worst]}
    return MismatchRow(percent=percent, law=law, reaching_bound_s=reaching_bound(
        gains, percent, s0), worst_corner=worst, **top)


def mismatch_sweep(ref, initial, percents=PERCENTS, laws=tuple(Law)) -> list[MismatchRow]:
    """`mismatch_row` for every percent and law, percent-major."""
    return [mismatch_row(ref, initial, p, law) for p in percents for law in laws]


def mismatch_ablation(ref, initial, percent: int = TARGET_PERCENT) -> MismatchRow:
    """The boundary-layer row with the switching term off (K = 0, the linear -c s kept)."""
    from auv_control.smc import SmcGains

    return mismatch_row(ref, initial, percent, Law.BOUNDARY_LAYER,
                        gains=SmcGains(k=(0.0, 0.0, 0.0, 0.0)))


def design() -> dict[str, Any]:
    """How the default K is chosen: the bound at the design mismatch and the margin it keeps."""
    from auv_control.smc import SmcGains
    from auv_control.uncertainty import (
        DESIGN_MARGIN,
        DESIGN_MISMATCH,
        Envelope,
        model_error_bound,
        switching_gain,
    )
    from auv_sim.params import load_vehicle_params

    gains, env = SmcGains(), Envelope()
    b = model_error_bound(load_vehicle_params(), DESIGN_MISMATCH, env)
    return {'design_percent': round(100 * DESIGN_MISMATCH), 'k': list(gains.k),
            'least_k': switching_gain(b, DESIGN_MARGIN).tolist(), 'eta': list(DESIGN_MARGIN),
            'mu': b.mu.tolist(), 'd': b.d.tolist(),
            'margin': (b.mu * np.asarray(gains.k) - b.d).tolist(),
            'envelope': {'velocity': list(env.velocity), 'current': env.current,
                         'acceleration': list(env.acceleration)}}


def row_of(rows: list[dict], percent: int, law: Law) -> dict:
    """The mismatch sweep's row (a JSON dict) at ``percent`` and ``law``."""
    return next(r for r in rows if r['percent'] == percent and r['law'] == law.value)


# ---- metrics ------------------------------------------------------------------------------
def metrics(ref, run: dict, initial) -> dict:
    """The nominal DDS flight's figures (module docstring) against the reference ``ref``.

    Errors count after the transient; ``core_max_pose_diff_m`` compares the flight with the
    in-process run from the same ``initial`` pose [x, y, z, psi].
    """
    from auv_control.smc import SmcGains, reaching_time_bound

    t, pose, _, _ = ref
    gains = SmcGains()
    odom, thrust, surface, wall = run['odom'], run['thrust'], run['surface'], run['wall']
    after = t >= TRANSIENT_S
    fig = flight_figures(ref, run['flight'], gains)
    err = odom[:, :3] - pose[:, :3]
    tau = thrust[:-1]
    phi = np.asarray(gains.phi)
    s = surface[:-1]
    entry = [reaching_time(t[:-1], s[:, i], phi[i]) for i in range(4)]
    bound = reaching_time_bound(gains, s[0])
    first = int(np.argmax(~np.isnan(wall[1:]))) + 1
    steps_per_s = (len(wall) - 1 - first) / (wall[-1] - wall[first])
    dtau = np.diff(tau[after[:-1]], axis=0)
    reversals = np.sum(np.diff(np.sign(dtau), axis=0) != 0, axis=0) / (len(dtau) * DT)
    core_sat = core_run('sat', ref, initial)
    core_sgn = core_run('sgn', ref, initial)
    sgn_dtau = np.diff(core_sgn.thrust[after[:-1]], axis=0)
    return {
        'rms_position_m': fig['rms_position_m'],
        'rms_yaw_rad': fig['rms_yaw_rad'],
        'max_position_error_m': float(np.max(np.linalg.norm(err[after], axis=1))),
        'max_thrust_N': float(np.max(np.abs(tau[:, :3]))),
        'max_moment_Nm': float(np.max(np.abs(tau[:, 3]))),
        'steps_per_s': float(steps_per_s),
        'reaching_time_s': fig['reaching_time_s'],
        'reaching_bound_s': float(np.max(bound[np.abs(s[0]) > phi])) if np.any(
            np.abs(s[0]) > phi) else 0.0,
        'reaching_time_per_axis_s': entry,
        'reaching_bound_per_axis_s': bound.tolist(),
        'surface_t0': s[0].tolist(),
        'gains': {'lam': list(gains.lam), 'c': list(gains.c), 'k': list(gains.k),
                  'phi': list(gains.phi)},
        'thrust_step_rms': np.sqrt(np.mean(dtau ** 2, axis=0)).tolist(),
        'thrust_step_rms_sgn': np.sqrt(np.mean(sgn_dtau ** 2, axis=0)).tolist(),
        'thrust_reversals_per_s': reversals.tolist(),
        'core_max_pose_diff_m': float(np.max(np.abs(core_sat.pose[:, :3] - odom[:, :3]))),
        'cpu_ms_per_step': {k: round(v, 3) for k, v in run['cpu'].items()},
        'steps': len(t) - 1,
        'sim_time_s': float(t[-1]),
        'wall_time_s': float(wall[-1] - wall[first]),
    }


def dds_control(ref, initial, run: dict, row: MismatchRow) -> dict[str, Any]:
    """The worst corner of ``row`` flown through the nodes against the same corner in-process
    (must match) and against the nominal vehicle (must not: the plant reached the simulator)."""
    from auv_control.smc import SmcGains

    gains = SmcGains()
    dds, corner = run['flight'], row.worst_corner
    core = core_run(row.law.switching, ref, initial, plant=corner)
    nominal = core_run(row.law.switching, ref, initial)
    out: dict[str, Any] = {'percent': row.percent, 'law': row.law.value, 'plant': list(corner)}
    out |= flight_figures(ref, dds, gains)
    out['reaching_bound_s'] = reaching_bound(gains, row.percent, dds.surface[0])
    out['core'] = flight_figures(ref, core, gains)
    out['core_max_pose_diff_m'] = float(np.max(np.abs(dds.pose[:, :3] - core.pose[:, :3])))
    out['nominal_max_pose_diff_m'] = float(np.max(np.abs(dds.pose[:, :3]
                                                         - nominal.pose[:, :3])))
    for key in ('reaching_time_s', 'reaching_bound_s'):
        out[key] = _json_number(out[key])
    out['core']['reaching_time_s'] = _json_number(out['core']['reaching_time_s'])
    return out


def targets(m: dict) -> dict[str, bool]:
    """Every target and control of the benchmark, by its text, and whether it holds."""
    row = row_of(m['mismatch'], TARGET_PERCENT, Law.BOUNDARY_LAYER)
    ablation, dds = m['mismatch_ablation'], m['mismatch_dds']
    reach, bound = row['reaching_time_s'], row['reaching_bound_s']
    sgn_more = all(row_of(m['mismatch'], p, Law.SGN)['thrust_step_rms_n']
                   > 10 * row_of(m['mismatch'], p, Law.BOUNDARY_LAYER)['thrust_step_rms_n']
                   for p in PERCENTS)
    return {
        'rms_position_m <= 0.5': m['rms_position_m'] <= 0.5,
        'rms_yaw_rad <= 0.035': m['rms_yaw_rad'] <= 0.035,
        'reaching_time_s <= reaching_bound_s': m['reaching_time_s'] <= m['reaching_bound_s'],
        'steps_per_s >= 200': m['steps_per_s'] >= 200,
        'no chattering (thrust_step_rms < 5% of sgn)': all(
            a < 0.05 * b for a, b in zip(m['thrust_step_rms'], m['thrust_step_rms_sgn'],
                                         strict=True) if b > 0),
        '20 % mismatch, boundary layer: rms_position_m <= 0.5': row['rms_position_m'] <= 0.5,
        '20 % mismatch, boundary layer: reaching_time_s <= reaching_bound_s':
            reach is not None and bound is not None and reach <= bound,
        'control: K = 0 at 20 % tracks worse than K':
            ablation['rms_position_m'] > row['rms_position_m'],
        'control: sgn thrust step RMS > 10x the boundary layer\'s at every mismatch': sgn_more,
        'control: 20 % over DDS matches the core run (pose diff <= 1e-6 m)':
            dds['core_max_pose_diff_m'] <= 1e-6 < dds['nominal_max_pose_diff_m'],
    }


def _fmt(x: float | None, digits: int) -> str:
    return '-' if x is None else f'{x:.{digits}f}'


def _mismatch_lines(m: dict) -> list[str]:
    d = m['mismatch_design']
    head = ('percent', 'law', 'rms position m', 'rms yaw rad', 'reaching s', 'eq. 32 bound s',
            'thrust step RMS N')
    lines = [f'plant mismatch (vehicle scaled, controller nominal; worst of the box\'s 8 '
             f'corners per figure), K = {d["k"]} chosen for +-{d["design_percent"]} %:',
             '  ' + ' | '.join(f'{h:>14s}' for h in head)]

    def line(r: dict, note: str = '') -> str:
        cells = (str(r['percent']), r['law'], _fmt(r['rms_position_m'], 4),
                 _fmt(r['rms_yaw_rad'], 4), _fmt(r['reaching_time_s'], 1),
                 _fmt(r['reaching_bound_s'], 2), _fmt(r['thrust_step_rms_n'], 2))
        return '  ' + ' | '.join(f'{c:>14s}' for c in cells) + note

    lines += [line(r) for r in m['mismatch']]
    lines.append(line(m['mismatch_ablation'], '   ablation: K = 0'))
    dds = m['mismatch_dds']
    lines.append(line(dds, f'   through DDS, plant {dds["plant"]}'))
    lines.append(line({**dds['core'], 'percent': dds['percent'], 'law': dds['law'],
                       'reaching_bound_s': dds['reaching_bound_s']},
                      f'   same corner in-process: max pose diff '
                      f'{dds["core_max_pose_diff_m"]:.1e} m (vs the nominal vehicle '
                      f'{dds["nominal_max_pose_diff_m"]:.3f} m)'))
    lines.append(f'  bound D at {d["design_percent"]} % over the cruise envelope: '
                 f'{[round(v, 4) for v in d["d"]]}, mu {[round(v, 3) for v in d["mu"]]}, '
                 f'least K = (D + eta) / mu {[round(v, 4) for v in d["least_k"]]}')
    return lines


def main(argv: list[str] | None = None) -> int:
    """Fly the nominal and the mismatch runs over DDS and print the figures (or JSON).

    Returns 0 if every target holds, else 1 (also when a run fails).
    """
    ap = argparse.ArgumentParser(prog='auv-bench tracking', description=__doc__.split('\n')[0])
    ap.add_argument('--json', action='store_true', help='print one JSON object')
    ap.add_argument('--domain', type=int, default=None,
                    help='ROS domain of the run (default: a free one)')
    ap.add_argument('--timeout', type=float, default=180.0, help='wall seconds for each run')
    args = ap.parse_args(argv)
    lease = domains.allocate() if args.domain is None else domains.Domain(args.domain)
    domain = lease.id
    ref = manoeuvre()
    initial = np.array(START) + np.array(OFFSET)
    sweep = mismatch_sweep(ref, initial)
    target_row = next(r for r in sweep
                      if r.percent == TARGET_PERCENT and r.law is Law.BOUNDARY_LAYER)
    with tempfile.TemporaryDirectory(prefix='auv-bench-tracking-') as tmp:
        try:
            run = dds_run(domain, ref, initial, Path(tmp) / 'nominal', timeout=args.timeout)
            run_mismatch = dds_run(domain, ref, initial, Path(tmp) / 'mismatch',
                                   timeout=args.timeout, plant=target_row.worst_corner)
        except RuntimeError as exc:
            logs = ''.join(f'\n--- {p.parent.name}/{p.name}\n'
                           f'{p.read_text(errors="replace")[-2000:]}'
                           for p in sorted(Path(tmp).glob('*/*.log')))
            print(f'auv-bench tracking: {exc}{logs}', file=sys.stderr)
            return 1
    m = metrics(ref, run, initial)
    m['domain'] = domain
    m['mismatch'] = [r.as_json() for r in sweep]
    m['mismatch_ablation'] = {**mismatch_ablation(ref, initial).as_json(),
                              'k': [0.0, 0.0, 0.0, 0.0]}
    m['mismatch_dds'] = dds_control(ref, initial, run_mismatch, target_row)
    m['mismatch_design'] = design()
    m['targets_met'] = targets(m)
    missed = [k for k, ok in m['targets_met'].items() if not ok]
    if args.json:
        print(json.dumps(m))
        return 1 if missed else 0
    axes = ('X', 'Y', 'Z', 'N')
    rows = [
        ('RMS position error after 30 s', f'{m["rms_position_m"]:.3f} m', '<= 0.5 m'),
        ('RMS yaw error after 30 s', f'{m["rms_yaw_rad"]:.4f} rad', '<= 0.035 rad'),
        ('max position error after 30 s', f'{m["max_position_error_m"]:.3f} m', ''),
        ('max |X|,|Y|,|Z| / max |N|', f'{m["max_thrust_N"]:.0f} N / '
                                      f'{m["max_moment_Nm"]:.0f} N m', ''),
        ('lockstep steps per wall second', f'{m["steps_per_s"]:.0f}', '>= 200'),
        ('reaching time (all axes stay in layer)', f'{m["reaching_time_s"]:.1f} s',
         f'<= eq. 32 bound {m["reaching_bound_s"]:.2f} s'),
        ('thrust step RMS, boundary layer', ' '.join(
            f'{a}={v:.2f}' for a, v in zip(axes, m['thrust_step_rms'], strict=True)), ''),
        ('thrust step RMS, sgn (in-process)', ' '.join(
            f'{a}={v:.1f}' for a, v in zip(axes, m['thrust_step_rms_sgn'], strict=True)), ''),
        ('CPU per step [ms]', ' '.join(f'{k.removeprefix("auv-")}={v:.2f}'
                                       for k, v in m['cpu_ms_per_step'].items()), ''),
        ('DDS run vs in-process twin', f'{m["core_max_pose_diff_m"]:.2e} m', ''),
    ]
    print(f'tracking benchmark: {m["steps"]} steps of {DT} s ({m["sim_time_s"]:.0f} s sim, '
          f'{m["wall_time_s"]:.1f} s wall), ROS domain {domain}, K = {m["gains"]["k"]}')
    for name, value, target in rows:
        print(f'  {name:38s} {value:30s} {target}')
    print('\n'.join(_mismatch_lines(m)))
    for name, ok in m['targets_met'].items():
        print(f'  {"PASS" if ok else "FAIL"}  {name}')
    print('targets: ' + ('all met' if not missed else 'MISSED ' + '; '.join(missed)))
    return 1 if missed else 0
