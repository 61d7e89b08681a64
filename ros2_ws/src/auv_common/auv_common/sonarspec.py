"""What a vehicle's forward-looking sonar is: the mission's ``sonar:`` block, validated once.

The block (every key optional; a mission without the block has no sonar)::

    sonar:
      range: 120.0            # m, the farthest near surface seen
      fov: [130.0, 20.0]      # deg, horizontal and vertical opening of the cone
      rate: 2.0               # pings per second; a whole number of steps between pings
      range_noise: 0.5        # m, 1 sigma
      bearing_noise: 0.5      # deg, 1 sigma, on azimuth and on elevation
      detection_probability: 0.9
      false_alarm_rate: 0.05  # spurious detections per ping (Poisson mean)

The defaults are those of a BlueView / Gemini class imaging sonar (100-150 m range). The spec
lives in the shared layer because the mission schema (``auv_planner.mission``) validates it
and the simulator (``auv_sim.sonar``, which re-exports :class:`SonarSpec`) flies it, and the
two may not import one another. It travels to the simulator as flat ROS parameters
(:meth:`SonarSpec.to_parameters`). No rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from auv_common.errors import ParameterError

#: Mission key of each field, in the block's order.
KEYS = {'range_m': 'range', 'fov_deg': 'fov', 'rate_hz': 'rate',
        'range_noise_m': 'range_noise', 'bearing_noise_deg': 'bearing_noise',
        'detection_probability': 'detection_probability',
        'false_alarm_rate': 'false_alarm_rate'}
#: The simulator parameter that says "no sonar" when 0, and the prefix of the others.
PREFIX = 'sonar_'


def _number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class SonarSpec:
    """A forward-looking sonar on the hull (module docstring); every field is checked.

    Attributes
    ----------
    range_m : float
        Farthest near-surface range seen [m], > 0.
    fov_deg : tuple of 2 float
        Horizontal and vertical opening of the cone [deg]: in (0, 360] and (0, 180].
    rate_hz : float
        Pings per second [Hz], > 0.
    range_noise_m : float
        Range noise of a return and of a detection's centre, 1 sigma [m], >= 0.
    bearing_noise_deg : float
        Azimuth and elevation noise, 1 sigma [deg], >= 0.
    detection_probability : float
        Chance that a sphere in view is detected at a ping, in [0, 1].
    false_alarm_rate : float
        Mean number of spurious detections per ping, >= 0.

    Raises
    ------
    ParameterError
        Naming the mission key (``sonar.range``, ...) and the value, at construction.
    """

    range_m: float = 120.0
    fov_deg: tuple[float, float] = (130.0, 20.0)
    rate_hz: float = 2.0
    range_noise_m: float = 0.5
    bearing_noise_deg: float = 0.5
    detection_probability: float = 0.9
    false_alarm_rate: float = 0.05

    def __post_init__(self) -> None:
        def bad(name: str, problem: str) -> ParameterError:
            value = getattr(self, name)
            return ParameterError(f'sonar.{KEYS[name]}', problem,
                                  list(value) if isinstance(value, tuple) else value)

        if not (_number(self.range_m) and self.range_m > 0):
            raise bad('range_m', 'must be a positive number of metres')
        fov = self.fov_deg
        if (not isinstance(fov, tuple | list) or len(fov) != 2
                or not all(_number(a) for a in fov)):
            raise bad('fov_deg', 'must be [horizontal, vertical] degrees')
        if not (0 < fov[0] <= 360 and 0 < fov[1] <= 180):
            raise bad('fov_deg', 'must be in (0, 360] horizontally and (0, 180] vertically')
        object.__setattr__(self, 'fov_deg', (float(fov[0]), float(fov[1])))
        if not (_number(self.rate_hz) and self.rate_hz > 0):
            raise bad('rate_hz', 'must be a positive number of pings per second')
        for name in ('range_noise_m', 'bearing_noise_deg', 'false_alarm_rate'):
            if not (_number(getattr(self, name)) and getattr(self, name) >= 0):
                raise bad(name, 'must be a number >= 0')
        p = self.detection_probability
        if not (_number(p) and 0 <= p <= 1):
            raise bad('detection_probability', 'must be a probability in [0, 1]')
        for f in fields(self):
            if f.name != 'fov_deg':
                object.__setattr__(self, f.name, float(getattr(self, f.name)))

    @classmethod
    def from_mission(cls, block: object) -> SonarSpec:
        """The spec of a mission's ``sonar:`` block (keys as in the file; absent: default).

        Raises
        ------
        ParameterError
            For a block that is not a mapping, an unknown key, or a bad value: one line naming
            ``sonar.<key>`` and the value.
        """
        if not isinstance(block, Mapping):
            raise ParameterError('sonar', 'must be a mapping of the sonar\'s settings', block)
        names = {key: name for name, key in KEYS.items()}
        for key in block:
            if key not in names:
                raise ParameterError(f'sonar.{key}', f'unknown key (known: '
                                     f'{", ".join(KEYS.values())})')
        fov = block.get('fov', cls.fov_deg)
        if isinstance(fov, list):
            fov = tuple(fov)
        return cls(**{names[k]: v for k, v in block.items() if k != 'fov'}, fov_deg=fov)

    def steps_between(self, dt: float, key: str = 'sonar.rate') -> int:
        """Steps of ``dt`` [s] between two pings, ``round(1 / (rate dt))``.

        Raises
        ------
        ParameterError
            Naming ``key`` when 1 / rate is not a whole number (>= 1) of steps.
        """
        period = self.rate_hz * dt
        steps = 1.0 / period if period > 0 else math.inf    # a rate that underflows: never
        if not math.isfinite(steps) or round(steps) < 1 or abs(steps - round(steps)) > 1e-9:
            raise ParameterError(key, f'1 / rate must be a whole number of steps of '
                                 f'{dt:g} s (at most {1 / dt:g} pings per second)', self.rate_hz)
        return round(steps)

    def to_parameters(self) -> dict[str, Any]:
        """The simulator's ROS parameters of this sonar (``sonar_range``, ``sonar_fov``, ...)."""
        return {PREFIX + KEYS[f.name]: (list(getattr(self, f.name)) if f.name == 'fov_deg'
                                        else getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> SonarSpec | None:
        """The spec the simulator's parameters give (:meth:`to_parameters`); None when
        ``sonar_range`` is absent or 0 (no sonar)."""
        if not values.get(PREFIX + 'range'):
            return None
        names = {PREFIX + key: name for name, key in KEYS.items()}
        given = {names[k]: v for k, v in values.items() if k in names}
        if 'fov_deg' in given:
            given['fov_deg'] = tuple(given['fov_deg'])
        try:
            return cls(**given)
        except ParameterError as exc:      # name the parameter, not the mission key
            raise ParameterError(exc.key.replace('.', '_'), exc.problem, exc.value) from None
