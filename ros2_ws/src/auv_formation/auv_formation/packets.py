"""Field layout of the communication packets carried on ``comms/tx`` and ``comms/rx``.

A packet is F = 13 float64 fields (SI units, ``map_ned``):

====  ==============  =============================================================
 idx  name            meaning
====  ==============  =============================================================
 0    sender_index    index of the sender in the fleet list (leader = 0)
 1    sent_time_s     t_k of the lockstep step the packet was sent at, seconds
 2    theta           sender's path parameter theta_k (nominal time, s)
 3    theta_dot       sender's d(theta_k)/dt over [t_k, t_k+1) (dimensionless)
 4-6  x, y, z         sender's measured position (odometry), metres
 7-9  ref_x..ref_z    sender's reference position r_k(theta_k), metres
10-12 ref_vx..ref_vz  sender's reference velocity (world frame), m/s
====  ==============  =============================================================

``comms/tx`` carries exactly one packet (``layout.data_offset = 0``). ``comms/rx`` carries a
batch: ``layout.data_offset = 1``, ``data[0]`` is the delivery time t_k in seconds (the lockstep
stamp the batch answers), then n packets of F fields; ``layout.dim`` is
``[{label: 'packet', size: n, stride: n*F}, {label: <field names>, size: F, stride: F}]``.
Times are carried as float seconds and matched after rounding to integer nanoseconds.
"""

from __future__ import annotations

FIELDS = ('sender_index', 'sent_time_s', 'theta', 'theta_dot', 'x', 'y', 'z',
          'ref_x', 'ref_y', 'ref_z', 'ref_vx', 'ref_vy', 'ref_vz')
F = len(FIELDS)
SENDER, SENT_TIME, THETA, THETA_DOT = 0, 1, 2, 3
POS = slice(4, 7)
REF_POS = slice(7, 10)
REF_VEL = slice(10, 13)
FIELD_LABEL = ','.join(FIELDS)


def seconds_to_ns(t: float) -> int:
    """A time in float seconds as integer nanoseconds (exact for lockstep stamps)."""
    return int(round(t * 1e9))


def ns_to_seconds(t_ns: int) -> float:
    return t_ns * 1e-9


def pack(sender: int, sent_time_ns: int, theta: float, theta_dot: float, position,
         ref_position, ref_velocity) -> list[float]:
    """One packet as a list of F floats (the order of :data:`FIELDS`)."""
    return [float(sender), ns_to_seconds(sent_time_ns), float(theta), float(theta_dot),
            float(position[0]), float(position[1]), float(position[2]),
            float(ref_position[0]), float(ref_position[1]), float(ref_position[2]),
            float(ref_velocity[0]), float(ref_velocity[1]), float(ref_velocity[2])]


def split_batch(data, n_fields: int = F) -> list[list[float]]:
    """Split a flat list of packets into packets; a trailing partial packet is an error."""
    if len(data) % n_fields:
        raise ValueError(f'batch of {len(data)} values is not a multiple of {n_fields} fields')
    return [list(data[i:i + n_fields]) for i in range(0, len(data), n_fields)]
