"""The hand-over of the filter's corrections (auv_nav.handover)."""

import math

import numpy as np
import pytest

from auv_common.errors import ParameterError
from auv_nav.ekf import Estimate
from auv_nav.handover import Handover

DT = 0.1


def estimate(k: int, position, yaw: float = 0.0, u: float = 1.0,
             sigma: float = 1.0) -> Estimate:
    return Estimate(t_ns=int(k * DT * 1e9), position=np.asarray(position, float), yaw=yaw,
                    velocity=np.array([u, 0.0, 0.0, 0.0]),
                    pose_cov=np.diag([sigma ** 2] * 3 + [1e-4]), velocity_cov=np.eye(4) * 1e-4,
                    gyro_bias=0.0, stale=(), fixes_fused=0, fixes_dropped=0)


def fly(handover: Handover, jump_at: int | None = None, jump=(0.0, 0.0, 0.0), steps: int = 600,
        yaw: float = math.radians(30.0)):
    """A vehicle at 1 m/s on heading ``yaw``; the filter's estimate jumps by ``jump`` at step
    ``jump_at``; returns the filter's and the published positions and covariances."""
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    filt, pub, cov = [], [], []
    for k in range(steps):
        p = k * DT * heading + (np.asarray(jump) if jump_at is not None and k >= jump_at
                                else 0.0)
        e = handover(estimate(k, p, yaw))
        filt.append(p)
        pub.append(e.position)
        cov.append(e.pose_cov)
    return np.array(filt), np.array(pub), np.array(cov)


def test_no_correction_publishes_the_filter():
    filt, pub, cov = fly(Handover(20.0, DT))
    assert np.abs(pub - filt).max() < 1e-9
    assert np.allclose(cov[:, :3, :3], np.eye(3))


def test_a_correction_is_handed_over_gradually_and_fully():
    tau, jump = 20.0, np.array([2.0, -1.0, 0.0])
    filt, pub, cov = fly(Handover(tau, DT), jump_at=100, jump=jump, steps=100 + int(8 * tau / DT))
    motion = np.diff(filt, axis=0) - np.where(np.arange(1, len(filt))[:, None] == 100, jump, 0)
    extra = np.linalg.norm(np.diff(pub, axis=0) - motion, axis=1)
    # the control: the filter itself steps by the whole correction
    assert np.linalg.norm(np.diff(filt, axis=0), axis=1).max() > 2.0
    # published: no step beyond |jump| dt / tau on top of the motion
    assert extra.max() <= np.linalg.norm(jump) * DT / tau * 1.001
    # and the correction arrives: after 8 tau the published position is the filter's
    assert np.linalg.norm(pub[-1] - filt[-1]) < np.linalg.norm(jump) * math.exp(-7.9)
    # the offset held back is in the covariance, so the truth stays inside the ellipsoid
    k = 100 + int(tau / DT)
    held = filt[k] - pub[k]
    assert cov[k, :3, :3] - np.eye(3) == pytest.approx(np.outer(held, held))


def test_tau_zero_is_the_filter_itself():
    filt, pub, _ = fly(Handover(0.0, DT), jump_at=100, jump=(3.0, 0.0, 0.0))
    assert np.array_equal(filt, pub)


@pytest.mark.parametrize('tau', [-1.0, math.inf, math.nan])
def test_bad_time_constant_is_refused(tau):
    with pytest.raises(ParameterError, match='handover'):
        Handover(tau, DT)
