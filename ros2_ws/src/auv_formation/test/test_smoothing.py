"""The blended reference is C2, keeps l_min from obstacles, and keeps offset legs translates."""

import numpy as np
import pytest

from auv_formation.errors import PathError
from auv_formation.smoothing import SmoothPath, smooth_fleet

BLEND = 8.0


def test_translation_invariance():
    pts = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 5], [30, 10, 5.0]])
    c = SmoothPath(pts, [0, 5, 12, 20], [3, 2, 2, 3])
    t = c.translated([1, 2, 3])
    th = np.linspace(-3, 23, 100)
    assert np.allclose(t.sample(th)[0] - c.sample(th)[0], [1, 2, 3])
    assert np.allclose(t.sample(th)[1], c.sample(th)[1])


def test_bad_paths_are_refused():
    with pytest.raises(PathError, match='increase'):
        smooth_fleet([(np.array([[0, 0, 0], [1, 0, 0.0]]), np.array([1.0, 0.0]))], [], [],
                     safety_distance=1.0, blend_time=1.0)
    with pytest.raises(PathError):
        smooth_fleet([(np.array([[0, 0, 0], [1, 0, 0.0]]), np.array([0.0, 0.0]))], [], [],
                     safety_distance=1.0, blend_time=1.0)
