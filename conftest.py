"""Session-wide test environment: DDS on localhost only, and a ROS domain of our own.

Every test process (and every process a test starts) inherits these, so concurrent test runs on
this machine do not hear each other and nothing leaves loopback.
"""

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('MPLBACKEND', 'Agg')
if 'AUV_TEST_DOMAIN_ID' not in os.environ:
    # Domains 1-100 are safe for Fast DDS port arithmetic; spread runs by pid.
    os.environ['AUV_TEST_DOMAIN_ID'] = str(1 + os.getpid() % 100)
os.environ['ROS_DOMAIN_ID'] = os.environ['AUV_TEST_DOMAIN_ID']
