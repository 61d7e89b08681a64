"""The world model's reading of a detections cloud (``formation_node.detections_of``): what a
simulator sends comes back as it was, and what no simulator sends is refused or empty, fast."""

from __future__ import annotations

import time

import numpy as np
import pytest

from auv_common import cdr
from auv_common.errors import InputError
from auv_formation.formation_node import DETECTION_FIELDS, detections_of


def test_a_simulators_detections_read_back_as_sent():
    rows = np.array([[1.0, 2.0, 3.0, 4.0, 0.5], [-5.0, 6.5, -7.0, 8.0, 1.0]])
    centers, radii, quality = detections_of(cdr.cloud(cdr.cloud_bytes(
        10, 'auv0/sonar', rows, DETECTION_FIELDS)))
    np.testing.assert_array_equal(centers, rows[:, :3])
    np.testing.assert_array_equal(radii, rows[:, 3])
    np.testing.assert_array_equal(quality, rows[:, 4])


def test_an_empty_cloud_of_any_height_is_no_detections_at_once():
    empty = cdr.cloud(cdr.cloud_bytes(10, 'auv0/sonar', np.zeros((0, 5)), DETECTION_FIELDS))
    tall = empty._replace(height=2_000_000, width=0, row_step=0)   # 0 bytes for 0 x H points
    start = time.perf_counter()
    for msg in (empty, tall):
        centers, radii, quality = detections_of(msg)
        assert centers.shape == (0, 3) and radii.shape == quality.shape == (0,)
    assert time.perf_counter() - start < 0.5       # no loop over the rows of nothing


def test_a_cloud_whose_data_does_not_hold_its_points_is_refused():
    msg = cdr.cloud(cdr.cloud_bytes(10, 'auv0/sonar', np.ones((2, 5)), DETECTION_FIELDS))
    with pytest.raises(InputError, match='bytes for 2 x 3 points'):
        detections_of(msg._replace(height=3))
