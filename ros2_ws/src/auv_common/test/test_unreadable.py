"""A lockstep message read from its bytes, or reported once as unreadable and ignored."""

import pytest

from auv_common.badinput import BadInput
from auv_common.cdr import CdrError, OdometryWriter, odometry_pose
from auv_common.unreadable import read


def test_unreadable_bytes_are_reported_once_and_give_none():
    warn = []
    bad = BadInput(warn.append)
    good = OdometryWriter('map_ned', 'auv0/base_link_frd')(5, (1.0, 2.0, 3.0, 0.0),
                                                           (0.0, 0.0, 0.0, 0.0))
    t_ns, eta = read(bad, 'odom', odometry_pose, good, 'odometry', 'odometry')
    assert t_ns == 5 and eta[:3] == pytest.approx((1.0, 2.0, 3.0))
    with pytest.raises(CdrError):
        odometry_pose(good[:10])
    assert read(bad, 'odom', odometry_pose, good[:10], 'odometry', 'odometry') is None
    assert read(bad, 'odom', odometry_pose, good[:12], 'odometry', 'odometry') is None
    assert len(warn) == 1 and warn[0].startswith('odom: unreadable odometry (')
    assert 'ignored (the step waits for its odometry)' in warn[0]
    assert bad.pending('odom') == 2
