"""Nonlinear sliding-mode tracking control after the paper's eqs. 19-32, in 4 DOF [x, y, z, psi].

Errors and the sliding surface live in map_ned (eqs. 19-21):

    e = eta - eta_d                 (yaw error wrapped to (-pi, pi])
    eta_r_dot = eta_d_dot - Lambda e                       (eq. 21, Lambda = the paper's G_m)
    s = eta_dot - eta_r_dot = e_dot + Lambda e             (eq. 19)

The control law (eqs. 24, 25, 27, 28) makes every component of s obey eq. 30 exactly (while the
model matches and no actuator saturates), with the paper's sgn replaced by a boundary layer:

    s_dot = -c s - K sat(s / phi)
    tau = M nu_dot* + C(nu) nu + D(nu) nu + g(eta)                 (equivalent control, eq. 24)
    nu_dot* = J^T (eta_r_ddot + s_dot* - J_dot nu),  eta_r_ddot = eta_d_ddot - Lambda e_dot

i.e. tau_eq = M J^T (eta_r_ddot - J_dot nu) + C nu + D nu + g and tau_sc = -M J^T (c s + K sat)
(eq. 27). Writing C(nu) nu = C(nu) nu_r + C(nu) S and likewise for D gives the paper's eq. 24
term by term; the J^T and J_dot terms are its "inverse velocity transformation" made explicit,
so that s, defined in map_ned, obeys eq. 30 even while the vehicle turns.

Outside the layer, |s| decays as eq. 31, reaching s = 0 no later than eq. 32:
    t_r = ln(1 + c |s(t0)| / K) / c   (the paper prints the 1/c inside the logarithm: a typo)
and reaching the layer |s| = phi at ln((|s0| + K/c) / (phi + K/c)) / c, which is never later.

The model is `auv_sim`'s (`VehicleParams`, `hydro_forces`): the equivalent control inverts the
same equations the simulator integrates, but the vehicle flown may not be that model (a plant
mismatch) and the ocean current is unknown to the controller. Both reach s as a disturbance d,
which the switching term has to overcome: the default K is chosen against the bound on d for a
+-20 % plant (`uncertainty.py`, which also gives eq. 32 for such a plant); the current is left
to the boundary layer's linear gain c + K/phi.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from auv_common.reference import Reference
from auv_control.errors import GainError, InputError
from auv_sim.dynamics import hydro_forces, nu_dot
from auv_sim.kinematics import wrap_angle
from auv_sim.params import VehicleParams

AXES = ('x', 'y', 'z', 'yaw')
#: A pose for the model's acceleration in still water, where the pose does not enter it.
_LEVEL = (0.0, 0.0, 0.0, 0.0)
#: The controller's parameters that are fields of :class:`SmcGains` (the node's, the twin's).
GAIN_PARAMETERS = ('lam', 'c', 'k', 'phi', 'switching')


class Switching(enum.Enum):
    """Switching function of the reaching law: the boundary layer (default) or the paper's sgn."""

    BOUNDARY_LAYER = 'sat'
    SIGN = 'sgn'


def _vector4(name: str, value, *, zero: bool = False) -> tuple[float, float, float, float]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise GainError(name, 'must be 4 numbers [x, y, z, yaw]', value) from None
    if len(out) != 4:
        raise GainError(name, 'must be 4 numbers [x, y, z, yaw]', value)
    if zero:
        if not all(math.isfinite(v) and v >= 0 for v in out):
            raise GainError(name, 'every entry must be finite and >= 0', value)
    elif not all(math.isfinite(v) and v > 0 for v in out):
        raise GainError(name, 'every entry must be finite and > 0', value)
    return (out[0], out[1], out[2], out[3])


