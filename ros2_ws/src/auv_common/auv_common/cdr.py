"""A few fields read straight from serialized messages, for nodes that hear every step.

rclpy's deserialisation builds a Python object per field; a listener that needs only the pose
of an odometry or the first point of a reference reads them from the CDR bytes in a few
microseconds. CDR (XCDR1, what ROS 2 writes): a 4-byte encapsulation header (byte 1: 1 = little
endian), then the fields in order, each aligned to its own size counted from the end of the
header; a string is a uint32 length (with its NUL) and the bytes; a sequence a uint32 count and
the elements. Layouts checked against rclpy's serializer in the tests.
"""

from __future__ import annotations

import functools
import math
import struct
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from auv_common.geometry import yaw_from_quaternion
from auv_common.navreadings import DvlReading, ImuReading
from auv_common.stamps import CdrError as CdrError  # the readers raise it, as the stamp's does

_HEADER = 4
_U32 = {True: struct.Struct('<I'), False: struct.Struct('>I')}
_TIME = {True: struct.Struct('<iI'), False: struct.Struct('>iI')}
_D1 = {True: struct.Struct('<d'), False: struct.Struct('>d')}
_D3 = {True: struct.Struct('<3d'), False: struct.Struct('>3d')}
_D7 = {True: struct.Struct('<7d'), False: struct.Struct('>7d')}
_D21 = {True: struct.Struct('<21d'), False: struct.Struct('>21d')}


class _Reader:
    __slots__ = ('data', 'at', 'le')

    def __init__(self, data: bytes):
        if len(data) < _HEADER + 8:
            raise CdrError(f'{len(data)} bytes is too short for a message')
        self.data, self.at, self.le = data, _HEADER, data[1] == 1

    def align(self, n: int) -> None:
        self.at += -(self.at - _HEADER) % n

    def u32(self) -> int:
        self.align(4)
        try:
            (v,) = _U32[self.le].unpack_from(self.data, self.at)
        except struct.error:
            raise CdrError('the message ends inside a length') from None
        self.at += 4
        return v

    def time_ns(self) -> int:
        self.align(4)
        try:
            sec, nsec = _TIME[self.le].unpack_from(self.data, self.at)
        except struct.error:
            raise CdrError('the message ends inside a time') from None
        self.at += 8
        return sec * 1_000_000_000 + nsec

    def skip_string(self) -> None:
        n = self.u32()
        self.at += n
        if self.at > len(self.data):
            raise CdrError('a string runs past the end')

    def string(self) -> str:
        n = self.u32()
        end = self.at + n
        if n == 0 or end > len(self.data):
            raise CdrError('a string runs past the end')
        text = self.data[self.at:end - 1].decode('utf-8', 'replace')   # without its NUL
        self.at = end
        return text

    def u8(self) -> int:
        if self.at >= len(self.data):
            raise CdrError('the message ends inside its fields')
        self.at += 1
        return self.data[self.at - 1]

    def octets(self) -> bytes:
        n = self.u32()
        end = self.at + n
        if end > len(self.data):
            raise CdrError('a sequence of bytes runs past the end')
        out = self.data[self.at:end]
        self.at = end
        return out

    def doubles(self, s: dict[bool, struct.Struct]) -> tuple[float, ...]:
        self.align(8)
        try:
            v = s[self.le].unpack_from(self.data, self.at)
        except struct.error:
            raise CdrError('the message ends inside its numbers') from None
        self.at += s[self.le].size
        return v


class Cloud(NamedTuple):
    """A sensor_msgs/PointCloud2 read from its CDR bytes (:func:`cloud`)."""

    t_ns: int
    frame_id: str
    height: int
    width: int
    fields: tuple[tuple[str, int, int, int], ...]     # name, offset, datatype, count
    is_bigendian: bool
    point_step: int
    row_step: int
    data: bytes
    is_dense: bool


