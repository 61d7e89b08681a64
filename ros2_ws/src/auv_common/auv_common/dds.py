"""The project's DDS settings, applied by every process of ours before rclpy starts.

A pure module (no ROS import): the launcher, the benchmarks and the tests use it too.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

#: The Fast DDS profile every process of ours loads (see the file for why).
FASTDDS_PROFILE = Path(__file__).with_name('fastdds.xml')
#: The variable Fast DDS 2.x (Jazzy's 2.14) reads a profiles file from, and Fast DDS 3's name
#: for it, which 2.14 ignores: a user's file named by the second is passed on in the first.
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def dds_environment(environ: Mapping[str, str]) -> dict[str, str]:
    """The variables to set in ``environ`` for the project's DDS settings.

    Discovery stays on loopback, whatever the environment says (the network rule). Writers
    take :data:`FASTDDS_PROFILE` unless the user named a profiles file of their own, by either
    name of :data:`PROFILE_VARIABLES`.
    """
    read, newer = PROFILE_VARIABLES
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            read: environ.get(read) or environ.get(newer) or str(FASTDDS_PROFILE)}


def dds_defaults() -> None:
    """Apply :func:`dds_environment` to this process; call before rclpy starts in it. Every
    child :class:`auv_common.process.Supervisor` starts gets the same settings."""
    os.environ.update(dds_environment(os.environ))