@dataclass(frozen=True)
class SmcGains:
    """Gains per axis [x, y, z, yaw]: lam, c, phi > 0, k >= 0.

    lam: Lambda of eq. 19 [1/s]; c: reaching rate of eq. 26/30 [1/s]; k: switching gain K
    [m/s^2, m/s^2, m/s^2, rad/s^2] (0 switches the term off: the ablation that shows what it
    buys); phi: boundary-layer half width [m/s, m/s, m/s, rad/s].

    The default K is chosen against the model error of the equivalent control for a plant whose
    mass, added mass and damping are each within +-20 % of the model, over the cruise envelope
    (`uncertainty.Envelope`): with that bound D and mu (the least share of a commanded
    acceleration such a plant delivers), K >= (D + eta) / mu with a margin eta of at least
    0.005 m/s^2 (yaw 0.01 rad/s^2). `uncertainty.switching_gain` computes the least such K,
    (0.053, 0.053, 0.062, 0.059); these are it rounded up, and test_uncertainty holds them to it.
    """

    lam: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.5)
    c: tuple[float, float, float, float] = (0.2, 0.2, 0.2, 1.0)
    k: tuple[float, float, float, float] = (0.055, 0.055, 0.065, 0.06)
    phi: tuple[float, float, float, float] = (0.02, 0.02, 0.02, 0.02)
    switching: Switching = Switching.BOUNDARY_LAYER

    def __post_init__(self):
        for name in ('lam', 'c', 'k', 'phi'):
            object.__setattr__(self, name, _vector4(name, getattr(self, name),
                                                    zero=name == 'k'))
        if not isinstance(self.switching, Switching):
            try:
                object.__setattr__(self, 'switching', Switching(self.switching))
            except ValueError:
                raise GainError('switching', "must be 'sat' or 'sgn'", self.switching) from None


@dataclass(frozen=True)
class SmcOutput:
    """One evaluation of the control law; arrays are (4,) over [x, y, z, yaw] / [X, Y, Z, N].

    tau: the command after clipping to the actuator limits [N, N, N, N m]; tau_unclipped: before;
    error e [m, rad]; error_rate e_dot [m/s, rad/s]; surface s [m/s, rad/s];
    saturated: whether any component was clipped.
    """

    tau: np.ndarray
    tau_unclipped: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    surface: np.ndarray
    saturated: bool


class SlidingModeController:
    """The control law of eq. 28 for one vehicle model and one set of gains (stateless)."""

    def __init__(self, params: VehicleParams, gains: SmcGains):
        self.params = params
        self.gains = gains
        self._m = (params.m11, params.m22, params.m33, params.m44)
        self._limit = np.array(params.max_thrust)

    def compute(self, eta, nu, ref: Reference) -> SmcOutput:
        """tau for state (eta [x,y,z,psi] map_ned, nu [u,v,w,r] body) tracking ``ref``.

        Raises `InputError` for a non-finite state or reference (nothing is computed).
        """
        eta = [float(v) for v in eta]
        nu = [float(v) for v in nu]
        if len(eta) != 4 or len(nu) != 4 or not all(map(math.isfinite, (*eta, *nu))):
            raise InputError(f'state is not 4+4 finite numbers: eta={eta}, nu={nu}')
        if not ref.is_finite():
            raise InputError(f'reference is not finite: {ref}')
        g = self.gains
        psi = eta[3]
        cs, sn = math.cos(psi), math.sin(psi)
        u, v, w, r = nu
        rate = (cs * u - sn * v, sn * u + cs * v, w, r)          # eta_dot = J nu (eq. 12)
        e = [eta[i] - ref.pose[i] for i in range(4)]
        e[3] = wrap_angle(e[3])
        e_dot = [rate[i] - ref.velocity[i] for i in range(4)]
        s = [e_dot[i] + g.lam[i] * e[i] for i in range(4)]
        sign_mode = g.switching is Switching.SIGN
        acc = []                                                # eta_ddot* in map_ned
        for i in range(4):
            sw = math.copysign(1.0, s[i]) if sign_mode else max(-1.0, min(1.0, s[i] / g.phi[i]))
            if sign_mode and s[i] == 0.0:
                sw = 0.0
            acc.append(ref.acceleration[i] - g.lam[i] * e_dot[i] - g.c[i] * s[i] - g.k[i] * sw)
        # eta_ddot = J_dot nu + J nu_dot with J_dot nu = [-r y_dot, r x_dot, 0, 0].
        ax = acc[0] + r * rate[1]
        ay = acc[1] - r * rate[0]
        body = (cs * ax + sn * ay, -sn * ax + cs * ay, acc[2], acc[3])
        f = hydro_forces(self.params, u, v, w, r)
        raw = np.array([self._m[i] * body[i] + f[i] for i in range(4)])
        tau = np.clip(raw, -self._limit, self._limit)
        tau[~np.asarray(self.params.actuated)] = 0.0
        return SmcOutput(tau=tau, tau_unclipped=raw, error=np.array(e),
                         error_rate=np.array(e_dot), surface=np.array(s),
                         saturated=bool(np.any(tau != raw)))


