"""A vehicle's world model: sonar detections and heard tracks in, obstacle tracks in map_ned out.

What the vehicle knows of the world besides its chart: what its own sonar saw, placed with the
pose the vehicle *believes* (its odometry), and what its neighbours said they track. Per ping
at time t, with the believed position p [m, map_ned] and the rotation R_nb (body FRD to
map_ned) of the hull:

1. every detection's fitted centre c_s [m, sonar frame = body FRD at the hull origin] goes to
   the map, z = p + R_nb c_s, with the covariance of a range / bearing sensor,
   R = R_nb (s_r^2 u u' + (|c_s| s_b)^2 (I - u u') + s_0^2 I) R_nb', u = c_s / |c_s|
   (s_r the range noise [m], s_b the bearing noise [rad], s_0 a floor for the sphere fit);
2. a detection within ``neighbour_gate + neighbour_speed x age`` of a position a neighbour
   reported (what the channel delivered, ``age`` s old, at most ``neighbour_max_age``) is
   that neighbour, and dropped; so is a detection whose centre lies inside a charted sphere
   (:meth:`WorldModel.set_chart`): the vehicle knows that obstacle already, and a track of it
   would carry a velocity fitted to noise that moves a static sphere into the path;
3. each track is predicted to t by a constant-velocity Kalman filter (state: centre and
   velocity, 6 x 6 covariance; white-noise acceleration of density ``accel_sigma``^2);
4. detections and tracks are paired by gated global nearest neighbour: every pair whose
   Mahalanobis distance d^2 = y' S^-1 y is below ``gate`` (chi^2, 3 dof), taken in order of
   d^2 (ties by track, then detection index, so the same inputs give the same tracks), each
   track and detection at most once;
5. a paired track takes the Kalman update and its radius moves ``radius_gain`` of the way
   to the detection's; an unpaired detection inside a track's sphere is absorbed (a large
   obstacle may return several fits), any other starts a tentative track (velocity 0,
   sigma ``initial_speed_sigma``);
6. a tentative track is confirmed when it was seen on ``confirm_hits`` of its last
   ``confirm_window`` pings, and dropped when its first ``confirm_window`` pings pass without;
   a track is deleted after ``delete_misses`` pings in a row unseen while its centre is
   inside the cone, or ``delete_after`` s unseen anywhere.

Tracks heard from other vehicles (track packets, :mod:`auv_formation.packets`) are kept per
(sender, track id), extrapolated at constant velocity from the time they were sent, dropped
``heard_timeout`` s after their last word, and listed beside the own tracks marked as heard;
a heard track within ``merge_margin`` of an own confirmed track's sphere is that track (the
own one wins). Only own confirmed tracks are shared (:meth:`WorldModel.shareable`), so a
heard track is never said again. Pure numpy: the formation node and the benchmarks drive the
same class.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from auv_common.checks import require
from auv_common.sonarspec import SonarSpec
from auv_formation.errors import ConfigError

#: Track ids are u16 in a track packet: they wrap past this.
MAX_TRACK_ID = 65535


@dataclass(frozen=True)
class TrackerParams:
    """Parameters of the world model (module docstring for where each acts).

    Attributes
    ----------
    sonar : SonarSpec
        The sonar whose detections come in: its range and field of view bound the cone a
        track is expected in, its range and bearing noise give a detection's covariance.
    position_floor_m : float
        Noise floor of a fitted centre on every axis, 1 sigma [m].
    accel_sigma : float
        White-noise acceleration of the constant-velocity model, 1 sigma [m/s^2].
    initial_speed_sigma : float
        Velocity uncertainty of a new track, 1 sigma per axis [m/s].
    gate : float
        Association gate on the Mahalanobis distance squared (chi^2 with 3 dof) [-].
    confirm_hits, confirm_window : int
        M and N of the M-of-N confirmation [pings].
    delete_misses : int
        Pings in a row unseen inside the cone that delete a track.
    delete_after : float
        Time unseen that deletes a track anywhere [s].
    radius_gain : float
        Share of the way a track's radius moves to a paired detection's, in (0, 1].
    neighbour_gate : float
        Distance from a neighbour's reported position within which a detection is that
        neighbour [m].
    neighbour_speed : float
        Growth of that distance with the report's age [m/s].
    neighbour_max_age : float
        A report older than this places no neighbour [s] (a silent vehicle's gate would
        otherwise grow without bound).
    heard_timeout : float
        A heard track is dropped this long after its last word [s].
    merge_margin : float
        A heard track whose centre is within an own confirmed track's radius plus this is
        that track [m].
    """

    sonar: SonarSpec = SonarSpec()
    position_floor_m: float = 0.3
    accel_sigma: float = 0.05
    # 3 sigma = 3 m/s, the fastest obstacle a mission may hold; a wider prior widens the
    # second ping's gate, and clutter near the sonar pairs into false tracks (1.2 per
    # vehicle-hour at 3 m/s, docs/bench-perception.md)
    initial_speed_sigma: float = 1.0
    gate: float = 16.0
    confirm_hits: int = 2
    confirm_window: int = 3
    delete_misses: int = 5
    delete_after: float = 8.0
    radius_gain: float = 0.3
    neighbour_gate: float = 6.0
    neighbour_speed: float = 2.5
    neighbour_max_age: float = 10.0
    heard_timeout: float = 10.0
    merge_margin: float = 3.0

    def __post_init__(self):
        require(self, positive=('initial_speed_sigma', 'gate', 'delete_after', 'radius_gain',
                                'heard_timeout', 'neighbour_max_age'),
                non_negative=('position_floor_m', 'accel_sigma', 'neighbour_gate',
                              'neighbour_speed', 'merge_margin'), error=ConfigError)
        if self.position_floor_m <= 0 and min(self.sonar.range_noise_m,
                                              self.sonar.bearing_noise_deg) <= 0:
            raise ConfigError('position_floor_m', 'must be positive when a sonar noise is 0',
                              self.position_floor_m)
        if self.radius_gain > 1:
            raise ConfigError('radius_gain', 'must be in (0, 1]', self.radius_gain)
        if not (1 <= self.confirm_hits <= self.confirm_window <= 32):
            raise ConfigError('confirm_hits', 'must satisfy 1 <= confirm_hits <= '
                              f'confirm_window={self.confirm_window} <= 32', self.confirm_hits)
        if self.delete_misses < 1:
            raise ConfigError('delete_misses', 'must be at least 1', self.delete_misses)


@dataclass(frozen=True)
class Track:
    """One obstacle as the world model holds it at a time.

    Attributes
    ----------
    track_id : int
        Its id, unique among the own tracks (u16); a heard track keeps its sender's.
    center : (3,) ndarray
        Centre [m, map_ned].
    velocity : (3,) ndarray
        Velocity [m/s, map_ned].
    radius : float
        Radius [m].
    quality : float
        In [0, 1]: the smoothed quality of its detections (a heard track: as sent).
    confirmed : bool
        Confirmed (M of N); a heard track is confirmed by its sender.
    sender : int
        -1 for an own track, else the fleet index of the vehicle that shared it (heard).
    hits : int
        Pings it was seen on (0 for a heard track).
    covariance : (6, 6) ndarray or None
        Covariance of (centre, velocity) [m^2, m^2/s, m^2/s^2]; None for a heard track.
    """

    track_id: int
    center: np.ndarray
    velocity: np.ndarray
    radius: float
    quality: float
    confirmed: bool
    sender: int = -1
    hits: int = 0
    covariance: np.ndarray | None = None

    @property
    def heard(self) -> bool:
        """True for a track another vehicle shared."""
        return self.sender >= 0


@dataclass(frozen=True)
class PingResult:
    """What one ping did to the model.

    Attributes
    ----------
    assigned : (K,) ndarray of int
        Per detection: the own track id it updated, started or was absorbed by; -1 if it was
        dropped as a neighbour, -2 if it was not finite, -3 if it is a charted obstacle.
    born : tuple of int
        Ids of the tracks it started.
    confirmed : tuple of int
        Ids of the tracks confirmed on it.
    deleted : tuple of int
        Ids of the tracks deleted on it.
    """

    assigned: np.ndarray
    born: tuple[int, ...]
    confirmed: tuple[int, ...]
    deleted: tuple[int, ...]


@dataclass
class _Heard:
    t: float
    center: np.ndarray
    velocity: np.ndarray
    radius: float
    quality: float


def in_cone(params: TrackerParams, points: ArrayLike, position: ArrayLike,
            rotation_nb: ArrayLike) -> np.ndarray:
    """Which points lie inside the sonar's cone.

    Parameters
    ----------
    params : TrackerParams
        The sonar's range and field of view.
    points : (N, 3) array_like
        Points [m, map_ned].
    position : (3,) array_like
        The hull origin [m, map_ned].
    rotation_nb : (3, 3) array_like
        Rotation from the body (FRD) frame to map_ned.

    Returns
    -------
    (N,) ndarray of bool
        Within range, and within half the horizontal and vertical field of view of the body x
        axis.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    body = (pts - np.asarray(position, dtype=float)) @ np.asarray(rotation_nb, dtype=float)
    rng = np.linalg.norm(body, axis=1)
    az = np.degrees(np.arctan2(body[:, 1], body[:, 0]))
    el = np.degrees(np.arctan2(body[:, 2], np.hypot(body[:, 0], body[:, 1])))
    h, v = params.sonar.fov_deg
    return (rng <= params.sonar.range_m) & (np.abs(az) <= h / 2) & (np.abs(el) <= v / 2)


