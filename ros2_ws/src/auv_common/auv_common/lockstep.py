"""Names and records of the lockstep protocol that several nodes share (ARCHITECTURE.md).

``/lockstep/lost`` (diagnostic_msgs/DiagnosticArray, transient-local history) lists every
participant declared gone: a vehicle (by name) or the channel (``comms``), with the step from
which it is gone and why. The clock declares vehicles (a planned loss at its step, or one that
stopped answering), the launcher declares processes that died; every node that waits on a
participant stops waiting for it from that step on.
"""

from __future__ import annotations

from dataclasses import dataclass

LOST_TOPIC = '/lockstep/lost'
#: The clock's last word (diagnostic_msgs/DiagnosticArray, one status ``end``): why the run is
#: over and at which step.
END_TOPIC = '/lockstep/end'
#: The recorder's node name (auv_bag.record_node): a reader of the verdict the clock waits
#: for by name when a run records.
RECORDER_NODE = 'recorder'
CHANNEL = 'comms'


@dataclass(frozen=True)
class Lost:
    """``name`` is gone from step ``step`` on: the first step it no longer delivers (-1: from
    whatever step its waiters are at, when the launcher saw its process die)."""

    name: str
    step: int
    reason: str