def cloud(data: bytes) -> Cloud:
    """Every field of a serialized sensor_msgs/PointCloud2 (either byte order); CdrError when
    the bytes end early or a length runs past them."""
    r = _Reader(data)
    t_ns = r.time_ns()
    frame = r.string()
    height, width, n = r.u32(), r.u32(), r.u32()
    if n > len(data):
        raise CdrError(f'{n} fields in {len(data)} bytes')
    fields = []
    for _ in range(n):
        name = r.string()
        offset = r.u32()
        fields.append((name, offset, r.u8(), r.u32()))
    big = bool(r.u8())
    point_step, row_step = r.u32(), r.u32()
    payload = r.octets()
    return Cloud(t_ns, frame, height, width, tuple(fields), big, point_step, row_step, payload,
                 bool(r.u8()))


def odometry_pose(data: bytes) -> tuple[int, tuple[float, float, float, float]]:
    """(stamp [ns], (x, y, z, yaw)) of a serialized nav_msgs/Odometry."""
    r = _Reader(data)
    t = r.time_ns()
    r.skip_string()                      # header.frame_id
    r.skip_string()                      # child_frame_id
    x, y, z, qx, qy, qz, qw = r.doubles(_D7)
    return t, (x, y, z, yaw_from_quaternion(qx, qy, qz, qw))


Vec4 = tuple[float, float, float, float]


def _belief(r: _Reader) -> tuple[int, Vec4, tuple[float, ...]]:
    # an Odometry's stamp, pose and position covariance, the reader left at the rest of the
    # pose covariance
    t = r.time_ns()
    r.skip_string()
    r.skip_string()
    x, y, z, qx, qy, qz, qw = r.doubles(_D7)
    c = r.doubles(_D21)                  # the 6 x 6 pose covariance's first three rows
    return t, (x, y, z, yaw_from_quaternion(qx, qy, qz, qw)), (c[0], c[1], c[2], c[7], c[8],
                                                               c[14])


def odometry_belief(data: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...]]:
    """(stamp [ns], (x, y, z, yaw), the position covariance's upper triangle (xx, xy, xz, yy,
    yz, zz) [m^2]) of a serialized nav_msgs/Odometry: what a navigation filter believes."""
    return _belief(_Reader(data))


def odometry_belief_yaw(data: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...],
                                               float]:
    """:func:`odometry_belief`'s stamp, pose and position covariance, and the yaw's variance
    (the pose covariance's last entry) [rad^2]."""
    r = _Reader(data)
    t, eta, cov = _belief(r)
    r.at += 14 * 8                       # the pose covariance up to its last entry
    (yaw_var,) = r.doubles(_D1)
    return t, eta, cov, yaw_var


def odometry_estimate(data: bytes) -> tuple[int, Vec4, tuple[float, ...], Vec4]:
    """(stamp [ns], (x, y, z, yaw), the position covariance's upper triangle as
    :func:`odometry_belief` gives it, nu = [u, v, w, r]) of a serialized nav_msgs/Odometry."""
    r = _Reader(data)
    t, eta, cov = _belief(r)
    r.at += 15 * 8                       # the rest of the pose covariance
    u, v, w, _, _, yaw_rate = r.doubles(_D6)
    return t, eta, cov, (u, v, w, yaw_rate)


def diagnostics(data: bytes) -> tuple[int, dict[str, dict[str, str]]]:
    """(stamp [ns], status name -> {key: value}) of a serialized diagnostic_msgs/
    DiagnosticArray: what :func:`auv_common.convert.diagnostics_of` gives of the message,
    without an object per key and value (a fleet's ``/comms/stats`` holds thousands)."""
    r = _Reader(data)
    t = r.time_ns()
    r.skip_string()                      # header.frame_id
    out: dict[str, dict[str, str]] = {}
    for _ in range(r.u32()):
        r.at += 1                        # level (a byte)
        name = r.string()
        r.skip_string()                  # message
        r.skip_string()                  # hardware_id
        values = {}
        for _ in range(r.u32()):
            key = r.string()
            values[key] = r.string()
        out[name] = values
    return t, out


def odometry_state(data: bytes) -> tuple[int, Vec4, Vec4]:
    """(stamp [ns], eta = [x, y, z, psi], nu = [u, v, w, r]) of a serialized
    nav_msgs/Odometry: what :func:`auv_common.convert.odometry_of` gives of the message."""
    r = _Reader(data)
    t = r.time_ns()
    r.skip_string()
    r.skip_string()
    x, y, z, qx, qy, qz, qw = r.doubles(_D7)
    r.at += 36 * 8                       # pose covariance
    u, v, w, _, _, yaw_rate = r.doubles(_D6)
    return t, (x, y, z, yaw_from_quaternion(qx, qy, qz, qw)), (u, v, w, yaw_rate)


