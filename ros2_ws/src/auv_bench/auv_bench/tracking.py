"""``auv-bench tracking``: one vehicle's clock + simulator + controller over real DDS.

Starts ``auv-clock``, ``auv-sim`` and ``auv-controller`` as separate processes on localhost in a
ROS domain of their own, and itself plays the formation layer: on each ``odom(t_k)`` it publishes
``reference(t_k)`` of a fixed manoeuvre (speed-up, straight run at 1.5 m/s, a 90 degree turn, a
10 m depth change, slow-down) flown through an ocean current. It records odometry, thrust and the
sliding surface, and prints:

* ``rms_position_m``, ``rms_yaw_rad``: RMS tracking error after the transient (t >= 30 s);
* ``max_thrust_N`` (largest |X|, |Y|, |Z|) and ``max_moment_Nm`` (|N|);
* ``steps_per_s``: lockstep steps per wall second, first to last step;
* ``reaching_time_s``: the latest time at which a component of s first entered its boundary
  layer |s_i| <= phi_i; ``reaching_bound_s``: eq. 32 for the same components, from s(t_0);
* chattering: ``thrust_step_rms`` = RMS of the step-to-step change of each thrust component
  after the transient, in N (N m for yaw), and the same for the paper's sgn law flown on the same
  model in-process (``thrust_step_rms_sgn``), which chatters; ``thrust_reversals_per_s`` = sign
  changes of that change per second (a chattering signal reverses every step: 10/s at dt = 0.1);
* ``core_max_pose_diff_m``: largest difference between the DDS run and the same run integrated
  in-process with the same seed (the lockstep graph is deterministic: expect ~1e-9 or less).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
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
def core_run(switching: str, ref, initial):
    from auv_common.reference import Reference
    from auv_control.smc import SlidingModeController, SmcGains, Switching
    from auv_sim.current import CurrentParams, OceanCurrent
    from auv_sim.dynamics import saturate
    from auv_sim.integrator import vehicle_step
    from auv_sim.params import load_vehicle_params

    p = load_vehicle_params()
    law = SlidingModeController(p, SmcGains(switching=Switching(switching)))
    current = OceanCurrent(CurrentParams(**CURRENT), np.random.default_rng(SEED))
    _, pose, vel, acc = ref
    eta, nu = np.array(initial, float), np.zeros(4)
    poses, taus = [eta.copy()], []
    for k in range(len(pose) - 1):
        out = law.compute(eta, nu, Reference(tuple(pose[k]), tuple(vel[k]), tuple(acc[k])))
        taus.append(out.tau)
        s = vehicle_step(p, eta, nu, saturate(p, out.tau), DT, current.velocity)
        current.step(DT)
        eta, nu = s.eta, s.nu
        poses.append(eta.copy())
    return np.array(poses), np.array(taus)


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


def start_vehicle(sup: Supervisor, ns: str, initial) -> None:
    """auv-clock, auv-sim and auv-controller for one vehicle, as separate processes."""
    c = CURRENT
    sup.start('auv-clock', 'auv-clock', ['--ros-args', '-p', f"vehicles:=['{ns.strip('/')}']",
                                         '-p', f'dt:={DT}', '-p', 'start_timeout:=60.0'])
    sup.start('auv-sim', 'auv-sim', [
        '--ros-args', '-r', f'__ns:={ns}', '-p', f'dt:={DT}',
        '-p', f'initial_pose:={list(map(float, initial))}',
        '-p', f'current_mean:={list(c["mean"])}', '-p', f'current_sigma:={list(c["sigma"])}',
        '-p', f'current_time_constant:={c["time_constant"]}', '-p', f'seed:={SEED}'])
    sup.start('auv-controller', 'auv-controller', ['--ros-args', '-r', f'__ns:={ns}'])


def dds_run(domain: int, ref, initial, logdir: Path, *, timeout: float = 120.0) -> dict:
    """Fly the manoeuvre over DDS; returns the recorded arrays, wall times and CPU per step."""
    from auv_bench.tracking_node import Harness

    sup = Supervisor(logdir, {'ROS_DOMAIN_ID': str(domain),
                              'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
    bench = Harness(domain, '/auv1', ref, step_ns(DT))
    node = bench.node
    start_vehicle(sup, '/auv1', initial)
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
            'wall': node.wall, 'cpu': cpu}


# ---- metrics ------------------------------------------------------------------------------
def metrics(ref, run: dict, initial) -> dict:
    from auv_control.smc import SmcGains, reaching_time_bound
    from auv_sim.kinematics import wrap_angle

    t, pose, _, _ = ref
    gains = SmcGains()
    odom, thrust, surface, wall = run['odom'], run['thrust'], run['surface'], run['wall']
    after = t >= TRANSIENT_S
    err = odom[:, :4] - pose
    err[:, 3] = wrap_angle(err[:, 3])
    rms_pos = float(np.sqrt(np.mean(np.sum(err[after, :3] ** 2, axis=1))))
    rms_yaw = float(np.sqrt(np.mean(err[after, 3] ** 2)))
    tau = thrust[:-1]
    phi = np.asarray(gains.phi)
    s = surface[:-1]
    inside = np.abs(s) <= phi
    entry = np.array([t[np.argmax(inside[:, i])] if inside[:, i].any() else math.inf
                      for i in range(4)])
    bound = reaching_time_bound(gains, s[0])
    first = int(np.argmax(~np.isnan(wall[1:]))) + 1
    steps_per_s = (len(wall) - 1 - first) / (wall[-1] - wall[first])
    dtau = np.diff(tau[after[:-1]], axis=0)
    reversals = np.sum(np.diff(np.sign(dtau), axis=0) != 0, axis=0) / (len(dtau) * DT)
    core_sat_pose, core_sat_tau = core_run('sat', ref, initial)
    _, core_sgn_tau = core_run('sgn', ref, initial)
    sgn_dtau = np.diff(core_sgn_tau[after[:-1]], axis=0)
    return {
        'rms_position_m': rms_pos,
        'rms_yaw_rad': rms_yaw,
        'max_position_error_m': float(np.max(np.linalg.norm(err[after, :3], axis=1))),
        'max_thrust_N': float(np.max(np.abs(tau[:, :3]))),
        'max_moment_Nm': float(np.max(np.abs(tau[:, 3]))),
        'steps_per_s': float(steps_per_s),
        'reaching_time_s': float(np.max(entry)),
        'reaching_bound_s': float(np.max(bound[np.abs(s[0]) > phi])) if np.any(
            np.abs(s[0]) > phi) else 0.0,
        'reaching_time_per_axis_s': entry.tolist(),
        'reaching_bound_per_axis_s': bound.tolist(),
        'surface_t0': s[0].tolist(),
        'thrust_step_rms': np.sqrt(np.mean(dtau ** 2, axis=0)).tolist(),
        'thrust_step_rms_sgn': np.sqrt(np.mean(sgn_dtau ** 2, axis=0)).tolist(),
        'thrust_reversals_per_s': reversals.tolist(),
        'core_max_pose_diff_m': float(np.max(np.abs(core_sat_pose[:, :3] - odom[:, :3]))),
        'cpu_ms_per_step': {k: round(v, 3) for k, v in run['cpu'].items()},
        'steps': len(t) - 1,
        'sim_time_s': float(t[-1]),
        'wall_time_s': float(wall[-1] - wall[first]),
    }


def targets(m: dict) -> dict:
    return {
        'rms_position_m <= 0.5': m['rms_position_m'] <= 0.5,
        'rms_yaw_rad <= 0.035': m['rms_yaw_rad'] <= 0.035,
        'reaching_time_s <= reaching_bound_s': m['reaching_time_s'] <= m['reaching_bound_s'],
        'steps_per_s >= 200': m['steps_per_s'] >= 200,
        'no chattering (thrust_step_rms < 5% of sgn)': all(
            a < 0.05 * b for a, b in zip(m['thrust_step_rms'], m['thrust_step_rms_sgn'],
                                         strict=True) if b > 0),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='auv-bench tracking', description=__doc__.split('\n')[0])
    ap.add_argument('--json', action='store_true', help='print one JSON object')
    ap.add_argument('--domain', type=int, default=None,
                    help='ROS domain of the run (default: a free one)')
    ap.add_argument('--timeout', type=float, default=180.0, help='wall seconds for the run')
    args = ap.parse_args(argv)
    lease = domains.allocate() if args.domain is None else domains.Domain(args.domain)
    domain = lease.id
    ref = manoeuvre()
    initial = np.array(START) + np.array(OFFSET)
    with tempfile.TemporaryDirectory(prefix='auv-bench-tracking-') as tmp:
        try:
            run = dds_run(domain, ref, initial, Path(tmp), timeout=args.timeout)
        except RuntimeError as exc:
            logs = ''.join(f'\n--- {p.name}\n{p.read_text(errors="replace")[-2000:]}'
                           for p in sorted(Path(tmp).glob('*.log')))
            print(f'auv-bench tracking: {exc}{logs}', file=sys.stderr)
            return 1
    m = metrics(ref, run, initial)
    m['domain'] = domain
    m['targets_met'] = targets(m)
    if args.json:
        print(json.dumps(m))
        return 0
    axes = ('X', 'Y', 'Z', 'N')
    rows = [
        ('RMS position error after 30 s', f'{m["rms_position_m"]:.3f} m', '<= 0.5 m'),
        ('RMS yaw error after 30 s', f'{m["rms_yaw_rad"]:.4f} rad', '<= 0.035 rad'),
        ('max position error after 30 s', f'{m["max_position_error_m"]:.3f} m', ''),
        ('max |X|,|Y|,|Z| / max |N|', f'{m["max_thrust_N"]:.0f} N / '
                                      f'{m["max_moment_Nm"]:.0f} N m', ''),
        ('lockstep steps per wall second', f'{m["steps_per_s"]:.0f}', '>= 200'),
        ('reaching time (all axes in layer)', f'{m["reaching_time_s"]:.1f} s',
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
          f'{m["wall_time_s"]:.1f} s wall), ROS domain {domain}')
    for name, value, target in rows:
        print(f'  {name:36s} {value:30s} {target}')
    missed = [k for k, ok in m['targets_met'].items() if not ok]
    print('targets: ' + ('all met' if not missed else 'MISSED ' + '; '.join(missed)))
    return 0
