"""Which navigation messages a step waits for: the sensor schedule of the navigation contract.

IMU, DVL and depth samples fall on the steps k with k % n == 0 (n = the sensor's steps between
samples, from step 0). USBL measurements are taken at the steps m = j P (j >= 1, P the period
in steps) and delivered L steps later (L: the travel time of ``max_range`` at the water's sound
speed, in whole steps), as a fix or as "no fix", so a vehicle knows at which steps to wait.
With ranging, the range to the station that each measurement step's broadcast gives is
delivered at the same steps (``station``), a range or "nothing heard".
"""

from __future__ import annotations

from dataclasses import dataclass

from auv_common.navspec import NavigationSpec

#: The inputs of a step, in the order a step reads them.
SOURCES = ('imu', 'dvl', 'depth', 'fix', 'station', 'ranges')


@dataclass(frozen=True)
class Schedule:
    """Steps between samples of each sensor and the USBL timing, in steps of ``dt``.

    Attributes
    ----------
    imu, dvl, depth : int
        Steps between two samples (>= 1).
    usbl : bool
        Whether USBL fixes are fused (``usbl`` in the spec's fixes).
    period, latency : int
        Steps between two USBL measurements, and from a measurement to its delivery (>= 1).
    ranging : bool
        Whether acoustic ranges are fused: step k (>= 1) then waits for the ranges the
        formation node took from the frames it heard at step k - 1 (``nav/ranges``), and each
        USBL delivery step for the range to the station (``usbl/range``).
    """

    imu: int
    dvl: int
    depth: int
    usbl: bool
    period: int
    latency: int
    ranging: bool = False

    @classmethod
    def from_spec(cls, spec: NavigationSpec, dt: float, water_sound_speed: float) -> Schedule:
        """The schedule of ``spec`` at step ``dt`` [s] with the water's sound speed [m/s].

        Raises
        ------
        ParameterError
            Naming the ``nav_*`` parameter whose rate or period is not whole steps of ``dt``.
        """
        return cls(imu=spec.steps_between(dt, 'imu', 'nav_imu_rate'),
                   dvl=spec.steps_between(dt, 'dvl', 'nav_dvl_rate'),
                   depth=spec.steps_between(dt, 'depth', 'nav_depth_rate'),
                   usbl='usbl' in spec.fixes,
                   period=spec.usbl_period_steps(dt, 'nav_usbl_period'),
                   latency=spec.usbl_latency_steps(dt, water_sound_speed),
                   ranging='ranging' in spec.fixes)

    def due(self, k: int) -> tuple[str, ...]:
        """The inputs (of :data:`SOURCES`) due at step ``k``, in that order."""
        out = [name for name, n in (('imu', self.imu), ('dvl', self.dvl),
                                    ('depth', self.depth)) if k % n == 0]
        if self.is_delivery(k):
            out.append('fix')
        if self.is_station_delivery(k):
            out.append('station')
        if self.ranging and k >= 1:
            out.append('ranges')
        return tuple(out)

    def is_delivery(self, k: int) -> bool:
        """Whether a USBL fix (or its absence) is delivered at step ``k``."""
        return self.usbl and self._measured_before(k)

    def is_station_delivery(self, k: int) -> bool:
        """Whether a range to the station (or its absence) is delivered at step ``k``."""
        return self.ranging and self._measured_before(k)

    def _measured_before(self, k: int) -> bool:
        m = k - self.latency
        return m >= self.period and m % self.period == 0

    def is_sample(self, source: str, k: int) -> bool:
        """Whether step ``k`` is a sample step of ``source`` (for ``fix`` and ``station``: a
        measurement step)."""
        if source in ('fix', 'station'):
            return k >= self.period and k % self.period == 0
        if source == 'ranges':
            return self.ranging
        return k % getattr(self, source) == 0
