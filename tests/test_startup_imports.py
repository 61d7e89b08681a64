"""Start-up cost: a mission's processes import no heavy package they never use.

Importing scipy costs about 0.9 CPU s per process on the reference host, more than the
interpreter, numpy and rclpy together; matplotlib, pandas and Dask are heavier still. Of a
mission's processes only the planner plans (and needs scipy); the channel, the clock, the
recorder and the launcher with its monitor must start without any of them. Each entry module
is imported in turn in one fresh interpreter (no ROS is started), and the heavy packages that
appeared with each are named.
"""

from __future__ import annotations

import json
import subprocess
import sys

#: Packages no process below needs at start-up (each costs ~1 CPU s or more to import).
HEAVY = ('scipy', 'matplotlib', 'pandas', 'dask', 'distributed')
#: The entry modules of the processes of a mission that never plan, as their console scripts
#: import them.
ENTRY_MODULES = ('auv_formation.comms_node', 'auv_sim.clock_node', 'auv_bag.record_node',
                 'auv_bringup.mission', 'auv_bringup.monitor_node', 'auv_bringup.vehicle_node',
                 'auv_nav.nav_node')

_PROBE = r'''
import importlib, json, sys
heavy = set(sys.argv[1].split(','))
out = {}
for name in sys.argv[2:]:
    before = {m.split('.')[0] for m in sys.modules}
    importlib.import_module(name)
    out[name] = sorted(heavy & ({m.split('.')[0] for m in sys.modules} - before))
print(json.dumps(out))
'''


def heavy_imports(modules: tuple[str, ...]) -> dict[str, list[str]]:
    """The packages of :data:`HEAVY` each module of ``modules`` brought in, imported in order
    in one fresh interpreter."""
    done = subprocess.run([sys.executable, '-c', _PROBE, ','.join(HEAVY), *modules],
                          capture_output=True, text=True, timeout=120, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_processes_that_never_plan_import_no_heavy_package():
    found = heavy_imports(ENTRY_MODULES)
    assert set(found) == set(ENTRY_MODULES)
    assert {m: pkgs for m, pkgs in found.items() if pkgs} == {}


def test_the_probe_sees_a_heavy_import():
    # the planner's node plans with scipy: the probe must notice it there
    found = heavy_imports(('auv_planner.planner_node',))
    assert 'scipy' in found['auv_planner.planner_node']
