"""No start-up cost inside a plan's timer.

The first plan of a fresh process must not import anything (every module the planner needs is
imported when its module loads), so its ``time_s`` measures planning only; ``auv-plan`` loads no
plotting, ROS or bag library unless asked to. These are checked on what a fresh interpreter
imports, not on timings (which load on the machine would make flaky): the timings are
``auv-bench startup``'s.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

REPO = Path(__file__).resolve().parents[4]
MISSION = REPO / 'tests' / 'data' / 'tiny-mission.yaml'

# In a fresh interpreter: import what auv-plan and the planner node import, load the problem,
# then plan (a scenario, or a mission's fleet as the node does) and list what the plan imported.
PROBE = """
import json, sys
import numpy as np
from auv_planner.fleet import plan_fleet
from auv_planner.mission import load_mission
from auv_planner.planner import PlannerConfig, plan
from auv_planner.scenario import load_scenario
kind, name = sys.argv[1], sys.argv[2]
problem = load_mission(name) if kind == 'mission' else load_scenario(name)
before = set(sys.modules)
if kind == 'mission':
    fleet = plan_fleet(problem, lambda sc, rng: plan(sc, PlannerConfig(), rng),
                       np.random.default_rng(1))
    ok = len(fleet.paths) == len(problem.vehicles)
else:
    ok = bool(plan(problem, PlannerConfig(), seed=0).feasible)
print(json.dumps({'ok': ok, 'imported': sorted(set(sys.modules) - before)}))
"""


def random_field(path: Path, n: int, seed: int) -> Path:
    """A scenario file: n spheres in a 500 m cube, a third on the start-goal line."""
    from auv_planner.scenario import random_field as field

    path.write_text(yaml.safe_dump(field(n, np.random.default_rng(seed), path.stem)))
    return path


def probe(kind: str, name: str) -> dict:
    proc = subprocess.run([sys.executable, '-c', PROBE, kind, name], capture_output=True,
                          text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


@pytest.mark.parametrize('scenario', ['paper-free', 'paper-rich', 'random'])
def test_the_first_plan_of_a_process_imports_nothing(tmp_path, scenario):
    name = str(random_field(tmp_path / 'random-30.yaml', 30, 5)) if scenario == 'random' \
        else scenario
    result = probe('scenario', name)
    assert result['ok']
    assert result['imported'] == []


def test_the_first_fleet_plan_imports_nothing():
    """What the planner node does on start-up: every leg of a mission's fleet."""
    result = probe('mission', str(MISSION))
    assert result['ok']
    assert result['imported'] == []


def test_auv_plan_loads_no_plotting_ros_or_bag_library():
    code = ('import json, sys\nfrom auv_planner import cli\n'
            "rc = cli.main(['paper-moderate', '--json'])\n"
            "print(json.dumps({'rc': rc, 'modules': sorted(sys.modules)}), file=sys.stderr)")
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, check=False)
    result = json.loads(proc.stderr.strip().splitlines()[-1])
    assert result['rc'] == 0 and json.loads(proc.stdout)['feasible']
    roots = {m.split('.')[0] for m in result['modules']}
    assert not roots & {'matplotlib', 'rclpy', 'rosbags', 'mcap', 'dask', 'distributed',
                        'auv_bringup', 'auv_bag', 'PIL'}


# A fleet's paths as exact bytes, planned in a fresh interpreter.
FLEET_BYTES = """
import sys
import numpy as np
from auv_planner.fleet import plan_fleet
from auv_planner.mission import load_mission
from auv_planner.planner import PlannerConfig, plan
m = load_mission(sys.argv[1])
fleet = plan_fleet(m, lambda sc, r: plan(sc, PlannerConfig(), r), np.random.default_rng(7))
sys.stdout.write(b''.join(p.points.tobytes() + p.times.tobytes() for p in fleet.paths).hex())
"""


def test_a_plan_is_the_same_bit_for_bit_whatever_blas_threads_the_machine_runs():
    """A threaded BLAS sums in another order: with OPENBLAS_NUM_THREADS 1 and 2 the tiny
    mission's paths once differed in their last bits, and its flight by 2 cm."""
    import os

    out = {}
    for threads in ('1', '2'):
        env = {**os.environ, 'OPENBLAS_NUM_THREADS': threads}
        run = subprocess.run([sys.executable, '-c', FLEET_BYTES, str(MISSION)], env=env,
                             capture_output=True, text=True, timeout=120, check=True)
        out[threads] = run.stdout
    assert out['1'] and out['1'] == out['2']
