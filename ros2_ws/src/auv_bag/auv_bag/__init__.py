"""rosbag2 recordings with MCAP storage, for any ROS 2 graph; this module is the public API.

    from auv_bag import BagWriter, TopicInfo, make_qos, bag_info, read_messages, recover
    with BagWriter('bags/run') as w:                   # Compression.ZSTD, one file
        ch = w.add_topic(TopicInfo('/auv0/odom', 'nav_msgs/msg/Odometry', (make_qos(),)))
        w.write(ch, log_time_ns, cdr_bytes)
    info = bag_info('bags/run')                        # topics, counts, start_ns, end_ns
    for m in read_messages('bags/run', topics=['/auv0/odom']):  # BagMessage(topic, type,
        ...                                                      #   log_time, data)
    recover('bags/cut')                                # a recording cut short, readable again

Pure modules (no rclpy): errors, qos, metadata, msgdefs, writer, reader, recover, convert, tf,
recording, playback, cli. ROS nodes: record_node (``auv-record``), replay_node
(``auv-replay``). Every failure is a :class:`BagError` naming the file and the problem.
"""

from auv_bag.convert import ConvertResult, convert
from auv_bag.errors import BagError, BagExistsError, BagWriteError, MsgDefError
from auv_bag.metadata import TopicInfo
from auv_bag.msgdefs import message_definition, type_hash
from auv_bag.qos import (
    Qos,
    QosDurability,
    QosHistory,
    QosReliability,
    make_qos,
)
from auv_bag.reader import BagInfo, BagMessage, bag_info, read_messages
from auv_bag.recover import RecoveryResult, recover
from auv_bag.writer import BagWriter, Compression, Split

__all__ = [
    'BagError', 'BagExistsError', 'BagInfo', 'BagMessage', 'BagWriteError', 'BagWriter',
    'Compression', 'ConvertResult', 'MsgDefError', 'Qos', 'QosDurability', 'QosHistory',
    'QosReliability', 'RecoveryResult', 'Split', 'TopicInfo', 'bag_info', 'convert',
    'make_qos', 'message_definition', 'read_messages', 'recover', 'type_hash',
]
