"""The reference one vehicle tracks at one step: what the formation layer sends its controller."""

from __future__ import annotations

import math
from dataclasses import dataclass

Vector4 = tuple[float, float, float, float]
_ZERO: Vector4 = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Reference:
    """Desired motion in map_ned over [x, y, z, psi]: pose, its rate and its second derivative.

    Units [m, m, m, rad], [m/s, m/s, m/s, rad/s], [m/s^2, m/s^2, m/s^2, rad/s^2].
    """

    pose: Vector4
    velocity: Vector4 = _ZERO
    acceleration: Vector4 = _ZERO

    def is_finite(self) -> bool:
        """True if no component of pose, velocity or acceleration is NaN or infinite."""
        return all(math.isfinite(v) for v in (*self.pose, *self.velocity, *self.acceleration))

    @classmethod
    def hold(cls, eta) -> Reference:
        """Station keeping at pose ``eta`` = [x, y, z, psi] (zero velocity and acceleration)."""
        x, y, z, psi = (float(v) for v in eta)
        return cls(pose=(x, y, z, psi))