def wrench(data: bytes) -> tuple[int, Vec4]:
    """(stamp [ns], tau = [X, Y, Z, N]) of a serialized geometry_msgs/WrenchStamped."""
    r = _Reader(data)
    t = r.time_ns()
    r.skip_string()
    fx, fy, fz, _, _, nz = r.doubles(_D6)
    return t, (fx, fy, fz, nz)


def reference_full(data: bytes) -> tuple[int, int, Vec4, Vec4, Vec4] | None:
    """(stamp, theta [ns], pose [x, y, z, yaw], velocity, acceleration [x, y, z, yaw rate]) of
    the first point of a serialized MultiDOFJointTrajectory, missing rates zero, as
    :func:`auv_common.convert.reference_of` reads it; None without a point and transform."""
    r = _Reader(data)
    t = r.time_ns()
    r.skip_string()
    for _ in range(r.u32()):
        r.skip_string()
    if r.u32() == 0:
        return None
    n = r.u32()
    if n == 0:
        return None
    x, y, z, qx, qy, qz, qw = r.doubles(_D7)
    for _ in range(n - 1):
        r.doubles(_D7)
    rates = []
    for _ in range(2):
        m = r.u32()
        first = r.doubles(_D6) if m else (0.0,) * 6
        for _ in range(m - 1):
            r.doubles(_D6)
        rates.append((first[0], first[1], first[2], first[5]))
    return (t, r.time_ns(), (x, y, z, yaw_from_quaternion(qx, qy, qz, qw)), rates[0],
            rates[1])


def odometry_frames_pose(data: bytes) -> tuple[int, int, bytes, bytes, tuple[float, ...]]:
    """(sec, nanosec, frame_id, child_frame_id, (x, y, z, qx, qy, qz, qw)) of a serialized
    nav_msgs/Odometry; the frame names as their bytes (without the NUL)."""
    r = _Reader(data)
    r.align(4)
    sec, nsec = _TIME[r.le].unpack_from(data, r.at)
    r.at += 8
    names = []
    for _ in range(2):
        n = r.u32()
        if n == 0 or r.at + n > len(data):
            raise CdrError('a frame name runs past the end')
        names.append(bytes(data[r.at:r.at + n - 1]))
        r.at += n
    return sec, nsec, names[0], names[1], r.doubles(_D7)


def transform_stamped_message(sec: int, nsec: int, parent: bytes, child: bytes,
                              pose: tuple[float, ...]) -> bytes:
    """A serialized tf2_msgs/TFMessage holding one TransformStamped (little endian)."""
    return transforms_message(sec, nsec, [(parent, child, pose)])


def transforms_message(sec: int, nsec: int,
                       transforms: Sequence[tuple[bytes, bytes, Sequence[float]]]) -> bytes:
    """A serialized tf2_msgs/TFMessage (little endian) of ``transforms``, each (parent, child,
    (x, y, z, qx, qy, qz, qw)), all stamped (sec, nsec)."""
    out = bytearray(b'\x00\x01\x00\x00')
    out += struct.pack('<I', len(transforms))
    for parent, child, pose in transforms:
        out += b'\x00' * (-(len(out) - _HEADER) % 4)
        out += struct.pack('<iI', sec, nsec)
        for name in (parent, child):
            out += b'\x00' * (-(len(out) - _HEADER) % 4)
            out += struct.pack('<I', len(name) + 1) + name + b'\x00'
        out += b'\x00' * (-(len(out) - _HEADER) % 8)
        out += struct.pack('<7d', *pose)
    return bytes(out)