def measurement_covariance(params: TrackerParams, centers_s: np.ndarray,
                           rotation_nb: np.ndarray) -> np.ndarray:
    """Covariance of detections' centres in map_ned (module docstring, step 1).

    Parameters
    ----------
    params : TrackerParams
        Range and bearing noise, the floor.
    centers_s : (K, 3) ndarray
        Fitted centres in the sonar frame [m].
    rotation_nb : (3, 3) ndarray
        Body (FRD) to map_ned.

    Returns
    -------
    (K, 3, 3) ndarray
        Covariance [m^2] of each centre in map_ned.
    """
    r = np.linalg.norm(centers_s, axis=1)
    u = centers_s / np.where(r > 1e-9, r, 1.0)[:, None]
    uu = np.einsum('ki,kj->kij', u, u)
    s_t = r * math.radians(params.sonar.bearing_noise_deg)
    eye = np.eye(3)
    cov_s = (params.sonar.range_noise_m ** 2 * uu + (s_t ** 2)[:, None, None] * (eye - uu)
             + params.position_floor_m ** 2 * eye)
    R = np.asarray(rotation_nb, dtype=float)
    return np.einsum('ij,kjl,ml->kim', R, cov_s, R)


class WorldModel:
    """One vehicle's tracks (module docstring). Deterministic: no randomness, ties broken by
    index, so the same pings, neighbours and heard tracks give the same tracks."""

    def __init__(self, params: TrackerParams | None = None):
        self.params = params if params is not None else TrackerParams()
        self.t: float | None = None          # time of the last ping, s
        self._ids = np.zeros(0, dtype=np.int64)
        self._x = np.zeros((0, 6))           # centre, velocity
        self._P = np.zeros((0, 6, 6))
        self._radius = np.zeros(0)
        self._quality = np.zeros(0)
        self._history = np.zeros(0, dtype=np.int64)   # bit i: seen i pings ago
        self._pings = np.zeros(0, dtype=np.int64)     # pings since birth
        self._hits = np.zeros(0, dtype=np.int64)
        self._misses = np.zeros(0, dtype=np.int64)    # in the cone, in a row
        self._last_seen = np.zeros(0)
        self._confirmed = np.zeros(0, dtype=bool)
        self._next_id = 0
        self._heard: dict[tuple[int, int], _Heard] = {}
        self.last_sent: dict[int, int] = {}           # own track id -> step last shared
        self._chart_centers = np.zeros((0, 3))
        self._chart_radii = np.zeros(0)

    def set_chart(self, centers: ArrayLike, radii: ArrayLike) -> None:
        """The charted spheres: a detection whose centre lies inside one is that obstacle,
        known already, and starts no track.

        Parameters
        ----------
        centers : (M, 3) array_like
            Sphere centres [m, map_ned].
        radii : (M,) array_like
            Their radii [m].
        """
        self._chart_centers = np.asarray(centers, dtype=float).reshape(-1, 3)
        self._chart_radii = np.asarray(radii, dtype=float).reshape(-1)
        if len(self._chart_radii) != len(self._chart_centers):
            raise ValueError(f'{len(self._chart_centers)} chart centres but '
                             f'{len(self._chart_radii)} radii')

    # ------------------------------------------------------------------ own tracks

    def __len__(self) -> int:
        """The number of own tracks, tentative and confirmed."""
        return len(self._ids)

    def _predict(self, t: float) -> None:
        if self.t is None or not len(self._ids):
            return
        dt = t - self.t
        if dt <= 0:
            return
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        q = self.params.accel_sigma ** 2
        Q = np.zeros((6, 6))
        Q[:3, :3] = q * dt ** 4 / 4 * np.eye(3)
        Q[:3, 3:] = Q[3:, :3] = q * dt ** 3 / 2 * np.eye(3)
        Q[3:, 3:] = q * dt ** 2 * np.eye(3)
        self._x = self._x @ F.T
        self._P = np.einsum('ij,tjk,lk->til', F, self._P, F) + Q

    def ping(self, t: float, centers: ArrayLike, radii: ArrayLike, quality: ArrayLike,
             position: ArrayLike, rotation_nb: ArrayLike, *,
             neighbours: ArrayLike | None = None,
             neighbour_ages: ArrayLike | None = None) -> PingResult:
        """Take one ping's detections.

        Parameters
        ----------
        t : float
            Ping time [s]; a ping not after the last one is refused (ValueError).
        centers : (K, 3) array_like
            Fitted sphere centres in the sonar frame [m]; K may be 0.
        radii, quality : (K,) array_like
            Radii [m] and qualities in [0, 1].
        position : (3,) array_like
            The hull origin the vehicle believes [m, map_ned].
        rotation_nb : (3, 3) array_like
            The believed rotation body (FRD) -> map_ned.
        neighbours : (N, 3) array_like, optional
            Positions the neighbours reported [m, map_ned].
        neighbour_ages : (N,) array_like, optional
            How old each report is [s] (0 if not given).

        Returns
        -------
        PingResult
            Per detection, the track it went to; the tracks born, confirmed and deleted.
        """
        p = self.params
        t = float(t)
        if self.t is not None and t <= self.t:
            raise ValueError(f'ping at t={t} s is not after the last one at t={self.t} s')
        C = np.asarray(centers, dtype=float).reshape(-1, 3)
        rad = np.asarray(radii, dtype=float).reshape(-1)
        qual = np.asarray(quality, dtype=float).reshape(-1)
        pos = np.asarray(position, dtype=float).reshape(3)
        R = np.asarray(rotation_nb, dtype=float).reshape(3, 3)
        K = len(C)
        if len(rad) != K or len(qual) != K:
            raise ValueError(f'{K} centres but {len(rad)} radii and {len(qual)} qualities')
        assigned = np.full(K, -1, dtype=np.int64)
        finite = np.isfinite(C).all(axis=1) & np.isfinite(rad) & np.isfinite(qual)
        assigned[~finite] = -2
        Z = pos + C @ R.T                                        # (K, 3) in map_ned
        keep = finite.copy()
        if neighbours is not None and K:
            N = np.asarray(neighbours, dtype=float).reshape(-1, 3)
            ages = (np.zeros(len(N)) if neighbour_ages is None
                    else np.asarray(neighbour_ages, dtype=float).reshape(-1))
            fresh = ages <= p.neighbour_max_age
            N, ages = N[fresh], ages[fresh]
            if len(N):
                gate = p.neighbour_gate + p.neighbour_speed * np.maximum(ages, 0.0)
                d = np.linalg.norm(Z[:, None, :] - N[None], axis=2)       # (K, N)
                keep &= ~(d < gate[None]).any(axis=1)
        if len(self._chart_radii) and K:
            d = np.linalg.norm(Z[:, None, :] - self._chart_centers[None], axis=2)   # (K, M)
            charted = keep & (d < self._chart_radii[None]).any(axis=1)
            assigned[charted] = -3
            keep &= ~charted
        self._predict(t)
        self.t = t
        idx = np.flatnonzero(keep)
        Zk, Rk = Z[idx], measurement_covariance(p, C[idx], R)
        T = len(self._ids)
        seen = np.zeros(T, dtype=bool)
        used = np.zeros(len(idx), dtype=bool)
        if T and len(idx):
            S = self._P[:, None, :3, :3] + Rk[None]                          # (T, K', 3, 3)
            y = Zk[None] - self._x[:, None, :3]                              # (T, K', 3)
            d2 = np.einsum('tki,tki->tk', y, np.linalg.solve(S, y[..., None])[..., 0])
            ti, kj = np.nonzero(d2 < p.gate)
            order = np.lexsort((kj, ti, d2[ti, kj]))
            pairs = []
            for a in order:
                i, j = ti[a], kj[a]
                if not seen[i] and not used[j]:
                    seen[i] = used[j] = True
                    pairs.append((i, j))
            if pairs:
                pi = np.array([i for i, _ in pairs])
                pj = np.array([j for _, j in pairs])
                self._update(pi, Zk[pj], Rk[pj], rad[idx[pj]], qual[idx[pj]], t)
                assigned[idx[pj]] = self._ids[pi]
        # unpaired detections inside a track's sphere are that obstacle, seen again
        free = np.flatnonzero(~used)
        if T and len(free):
            inside = (np.linalg.norm(Zk[free][:, None] - self._x[None, :, :3], axis=2)
                      < self._radius[None])
            hit = inside.any(axis=1)
            for j, row in zip(free[hit], inside[hit], strict=True):
                assigned[idx[j]] = self._ids[np.flatnonzero(row)[0]]
            free = free[~hit]
        # the tracks' bookkeeping for this ping, then births
        cone = in_cone(p, self._x[:, :3], pos, R) if T else np.zeros(0, bool)
        self._history = ((self._history << 1) | seen) & ((1 << p.confirm_window) - 1)
        self._pings += 1
        self._misses = np.where(seen, 0, self._misses + cone)
        newly = (~self._confirmed
                 & (_popcount(self._history, p.confirm_window) >= p.confirm_hits))
        self._confirmed |= newly
        confirmed = tuple(int(i) for i in self._ids[newly])
        dead = ((self._misses >= p.delete_misses) | (t - self._last_seen > p.delete_after)
                | (~self._confirmed & (self._pings >= p.confirm_window)))
        deleted = tuple(int(i) for i in self._ids[dead])
        self._drop(~dead)
        born = []
        for j in free:
            tid = self._birth(Zk[j], Rk[j], rad[idx[j]], qual[idx[j]], t)
            assigned[idx[j]] = tid
            born.append(tid)
        if p.confirm_hits == 1 and born:     # M = 1: a birth is a confirmation
            n = len(born)
            self._confirmed[-n:] = True
            confirmed += tuple(born)
        for tid in deleted:
            self.last_sent.pop(tid, None)
        return PingResult(assigned, tuple(born), confirmed, deleted)

    def _update(self, i: np.ndarray, z: np.ndarray, Rz: np.ndarray, radius: np.ndarray,
                quality: np.ndarray, t: float) -> None:
        P, x = self._P[i], self._x[i]
        S = P[:, :3, :3] + Rz
        PHt = P[:, :, :3]                                            # (n, 6, 3)
        G = np.linalg.solve(S, PHt.transpose(0, 2, 1)).transpose(0, 2, 1)   # P H' S^-1
        self._x[i] = x + np.einsum('nij,nj->ni', G, z - x[:, :3])
        IKH = np.eye(6)[None] - np.concatenate([G, np.zeros((len(i), 6, 3))], axis=2)
        # Joseph form: stays symmetric and positive through float32-sized innovations
        self._P[i] = (np.einsum('nij,njk,nlk->nil', IKH, P, IKH)
                      + np.einsum('nij,njk,nlk->nil', G, Rz, G))
        g = self.params.radius_gain
        self._radius[i] += g * (radius - self._radius[i])
        self._quality[i] += g * (quality - self._quality[i])
        self._hits[i] += 1
        self._last_seen[i] = t

    def _birth(self, z: np.ndarray, Rz: np.ndarray, radius: float, quality: float,
               t: float) -> int:
        tid = self._next_id
        self._next_id = (self._next_id + 1) % (MAX_TRACK_ID + 1)
        P = np.zeros((6, 6))
        P[:3, :3] = Rz
        P[3:, 3:] = self.params.initial_speed_sigma ** 2 * np.eye(3)
        self._ids = np.append(self._ids, tid)
        self._x = np.vstack([self._x, np.concatenate([z, np.zeros(3)])])
        self._P = np.concatenate([self._P, P[None]])
        self._radius = np.append(self._radius, float(radius))
        self._quality = np.append(self._quality, float(quality))
        self._history = np.append(self._history, 1)
        self._pings = np.append(self._pings, 1)
        self._hits = np.append(self._hits, 1)
        self._misses = np.append(self._misses, 0)
        self._last_seen = np.append(self._last_seen, t)
        self._confirmed = np.append(self._confirmed, False)
        return tid

    def _drop(self, keep: np.ndarray) -> None:
        for name in ('_ids', '_x', '_P', '_radius', '_quality', '_history', '_pings',
                     '_hits', '_misses', '_last_seen', '_confirmed'):
            setattr(self, name, getattr(self, name)[keep])

    def own(self, t: float | None = None) -> list[Track]:
        """The own tracks, tentative and confirmed, in order of birth.

        Parameters
        ----------
        t : float, optional
            Time to extrapolate the centres to [s] (constant velocity); None: the last ping.

        Returns
        -------
        list of Track
            With ``sender`` -1 and their covariance (at the last ping).
        """
        dt = 0.0 if t is None or self.t is None else float(t) - self.t
        return [Track(int(self._ids[i]), self._x[i, :3] + dt * self._x[i, 3:],
                      self._x[i, 3:].copy(), float(self._radius[i]),
                      float(self._quality[i]), bool(self._confirmed[i]), -1,
                      int(self._hits[i]), self._P[i].copy())
                for i in range(len(self._ids))]

    # ------------------------------------------------------------------ heard tracks

    def hear(self, sender: int, t_sent: float, tracks: Iterable[tuple]) -> None:
        """Take the tracks of one received frame.

        Parameters
        ----------
        sender : int
            The fleet index of the vehicle that sent them.
        t_sent : float
            When the frame was sent [s]: the time of the centres.
        tracks : iterable of tuple
            Track packet bodies ``(id, cx, cy, cz, vx, vy, vz, radius, quality u8)``
            (:data:`auv_common.comms.KINDS`, kind 1); a body with a non-finite number or a
            radius <= 0 is skipped.
        """
        for tid, cx, cy, cz, vx, vy, vz, r, q in tracks:
            c, v = np.array([cx, cy, cz], float), np.array([vx, vy, vz], float)
            if not (np.isfinite(c).all() and np.isfinite(v).all() and math.isfinite(r)
                    and r > 0):
                continue
            key = (int(sender), int(tid))
            old = self._heard.get(key)
            if old is None or old.t <= t_sent:
                self._heard[key] = _Heard(float(t_sent), c, v, float(r), q / 255.0)

    def heard(self, t: float) -> list[Track]:
        """The heard tracks alive at ``t`` [s] (those older than ``heard_timeout`` are
        forgotten), extrapolated to ``t``, by (sender, id); own tracks do not hide them here.

        Returns
        -------
        list of Track
            Confirmed, ``sender`` >= 0, no covariance.
        """
        limit = self.params.heard_timeout
        for key in [k for k, h in self._heard.items() if t - h.t > limit]:
            del self._heard[key]
        return [Track(tid, h.center + (t - h.t) * h.velocity, h.velocity.copy(), h.radius,
                      h.quality, True, sender)
                for (sender, tid), h in sorted(self._heard.items())]

    # ------------------------------------------------------------------ what goes out

    def tracks(self, t: float) -> list[Track]:
        """Every track the vehicle holds at ``t`` [s]: its own (tentative and confirmed),
        then the heard ones that no own confirmed track explains (module docstring)."""
        own = self.own(t)
        mine = [tr for tr in own if tr.confirmed]
        out = list(own)
        for h in self.heard(t):
            if not any(np.linalg.norm(h.center - m.center) < m.radius + self.params.merge_margin
                       for m in mine):
                out.append(h)
        return out

    def shareable(self, t: float) -> list[Track]:
        """The own confirmed tracks at ``t`` [s], the least recently shared first (never
        shared first, then by the step last shared, then by id): what fills a frame's track
        packets, so tracks that did not fit go first in the next frame."""
        own = [tr for tr in self.own(t) if tr.confirmed]
        return sorted(own, key=lambda tr: (self.last_sent.get(tr.track_id, -1), tr.track_id))

    def mark_sent(self, track_ids: Iterable[int], step: int) -> None:
        """Record that these own tracks went out in the frame of ``step``."""
        for tid in track_ids:
            self.last_sent[int(tid)] = int(step)


def _popcount(a: np.ndarray, bits: int) -> np.ndarray:
    out = np.zeros(a.shape, dtype=np.int64)
    for b in range(bits):
        out += (a >> b) & 1
    return out


def track_body(track: Track) -> tuple:
    """The fields of a track packet (kind 1 of :data:`auv_common.comms.KINDS`) for ``track``:
    id, centre [m], velocity [m/s], radius [m], quality x 255 as u8."""
    q = max(0, min(255, round(track.quality * 255)))
    return (track.track_id & MAX_TRACK_ID, *(float(v) for v in track.center),
            *(float(v) for v in track.velocity), float(track.radius), q)


def yaw_rotation(psi: float) -> np.ndarray:
    """The rotation body (FRD) -> map_ned of a hull at yaw ``psi`` [rad], level (the vehicle
    model has no roll or pitch): (3, 3) ndarray."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