def estimate_gains(gains: SmcGains, boundary_layer: float) -> SmcGains:
    """``gains`` for a vehicle flying on a navigation estimate: the boundary layer on x, y and
    z set to ``boundary_layer`` [m/s] (:class:`VelocityFilter` says why); yaw keeps its own."""
    return replace(gains, phi=(boundary_layer, boundary_layer, boundary_layer, gains.phi[3]))


class VelocityFilter:
    """Model-aided low-pass of the body velocity [u, v, w, r] the law reads from an estimate.

    A navigation filter's velocity carries step-to-step noise the truth has not; inside the
    boundary layer the switching term multiplies it by K / phi. A plain first-order low-pass
    removes the noise but lags the velocity by ``tau``, and a lagged velocity in the feedback
    loop makes the closed loop ring: converging onto a circle from 3 m off on the true
    velocity, a 3 s lag alone steps the force command 2.2 times as much as the law reading the
    velocity as it is (``test_smc``). So the filter predicts each sample with
    the vehicle model and the commands the law sent since the last one (:meth:`commanded`),
    each over the time it acted, and low-passes only what the model does not explain::

        nu_p = nu_f(k-1) + dt nu_dot(nu_f(k-1), tau(k-1))        (the model, no current)
        nu_f(k) = nu_p + a (nu(k) - nu_p),  a = 1 - exp(-dt / tau)

    dt the time since the last sample, the first sample taken as it is. The motion the model
    explains passes without lag and the noise is smoothed over ``tau``. What the model gets
    wrong, an acceleration error da from the plant's mismatch, the current or a thrust fault,
    biases the filtered velocity by about ``tau`` da where the plain low-pass settles on the
    sample at constant speed: with 30 % more surge damping than the model at 1.5 m/s it reads
    1.526 m/s (``test_smc``). That bias feeds back: the law's gain on the velocity times
    ``tau`` da can exceed the command that caused it, and a vehicle lighter or less damped
    than the model then drives an axis to its limit and holds it there (a generated mission
    in docs/bench-navigation.md held its leader's sway force at 400 N for 100 s). With
    ``disturbance`` > 0 the filter learns da from the IMU's measured acceleration
    (:meth:`measured`), a first-order estimate over that time constant of the measured
    acceleration less the model's, and adds it to the prediction::

        da(k) = da(k-1) + min(1, h / disturbance) (a_imu(k) - nu_dot(nu_s, tau_s) - da(k-1))

    h the time since the last sample learnt from (its rate at most 1: a time constant shorter
    than the samples' spacing takes each sample as it is), tau_s the last command before the
    sample and nu_s the predicted velocity it started acting on (what the IMU measured was
    its effect). The model's error then no longer biases the velocity, and the accelerometers'
    noise is averaged over ``disturbance`` before it reaches it. Their bias stays in da:
    0.005 m/s^2 biases the velocity by ``tau`` x that (1.516 m/s for the example above,
    ``test_smc``), which, unlike the model's error, does not grow with the command and so does
    not feed back. Without a model, or before the first command, the prediction is nu_f(k-1)
    (the plain low-pass). ``tau`` = 0 passes the velocity through unchanged (the same
    object).

    Parameters
    ----------
    tau : float
        Time constant [s], >= 0 (key ``velocity_filter``).
    params : VehicleParams, optional
        The model the prediction integrates (None: no prediction).
    disturbance : float
        Time constant [s], >= 0, of the model error learnt from the IMU (key
        ``velocity_disturbance``; 0, or no model: not learnt).
    """

    def __init__(self, tau: float, params: VehicleParams | None = None,
                 disturbance: float = 0.0):
        for key, value in (('velocity_filter', tau), ('velocity_disturbance', disturbance)):
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value >= 0):
                raise GainError(key, 'must be a finite number >= 0 [s]', value)
        self.tau = float(tau)
        self.params = params
        self.disturbance = float(disturbance)
        #: Whether :meth:`measured` is used: a model to correct and a time to learn over.
        self.learns = self.tau > 0.0 and params is not None and self.disturbance > 0.0
        self._t_ns: int | None = None
        self._nu: list[float] = []
        self._commands: list[tuple[int, tuple[float, float, float, float]]] = []
        self._da = [0.0, 0.0, 0.0]          # the model's acceleration error [m/s^2], body
        self._measured: tuple[float, float, float] | None = None
        self._learnt_ns: int | None = None   # the stamp of the last sample learnt from

    def measured(self, accel) -> None:
        """The IMU's body acceleration [du/dt, dv/dt, dw/dt] [m/s^2] at the stamp of the next
        sample (three finite numbers): the next call learns the model's error from it."""
        if self.learns:
            self._measured = (float(accel[0]), float(accel[1]), float(accel[2]))

    def commanded(self, tau, t_ns: int | None = None) -> None:
        """The command [X, Y, Z, N] the law sent at ``t_ns`` [ns] (None: the stamp of the
        velocity returned last); the next sample is predicted with every command since the
        last sample, each from its stamp to the next."""
        if self.tau > 0.0 and self.params is not None and self._t_ns is not None:
            at = self._t_ns if t_ns is None else max(int(t_ns), self._t_ns)
            self._commands.append((at, (float(tau[0]), float(tau[1]), float(tau[2]),
                                        float(tau[3]))))

    def __call__(self, t_ns: int, nu):
        """The filtered velocity (4 floats) for the sample ``nu`` (4 finite numbers) stamped
        ``t_ns`` [ns], which must increase from call to call; ``nu`` itself when off."""
        if self.tau == 0.0:
            return nu
        u = [float(v) for v in nu]
        if self._t_ns is None:
            self._nu = u
        else:
            dt = (t_ns - self._t_ns) / 1e9
            f = self._nu
            # each command from its stamp to the next one's, the last to this sample (no
            # commands without a model, or when none was sent since the last sample)
            ends = [at for at, _ in self._commands[1:]] + [t_ns]
            da = self._da
            model = None
            for (at, command), end in zip(self._commands, ends, strict=False):
                h = (min(end, t_ns) - at) / 1e9
                if h > 0.0:
                    assert self.params is not None     # commands are kept only with a model
                    acc = nu_dot(self.params, _LEVEL, f, command)       # still water
                    model = acc
                    if self.learns:
                        f = [f[0] + h * (float(acc[0]) + da[0]),
                             f[1] + h * (float(acc[1]) + da[1]),
                             f[2] + h * (float(acc[2]) + da[2]), f[3] + h * float(acc[3])]
                    else:
                        f = [f[i] + h * float(acc[i]) for i in range(4)]
            if self._measured is not None and model is not None:
                since = self._t_ns if self._learnt_ns is None else self._learnt_ns
                b = min(1.0, (t_ns - since) / 1e9 / self.disturbance)
                self._da = [d + b * (m - float(model[i]) - d)
                            for i, (d, m) in enumerate(zip(da, self._measured, strict=True))]
                self._learnt_ns = t_ns
            a = -math.expm1(-dt / self.tau)
            self._nu = [p + a * (x - p) for p, x in zip(f, u, strict=True)]
        self._t_ns = t_ns
        self._commands = []
        self._measured = None
        return (self._nu[0], self._nu[1], self._nu[2], self._nu[3])


def reaching_time_bound(gains: SmcGains, s0) -> np.ndarray:
    """Eq. 32: time [s] by which each |s_i| reaches 0 from |s0_i| under eq. 30 (sgn), (4,);
    inf where K_i = 0 and s0_i != 0 (the linear part alone never reaches 0)."""
    s0 = np.abs(np.asarray(s0, dtype=float))
    c, k = np.asarray(gains.c), np.asarray(gains.k)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(s0 > 0, np.log1p(c * s0 / k) / c, 0.0)


def layer_entry_time(gains: SmcGains, s0) -> np.ndarray:
    """Time [s] for |s_i| to shrink from |s0_i| to phi_i under eq. 30 (0 when already inside)."""
    s0 = np.abs(np.asarray(s0, dtype=float))
    c, k, phi = np.asarray(gains.c), np.asarray(gains.k), np.asarray(gains.phi)
    t = np.log((s0 + k / c) / (phi + k / c)) / c
    return np.where(s0 > phi, t, 0.0)
