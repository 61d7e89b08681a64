"""The bag library in one import: rosbag2 folders with MCAP storage, written from raw CDR bytes.

    from auv_bringup import bag
    with bag.BagWriter('bags/run', compression=bag.Compression.ZSTD) as w:
        ch = w.add_topic(bag.TopicInfo('/auv0/odom', 'nav_msgs/msg/Odometry',
                                       (bag.Qos('reliable', 'transient_local'),), 'RIHS01_...'))
        w.write(ch, log_time_ns, cdr_bytes)
    info = bag.bag_info('bags/run')            # topics, counts, times (from the MCAP summary)
    for m in bag.read_messages('bags/run'):    # BagMessage(topic, type, log_time, ..., data)
        ...
    bag.recover('bags/cut')                    # a recording killed mid-write, readable again

One concept per module: msgdefs (schemas), bagmeta (QoS, topics, metadata.yaml), bagwriter,
bagreader, recover, bagerrors.
"""

from auv_bringup.bagerrors import BagError, BagExistsError, MsgDefError
from auv_bringup.bagmeta import (
    INFINITE_NS,
    BagMetadata,
    Qos,
    TopicInfo,
    qos_from_yaml,
    qos_to_yaml,
    read_metadata,
    write_metadata,
)
from auv_bringup.bagreader import BagInfo, BagMessage, bag_info, mcap_file, read_messages
from auv_bringup.bagwriter import BagWriter, Compression, mcap_name
from auv_bringup.msgdefs import message_definition
from auv_bringup.recover import RecoveryResult, is_finished, rebuild_metadata, recover

__all__ = [
    'INFINITE_NS', 'BagError', 'BagExistsError', 'BagInfo', 'BagMessage', 'BagMetadata',
    'BagWriter', 'Compression', 'MsgDefError', 'Qos', 'RecoveryResult', 'TopicInfo', 'bag_info',
    'is_finished', 'mcap_file', 'mcap_name', 'message_definition', 'qos_from_yaml', 'qos_to_yaml',
    'read_messages', 'read_metadata', 'rebuild_metadata', 'recover', 'write_metadata',
]
