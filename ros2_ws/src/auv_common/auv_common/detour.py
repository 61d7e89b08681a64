"""The path-change packet: a detour of via points replacing the stretch between two thetas.

A :class:`Detour` says that a path leaves its old course at its point at ``theta_from``,
passes a few via points (offsets from that point, so one packet moves every translate of
the sender's path the same way) at their nominal times, and rejoins the old path at its point
at ``theta_to``, reached at ``rejoin``. :func:`encode_detour` and :func:`decode_detour` are the
25-byte body of the path-change packet (kind 2 of :data:`auv_common.comms.KINDS`);
:func:`apply_detour` splices a detour into a path with theta continuous. Every vehicle, the
sender included, applies the decoded detour, so all fly the same bytes. Pure: struct and
numpy only.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from auv_common.errors import InputError


def path_arrays(points: ArrayLike, times: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """A path's (N, 3) points [m] and (N,) nominal times [s] as float arrays; ValueError
    unless N >= 2, every number is finite and the times strictly increase."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    t = np.asarray(times, dtype=float).reshape(-1)
    if len(p) < 2 or t.shape != (len(p),):
        raise ValueError(f'path: points (N>=2, 3) and times (N,) (got {p.shape}, {t.shape})')
    if not (np.isfinite(p).all() and np.isfinite(t).all()) or np.any(np.diff(t) <= 0):
        raise ValueError('path: points and times must be finite, times strictly increasing')
    return p, t


#: Layout version of the path-change packet (the high nibble of its first byte).
DETOUR_VERSION = 1
#: Via points one packet holds.
VIA_SLOTS = 2
#: The packet body after the comms kind byte, little endian, 25 bytes: version << 4 | seq
#: (u8); theta_from [cs] (u32); theta_to - theta_from [cs] (u16); rejoin - theta_from [cs]
#: (u16); then per via slot dx, dy, dz from the path's point at theta_from [dm] (3 x i16) and
#: its nominal time - theta_from [cs] (u16; 0: the slot is unused).
DETOUR = struct.Struct('<BIHH' + '3hH' * VIA_SLOTS)
CS, DM = 100.0, 10.0          # centiseconds and decimetres per second and metre
_U16, _I16, _U32 = 65535, 32767, 2 ** 32 - 1


@dataclass(frozen=True, eq=False)
class Detour:
    """A path change: via points that replace the stretch between two nominal times.

    The new path leaves the old one at its point at ``theta_from``, passes ``anchor +
    offsets[k]`` at ``via_times[k]`` and rejoins the old path at its point at ``theta_to``,
    reached at ``rejoin``; what followed ``theta_to`` follows ``rejoin`` (every later time
    shifted by :attr:`extra`). The offsets are from the path's own point at ``theta_from``,
    so one packet moves every path that is a translate of the sender's the same way.

    Attributes
    ----------
    seq : int
        The detour's number, mod 16: a receiver applies the one after the last it applied.
    theta_from, theta_to : float
        The replaced stretch of the old path [s], ``theta_from < theta_to``.
    rejoin : float
        Nominal time at which the new path reaches the old path's point at ``theta_to`` [s].
    offsets : (K, 3) ndarray
        Via points from the old path's point at ``theta_from`` [m], K <= :data:`VIA_SLOTS`.
    via_times : (K,) ndarray
        Their nominal times [s], strictly between ``theta_from`` and ``rejoin``, increasing.
    version : int
        The layout version.

    Raises
    ------
    InputError
        On any of these broken.
    """

    seq: int
    theta_from: float
    theta_to: float
    rejoin: float
    offsets: np.ndarray
    via_times: np.ndarray
    version: int = DETOUR_VERSION

    def __post_init__(self) -> None:
        off = np.array(self.offsets, dtype=float).reshape(-1, 3)
        vt = np.array(self.via_times, dtype=float).reshape(-1)
        if not (isinstance(self.seq, int) and 0 <= self.seq <= 15):
            raise InputError(f'detour seq: must be an integer in [0, 15] (got {self.seq!r})')
        if vt.shape != (len(off),) or len(off) > VIA_SLOTS:
            raise InputError(f'detour: at most {VIA_SLOTS} via points, one time each (got '
                             f'{off.shape}, {vt.shape})')
        ts = np.concatenate([[self.theta_from], vt, [self.rejoin]])
        if not (np.isfinite(ts).all() and np.isfinite(off).all()
                and math.isfinite(self.theta_to)):
            raise InputError('detour: times and offsets must be finite')
        if not (self.theta_from < self.theta_to and np.all(np.diff(ts) > 0)):
            raise InputError(f'detour: needs theta_from < theta_to and theta_from < via times '
                             f'< rejoin, increasing (got {self.theta_from!r}, '
                             f'{self.theta_to!r}, {vt.tolist()}, {self.rejoin!r})')
        off.setflags(write=False)
        vt.setflags(write=False)
        object.__setattr__(self, 'offsets', off)
        object.__setattr__(self, 'via_times', vt)
        for name in ('theta_from', 'theta_to', 'rejoin'):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def extra(self) -> float:
        """How much later the rest of the path is flown [s] (negative: earlier)."""
        return self.rejoin - self.theta_to


