"""Decision vector <-> waypoints: how an optimiser's (S, N) population becomes (S, M, 3) paths.

A path has I interior waypoints (the paper's I) between the fixed start and goal, M = I + 2.
Two encodings (:class:`Encoding`), both N = 3 I numbers per candidate:

``free`` (the paper's): the decision vector is the interior waypoints themselves,
``x = (x_1, y_1, z_1, ..., x_I, y_I, z_I)``, bounded by the box of eq. 39. Waypoints are
independent, so a random candidate zig-zags across the box, and the optimiser must discover the
ordering of the waypoints along the way; in practice the paths come out far longer than the
optimum (the paper's own Table 1 obstacle-free GA length is 679 m for a 353.6 m straight line).

``line`` (the default): waypoint i sits at the fraction
``s_i = (i + delta_i) / (I + 1)`` of the start-goal line, displaced by ``(u_i, v_i)`` metres in a
frame perpendicular to the line (``e2`` horizontal, ``e3 = e1 x e2``, where ``e1`` points from
start to goal). Per waypoint ``x = (delta_i, u_i, v_i)`` with ``delta_i`` in [-1/2, 1/2] (the
stations keep their order) and ``u_i, v_i`` in [-W, W], ``W = spread * |goal - start|``. The
zero vector is the straight line, and the paths are ordered along it by construction.

Both encodings clip the decoded waypoints to the box of eq. 39 (closed bounds), so every decoded
path stays inside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np


class Encoding(Enum):
    """How a decision vector places the interior waypoints (module docstring)."""
    FREE = 'free'
    LINE = 'line'


@dataclass(frozen=True, eq=False)
class Encoder:
    """Maps (S, N) decision vectors to (S, I+2, 3) waypoints for one start, goal and box.

    Attributes:
        kind: the :class:`Encoding`.
        n_interior: I, interior waypoints per path.
        lower, upper: (N,) bounds of the decision vector, N = 3 I.
        start, goal: (3,) metres.
        box_lower, box_upper: (3,) the bounds of eq. 39, metres.
        frame: (3, 3) rows e1, e2, e3 (line encoding; e1 start->goal unit vector).
    """

    kind: Encoding
    n_interior: int
    lower: np.ndarray
    upper: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    box_lower: np.ndarray
    box_upper: np.ndarray
    frame: np.ndarray

    @property
    def dim(self) -> int:
        """N = 3 I, the length of one decision vector."""
        return 3 * self.n_interior

    @property
    def n_points(self) -> int:
        """M = I + 2, waypoints per decoded path (start and goal included)."""
        return self.n_interior + 2

    def decode(self, x: np.ndarray) -> np.ndarray:
        """(S, N) or (N,) decision vectors -> (S, I+2, 3) or (I+2, 3) waypoints, metres."""
        x = np.asarray(x, dtype=float)
        single = x.ndim == 1
        X = x.reshape(-1, self.n_interior, 3)
        S = X.shape[0]
        if self.kind is Encoding.FREE:
            inner = X
        else:
            stations = (np.arange(1, self.n_interior + 1) + X[..., 0]) / (self.n_interior + 1)
            e1, e2, e3 = self.frame
            chord = self.goal - self.start
            inner = (self.start + stations[..., None] * chord
                     + X[..., 1, None] * e2 + X[..., 2, None] * e3)
        w = np.empty((S, self.n_points, 3))
        w[:, 0] = self.start
        w[:, -1] = self.goal
        np.clip(inner, self.box_lower, self.box_upper, out=w[:, 1:-1])
        return w[0] if single else w

    def encode(self, w: np.ndarray) -> np.ndarray:
        """(S, I+2, 3) or (I+2, 3) waypoints -> decision vectors, clipped to the bounds.

        The inverse of :meth:`decode` for waypoints it can represent (line encoding: interior
        waypoints whose station lies within half a spacing of its nominal place).
        """
        w = np.asarray(w, dtype=float)
        single = w.ndim == 2
        W = w.reshape(-1, self.n_points, 3)[:, 1:-1]
        if self.kind is Encoding.FREE:
            X = W
        else:
            e1, e2, e3 = self.frame
            rel = W - self.start
            chord = max(float(np.linalg.norm(self.goal - self.start)), 1e-12)
            stations = rel @ e1 / chord
            X = np.stack([stations * (self.n_interior + 1) - np.arange(1, self.n_interior + 1),
                          rel @ e2, rel @ e3], axis=-1)
        x = np.clip(X.reshape(len(W), -1), self.lower, self.upper)
        return x[0] if single else x


def perpendicular_frame(start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(3, 3) rows e1 (start->goal), e2 (horizontal, perpendicular to e1), e3 = e1 x e2."""
    e1 = np.subtract(goal, start).astype(float)
    if np.linalg.norm(e1) == 0:                    # start == goal: any frame will do
        return np.eye(3)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(e1, [0.0, 0.0, 1.0])
    if np.linalg.norm(e2) < 1e-9:                  # a vertical line: any horizontal axis
        e2 = np.array([1.0, 0.0, 0.0])
    e2 /= np.linalg.norm(e2)
    e3 = np.cross(e1, e2)
    return np.stack([e1, e2, e3])


def make_encoder(scenario, n_interior: int, kind: Encoding = Encoding.LINE, *,
                 spread: float = 0.5) -> Encoder:
    """Build the encoder of a scenario's start, goal and box.

    Args:
        scenario: a :class:`~auv_planner.scenario.Scenario` with start and goal.
        n_interior: I >= 1 interior waypoints.
        kind: :class:`Encoding`.
        spread: line encoding, the largest offset from the line as a fraction of its length.
    """
    if scenario.start is None or scenario.goal is None:
        raise ValueError('scenario has no start/goal')
    if n_interior < 1:
        raise ValueError(f'n_interior: must be >= 1 (got {n_interior!r})')
    start = np.asarray(scenario.start, dtype=float)
    goal = np.asarray(scenario.goal, dtype=float)
    lo = np.asarray(scenario.lower, dtype=float)
    hi = np.asarray(scenario.upper, dtype=float)
    frame = perpendicular_frame(start, goal)
    if kind is Encoding.FREE:
        lower, upper = np.tile(lo, n_interior), np.tile(hi, n_interior)
    else:
        half = spread * float(np.linalg.norm(goal - start))
        lower = np.tile([-0.5, -half, -half], n_interior)
        upper = np.tile([0.5, half, half], n_interior)
    for a in (lower, upper, start, goal, lo, hi, frame):
        a.setflags(write=False)
    return Encoder(kind, n_interior, lower, upper, start, goal, lo, hi, frame)