def reference_point(data: bytes) -> tuple[int, int, tuple[float, float, float]] | None:
    """(stamp [ns], theta = time_from_start [ns], position) of the first point of a serialized
    trajectory_msgs/MultiDOFJointTrajectory, or None if it has no point or no transform."""
    r = _Reader(data)
    t = r.time_ns()
    r.skip_string()                      # header.frame_id
    for _ in range(r.u32()):             # joint_names
        r.skip_string()
    if r.u32() == 0:                     # points
        return None
    n = r.u32()                          # points[0].transforms
    if n == 0:
        return None
    x, y, z, *_ = r.doubles(_D7)         # translation, rotation
    for _ in range(n - 1):
        r.doubles(_D7)
    for _ in range(2):                   # velocities, accelerations: Twists of 6 doubles
        for _ in range(r.u32()):
            r.doubles(_D6)
    return t, r.time_ns(), (x, y, z)


_D6 = {True: struct.Struct('<6d'), False: struct.Struct('>6d')}


# ------------------------------------------------------------------------------ writers
#
# The messages a node publishes every step, written as CDR bytes (``Publisher.publish`` takes
# bytes as they are). Filling a message object and letting rclpy serialise it took half of a
# simulator's CPU (py-spy, on the rich mission); these write each from a template made once
# (the constant frames and zero covariances) by packing the step's numbers into it. Little
# endian, as rclpy writes on this machine; the tests check every writer against rclpy's
# serialiser.

_LE_TIME = struct.Struct('<iI')
#: Alignment of a struct format's first field.
_SIZES = {'d': 8, 'f': 4, 'i': 4, 'I': 4}


