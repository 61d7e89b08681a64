"""Session-wide test environment: the project's DDS settings, and a ROS domain of our own.

Every test process (and every process a test starts) inherits these, so concurrent test runs on
this machine do not hear each other and nothing leaves loopback.
"""

import os

from auv_common.dds import dds_defaults

dds_defaults()  # DDS on localhost only, with the project's Fast DDS profile
os.environ.setdefault('MPLBACKEND', 'Agg')
# A domain of our own, held for the session (auv_common.domain: missions and campaigns on
# this host allocate from the same lock files, so none of them can land in ours). Each pytest-
# xdist worker is a session of its own and takes its own domain: the controller's, which the
# workers inherit, would let two workers' graphs hear each other.
if 'AUV_TEST_DOMAIN_ID' not in os.environ or (
        'PYTEST_XDIST_WORKER' in os.environ
        and os.environ.get('AUV_TEST_DOMAIN_OWNER') != os.environ['PYTEST_XDIST_WORKER']):
    from auv_common.domain import allocate

    _DOMAIN = allocate()
    os.environ['AUV_TEST_DOMAIN_ID'] = str(_DOMAIN.id)
    os.environ['AUV_TEST_DOMAIN_OWNER'] = os.environ.get('PYTEST_XDIST_WORKER', 'main')
os.environ['ROS_DOMAIN_ID'] = os.environ['AUV_TEST_DOMAIN_ID']


#: Test modules whose module- or session-scoped fixtures fly or compute something once for
#: several tests. Under pytest-xdist (``make test``: ``--dist loadgroup``) each runs on one
#: worker, so that is done once; every other test goes to whichever worker is free.
ONE_WORKER = {'test_cli_pipes', 'test_shipped_missions', 'test_bench_tracking', 'test_peers',
              'test_fuzz_parsers', 'test_polish_roadmap', 'test_planner',
              'test_readme_commands'}
#: Fixtures of a wider scope inside modules whose other tests may spread.
ONE_WORKER_FIXTURES = {'seed7'}
#: Test modules that are slow as a whole (whole missions, campaigns, a colcon build, sweeps,
#: a process per case): with every test that starts real ROS processes (the ``ros`` marker),
#: the ``slow`` tier, which ``make test-fast`` leaves out.
SLOW_MODULES = {'test_mission_e2e', 'test_campaign_runs', 'test_colcon_build',
                'test_readme_commands', 'test_bad_options', 'test_exit_codes',
                'test_bench_tracking', 'test_fuzz_parsers', 'test_soak', 'test_bench_formation',
                'test_peers', 'test_recover', 'test_convert', 'test_cli_pipes',
                'test_bag_damage', 'test_architecture', 'test_bench_mission'}


def pytest_collection_modifyitems(config, items):
    """Group the tests that share a costly fixture on one xdist worker; mark the slow tier."""
    import pytest

    for item in items:
        module = item.path.stem
        if module in ONE_WORKER:
            item.add_marker(pytest.mark.xdist_group(module))
        shared = ONE_WORKER_FIXTURES & set(getattr(item, 'fixturenames', ()))
        if shared:
            item.add_marker(pytest.mark.xdist_group(min(shared)))
        if module in SLOW_MODULES or item.get_closest_marker('ros') is not None:
            item.add_marker(pytest.mark.slow)
