"""The QoS profiles of the graph (README "Topics"), defined once.

``LOCKSTEP``: reliable, transient-local, keep-last 1000: a node that joins late still
receives what was said before it came, so start-up order never loses a step; and a reader
that falls behind (the recorder, on a loaded host) is sent again what the transport dropped
for as long as the writer still holds it, 100 s of simulated time at 10 Hz. The cost is
memory: about 1 MB per writer at full history. ``LATCHED``: the same with depth 1, for what
is said once (paths, obstacles). The clock's publisher keeps a long history so a recorder that
subscribes a moment after the clock started still gets every tick.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def _reliable_latched(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


LOCKSTEP = _reliable_latched(1000)
LATCHED = _reliable_latched(1)
#: Statistics and events: a late subscriber still gets the history.
HISTORY = _reliable_latched(100)
#: /clock subscribers ask for the newest tick; the publisher keeps 1000 for late joiners.
CLOCK = _reliable_latched(1)
CLOCK_PUBLISHER = _reliable_latched(1000)
#: A listener that reads in bursts (the launcher's monitor) must not drop a lockstep step.
DEEP = _reliable_latched(5000)
