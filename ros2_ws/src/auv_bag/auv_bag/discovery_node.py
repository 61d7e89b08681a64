"""Topic discovery for the generic tools (``auv-record``, ``auv-foxglove``): which topics the
graph has, with what type, QoS and type hash, and a raw subscription to each, adapted as
rosbag2 adapts it.

:class:`TopicWatcher` polls a node's graph (``poll_period``, wall time), so topics that appear
later are found too. A topic is taken once it has a publisher (its QoS decides ours): the
watcher hands a :class:`FoundTopic` to the tool's ``found`` callback, which returns the
function the raw bytes go to (or raises :class:`TopicSkipped` to leave the topic alone), and
subscribes to it raw with QoS adapted to the publishers: reliable only if every publisher is,
transient-local only if every one is, keep-last ``depth``. Messages the middleware reports
lost on the way (the publisher's history overwritten before this reader had them) are
counted per topic in :attr:`TopicWatcher.lost` and logged once per topic.
"""

from __future__ import annotations

import functools
import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from auv_bag.metadata import TopicInfo
from auv_bag.qos import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    all_latched,
    all_reliable,
    qos_time,
)
from auv_bag.recording import TopicFilter

RawCallback = Callable[[bytes], None]
#: Wall seconds of subscribing one poll may spend before it lets the executor run.
POLL_SLICE_S = 0.2


class TopicSkipped(Exception):
    """Raised by a ``found`` callback: the topic is not taken (the message says why)."""


def message_class(msgtype: str):
    """``pkg/msg/Type`` -> the generated Python class (no rosidl_runtime_py on PyPI)."""
    pkg, kind, name = msgtype.split('/')
    if kind != 'msg':
        raise ImportError(f'{msgtype}: only messages can be subscribed')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def ros_qos(reliable: bool, latched: bool, depth: int) -> QoSProfile:
    """An rclpy keep-last profile of ``depth`` messages: reliable or not, latched or not."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def offered_qos(q: QoSProfile) -> Qos:
    """A publisher's QoS (rclpy) as the bag stores it (rosbags)."""
    def member(enum, policy):
        return enum.__members__.get(policy.name, enum.UNKNOWN)
    return Qos(member(QosHistory, q.history), int(q.depth),
               member(QosReliability, q.reliability), member(QosDurability, q.durability),
               qos_time(q.deadline.nanoseconds), qos_time(q.lifespan.nanoseconds),
               member(QosLiveliness, q.liveliness),
               qos_time(q.liveliness_lease_duration.nanoseconds),
               bool(q.avoid_ros_namespace_conventions))


@dataclass(frozen=True)
class FoundTopic:
    """A topic with a publisher: name, type, offered profiles and type hash (``info``), and
    whether its publishers are all transient-local (``latched``)."""

    info: TopicInfo

    @property
    def latched(self) -> bool:
        """True if every publisher of the topic offers transient-local durability."""
        return all_latched(self.info.qos)


class TopicWatcher:
    """Finds the wanted topics of ``node``'s graph and subscribes to each raw (module
    docstring); ``found(topic)`` returns the callback of its bytes."""

    def __init__(self, node: Node, topic_filter: TopicFilter, depth: int,
                 found: Callable[[FoundTopic], RawCallback], *, poll_period: float,
                 verb: str = 'subscribing'):
        self.node, self.filter, self.depth, self.found = node, topic_filter, depth, found
        self.verb = verb  # for the log: 'recording /x [pkg/msg/T]', 'not recording /y: why'
        self.subscriptions: dict[str, Subscription] = {}
        self.skipped: set[str] = set()
        #: Messages the middleware reported lost before they reached us, per topic.
        self.lost: dict[str, int] = {}
        # made once: rclpy builds a logger object per get_logger() call, and on a loaded machine
        # that was a third of what taking one topic cost (a 50-vehicle graph has ~450 topics)
        self.logger = node.get_logger()
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # polls run on wall time
        node.create_timer(poll_period, self.poll, clock=steady)
        # a poll that ran out of its slice goes on at once, between the messages and signals
        self._more = node.create_timer(0.0, self.poll, clock=steady, autostart=False)

    def poll(self) -> None:
        """Look at the graph and take the wanted topics not yet subscribed to nor skipped.

        One call takes topics for at most :data:`POLL_SLICE_S` of wall time and leaves the rest
        to a call right after it, so a graph of hundreds of new topics never keeps the
        executor from messages, nor a signal from ending the tool, for long.
        """
        self._more.cancel()
        end = time.monotonic() + POLL_SLICE_S
        for topic, types in self.node.get_topic_names_and_types():
            if topic not in self.subscriptions and topic not in self.skipped \
                    and self.filter.wanted(topic):
                if time.monotonic() >= end:
                    self._more.reset()
                    return
                self.take(topic, types)

    def take(self, topic: str, types: list[str]) -> None:
        """Subscribe to ``topic`` raw, skip it for good, or leave it for a later poll.

        A topic with several ``types``, a type that cannot be imported, or one ``found`` refuses
        is skipped; one without a publisher yet is left as it is (its publishers' QoS decide ours).
        """
        if len(types) != 1:
            return self.skip(topic, f'has {len(types)} types {types}')
        infos = [i for i in self.node.get_publishers_info_by_topic(topic)
                 if i.topic_type == types[0]]
        if not infos:
            return None  # no publisher yet: its QoS decides ours, so wait
        try:
            cls = message_class(types[0])
        except (ImportError, AttributeError, ValueError) as exc:
            return self.skip(topic, f'type {types[0]} cannot be imported ({exc})')
        profiles = tuple(offered_qos(i.qos_profile) for i in infos)
        try:
            callback = self.found(FoundTopic(TopicInfo(topic, types[0], profiles,
                                                       str(infos[0].topic_type_hash))))
        except TopicSkipped as exc:
            return self.skip(topic, str(exc))
        qos = ros_qos(all_reliable(profiles, default=False), all_latched(profiles), self.depth)
        events = SubscriptionEventCallbacks(message_lost=functools.partial(self._lost, topic))
        self.subscriptions[topic] = self.node.create_subscription(
            cls, topic, callback, qos, raw=True, event_callbacks=events)
        self.logger.info(f'{self.verb} {topic} [{types[0]}]')
        return None

    def _lost(self, topic: str, status) -> None:
        # rmw's message-lost status: total_count since the subscription was made
        first = topic not in self.lost
        self.lost[topic] = int(status.total_count)
        if first:
            self.logger.warning(f'{topic}: {status.total_count} message(s) lost before they '
                                f'reached us (the publisher\'s history was overwritten); '
                                f'counted, logged once per topic')

    def skip(self, topic: str, why: str) -> None:
        """Never take ``topic`` again; log a warning with ``why``."""
        self.skipped.add(topic)
        self.logger.warning(f'not {self.verb} {topic}: {why}')
