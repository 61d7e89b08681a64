"""Session-wide test environment: the project's DDS settings, and a ROS domain of our own.

Every test process (and every process a test starts) inherits these, so concurrent test runs on
this machine do not hear each other and nothing leaves loopback.
"""

import json
import os
import tempfile
from pathlib import Path

import pytest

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
              'test_readme_commands', 'test_truth_and_belief', 'test_navigation_e2e',
              'test_optimizer_plugin', 'test_comms_fault', 'test_architecture', 'test_bag_plot'}
#: Fixtures of a wider scope inside modules whose other tests may spread.
ONE_WORKER_FIXTURES = {'seed7', 'seed7_shared', 'seed8_live', 'big_recording', 'cut_off_twin',
                       'resumed', 'controls_sweep'}
#: Modules handed out first, longest first (wall seconds on one worker of ``make test``: a
#: module fixture's flights, a build), so that no worker is left with a long one while
#: the others have finished; the rest follow in collection order. ``make test`` keeps this order
#: (``--no-loadscope-reorder``) instead of xdist's largest-group-first.
FIRST = ('test_readme_commands', 'test_bench_tracking', 'test_mission_e2e', 'test_colcon_build',
         'test_navigation_e2e', 'test_truth_and_belief', 'test_campaign_runs',
         'test_bench_formation', 'test_soak', 'test_foxglove_bridge', 'test_record',
         'test_replay', 'test_formation_comms', 'test_cli_pipes', 'test_bad_messages',
         'test_vehicle_topics', 'test_bag_damage', 'test_recover', 'test_fuzz_parsers')
#: Test modules that are slow as a whole (whole missions, campaigns, a colcon build, sweeps,
#: a process per case): with every test that starts real ROS processes (the ``ros`` marker),
#: the ``slow`` tier, which ``make test-fast`` leaves out.
SLOW_MODULES = {'test_mission_e2e', 'test_campaign_runs', 'test_colcon_build',
                'test_readme_commands', 'test_bad_options', 'test_exit_codes',
                'test_bench_tracking', 'test_fuzz_parsers', 'test_soak', 'test_bench_formation',
                'test_peers', 'test_recover', 'test_convert', 'test_cli_pipes',
                'test_bag_damage', 'test_architecture', 'test_bench_mission',
                'test_bench_formation_controls', 'test_comms_fault',
                'test_signals_every_tool', 'test_optimizer_plugin', 'test_league',
                'test_sonar_topics', 'test_world_model_node', 'test_bench_perception',
                'test_record_backlog', 'test_signals_short_tools', 'test_nevergrad_adapter',
                'test_nav_node', 'test_nav_topics', 'test_navigation_e2e', 'test_replan_topics',
                'test_bench_navigation', 'test_twin_graph_replan'}


def groups_file(controller_pid: int) -> Path:
    """Where the first xdist worker leaves each grouped test's group for the controller."""
    return Path(tempfile.gettempdir()) / f'auv-xdist-groups-{controller_pid}.json'


def pytest_collection_modifyitems(config, items):
    """Group the tests that share a costly fixture on one xdist worker; mark the slow tier;
    put the long modules first (:data:`FIRST`), each module's tests together and in order."""
    rank = {module: k for k, module in enumerate(FIRST)}
    items.sort(key=lambda item: rank.get(item.path.stem, len(FIRST)))   # stable
    groups = {}
    for item in items:
        module = item.path.stem
        if module in ONE_WORKER:
            item.add_marker(pytest.mark.xdist_group(module))
        shared = ONE_WORKER_FIXTURES & set(getattr(item, 'fixturenames', ()))
        if shared:
            item.add_marker(pytest.mark.xdist_group(min(shared)))
        marker = item.get_closest_marker('xdist_group')
        if marker is not None:
            groups[item.nodeid] = str(marker.args[0] if marker.args
                                      else marker.kwargs.get('name', 'default'))
        if module in SLOW_MODULES or item.get_closest_marker('ros') is not None:
            item.add_marker(pytest.mark.slow)
    # xdist 3.8 marks a group by renaming the test's nodeid, which pytest 9 ignores (its nodeid
    # is derived from a structured id): the groups go to the controller's scheduler instead
    # (pytest_xdist_make_scheduler below). Every worker collects the same; the first writes.
    if os.environ.get('PYTEST_XDIST_WORKER') == 'gw0':
        groups_file(os.getppid()).write_text(json.dumps(groups))


@pytest.hookimpl(optionalhook=True)      # the peers venv runs its checks without xdist
def pytest_xdist_make_scheduler(config, log):
    """``--dist loadgroup``: xdist's scope scheduling, a scope being a test's group (the
    workers' :func:`pytest_collection_modifyitems`) or else the test alone."""
    if config.getvalue('dist') != 'loadgroup':
        return None
    from xdist.scheduler import LoadScopeScheduling

    class GroupScheduling(LoadScopeScheduling):
        """Whole groups to one worker, every other test to whichever worker is free."""

        groups: dict[str, str] | None = None

        def _split_scope(self, nodeid: str) -> str:
            if self.groups is None:
                path = groups_file(os.getpid())
                self.groups = json.loads(path.read_text()) if path.exists() else {}
                path.unlink(missing_ok=True)
            return self.groups.get(nodeid, nodeid)

    return GroupScheduling(config, log)
