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

from collections.abc import Iterable, Sequence

from auv_common.errors import InputError
from auv_common.stamps import ns_to_seconds, seconds_to_ns

FIELDS = ('sender_index', 'sent_time_s', 'theta', 'theta_dot', 'x', 'y', 'z',
          'ref_x', 'ref_y', 'ref_z', 'ref_vx', 'ref_vy', 'ref_vz')
F = len(FIELDS)
SENDER, SENT_TIME, THETA, THETA_DOT = 0, 1, 2, 3
POS = slice(4, 7)
REF_POS = slice(7, 10)
REF_VEL = slice(10, 13)
FIELD_LABEL = ','.join(FIELDS)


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


Dims = list[tuple[str, int, int]]


def _dims(n: int) -> Dims:
    return [('packet', n, n * F), (FIELD_LABEL, F, F)]


def tx_payload(packet: Sequence[float]) -> tuple[list[float], Dims, int]:
    """(data, layout dims, data_offset) of a ``comms/tx`` message: one packet at offset 0."""
    return [float(x) for x in packet], _dims(1), 0


def parse_tx(offset: int, data: Sequence[float]) -> list[float]:
    if offset != 0 or len(data) != F:
        raise InputError(f'a tx message holds one packet of {F} fields at offset 0 '
                         f'(got {len(data)} values at offset {offset})')
    return list(data)


def rx_payload(t_ns: int, batch: Iterable[Sequence[float]]) -> tuple[list[float], Dims, int]:
    """(data, dims, data_offset) of a ``comms/rx`` batch: delivery time [s], then packets."""
    packets = list(batch)
    data = [ns_to_seconds(t_ns)]
    for p in packets:
        data.extend(float(x) for x in p)
    return data, _dims(len(packets)), 1


def parse_rx(offset: int, data: Sequence[float]) -> tuple[int, list[list[float]]]:
    """(delivery stamp [ns], packets) of a ``comms/rx`` batch."""
    if offset != 1 or not data or (len(data) - 1) % F:
        raise InputError(f'an rx message holds data[0] = delivery time then packets of {F} '
                         f'fields (got {len(data)} values at offset {offset})')
    return seconds_to_ns(data[0]), split_batch(data[1:])