class _Template:
    """Builds a message's bytes once, remembering where the variable parts go."""

    def __init__(self) -> None:
        self.buf = bytearray(b'\x00\x01\x00\x00')       # CDR little endian, no options

    def align(self, n: int) -> None:
        self.buf += b'\x00' * (-(len(self.buf) - _HEADER) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack('<I', v)

    def time(self) -> int:
        self.align(4)
        at = len(self.buf)
        self.buf += bytes(8)
        return at

    def string(self, s: str) -> None:
        b = s.encode() + b'\x00'
        self.u32(len(b))
        self.buf += b

    def doubles(self, n: int) -> int:
        self.align(8)
        at = len(self.buf)
        self.buf += bytes(8 * n)
        return at

    # written as they come, for messages built whole each time

    def u8(self, v: int) -> None:
        self.buf.append(v)

    def pack(self, s: struct.Struct, *values) -> None:
        """``values`` by ``s`` (little endian, one kind of field), aligned to its first."""
        self.align(_SIZES[s.format[-1]])
        self.buf += s.pack(*values)

    def stamp(self, t_ns: int) -> None:
        self.align(4)
        self.buf += _LE_TIME.pack(*divmod(int(t_ns), 1_000_000_000))

    def octets(self, data: bytes) -> None:
        """A sequence<uint8>: its length, then its bytes."""
        self.u32(len(data))
        self.buf += data


def _stamp(buf: bytearray, at: int, t_ns: int) -> None:
    _LE_TIME.pack_into(buf, at, *divmod(int(t_ns), 1_000_000_000))


class OdometryWriter:
    """nav_msgs/Odometry: pose eta = [x, y, z, psi] (yaw quaternion), twist nu = [u, v, w, r]
    (angular x, y zero); the covariances given, else zero."""

    _POSE = struct.Struct('<7d')
    _TWIST = struct.Struct('<6d')

    _COV = struct.Struct('<36d')

    def __init__(self, frame_id: str, child_frame_id: str) -> None:
        t = _Template()
        self._stamp = t.time()
        t.string(frame_id)
        t.string(child_frame_id)
        self._pose = t.doubles(7)
        self._pose_cov = t.doubles(36)
        self._twist = t.doubles(6)
        self._twist_cov = t.doubles(36)
        self._template = bytes(t.buf)

    def __call__(self, t_ns: int, eta, nu, pose_cov=None, twist_cov=None) -> bytes:
        """Serialize one odometry message.

        Parameters
        ----------
        t_ns : int
            Header stamp [ns].
        eta : sequence of 4 float
            Pose [x, y, z, psi] in m and rad; written as position and a yaw-only quaternion.
        nu : sequence of 4 float
            Body velocities [u, v, w] in m/s and yaw rate r in rad/s.
        pose_cov, twist_cov : sequence of 36 float, optional
            The 6 x 6 row-major covariances of the pose [x y z roll pitch yaw] and of the
            twist (None: zero, as while the odometry is the truth).

        Returns
        -------
        bytes
            The CDR message, ready for ``Publisher.publish``.
        """
        buf = bytearray(self._template)
        _stamp(buf, self._stamp, t_ns)
        half = 0.5 * float(eta[3])
        self._POSE.pack_into(buf, self._pose, float(eta[0]), float(eta[1]), float(eta[2]),
                             0.0, 0.0, math.sin(half), math.cos(half))
        self._TWIST.pack_into(buf, self._twist, float(nu[0]), float(nu[1]), float(nu[2]),
                              0.0, 0.0, float(nu[3]))
        if pose_cov is not None:
            self._COV.pack_into(buf, self._pose_cov, *map(float, pose_cov))
        if twist_cov is not None:
            self._COV.pack_into(buf, self._twist_cov, *map(float, twist_cov))
        return bytes(buf)


class WrenchWriter:
    """geometry_msgs/WrenchStamped: tau = [X, Y, Z, N] (roll and pitch moments zero)."""

    _WRENCH = struct.Struct('<6d')

    def __init__(self, frame_id: str) -> None:
        t = _Template()
        self._stamp = t.time()
        t.string(frame_id)
        self._wrench = t.doubles(6)
        self._template = bytes(t.buf)

    def __call__(self, t_ns: int, tau) -> bytes:
        """Serialize one wrench stamped at ``t_ns`` [ns]; returns the CDR message bytes.

        ``tau`` = [X, Y, Z, N]: the forces X, Y, Z [N] and the yaw moment N [N m].
        """
        buf = bytearray(self._template)
        _stamp(buf, self._stamp, t_ns)
        self._WRENCH.pack_into(buf, self._wrench, float(tau[0]), float(tau[1]), float(tau[2]),
                               0.0, 0.0, float(tau[3]))
        return bytes(buf)


class JointStateWriter:
    """sensor_msgs/JointState with fixed names and one position, velocity and effort each."""

    def __init__(self, names, frame_id: str = '') -> None:
        names = list(names)
        n = len(names)
        t = _Template()
        self._stamp = t.time()
        t.string(frame_id)
        t.u32(n)
        for name in names:
            t.string(name)
        self._rows = []
        for _ in range(3):
            t.u32(n)
            self._rows.append(t.doubles(n))
        self._n = n
        self._row = struct.Struct(f'<{n}d')
        self._template = bytes(t.buf)

    def __call__(self, t_ns: int, position, velocity, effort) -> bytes:
        """Serialize one joint state stamped at ``t_ns`` [ns].

        ``position``, ``velocity`` and ``effort`` each hold one float per joint name, in the order
        the names were given; returns the CDR message bytes.
        """
        buf = bytearray(self._template)
        _stamp(buf, self._stamp, t_ns)
        for at, values in zip(self._rows, (position, velocity, effort), strict=True):
            self._row.pack_into(buf, at, *(float(v) for v in values))
        return bytes(buf)


class ReferenceWriter:
    """trajectory_msgs/MultiDOFJointTrajectory with one joint and one point: ``transforms[0]``
    the pose (yaw quaternion), ``velocities[0]`` and ``accelerations[0]`` linear rates with
    ``angular.z`` the yaw rate, ``time_from_start`` theta (may be negative)."""

    _TRANSFORM = struct.Struct('<7d')
    _TWIST = struct.Struct('<6d')

    def __init__(self, frame_id: str, joint: str) -> None:
        t = _Template()
        self._stamp = t.time()
        t.string(frame_id)
        t.u32(1)
        t.string(joint)
        t.u32(1)                                    # one point
        t.u32(1)
        self._transform = t.doubles(7)
        t.u32(1)
        self._velocity = t.doubles(6)
        t.u32(1)
        self._acceleration = t.doubles(6)
        self._theta = t.time()
        self._template = bytes(t.buf)

    def __call__(self, t_ns: int, pose, velocity, acceleration, theta_ns: int) -> bytes:
        """Serialize one reference point.

        Parameters
        ----------
        t_ns : int
            Header stamp [ns].
        pose : sequence of 4 float
            [x, y, z, yaw] in m and rad (the yaw as a quaternion).
        velocity, acceleration : sequence of 4 float
            Linear rates [x, y, z] (m/s, m/s^2) and the yaw rate (rad/s, rad/s^2) as ``angular.z``.
        theta_ns : int
            Path parameter theta [ns], written as ``time_from_start``; may be negative.

        Returns
        -------
        bytes
            The CDR message bytes.
        """
        buf = bytearray(self._template)
        _stamp(buf, self._stamp, t_ns)
        half = 0.5 * float(pose[3])
        self._TRANSFORM.pack_into(buf, self._transform, float(pose[0]), float(pose[1]),
                                  float(pose[2]), 0.0, 0.0, math.sin(half), math.cos(half))
        for at, v in ((self._velocity, velocity), (self._acceleration, acceleration)):
            self._TWIST.pack_into(buf, at, float(v[0]), float(v[1]), float(v[2]), 0.0, 0.0,
                                  float(v[3]))
        _stamp(buf, self._theta, theta_ns)
        return bytes(buf)


# ---------------------------------------------------------------- clouds and markers

#: sensor_msgs/PointField datatypes.
_FLOAT32, _FLOAT64 = 7, 8
_I32x3 = struct.Struct('<3i')
_F4 = struct.Struct('<4f')


def cloud_bytes(t_ns: int, frame: str, rows, names: Sequence[str], *,
                double: bool = False) -> bytes:
    """sensor_msgs/PointCloud2 of (N, F) ``rows`` with fields ``names``, one row a point:
    float32 fields (``double``: float64), little endian, dense, stamped ``t_ns`` [ns] in
    ``frame``; the bytes rclpy serializes such a cloud to (padding zero)."""
    size, kind, dtype = (8, _FLOAT64, '<f8') if double else (4, _FLOAT32, '<f4')
    rows = np.asarray(rows).reshape(-1, len(names))
    w = _Template()
    w.stamp(t_ns)
    w.string(frame)
    w.u32(1)                                    # height
    w.u32(len(rows))                            # width
    w.buf += _cloud_fields(tuple(names), size, kind)
    w.u32(size * len(names))                    # point_step
    w.u32(size * len(names) * len(rows))        # row_step
    w.octets(rows.astype(dtype).tobytes())
    w.u8(1)                                     # is_dense
    return bytes(w.buf)


def cloud_points(data: bytes, names: Sequence[str], *, double: bool = False
                 ) -> tuple[int, str, int, bytes] | None:
    """The stamp [ns], frame, width and point bytes of a serialized PointCloud2 laid out as
    :func:`cloud_bytes` writes ``names`` (little endian, float32 or ``double`` float64
    fields in order, one row of points); None for any other layout, which :func:`cloud`
    reads field by field. Comparing the fields' bytes whole costs a tenth of reading them.
    CdrError when the bytes end early or a length runs past them."""
    r = _Reader(data)
    if not r.le:
        return None
    t_ns = r.time_ns()
    frame = r.string()
    height, width = r.u32(), r.u32()
    size, kind = (8, _FLOAT64) if double else (4, _FLOAT32)
    block = _cloud_fields(tuple(names), size, kind)
    if height != 1 or data[r.at:r.at + len(block)] != block:
        return None
    r.at += len(block)
    point_step, row_step = r.u32(), r.u32()
    points = r.octets()
    if point_step != size * len(names) or row_step != point_step * width \
            or len(points) != row_step:
        return None
    return t_ns, frame, width, points


@functools.lru_cache(maxsize=32)
def _cloud_fields(names: tuple[str, ...], size: int, kind: int) -> bytes:
    """A cloud's fields and is_bigendian (false). The block starts 4-aligned (after the
    width), so its padding, and so its bytes, are the same in every cloud of these fields."""
    w = _Template()
    w.u32(len(names))
    for i, name in enumerate(names):
        w.string(name)
        w.u32(size * i)                         # offset
        w.u8(kind)
        w.u32(1)                                # count
    w.u8(0)                                     # is_bigendian
    return bytes(w.buf[_HEADER:])


class PlainMarker(NamedTuple):
    """A visualization_msgs/Marker without points, colours, texture or mesh: what a sphere,
    a cube or a DELETEALL needs. Lengths in metres, colour components in [0, 1]."""

    ns: str = ''
    id: int = 0
    type: int = 0
    action: int = 0
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)   # x, y, z, w
    scale: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    text: str = ''


