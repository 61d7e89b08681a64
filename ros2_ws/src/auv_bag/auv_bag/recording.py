"""What a recorder does with the messages it hears, without ROS: which topics it records, and
the bag it writes them to, frames included (``/tf_static`` from a file, ``/tf`` from odometry).

``Recording.sink(topic)`` hands the recorder one write function per topic, called with the log
time [ns] and the serialized bytes. The static transforms are written at the start of every
file (so each file of a split bag opens on its own in a viewer), right after its first message
and with that message's log time as stamp and log time; with ``tf_from_odometry`` every
nav_msgs/Odometry message is followed by a ``/tf`` TFMessage of its pose, at the same log time
(a navigating vehicle's through its odom frame, :class:`auv_bag.tf.BeliefFrames`).
A graph that publishes ``/tf`` or ``/tf_static`` itself shares the channel.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from functools import partial

from rosbags.rosbag2.metadata import Metadata

from auv_bag.metadata import TopicInfo
from auv_bag.qos import QosDurability, make_qos
from auv_bag.tf import (
    ODOMETRY_TYPE,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    TF_TYPE,
    BeliefFrames,
    Transform,
    odometry_tf,
    tf_message,
)
from auv_bag.writer import BagWriter
from auv_common.frames import is_truth_topic

#: The QoS tf2's broadcasters offer (static: latched depth 1; dynamic: volatile depth 100).
TF_STATIC = TopicInfo(TF_STATIC_TOPIC, TF_TYPE,
                      (make_qos(durability=QosDurability.TRANSIENT_LOCAL, depth=1),))
TF = TopicInfo(TF_TOPIC, TF_TYPE, (make_qos(depth=100),))

Sink = Callable[[int, bytes], None]


class TopicFilter:
    """Which topics to record: the named ones (all if none), minus those ``exclude`` (a regular
    expression) matches; hidden topics (a name part starting with ``_``) only if asked or
    named."""

    def __init__(self, topics: Sequence[str] = (), exclude: str = '', *,
                 include_hidden: bool = False):
        self.topics = set(topics)
        self.exclude = re.compile(exclude) if exclude else None
        self.include_hidden = include_hidden or bool(self.topics)

    def wanted(self, topic: str) -> bool:
        """True if ``topic`` is to be recorded (see the class docstring)."""
        if self.topics and topic not in self.topics:
            return False
        if self.exclude is not None and self.exclude.search(topic):
            return False
        return self.include_hidden or not any(p.startswith('_') for p in topic.split('/'))


class Recording:
    """A BagWriter fed topic by topic (see the module docstring)."""

    def __init__(self, writer: BagWriter, *, static_tf: Sequence[Transform] = (),
                 tf_from_odometry: bool = False):
        self.writer = writer
        self.tf_from_odometry = tf_from_odometry
        self._static = list(static_tf)
        self._static_channel = self._channel(TF_STATIC) if static_tf else 0
        self._static_files = 0  # files that have the static transforms

    def _channel(self, topic: TopicInfo, msgdef: str | None = None) -> int:
        return self.writer.channel(topic.name) or self.writer.add_topic(topic, msgdef)

    def sink(self, topic: TopicInfo, msgdef: str | None = None) -> Sink:
        """The write function of ``topic`` (added to the bag now)."""
        channel = self._channel(topic, msgdef)
        if not (self.tf_from_odometry and topic.type == ODOMETRY_TYPE):
            return partial(self._write, channel)
        tf = self._channel(TF)
        frames = (partial(odometry_tf, truth=True) if is_truth_topic(topic.name)
                  else BeliefFrames())

        def write_with_tf(log_time: int, data: bytes) -> None:
            self._write(channel, log_time, data)
            self.writer.write(tf, log_time, frames(data))

        return write_with_tf

    def _write(self, channel: int, log_time: int, data: bytes) -> None:
        self.writer.write(channel, log_time, data)
        if self._static and self._static_files != len(self.writer.files):
            self._static_files = len(self.writer.files)
            self.writer.write(self._static_channel, log_time, tf_message(self._static, log_time))

    def flush(self, *, metadata: bool = True) -> None:
        """Write the chunk in progress, flush the file; refresh metadata.yaml if ``metadata``."""
        self.writer.flush(metadata=metadata)

    def close(self) -> Metadata:
        """Finish the bag; returns its final ``metadata.yaml`` mapping."""
        return self.writer.close()