def encode_detour(detour: Detour) -> bytes:
    """The :data:`DETOUR` body of a detour, 25 bytes (times to 0.01 s, offsets to 0.1 m).

    Decode what is sent and apply the decoded detour on the sender too, so every vehicle
    flies the same bytes.

    Raises
    ------
    InputError
        When a value does not fit its field (theta_from beyond 4.29e7 s, a stretch or a
        detour longer than 655.35 s, an offset beyond 3276.7 m) or two times round to one.
    """
    base = round(detour.theta_from * CS)
    to = round(detour.theta_to * CS) - base
    rejoin = round(detour.rejoin * CS) - base
    vias = [(*(round(x * DM) for x in off), round(t * CS) - base)
            for off, t in zip(detour.offsets.tolist(), detour.via_times.tolist(), strict=True)]
    fields_ = [(detour.version << 4) | detour.seq, base, to, rejoin]
    for k in range(VIA_SLOTS):
        fields_ += vias[k] if k < len(vias) else [0, 0, 0, 0]
    if not (0 <= base <= _U32 and 0 < to <= _U16 and 0 < rejoin <= _U16
            and all(abs(v) <= _I16 for via in vias for v in via[:3])
            and all(0 < via[3] < rejoin for via in vias)):
        raise InputError('detour: a value does not fit the packet (theta_from in [0, 4.29e7] '
                         's, stretch and detour up to 655.35 s, offsets within 3276.7 m)')
    times = [0, *(via[3] for via in vias), rejoin]
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise InputError('detour: two times round to the same 0.01 s')
    return DETOUR.pack(*fields_)


def decode_detour(data: bytes) -> Detour:
    """The detour a :data:`DETOUR` body holds.

    Raises
    ------
    InputError
        On a body of another length, another layout version, used slots after an unused
        one, or values that make no detour.
    """
    if len(data) != DETOUR.size:
        raise InputError(f'detour: a body is {DETOUR.size} bytes (got {len(data)})')
    head, base, to, rejoin, *slots = DETOUR.unpack(bytes(data))
    version, seq = head >> 4, head & 0x0F
    if version != DETOUR_VERSION:
        raise InputError(f'detour: layout version {version} unknown (this reader: '
                         f'{DETOUR_VERSION})')
    vias = [slots[4 * k:4 * k + 4] for k in range(VIA_SLOTS)]
    used = [v[3] != 0 for v in vias]
    if any(b and not a for a, b in zip(used, used[1:], strict=False)):
        raise InputError('detour: a used via slot after an unused one')
    vias = [v for v, u in zip(vias, used, strict=True) if u]
    return Detour(seq, base / CS, (base + to) / CS, (base + rejoin) / CS,
                  np.array([v[:3] for v in vias], dtype=float).reshape(-1, 3) / DM,
                  np.array([(base + v[3]) / CS for v in vias]), version)


def apply_detour(points: ArrayLike, times: ArrayLike, detour: Detour
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Splice a detour into a path, keeping theta continuous.

    Parameters
    ----------
    points : (N, 3) array_like
        The path [m].
    times : (N,) array_like
        Its nominal times [s], strictly increasing, spanning [theta_from, theta_to].

    Returns
    -------
    points : (N', 3) ndarray
        The points before ``theta_from``, the old path's point at ``theta_from``, the via
        points, the old path's point at ``theta_to``, then the points after ``theta_to``.
    times : (N',) ndarray
        Their nominal times: unchanged before the splice, ``theta_from``, the via times,
        ``rejoin``, then the old times after ``theta_to`` plus :attr:`Detour.extra`; so the
        path is flown as before up to ``theta_from`` and, after the detour, as before delayed
        by ``extra``.

    Raises
    ------
    InputError
        When the stretch is not within the path's times.
    """
    try:
        p, t = path_arrays(points, times)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if not (t[0] <= detour.theta_from and detour.theta_to <= t[-1]):
        raise InputError(f'detour: stretch {detour.theta_from:g}..{detour.theta_to:g} s is '
                         f'not within the path ({t[0]:g}..{t[-1]:g} s)')
    ends = np.stack([np.interp([detour.theta_from, detour.theta_to], t, p[:, d])
                     for d in range(3)], axis=1)
    before, after = t < detour.theta_from, t > detour.theta_to
    new_p = np.concatenate([p[before], ends[:1], ends[0] + detour.offsets, ends[1:], p[after]])
    new_t = np.concatenate([t[before], [detour.theta_from], detour.via_times, [detour.rejoin],
                            t[after] + detour.extra])
    return new_p, new_t