def _marker_empty_middle() -> bytes:
    """A plain marker's fields from its lifetime (0) to its uv_coordinates (none), every one
    empty. The block starts 4-aligned (after the colour), so its bytes never change."""
    w = _Template()
    w.stamp(0)                                  # lifetime
    w.u8(0)                                     # frame_locked
    w.u32(0)                                    # points
    w.u32(0)                                    # colors
    w.string('')                                # texture_resource
    w.stamp(0)                                  # texture: header, format, data
    w.string('')
    w.string('')
    w.u32(0)
    w.u32(0)                                    # uv_coordinates
    return bytes(w.buf[_HEADER:])


_MARKER_EMPTY_MIDDLE = _marker_empty_middle()


def marker_array_bytes(t_ns: int, frame: str, markers: Sequence[PlainMarker]) -> bytes:
    """visualization_msgs/MarkerArray of ``markers``, each stamped ``t_ns`` [ns] in ``frame``,
    lifetime 0 (forever), not frame-locked: the bytes rclpy serializes the same markers to."""
    w = _Template()
    w.u32(len(markers))
    for m in markers:
        w.stamp(t_ns)
        w.string(frame)
        w.string(m.ns)
        w.pack(_I32x3, m.id, m.type, m.action)
        w.pack(_D7[True], *m.position, *m.orientation)
        w.pack(_D3[True], *m.scale)
        w.pack(_F4, *m.rgba)
        w.buf += _MARKER_EMPTY_MIDDLE
        w.string(m.text)
        w.string('')                            # mesh_resource
        w.string('')                            # mesh_file: filename, data
        w.u32(0)
        w.u8(0)                                 # mesh_use_embedded_materials
    return bytes(w.buf)


