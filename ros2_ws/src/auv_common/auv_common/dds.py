"""The project's DDS settings, applied by every process of ours before rclpy starts.

A pure module (no ROS import): the launcher, the benchmarks and the tests use it too.
"""

from __future__ import annotations

import os
from pathlib import Path

#: The Fast DDS profile every process of ours loads (see the file for why).
FASTDDS_PROFILE = Path(__file__).with_name('fastdds.xml')
#: The variables Fast DDS 2.x reads a profiles file from (the second is its newer name).
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def dds_defaults() -> None:
    """The project's DDS settings; call before rclpy starts in a process (processes started
    from it inherit them).

    Discovery stays on loopback, whatever the shell says (the network rule). Writers take
    :data:`FASTDDS_PROFILE` unless the user named a profiles file of their own.
    """
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if not any(os.environ.get(v) for v in PROFILE_VARIABLES):
        os.environ[PROFILE_VARIABLES[0]] = str(FASTDDS_PROFILE)
