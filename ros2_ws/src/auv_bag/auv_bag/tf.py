"""Frames in a recording: static transforms from a YAML file, and transforms from odometry.

tf2 is not on PyPI, so the recorder writes ``tf2_msgs/msg/TFMessage`` itself, serialised with
rosbags' Jazzy typestore. A transform parent -> child is the child frame's pose in the parent
frame: ``p_parent = R(rotation) p_child + translation``.

The static-transform file is a YAML list; each item has ``parent``, ``child``, ``translation``
``[x, y, z]`` (m, default 0) and either ``rotation`` ``[x, y, z, w]`` (a quaternion, normalised
here) or ``rpy`` ``[roll, pitch, yaw]`` (rad, about the fixed x, y, z axes as tf2's setRPY).
For example a z-up world ``map`` (ENU) above the NED frame ``map_ned`` the graph uses, so
Foxglove's 3D panel shows depth downward::

    - parent: map
      child: map_ned
      rotation: [0.7071067811865476, 0.7071067811865476, 0.0, 0.0]   # or rpy: [pi, 0, pi/2]

(a half turn about (x + y)/sqrt 2: x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from auv_bag.msgdefs import typestore
from auv_common import cdr
from auv_common.errors import ParameterError
from auv_common.frames import odom_frame, truth_frame

TF_TYPE = 'tf2_msgs/msg/TFMessage'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
TF_TOPIC = '/tf'
TF_STATIC_TOPIC = '/tf_static'


@dataclass(frozen=True)
class Transform:
    """A transform parent -> child: translation [m] and unit quaternion (x, y, z, w)."""
    parent: str
    child: str
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # x, y, z, w


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, ...]:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def _numbers(item: dict, key: str, n: int, where: str) -> tuple[float, ...]:
    value = item[key]
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        out = ()
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ParameterError(f'{where}.{key}', f'must be {n} finite numbers', value)
    return out


def _transform(item: object, where: str) -> Transform:
    if not isinstance(item, dict) or not {'parent', 'child'} <= set(item):
        raise ParameterError(where, 'must be a mapping with parent and child', item)
    if ('rotation' in item) == ('rpy' in item):
        raise ParameterError(where, 'needs either rotation [x, y, z, w] or rpy [r, p, y]')
    if unknown := set(item) - {'parent', 'child', 'translation', 'rotation', 'rpy'}:
        raise ParameterError(where, 'unknown keys', sorted(unknown))
    q = (_numbers(item, 'rotation', 4, where) if 'rotation' in item
         else quaternion_from_rpy(*_numbers(item, 'rpy', 3, where)))
    norm = math.sqrt(sum(c * c for c in q))
    if norm < 1e-9:
        raise ParameterError(f'{where}.rotation', 'is not a rotation (zero quaternion)', q)
    t = _numbers(item, 'translation', 3, where) if 'translation' in item else (0.0, 0.0, 0.0)
    frames = (str(item['parent']).strip(), str(item['child']).strip())
    if not all(frames) or frames[0] == frames[1]:
        raise ParameterError(where, 'parent and child must be two frame names', frames)
    return Transform(*frames, (t[0], t[1], t[2]),
                     (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm))


def load_static_transforms(path: Path | str) -> list[Transform]:
    """The transforms of a static-transform file (see the module docstring)."""
    try:
        items = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ParameterError('static_tf', f'cannot read {path}: {exc}') from None
    if not isinstance(items, list) or not items:
        raise ParameterError('static_tf', 'must be a non-empty YAML list of transforms',
                             items, source=str(path))
    try:
        return [_transform(item, f'[{i}]') for i, item in enumerate(items)]
    except ParameterError as exc:
        raise ParameterError(exc.key, exc.problem, exc.value, source=str(path)) from None


def _stamped(parent: str, child: str, stamp, translation, rotation):
    T = typestore().types
    return T['geometry_msgs/msg/TransformStamped'](
        header=T['std_msgs/msg/Header'](stamp=stamp, frame_id=parent), child_frame_id=child,
        transform=T['geometry_msgs/msg/Transform'](
            translation=T['geometry_msgs/msg/Vector3'](*translation),
            rotation=T['geometry_msgs/msg/Quaternion'](*rotation)))


def _tf_bytes(stamped: list) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types[TF_TYPE](transforms=stamped), TF_TYPE))


def tf_message(transforms: Sequence[Transform], stamp_ns: int) -> bytes:
    """A serialized TFMessage of ``transforms``, stamped ``stamp_ns``."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    stamp = typestore().types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec)
    return _tf_bytes([_stamped(t.parent, t.child, stamp, t.translation, t.rotation)
                      for t in transforms])


