"""Vehicle parameters (paper Table 2 plus the values it lacks), loaded from one YAML file.

`VehicleParams` is frozen and validated once; the dynamics (`dynamics.py`) and the controller's
equivalent control (auv_control) read the same object, so the model the controller inverts is the
model the simulator integrates unless a caller deliberately passes different files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from auv_common.errors import ParameterError

#: The shipped parameter file (package data; the source tree in an editable install).
DEFAULT_PARAMS_FILE = Path(str(resources.files('auv_sim') / 'config' / 'vehicle.yaml'))

# name -> (unit the YAML must state, sign rule). Sign rules follow Fossen's convention that
# added masses and pure damping derivatives are negative; cross terms may have either sign.
_SCALARS: dict[str, tuple[str, str]] = {
    'mass': ('kg', '+'),
    'length': ('m', '+'),
    'I_z': ('kg m^2', '+'),
    'X_udot': ('kg', '-'),
    'Y_vdot': ('kg', '-'),
    'Z_wdot': ('kg', '-'),
    'N_rdot': ('kg m^2/rad', '-'),
    'X_uu': ('kg/m', '-'),
    'Y_vv': ('kg/m', '-'),
    'Z_ww': ('kg/m', '-'),
    'N_rr': ('kg m^2/rad^2', '-'),
    'N_vv': ('kg', 'any'),
    'X_vr': ('kg/rad', 'any'),
    'Y_ur': ('kg/rad', 'any'),
    'N_ur': ('kg m/rad', 'any'),
    'Y_uv': ('kg/m', 'any'),
    'N_vr': ('kg m/rad', 'any'),
    'gravity': ('m/s^2', '+'),
    'buoyancy_ratio': ('1', '+'),
}
_VECTORS: dict[str, str] = {
    'max_thrust': '[N, N, N, N m]',
    'actuated': '1',
}


@dataclass(frozen=True)
class VehicleParams:
    """4-DOF (surge, sway, heave, yaw) vehicle model; SI units as in vehicle.yaml.

    Hydrodynamic derivatives use Fossen's names and signs (X_uu < 0 etc.). ``max_thrust`` is
    the symmetric actuator limit of [X, Y, Z, N] in [N, N, N, N m]; ``actuated`` says which of
    the four an actuator can produce (all four in the paper's model).
    """

    mass: float
    length: float
    I_z: float
    X_udot: float
    Y_vdot: float
    Z_wdot: float
    N_rdot: float
    X_uu: float
    Y_vv: float
    Z_ww: float
    N_rr: float
    N_vv: float
    X_vr: float
    Y_ur: float
    N_ur: float
    Y_uv: float
    N_vr: float
    gravity: float = 9.81
    buoyancy_ratio: float = 1.0
    max_thrust: tuple[float, float, float, float] = (200.0, 400.0, 800.0, 1000.0)
    actuated: tuple[bool, bool, bool, bool] = (True, True, True, True)

    def __post_init__(self):
        for name, (_, sign) in _SCALARS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ParameterError(name, 'must be a finite number', value)
            if sign == '+' and value <= 0:
                raise ParameterError(name, 'must be positive', value)
            if sign == '-' and value > 0:
                raise ParameterError(name, 'must be negative or zero (Fossen sign convention)',
                                     value)
            object.__setattr__(self, name, float(value))
        limits = tuple(self.max_thrust)
        if len(limits) != 4 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                and v > 0 for v in limits):
            raise ParameterError('max_thrust', 'must be 4 positive finite numbers',
                                 self.max_thrust)
        object.__setattr__(self, 'max_thrust', tuple(float(v) for v in limits))
        mask = tuple(self.actuated)
        if len(mask) != 4 or not all(isinstance(v, bool) for v in mask):
            raise ParameterError('actuated', 'must be 4 booleans', self.actuated)
        object.__setattr__(self, 'actuated', mask)

    # Diagonal of M = M_RB + M_A (eq. 4); the body origin is the centre of gravity (r_g = 0).
    @property
    def m11(self) -> float:
        """Surge entry of M = M_RB + M_A: mass - X_udot, kg."""
        return self.mass - self.X_udot

    @property
    def m22(self) -> float:
        """Sway entry of M = M_RB + M_A: mass - Y_vdot, kg."""
        return self.mass - self.Y_vdot

    @property
    def m33(self) -> float:
        """Heave entry of M = M_RB + M_A: mass - Z_wdot, kg."""
        return self.mass - self.Z_wdot

    @property
    def m44(self) -> float:
        """Yaw entry of M = M_RB + M_A: I_z - N_rdot, kg m^2."""
        return self.I_z - self.N_rdot

    @property
    def net_weight(self) -> float:
        """W - B in newtons (positive: the vehicle sinks)."""
        return self.mass * self.gravity * (1.0 - self.buoyancy_ratio)


def load_vehicle_params(path: str | Path | None = None) -> VehicleParams:
    """Read a vehicle YAML file (default: the shipped one) into a validated `VehicleParams`.

    Raises `ParameterError` naming the file, the key and the value for a missing or unknown
    key, a unit other than the expected one, or a value that breaks a sign/finiteness rule.
    """
    path = Path(path) if path else DEFAULT_PARAMS_FILE
    source = str(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ParameterError('params_file', f'cannot read: {exc.strerror}', source) from None
    except yaml.YAMLError as exc:
        raise ParameterError('params_file', f'not valid YAML: {exc}', source) from None
    if not isinstance(data, dict):
        raise ParameterError('<root>', 'must be a mapping of parameters', type(data).__name__,
                             source=source)
    expected = {**{k: u for k, (u, _) in _SCALARS.items()}, **_VECTORS}
    unknown = sorted(set(data) - set(expected))
    if unknown:
        raise ParameterError(unknown[0], 'unknown parameter', source=source)
    values = {}
    for key, unit in expected.items():
        if key not in data:
            raise ParameterError(key, 'missing', source=source)
        entry = data[key]
        if not isinstance(entry, dict) or set(entry) != {'value', 'unit'}:
            raise ParameterError(key, 'must be {value: ..., unit: ...}', entry, source=source)
        if str(entry['unit']) != unit:
            raise ParameterError(key, f'unit must be {unit!r}', entry['unit'], source=source)
        values[key] = entry['value']
    for key in _VECTORS:
        if not isinstance(values[key], list):
            raise ParameterError(key, 'must be a list of 4', values[key], source=source)
    try:
        return VehicleParams(**values)
    except ParameterError as exc:
        raise ParameterError(exc.key, exc.problem, exc.value, source=source) from None


#: The derivatives each factor of :func:`scaled` multiplies (the added-mass Coriolis term X_vr
#: = -Y_vdot goes with the added masses; the lift-like Y_ur, N_ur with the damping).
_ADDED_MASS = ('X_udot', 'Y_vdot', 'Z_wdot', 'N_rdot', 'X_vr')
_DAMPING = ('X_uu', 'Y_vv', 'Z_ww', 'N_rr', 'N_vv', 'Y_ur', 'N_ur', 'Y_uv', 'N_vr')


def scaled(p: VehicleParams, *, mass: float = 1.0, added_mass: float = 1.0,
           damping: float = 1.0) -> VehicleParams:
    """A vehicle unlike its model: rigid-body mass and yaw inertia times ``mass`` (weight and
    buoyancy alike, since the buoyancy ratio is kept, so the vehicle stays trimmed), every
    added mass times ``added_mass``, every damping derivative times ``damping``."""
    for name, f in (('mass', mass), ('added_mass', added_mass), ('damping', damping)):
        if not (isinstance(f, int | float) and math.isfinite(f) and f > 0):
            raise ParameterError(f'plant.{name}', 'must be a positive factor', f)
    changes: dict[str, Any] = {'mass': p.mass * mass, 'I_z': p.I_z * mass}
    changes |= {k: getattr(p, k) * added_mass for k in _ADDED_MASS}
    changes |= {k: getattr(p, k) * damping for k in _DAMPING}
    return replace(p, **changes)
