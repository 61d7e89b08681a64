"""Acoustic ranges from the packets a vehicle hears: one-way travel time to an uncertain beacon.

Every frame that crosses the acoustic channel is a range measurement. The channel delivers it
with its exact travel time (airtime of the frame plus the true distance over the water's sound
speed, at the sending step); the receiver knows the frame's airtime (its length and the
modem's bitrate), so the rest of the travel time times the sound speed it *assumes* is its
distance to the sender at the sending step, off by the sound-speed error. The sender's state
packet says where the sender believed it was at that step, and its navigation packet (kind 4:
the standard deviations of that belief per axis, only sent when navigation is not the truth)
how sure it was: together a beacon whose own uncertainty the filter must consider
(:meth:`auv_nav.ekf.Navigator.fuse_range`).

A frame without a navigation packet gives no range: a beacon of unknown uncertainty would make
the filter overconfident. Pure: no rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from auv_common.comms import airtime_s, kind_named
from auv_common.errors import InputError
from auv_common.navreadings import RANGE_FIELDS

#: The navigation packet's kind byte; its body is (sigma_x, sigma_y, sigma_z) [m], 3 x f32.
NAVIGATION = kind_named('navigation').code
#: Columns of a range row (:func:`ranges_of`).
COLUMNS = RANGE_FIELDS


def navigation_body(position_cov) -> tuple[float, float, float]:
    """The navigation packet body of a belief: the standard deviations of its position
    [m] from the (3, 3) position covariance [m^2]."""
    d = np.sqrt(np.clip(np.diag(np.asarray(position_cov, float)), 0.0, None))
    return float(d[0]), float(d[1]), float(d[2])


def range_of(travel_ns: int, frame_bytes: int, bitrate: float, sound_speed: float) -> float:
    """The distance a frame's one-way travel time gives [m]: (travel time - the frame's
    airtime) x the assumed ``sound_speed`` [m/s]; ``bitrate`` in bit/s."""
    return (travel_ns * 1e-9 - airtime_s(bitrate, frame_bytes)) * sound_speed


def ranges_of(frames: Iterable[tuple[int, int, bytes]], bitrate: float, sound_speed: float,
              decode) -> np.ndarray:
    """The ranges a step's delivered frames give.

    Parameters
    ----------
    frames : iterable of (sent_step, travel_ns, frame bytes)
        The delivered frames of neighbours (PACKET records of ``comms/rx``), travel time > 0.
    bitrate : float
        The modem's bitrate [bit/s].
    sound_speed : float
        The speed of sound the vehicle assumes [m/s].
    decode : callable
        ``auv_formation.packets.decode_frame``: bytes -> a Frame (state, packets).

    Returns
    -------
    numpy.ndarray
        (M, 8) rows of :data:`COLUMNS`, one per frame carrying a navigation packet with a
        finite, positive uncertainty; frames that cannot be decoded are left out.
    """
    rows = []
    for sent, travel, data in frames:
        if travel <= 0:
            continue
        try:
            frame = decode(data)
        except InputError:
            continue
        sigma = next((f for code, f in frame.packets if code == NAVIGATION), None)
        if sigma is None or not all(math.isfinite(s) and s > 0 for s in sigma):
            continue
        rows.append((float(sent), range_of(travel, len(data), bitrate, sound_speed),
                     *frame.state.position, *sigma))
    return np.array(rows, dtype=float).reshape(-1, len(COLUMNS))
