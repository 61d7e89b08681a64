"""Figures of merit of auv_viz.metrics that the other test files do not cover."""

import numpy as np
import pytest

from auv_viz.metrics import thrust_step_rms


def test_thrust_step_rms_counts_only_steps_flown():
    tau = np.array([[0.0, 0, 0, 5], [3.0, 4, 0, 9], [3.0, 4, 0, 1], [np.nan] * 4, [9.0, 9, 9, 9]])
    # steps: |(3, 4, 0)| = 5, then 0; the two touching the NaN row are left out; N ignored
    assert thrust_step_rms(tau) == pytest.approx(np.sqrt((25 + 0) / 2))
    assert np.isnan(thrust_step_rms(tau[:1]))
