"""``auv-replay``: plays a rosbag2 (MCAP) recording back onto the graph, bytes as recorded.

    auv-replay BAG [--rate R] [--topics T ...] [--loop] [--no-clock] [--delay S]
               [--wait-for-subscribers] [--clock-period S]

Every recorded topic (or those named) gets a publisher with the recorded QoS: reliable only if
every recorded publisher was, transient-local only if every one was (so a late subscriber still
gets the latched path, obstacles and the last lockstep messages). Depth: the recorded keep-last
depth when the recording knows it, else 100 for transient-local topics (the lockstep depth of the
README) and 1000 for volatile ones. Messages go out raw, at their log times scaled by ``1/rate``.

``/clock`` (rosgraph_msgs/Clock) follows the recording's timeline: it is published before the
first message of each new log time, and every ``clock_period`` of wall time in between, so
``use_sim_time`` nodes follow the replay. A recorded ``/clock`` topic is then not republished
(with ``--no-clock`` it is, as recorded). The player itself runs on wall time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass

from auv_bringup.bag import BagError, BagInfo, TopicInfo, bag_info, read_messages
from auv_bringup.record import ConfigError, message_class

NODE_NAME = 'player'
CLOCK_TOPIC = '/clock'


@dataclass(frozen=True)
class PlayerConfig:
    bag: str
    rate: float = 1.0
    topics: tuple[str, ...] = ()
    loop: bool = False
    clock: bool = True
    clock_period: float = 0.05  # wall seconds between /clock ticks during gaps
    delay: float = 0.5  # wall seconds between creating publishers and the first message
    wait_for_subscribers: bool = False
    wait_timeout: float = 20.0

    def __post_init__(self):
        if not self.rate > 0:
            raise ConfigError('rate', self.rate, 'must be > 0')
        if not self.clock_period > 0:
            raise ConfigError('clock_period', self.clock_period, 'must be > 0 s')
        if self.delay < 0:
            raise ConfigError('delay', self.delay, 'must be >= 0 s')


def replay_qos(topic: TopicInfo):
    """Publisher QoS from the recorded offered profiles (see the module docstring)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profiles = topic.qos_profiles
    reliable = not profiles or all(p.reliability == 'reliable' for p in profiles)
    latched = bool(profiles) and all(p.durability == 'transient_local' for p in profiles)
    depths = [p.depth for p in profiles if p.history == 'keep_last' and p.depth > 0]
    depth = max(depths) if depths else (100 if latched else 1000)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def played_topics(info: BagInfo, cfg: PlayerConfig) -> list[TopicInfo]:
    out = []
    for t in info.topics:
        if cfg.topics and t.name not in cfg.topics:
            continue
        if t.name == CLOCK_TOPIC and cfg.clock:
            continue  # we publish our own /clock on the recording's timeline
        out.append(t)
    return out


