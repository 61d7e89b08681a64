"""The sonar's PointCloud2 messages (auv_common.cdr.cloud_bytes, as the simulator publishes
them): fields, frame, stamp and rows read back through rclpy, and a ping with nothing detected
is an empty cloud of the same layout."""

import numpy as np

from auv_common import cdr
from auv_common.world import World
from auv_sim import sonar


def read(data: bytes):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2

    return deserialize_message(data, PointCloud2)


def test_detections_read_back_as_written():
    rows = np.array([[60.0, -1.5, 0.25, 9.8, 1.0], [30.0, 2.0, -1.0, 1.0, 0.5]], np.float32)
    msg = read(cdr.cloud_bytes(2_500_000_000, 'auv1/sonar', rows, sonar.DETECTION_FIELDS))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (2, 500_000_000)
    assert msg.header.frame_id == 'auv1/sonar'
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
        (n, 4 * i, 7, 1) for i, n in enumerate(sonar.DETECTION_FIELDS)]
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 2, 20, 40)
    assert not msg.is_bigendian
    np.testing.assert_array_equal(np.frombuffer(bytes(msg.data), '<f4').reshape(2, 5), rows)


def test_nothing_detected_is_an_empty_cloud_with_the_fields():
    empty = sonar.detections_rows(sonar.ping(
        sonar.SonarSpec(false_alarm_rate=0.0), World(), 0.0, np.zeros(3), np.eye(3),
        np.random.default_rng(0)))
    assert empty.shape == (0, 5)
    msg = read(cdr.cloud_bytes(0, 'auv1/sonar', empty, sonar.DETECTION_FIELDS))
    assert msg.width == 0 and len(msg.data) == 0 and len(msg.fields) == 5
