"""The world model and the chart: the sonar's returns of a charted sphere start no track (the
vehicle knows that obstacle), an uncharted one beside it still does."""

from __future__ import annotations

import numpy as np
import pytest

from auv_formation.world_model import WorldModel

DT = 0.5                       # s between pings
EYE = np.eye(3)


def ping(model, t, points, radii):
    c = np.asarray(points, float).reshape(-1, 3)
    return model.ping(t, c, np.asarray(radii, float), np.ones(len(c)), np.zeros(3), EYE)


def test_a_charted_sphere_starts_no_track_and_an_uncharted_one_beside_it_does():
    model = WorldModel()
    model.set_chart([[80.0, 0.0, 0.0]], [30.0])
    # a big charted sphere returns fits near its centre; a small uncharted sphere touches it
    seen = [[78.0, 2.0, -1.0], [85.0, -4.0, 3.0], [80.0, 36.0, 0.0]]
    for i in range(4):
        res = ping(model, i * DT, seen, [29.0, 27.0, 5.0])
        assert res.assigned[:2].tolist() == [-3, -3]
        assert res.assigned[2] >= 0
    (track,) = model.own()
    assert track.confirmed and np.allclose(track.center, [80.0, 36.0, 0.0])


def test_without_a_chart_the_same_returns_are_tracked():
    model = WorldModel()
    for i in range(3):
        res = ping(model, i * DT, [[78.0, 2.0, -1.0]], [29.0])
    assert res.assigned.tolist() == [0] and model.own()[0].confirmed


def test_a_chart_replaced_or_emptied_applies_from_the_next_ping():
    model = WorldModel()
    model.set_chart([[80.0, 0.0, 0.0]], [30.0])
    assert ping(model, 0.0, [[80.0, 0.0, 0.0]], [30.0]).assigned.tolist() == [-3]
    model.set_chart(np.zeros((0, 3)), [])
    assert ping(model, DT, [[80.0, 0.0, 0.0]], [30.0]).assigned.tolist() == [0]


def test_a_chart_with_mismatched_arrays_is_refused():
    with pytest.raises(ValueError, match='2 chart centres but 1 radii'):
        WorldModel().set_chart([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [3.0])
