"""Serialized messages handed between nodes composed in one process (auv_common.handoff).

In one rclpy context: a reader made after a hand-off publisher of its topic is handed each
message inside ``publish``, first the history said before it came, in order; a DDS reader of
the same topic (the recorder's part) still gets every message; a reader of a topic no
hand-off publisher writes, or of another namespace's topic, subscribes on DDS; and a second
context does not see the first one's publishers.
"""

from __future__ import annotations

import pytest
from rostools import spin_until

pytestmark = pytest.mark.ros


def _imu_bytes(t_ns: int) -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return serialize_message(m)


def test_a_composed_reader_is_handed_the_bytes_and_dds_readers_still_get_them(ros_context):
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu

    from auv_common import handoff, qos

    rclpy, ctx = ros_context
    sim = rclpy.create_node('sim', namespace='/hv0', context=ctx)
    nav = rclpy.create_node('nav', namespace='/hv0', context=ctx)
    other = rclpy.create_node('nav', namespace='/hv1', context=ctx)
    listener = rclpy.create_node('listener', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    for n in (sim, nav, other, listener):
        executor.add_node(n)
    try:
        pub = handoff.publisher(sim, Imu, 'imu', qos.LOCKSTEP)
        assert pub.topic_name == '/hv0/imu'
        said = [_imu_bytes(k * 100_000_000) for k in range(5)]
        pub.publish(said[0])
        pub.publish(said[1])                         # before the reader comes

        handed: list[bytes] = []
        during: list[int] = []

        def take(data: bytes) -> None:
            handed.append(data)

        assert handoff.subscribe(nav, Imu, 'imu', take, qos.LOCKSTEP) is True
        assert handed == said[:2]                    # the history, in order, at once
        on_dds: list[bytes] = []
        listener.create_subscription(Imu, '/hv0/imu', on_dds.append, qos.LOCKSTEP, raw=True)
        for data in said[2:]:
            pub.publish(data)
            during.append(len(handed))               # handed inside publish, not later
        assert during == [3, 4, 5] and handed == said
        assert spin_until(executor, lambda: len(on_dds) == len(said), 10.0), len(on_dds)
        assert on_dds == said                        # transient local: the recorder's view

        # another vehicle's topic, and a topic nobody hands off: DDS subscriptions
        assert handoff.subscribe(other, Imu, 'imu', take, qos.LOCKSTEP) is False
        assert handoff.subscribe(nav, Imu, 'dvl', take, qos.LOCKSTEP) is False
        assert handed == said

        # a reader whose node the runner has destroyed is handed nothing more
        nav.destroyed = True
        pub.publish(_imu_bytes(600_000_000))
        assert handed == said and pub._topic.readers == []
    finally:
        executor.shutdown()
        for n in (sim, nav, other, listener):
            n.destroy_node()


def test_another_context_does_not_see_the_publisher(ros_context):
    from rclpy.context import Context
    from sensor_msgs.msg import Imu

    from auv_common import handoff, qos

    rclpy, ctx = ros_context
    sim = rclpy.create_node('sim', namespace='/hv2', context=ctx)
    second = Context()
    rclpy.init(context=second, domain_id=ctx.get_domain_id())
    nav = rclpy.create_node('nav', namespace='/hv2', context=second)
    try:
        handoff.publisher(sim, Imu, 'imu', qos.LOCKSTEP)
        assert handoff.subscribe(nav, Imu, 'imu', lambda data: None, qos.LOCKSTEP) is False
    finally:
        nav.destroy_node()
        sim.destroy_node()
        rclpy.try_shutdown(context=second)
