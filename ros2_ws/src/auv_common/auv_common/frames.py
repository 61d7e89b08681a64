"""Frame names of the graph (README "Topics").

The world frame is the paper's, Fossen's NED convention: x, y horizontal, z depth, positive
down (``map_ned``). ``map`` is the z-up (ENU, REP 105) frame viewers expect; a vehicle's body
frame is forward-right-down, ``<ns>/base_link_frd``.

What is true and what a vehicle believes are told apart by name (ARCHITECTURE.md "Truth and
belief"): the simulator's truth is ``/<ns>/ground_truth/odom``, what the vehicle believes
``/<ns>/odom``; in recordings and the live view the truth's body frame is
``<ns>/ground_truth/base_link_frd``. A vehicle that navigates on a filter's estimate has, after
REP 105, ``map_ned -> <ns>/odom -> <ns>/base_link_frd``: the odom frame follows the estimate's
own velocity without the fixes' jumps, and ``map_ned -> <ns>/odom`` carries the corrections.
"""

from __future__ import annotations

WORLD_FRAME = 'map_ned'
ENU_FRAME = 'map'
BODY_FRAME = 'base_link_frd'


def body_frame(namespace: str) -> str:
    """``auv1/base_link_frd`` for the namespace ``/auv1`` (no leading slash, as tf2 wants)."""
    ns = namespace.strip('/')
    return f'{ns}/{BODY_FRAME}' if ns else BODY_FRAME


#: The last element of a vehicle's odometry frame (REP 105's continuous frame).
ODOM_FRAME = 'odom'


def odom_frame(child: str) -> str:
    """The odometry frame of a body frame: ``auv1/odom`` for ``auv1/base_link_frd``."""
    head, _, _ = child.rpartition('/')
    return f'{head}/{ODOM_FRAME}' if head else ODOM_FRAME


#: The simulator's truth, relative to a vehicle's namespace (after Gazebo's and UUV
#: Simulator's ground-truth topics); ``odom`` is what the vehicle believes.
TRUTH_TOPIC = 'ground_truth/odom'
BELIEF_TOPIC = 'odom'
#: The truths the sonars see the fleet by: each simulator with a sonar publishes its truth
#: here too (the same bytes, its body frame naming the vehicle), on the steps before a ping
#: only, so a simulator hears the fleet once a ping, on one topic, not every step on N - 1.
#: Hidden (ROS 2's leading underscore): plumbing between simulators, a copy of recorded
#: messages, so neither the recorder nor the live view takes it.
FLEET_TRUTH_TOPIC = '/_ground_truth/fleet'
#: The part a truth topic's body frame gains before its last element.
TRUTH_PREFIX = 'ground_truth'


def is_truth_topic(topic: str) -> bool:
    """Whether ``topic`` is a vehicle's true odometry (``/<ns>/ground_truth/odom``)."""
    return topic.endswith('/' + TRUTH_TOPIC)


def truth_frame(child: str) -> str:
    """The frame name a truth topic's transform takes: ``auv1/ground_truth/base_link_frd`` for
    its odometry's ``auv1/base_link_frd``, so nobody mistakes it for the believed one."""
    head, _, last = child.rpartition('/')
    return f'{head}/{TRUTH_PREFIX}/{last}' if head else f'{TRUTH_PREFIX}/{last}'
