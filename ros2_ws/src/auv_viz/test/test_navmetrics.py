"""The navigation figures: error, drift, and the consistency of a filter's covariance."""

import math

import numpy as np
import pytest

from auv_viz import navmetrics


def test_a_consistent_estimate_keeps_the_truth_inside_its_3_sigma_ellipsoid():
    rng = np.random.default_rng(3)
    T = 4000
    truth = np.cumsum(np.full((T, 3), [1.0, 0.5, 0.0]), axis=0)
    sigma = np.array([2.0, 1.0, 0.3])
    belief = truth + rng.normal(0.0, sigma, (T, 3))
    cov = np.broadcast_to(np.diag(sigma ** 2), (T, 3, 3))
    f = navmetrics.figures(truth, belief, cov)
    assert 0.99 <= f.consistency <= 1.0
    assert math.isclose(f.error_rms_m, math.sqrt((sigma ** 2).sum()), rel_tol=0.05)
    assert math.isclose(f.nees, 3.0, rel_tol=0.1)        # the degrees of freedom
    overconfident = navmetrics.figures(truth, belief, cov / 25.0)
    assert overconfident.consistency < 0.5
    assert math.isclose(overconfident.nees, 75.0, rel_tol=0.1)


def test_only_the_nees_sees_a_filter_too_unsure_of_itself():
    rng = np.random.default_rng(4)
    T = 4000
    truth = np.zeros((T, 3))
    belief = rng.normal(0.0, 1.0, (T, 3))
    unsure = navmetrics.figures(truth, belief, np.broadcast_to(np.eye(3) * 9.0, (T, 3, 3)))
    assert unsure.consistency == 1.0                     # the share cannot tell
    assert math.isclose(unsure.nees, 3.0 / 9.0, rel_tol=0.1)   # sigma 3x its error: 3 / 9


def test_drift_is_the_final_error_over_the_distance_travelled():
    truth = np.stack([np.linspace(0.0, 1000.0, 101), np.zeros(101), np.zeros(101)], axis=1)
    belief = truth.copy()
    belief[:, 1] = np.linspace(0.0, 10.0, 101)          # 10 m off after 1000 m: 1 %
    f = navmetrics.figures(truth, belief, np.broadcast_to(np.eye(3), (101, 3, 3)))
    assert math.isclose(f.distance_m, 1000.0)
    assert math.isclose(f.drift_percent, 1.0)
    assert math.isclose(f.final_error_m, f.error_max_m)


def test_missing_steps_and_singular_covariances_are_left_out():
    truth = np.zeros((4, 3))
    belief = np.array([[0.0, 0, 0], [np.nan] * 3, [0.1, 0, 0], [5.0, 0, 0]])
    cov = np.stack([np.eye(3), np.eye(3), np.zeros((3, 3)), np.eye(3)])
    inside = navmetrics.inside_3sigma(truth, belief, cov)
    assert inside[0] == 1.0 and math.isnan(inside[1]) and math.isnan(inside[2])
    assert inside[3] == 0.0
    f = navmetrics.figures(truth, belief, cov)
    assert f.consistency == 0.5
    assert math.isclose(f.nees, (0.0 + 25.0) / 2)        # the two known steps
    d2 = navmetrics.normalised_errors(truth, belief, cov)
    assert d2[3] == 25.0 and math.isnan(d2[1]) and math.isnan(d2[2])
    # a positive determinant is not enough: two negative variances are no covariance
    bent = np.stack([np.diag([-1.0, -1.0, 1.0])] * 4)
    assert np.isnan(navmetrics.normalised_errors(truth, np.ones((4, 3)), bent)).all()
    empty = navmetrics.figures(truth, np.full((4, 3), np.nan), cov)
    assert math.isnan(empty.error_rms_m) and math.isnan(empty.consistency)
    assert math.isnan(empty.nees)


def test_covariances_are_rebuilt_symmetric_from_their_upper_triangles():
    c = navmetrics.covariance_from_upper(np.array([[1.0, 2, 3, 4, 5, 6]]))
    assert c.shape == (1, 3, 3)
    assert np.array_equal(c[0], c[0].T) and c[0, 0, 2] == 3 and c[0, 1, 2] == 5


def test_heading_errors_wrap_and_leave_out_missing_steps():
    true = np.radians([179.0, -179.0, 10.0, 0.0])
    believed = np.radians([-179.0, 179.0, 13.0, np.nan])   # 2, 2 and 3 deg off, one unknown
    rms, worst = navmetrics.heading_errors(true, believed)
    assert math.isclose(worst, 3.0, rel_tol=1e-9)
    assert math.isclose(rms, math.sqrt((4.0 + 4.0 + 9.0) / 3.0), rel_tol=1e-9)
    assert all(math.isnan(x) for x in navmetrics.heading_errors([np.nan], [0.0]))


def test_heading_consistency_is_the_share_within_three_sigma_of_the_filters_yaw():
    true = np.radians([179.0, 0.0, 0.0, 0.0, 0.0])
    believed = np.radians([-179.0, 2.0, 4.0, np.nan, 1.0])    # 2, 2, 4 deg off, one unknown
    var = np.radians([1.0, 1.0, 1.0, 1.0, np.nan]) ** 2       # sigma 1 deg; one variance unknown
    # within 3 sigma: 2 and 2 deg (across the wrap), not 4 deg; the unknown steps left out
    assert navmetrics.heading_consistency(true, believed, var) == pytest.approx(2.0 / 3.0)
    assert math.isnan(navmetrics.heading_consistency([0.0], [0.0], [np.nan]))
