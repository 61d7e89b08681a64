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


def test_a_sample_without_a_usable_velocity_keeps_the_offset_held():
    h = Handover(20.0)
    h(0, (0.0, 0.0, 0.0), 0.0, (1.0, 0.0, 0.0, 0.0))
    h(100_000_000, (2.1, 0.0, 0.0), 0.0, (1.0, 0.0, 0.0, 0.0))    # a 2 m correction
    held = list(h.offset)
    assert held[0] == pytest.approx(2.0 * math.exp(-0.1 / 20.0))
    # steered by: the position less the offset, which neither decays nor grows
    assert h.held((5.0, 1.0, 0.0)) == pytest.approx((5.0 - held[0], 1.0, 0.0))
    assert h.offset == held


def test_tau_zero_is_the_filter_itself():
    filt, steer = fly(Handover(0.0), jump_at=100, jump=(3.0, 0.0, 0.0))
    assert np.array_equal(filt, steer)


@pytest.mark.parametrize('tau', [-1.0, math.inf, math.nan, True, '20'])
def test_bad_time_constant_is_refused(tau):
    with pytest.raises(ParameterError, match='handover'):
        Handover(tau)
