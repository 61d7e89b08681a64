"""Session-wide test environment: the project's DDS settings, and a ROS domain of our own.

Every test process (and every process a test starts) inherits these, so concurrent test runs on
this machine do not hear each other and nothing leaves loopback.
"""

import os

from auv_common.dds import dds_defaults

dds_defaults()  # DDS on localhost only, with the project's Fast DDS profile
os.environ.setdefault('MPLBACKEND', 'Agg')
if 'AUV_TEST_DOMAIN_ID' not in os.environ:
    # A domain of our own, held for the session (auv_common.domain: missions and campaigns on
    # this host allocate from the same lock files, so none of them can land in ours).
    from auv_common.domain import allocate

    _DOMAIN = allocate()
    os.environ['AUV_TEST_DOMAIN_ID'] = str(_DOMAIN.id)
os.environ['ROS_DOMAIN_ID'] = os.environ['AUV_TEST_DOMAIN_ID']