def odometry_tf(odometry: bytes, *, truth: bool = False) -> bytes:
    """A serialized TFMessage with the pose of a serialized nav_msgs/Odometry:
    header.frame_id -> child_frame_id, with the odometry's stamp. Read and written straight
    from and to CDR (auv_common.cdr): the recorder does it for every odometry it hears, and
    through the typestore it cost more than the rest of recording that message.

    ``truth``: the odometry is a vehicle's truth (``/<ns>/ground_truth/odom``), whose body
    frame is named :func:`auv_common.frames.truth_frame` of its child frame, so the truth and
    what the vehicle believes stand side by side on /tf.
    """
    if odometry[1] != 1:                     # big endian: rare enough for the typestore
        return odometry_tf_typestore(odometry, truth=truth)
    try:
        sec, nsec, parent, child, pose = cdr.odometry_frames_pose(odometry)
    except (cdr.CdrError, struct.error):
        return odometry_tf_typestore(odometry, truth=truth)
    if truth:
        child = truth_frame(child.decode()).encode()
    return cdr.transform_stamped_message(sec, nsec, parent, child, pose)


class BeliefFrames:
    """The frames of one vehicle's believed odometry (``/<ns>/odom``), after REP 105.

    While the odometry carries no position covariance (the vehicle believes the truth) each
    message is :func:`odometry_tf` of it: ``map_ned -> <ns>/base_link_frd``. Once it carries one
    (a navigation filter's estimate), each message gives ``map_ned -> <ns>/odom`` and
    ``<ns>/odom -> <ns>/base_link_frd`` (:func:`auv_common.frames.odom_frame`): the odom frame's
    body pose starts at the first estimate and then follows the estimate's own velocity
    (its body velocity turned by its heading, integrated over the stamps), so it is continuous
    and drifts as dead reckoning does; ``map_ned -> <ns>/odom`` is the estimate less that, the
    corrections the fixes and ranges made, a translation (the odom pose takes the estimate's
    heading). Stateful: one instance per topic, fed in order.
    """

    def __init__(self) -> None:
        # stamp [ns], the odom frame's body position [m], (u, v, w [m/s], psi [rad]) of then
        self._last: tuple[int, tuple[float, ...], tuple[float, ...]] | None = None

    def __call__(self, odometry: bytes) -> bytes:
        """The serialized TFMessage that follows ``odometry`` (a serialized nav_msgs/Odometry)."""
        try:
            t, _, cov = cdr.odometry_belief(odometry)
        except (cdr.CdrError, struct.error):
            return odometry_tf(odometry)
        if odometry[1] != 1 or not cov[0] > 0:      # the truth believed (or big endian)
            self._last = None
            return odometry_tf(odometry)
        try:
            _, eta, nu = cdr.odometry_state(odometry)
            sec, nsec, parent, child, pose = cdr.odometry_frames_pose(odometry)
        except (cdr.CdrError, struct.error):
            return odometry_tf(odometry)
        p_est = tuple(eta[:3])
        if self._last is None or t <= self._last[0]:
            p_odom = p_est
        else:
            t0, (x, y, z), (u, v, w, psi) = self._last
            dt = (t - t0) * 1e-9
            c, s = math.cos(psi), math.sin(psi)
            p_odom = (x + dt * (c * u - s * v), y + dt * (s * u + c * v), z + dt * w)
        self._last = (t, p_odom, (nu[0], nu[1], nu[2], eta[3]))
        odom = odom_frame(child.decode()).encode()
        correction = tuple(a - b for a, b in zip(p_est, p_odom, strict=True))
        return cdr.transforms_message(sec, nsec, [
            (parent, odom, (*correction, 0.0, 0.0, 0.0, 1.0)),
            (odom, child, (*p_odom, *pose[3:]))])


def odometry_tf_typestore(odometry: bytes, *, truth: bool = False) -> bytes:
    """:func:`odometry_tf` through rosbags' typestore (the reference the fast path is tested
    against)."""
    odom = typestore().deserialize_cdr(odometry, ODOMETRY_TYPE)
    p, q = odom.pose.pose.position, odom.pose.pose.orientation  # type: ignore[attr-defined]
    child = odom.child_frame_id  # type: ignore[attr-defined]
    return _tf_bytes([_stamped(odom.header.frame_id,  # type: ignore[attr-defined]
                               truth_frame(child) if truth else child,
                               odom.header.stamp,  # type: ignore[attr-defined]
                               (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))])
