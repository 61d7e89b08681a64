"""The hand-over of a filter's corrections to what a vehicle steers by (auv_common.handover)."""

import math

import numpy as np
import pytest

from auv_common.errors import ParameterError
from auv_common.handover import Handover

DT = 0.1


def fly(handover: Handover, jump_at: int | None = None, jump=(0.0, 0.0, 0.0), steps: int = 600,
        yaw: float = math.radians(30.0)):
    """A vehicle at 1 m/s on heading ``yaw``; the filter's estimate jumps by ``jump`` at step
    ``jump_at``; returns the filter's positions and those steered by."""
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    filt, steer = [], []
    for k in range(steps):
        p = k * DT * heading + (np.asarray(jump) if jump_at is not None and k >= jump_at
                                else 0.0)
        steer.append(handover(int(round(k * DT * 1e9)), p, yaw, (1.0, 0.0, 0.0, 0.0)))
        filt.append(p)
    return np.array(filt), np.array(steer)


def test_no_correction_steers_by_the_filter():
    filt, steer = fly(Handover(20.0))
    assert np.abs(steer - filt).max() < 1e-9


def test_a_correction_is_handed_over_gradually_and_fully():
    tau, jump = 20.0, np.array([2.0, -1.0, 0.0])
    filt, steer = fly(Handover(tau), jump_at=100, jump=jump, steps=100 + int(8 * tau / DT))
    motion = np.diff(filt, axis=0) - np.where(np.arange(1, len(filt))[:, None] == 100, jump, 0)
    extra = np.linalg.norm(np.diff(steer, axis=0) - motion, axis=1)
    # the control: the filter itself steps by the whole correction
    assert np.linalg.norm(np.diff(filt, axis=0), axis=1).max() > 2.0
    # steered by: no step beyond |jump| dt / tau on top of the motion
    assert extra.max() <= np.linalg.norm(jump) * DT / tau * 1.001
    # and the correction arrives: after 8 tau the position steered by is the filter's
    assert np.linalg.norm(steer[-1] - filt[-1]) < np.linalg.norm(jump) * math.exp(-7.9)


def test_two_hand_overs_of_the_same_odometry_steer_alike():
    # the controller and the formation node each run one: they must agree to the bit
    a, b = Handover(20.0), Handover(20.0)
    rng = np.random.default_rng(3)
    for k in range(300):
        p, nu = rng.normal(size=3), rng.normal(size=4)
        assert a(k * 100_000_000, p, 0.3, nu) == b(k * 100_000_000, p, 0.3, nu)


def test_tau_zero_is_the_filter_itself():
    filt, steer = fly(Handover(0.0), jump_at=100, jump=(3.0, 0.0, 0.0))
    assert np.array_equal(filt, steer)


@pytest.mark.parametrize('tau', [-1.0, math.inf, math.nan, True, '20'])
def test_bad_time_constant_is_refused(tau):
    with pytest.raises(ParameterError, match='handover'):
        Handover(tau)
