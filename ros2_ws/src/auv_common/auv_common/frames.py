"""Frame names of the graph (README "Topics").

The world frame is the paper's, Fossen's NED convention: x, y horizontal, z depth, positive
down (``map_ned``). ``map`` is the z-up (ENU, REP 105) frame viewers expect; a vehicle's body
frame is forward-right-down, ``<ns>/base_link_frd``.
"""

from __future__ import annotations

WORLD_FRAME = 'map_ned'
ENU_FRAME = 'map'
BODY_FRAME = 'base_link_frd'


def body_frame(namespace: str) -> str:
    """``auv1/base_link_frd`` for the namespace ``/auv1`` (no leading slash, as tf2 wants)."""
    ns = namespace.strip('/')
    return f'{ns}/{BODY_FRAME}' if ns else BODY_FRAME