def make_player_class():
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    class Player(Node):
        """Publishers for a bag's topics; ``play()`` sends the recording once."""

        def __init__(self, config: PlayerConfig, **kwargs):
            super().__init__(NODE_NAME, **kwargs)
            self.config = config
            self.info = bag_info(config.bag)
            self.publishers_by_topic = {}
            for t in played_topics(self.info, config):
                try:
                    cls = message_class(t.type)
                except (ImportError, AttributeError, ValueError) as exc:
                    self.get_logger().warning(f'not replaying {t.name}: {t.type} ({exc})')
                    continue
                self.publishers_by_topic[t.name] = self.create_publisher(cls, t.name,
                                                                         replay_qos(t))
            self.clock_pub = None
            if config.clock:
                self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(
                    depth=1, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL))
            self._clock_msg = Clock()
            self.published = 0

        def publish_clock(self, t_ns: int) -> None:
            if self.clock_pub is not None:
                self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(
                    t_ns, 1_000_000_000)
                self.clock_pub.publish(self._clock_msg)

        def wait_for_subscribers(self, ok) -> bool:
            deadline = time.monotonic() + self.config.wait_timeout
            while time.monotonic() < deadline and ok():
                if all(p.get_subscription_count() > 0
                       for p in self.publishers_by_topic.values()):
                    return True
                time.sleep(0.05)
            return False

        def play(self, ok) -> int:
            """Publish the recording once, paced by log time; returns messages sent."""
            cfg = self.config
            pubs = self.publishers_by_topic
            t0 = self.info.start_ns
            w0 = time.monotonic()
            scale = 1e-9 / cfg.rate
            last_t = None
            sent = 0
            for m in read_messages(cfg.bag, topics=list(pubs)):
                if not ok():
                    break
                target = w0 + (m.log_time - t0) * scale
                while True:  # sleep to the message's time, ticking /clock meanwhile
                    now = time.monotonic()
                    if now >= target:
                        break
                    step = min(cfg.clock_period, target - now)
                    time.sleep(step)
                    if self.clock_pub is not None and target - time.monotonic() > 1e-3:
                        self.publish_clock(t0 + int((time.monotonic() - w0) / scale))
                if m.log_time != last_t:
                    self.publish_clock(m.log_time)
                    last_t = m.log_time
                pubs[m.topic].publish(m.data)
                sent += 1
            self.published += sent
            return sent

        def wait_acked(self, seconds: float = 5.0) -> None:
            from rclpy.duration import Duration

            for p in self.publishers_by_topic.values():
                if p.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                    p.wait_for_all_acked(Duration(seconds=seconds))

    return Player


def parse_args(argv):
    from rclpy.utilities import remove_ros_args

    ap = argparse.ArgumentParser(prog='auv-replay', description=__doc__.split('\n')[0])
    ap.add_argument('bag', help='rosbag2 folder (or its .mcap)')
    ap.add_argument('--rate', type=float, default=1.0, help='playback speed factor (default 1)')
    ap.add_argument('--topics', nargs='+', default=[], metavar='T', help='replay only these')
    ap.add_argument('--loop', action='store_true', help='play again and again')
    ap.add_argument('--no-clock', action='store_true',
                    help='do not publish /clock (a recorded /clock is then replayed as is)')
    ap.add_argument('--clock-period', type=float, default=0.05, metavar='S',
                    help='wall seconds between /clock ticks in gaps (default 0.05)')
    ap.add_argument('--delay', type=float, default=0.5, metavar='S',
                    help='wall seconds to wait before the first message (default 0.5)')
    ap.add_argument('--wait-for-subscribers', action='store_true',
                    help='first wait (up to 20 s) until every topic has a subscriber')
    return ap.parse_args(remove_ros_args(argv)[1:])


def main(args=None):
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    argv = list(sys.argv if args is None else ['auv-replay', *args])
    opts = parse_args(argv)
    import rclpy
    from rclpy.executors import ExternalShutdownException

    try:
        cfg = PlayerConfig(bag=opts.bag, rate=opts.rate, topics=tuple(opts.topics),
                           loop=opts.loop, clock=not opts.no_clock,
                           clock_period=opts.clock_period, delay=opts.delay,
                           wait_for_subscribers=opts.wait_for_subscribers)
    except ConfigError as exc:
        print(f'auv-replay: {exc}', file=sys.stderr)
        sys.exit(2)
    rclpy.init(args=argv)
    node = None
    try:
        try:
            node = make_player_class()(cfg)
        except BagError as exc:
            print(f'auv-replay: {exc}', file=sys.stderr)
            sys.exit(2)
        ok = rclpy.ok
        if cfg.wait_for_subscribers and not node.wait_for_subscribers(ok):
            node.get_logger().warning('not every topic has a subscriber; playing anyway')
        time.sleep(cfg.delay)
        while ok():
            node.play(ok)
            if not cfg.loop:
                break
        if ok():
            node.wait_acked()
        print(f'auv-replay: {node.published} messages on {len(node.publishers_by_topic)} '
              f'topics from {cfg.bag}', file=sys.stderr)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