def clock_bytes(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock at ``t_ns``."""
    return b'\x00\x01\x00\x00' + _LE_TIME.pack(*divmod(int(t_ns), 1_000_000_000))


# ---------------------------------------------------------------- navigation sensors

#: Doubles after the header of each navigation message: sensor_msgs/Imu (orientation 4,
#: its covariance 9, angular velocity 3 and 9, linear acceleration 3 and 9),
#: geometry_msgs/TwistWithCovarianceStamped (twist 6, covariance 36) and
#: PoseWithCovarianceStamped (pose 7, covariance 36).
IMU_DOUBLES, TWIST_COV_DOUBLES, POSE_COV_DOUBLES = 37, 42, 43
#: A covariance entry's "not measured" (REP 145's convention for a quantity a sensor lacks).
NOT_MEASURED = -1.0
#: The variance written for what a 4-DOF vehicle holds at zero (roll, pitch, their rates).
SMALL_VARIANCE = 1e-6


class StampedDoublesWriter:
    """A stamped message whose body is ``n`` float64 fields after its header (the layouts of
    :data:`IMU_DOUBLES`, :data:`TWIST_COV_DOUBLES`, :data:`POSE_COV_DOUBLES`)."""

    def __init__(self, frame_id: str, n: int) -> None:
        t = _Template()
        self._stamp = t.time()
        t.string(frame_id)
        self._body = t.doubles(n)
        self._struct = struct.Struct(f'<{n}d')
        self._template = bytes(t.buf)

    def __call__(self, t_ns: int, values) -> bytes:
        """The CDR bytes stamped ``t_ns`` [ns] with the ``n`` ``values`` as the body."""
        buf = bytearray(self._template)
        _stamp(buf, self._stamp, t_ns)
        self._struct.pack_into(buf, self._body, *values)
        return bytes(buf)


_STAMPED = {n: {True: struct.Struct(f'<{n}d'), False: struct.Struct(f'>{n}d')}
            for n in (IMU_DOUBLES, TWIST_COV_DOUBLES, POSE_COV_DOUBLES)}


def stamped_doubles(data: bytes, n: int) -> tuple[int, str, tuple[float, ...]]:
    """(stamp [ns], frame_id, the ``n`` doubles of the body) of a serialized stamped message
    whose body is ``n`` float64 fields (see :class:`StampedDoublesWriter`)."""
    r = _Reader(data)
    t = r.time_ns()
    frame = r.string()
    return t, frame, r.doubles(_STAMPED[n])


def imu_values(r) -> list[float]:
    """The body of sensor_msgs/Imu for an :class:`auv_common.navreadings.ImuReading`: the
    AHRS yaw as a quaternion (roll, pitch 0), yaw rate about z, body acceleration, and their
    variances on the covariance diagonals (roll, pitch and their rates: SMALL_VARIANCE)."""
    half = 0.5 * float(r.yaw)
    s = SMALL_VARIANCE
    ax, ay, az = (float(v) for v in r.accel)
    vx, vy, vz = (float(v) for v in r.accel_var)
    return [0.0, 0.0, math.sin(half), math.cos(half),
            s, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, float(r.yaw_var),
            0.0, 0.0, float(r.rate),
            s, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, float(r.rate_var),
            ax, ay, az,
            vx, 0.0, 0.0, 0.0, vy, 0.0, 0.0, 0.0, vz]


def _diagonal(n: int, values) -> list[float]:
    out = [0.0] * (n * n)
    for i, v in enumerate(values):
        out[(n + 1) * i] = float(v)
    return out


def dvl_values(r) -> list[float]:
    """The body of geometry_msgs/TwistWithCovarianceStamped for a
    :class:`auv_common.navreadings.DvlReading`: body velocity; ``angular.x`` 1 for bottom
    lock, 0 for water-track (the status field); variances on the linear diagonal, the angular
    part not measured."""
    vx, vy, vz = (float(v) for v in r.velocity)
    return [vx, vy, vz, 1.0 if r.bottom_lock else 0.0, 0.0, 0.0,
            *_diagonal(6, (*r.variance, NOT_MEASURED, NOT_MEASURED, NOT_MEASURED))]


def pose_values(position, variance) -> list[float]:
    """The body of geometry_msgs/PoseWithCovarianceStamped for a position [m] with per-axis
    ``variance`` [m^2] (NOT_MEASURED where an axis is not measured); orientation identity,
    not measured."""
    x, y, z = (float(v) for v in position)
    return [x, y, z, 0.0, 0.0, 0.0, 1.0,
            *_diagonal(6, (*variance, NOT_MEASURED, NOT_MEASURED, NOT_MEASURED))]


def imu_reading(data: bytes) -> ImuReading:
    """The :class:`auv_common.navreadings.ImuReading` of a serialized sensor_msgs/Imu: AHRS
    yaw, yaw rate, body acceleration and the variances on their covariance diagonals."""
    t, _, v = stamped_doubles(data, IMU_DOUBLES)
    return ImuReading(t, yaw_from_quaternion(*v[0:4]), v[12], v[15], v[24],
                      np.array(v[25:28]), np.array((v[28], v[32], v[36])))


def imu_acceleration(data: bytes) -> tuple[int, tuple[float, float, float]]:
    """(stamp [ns], body acceleration [m/s^2]) of a serialized sensor_msgs/Imu: the part of
    :func:`imu_reading` a controller learning its model's error reads every step."""
    t, _, v = stamped_doubles(data, IMU_DOUBLES)
    return t, (v[25], v[26], v[27])


def dvl_reading(data: bytes) -> DvlReading:
    """The :class:`auv_common.navreadings.DvlReading` of a serialized DVL twist (angular.x
    1: bottom lock)."""
    t, _, v = stamped_doubles(data, TWIST_COV_DOUBLES)
    return DvlReading(t, np.array(v[0:3]), np.array((v[6], v[13], v[20])), v[3] == 1.0)


def pose_reading(data: bytes) -> tuple[int, tuple[float, float, float],
                                       tuple[float, float, float]]:
    """(stamp [ns], position [m], per-axis variance [m^2], NOT_MEASURED where an axis is not
    measured) of a serialized geometry_msgs/PoseWithCovarianceStamped."""
    t, _, v = stamped_doubles(data, POSE_COV_DOUBLES)
    return t, (v[0], v[1], v[2]), (v[7], v[14], v[21])
