"""Serialized messages handed from one node to another composed in the same process.

Two nodes on one executor still talk through DDS: the publisher's write, then a wake of the
executor, a take and a callback dispatch before the reader sees the bytes, on the critical
path of every lockstep step. A publisher made with :func:`publisher` publishes on DDS as
before (every other reader, the recorder among them, gets the same message) and then hands
the same bytes, synchronously, to the readers of its topic made with :func:`subscribe` in
this process. :func:`subscribe` takes the hand-off when a hand-off publisher of that topic
exists in the node's context when it is called, and a raw DDS subscription otherwise, so a
node run alone (``auv-nav`` in its own process, ``--no-compose``) reads its topics from DDS
exactly as before. Create the publishing node first to get the hand-off: a reader made
before its publisher keeps its DDS subscription, and gets each message once. A reader whose
node the runner has destroyed (``auv_common.node.spin_nodes`` marks it ``destroyed``) is
handed nothing more.

The reader's callback runs inside the publisher's ``publish``; it must not publish on a topic
whose hand-off leads back to the caller (none does: the hand-off carries sensor readings and
acoustic ranges to a navigation filter and sonar detections to a world model, which publish
on DDS only).
"""

from __future__ import annotations

import weakref
from collections import deque
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy


class _Topic:
    """The hand-off readers of one topic and, for a transient-local profile, its history."""

    def __init__(self, depth: int) -> None:
        # each reader with its node: a node the runner has destroyed is handed nothing more
        self.readers: list[tuple[weakref.ref[Node], Callable[[bytes], None]]] = []
        self.history: deque[bytes] = deque(maxlen=depth)

    def deliver(self, data: bytes) -> None:
        """Hand ``data`` to each reader whose node is alive; forget the others."""
        gone = False
        for node, callback in self.readers:
            if _alive(node):
                callback(data)
            else:
                gone = True
        if gone:
            self.readers = [(node, cb) for node, cb in self.readers if _alive(node)]


def _alive(ref: weakref.ref[Node]) -> bool:
    node = ref()
    return node is not None and not getattr(node, 'destroyed', False)


#: Per rclpy context: topic (fully qualified) -> its hand-off.
_TOPICS: weakref.WeakKeyDictionary[Any, dict[str, _Topic]] = weakref.WeakKeyDictionary()


class Publisher:
    """A raw lockstep publisher that also hands its bytes to this process's readers."""

    def __init__(self, node: Node, msg_type: type, topic: str, qos_profile) -> None:
        self._pub = node.create_publisher(msg_type, topic, qos_profile)
        self.topic_name: str = self._pub.topic_name
        latched = qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        self._topic = _TOPICS.setdefault(node.context, {}).setdefault(
            self.topic_name, _Topic(qos_profile.depth if latched else 0))

    def publish(self, data: bytes) -> None:
        """Publish the serialized message on DDS, then hand it to each reader here."""
        self._pub.publish(data)
        topic = self._topic
        topic.history.append(data)
        topic.deliver(data)


def publisher(node: Node, msg_type: type, topic: str, qos_profile) -> Publisher:
    """A :class:`Publisher` of serialized ``msg_type`` on ``topic`` (resolved in ``node``)."""
    return Publisher(node, msg_type, topic, qos_profile)


def subscribe(node: Node, msg_type: type, topic: str, callback: Callable[[bytes], None],
              qos_profile) -> bool:
    """Read the serialized ``msg_type`` on ``topic``: handed off where this process publishes
    it through :func:`publisher`, from DDS otherwise.

    A hand-off reader is first given, in order, what a transient-local publisher said before
    it came (at most the profile's depth), as a DDS reader of that profile would be.

    Returns
    -------
    bool
        True for the hand-off, False for a raw DDS subscription.
    """
    found = _TOPICS.get(node.context, {}).get(node.resolve_topic_name(topic))
    if found is None:
        node.create_subscription(msg_type, topic, callback, qos_profile, raw=True)
        return False
    for data in tuple(found.history):
        callback(data)
    found.readers.append((weakref.ref(node), callback))
    return True
