"""Ocean current: a constant mean plus a first-order Gauss-Markov process, in map_ned.

V_c(t) = mean + b(t),  b_dot = -b / T + w(t)  (a first-order Gauss-Markov current, as among
Fossen 2011's ocean-current models), sampled exactly at the step:
b_{k+1} = a b_k + sigma sqrt(1 - a^2) n_k with a = exp(-dt / T) and n_k ~ N(0, I), so sigma is
the stationary standard deviation of b whatever the step. The current acts on the vehicle
through the relative velocity (`dynamics.nu_dot`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv_common.errors import ParameterError


@dataclass(frozen=True)
class CurrentParams:
    """mean [m/s] (3, map_ned), sigma [m/s] (3, stationary std), time_constant T [s]."""

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time_constant: float = 60.0

    def __post_init__(self):
        for name in ('mean', 'sigma'):
            value = tuple(getattr(self, name))
            if len(value) != 3 or not all(
                    isinstance(v, (int, float)) and math.isfinite(v) for v in value):
                raise ParameterError(f'current_{name}', 'must be 3 finite numbers [m/s]',
                                     getattr(self, name))
            object.__setattr__(self, name, tuple(float(v) for v in value))
        if any(s < 0 for s in self.sigma):
            raise ParameterError('current_sigma', 'must be >= 0 [m/s]', self.sigma)
        t = self.time_constant
        if not isinstance(t, (int, float)) or not math.isfinite(t) or t <= 0:
            raise ParameterError('current_time_constant', 'must be a positive number [s]', t)
        object.__setattr__(self, 'time_constant', float(t))


class OceanCurrent:
    """The current's state b (the Gauss-Markov part); `velocity` is mean + b in map_ned.

    b starts at a draw from its stationary distribution, so statistics do not depend on when a
    run starts. Deterministic for a given ``rng`` seed.
    """

    def __init__(self, params: CurrentParams, rng: np.random.Generator):
        self.params = params
        self._rng = rng
        self._mean = np.asarray(params.mean)
        self._sigma = np.asarray(params.sigma)
        self._b = self._sigma * rng.standard_normal(3)
        self._a_dt: tuple[float, float] | None = None

    @property
    def velocity(self) -> tuple[float, float, float]:
        """Current velocity [m/s] in map_ned (x, y, z)."""
        v = self._mean + self._b
        return float(v[0]), float(v[1]), float(v[2])

    def step(self, dt: float) -> tuple[float, float, float]:
        """Advance the Gauss-Markov part by dt seconds; returns the new velocity."""
        if self._a_dt is None or self._a_dt[0] != dt:
            a = math.exp(-dt / self.params.time_constant)
            self._a_dt = (dt, a)
        a = self._a_dt[1]
        self._b = a * self._b + self._sigma * (math.sqrt(1.0 - a * a)
                                               * self._rng.standard_normal(3))
        return self.velocity
