"""``auv-bench startup --registry``: both arms plan the same path; the stand-in replaces the
registry; pairs alternate their order. What is checked is what ran, not how long it took."""

import json
import subprocess
import sys

from auv_bench import startup


def test_without_the_registry_the_stand_in_is_what_the_planner_calls():
    code = startup.WITHOUT_REGISTRY.replace(
        'sys.exit(main())',
        'rc = main()\nopt = sys.modules["auv_planner.optimizers"]\n'
        'print(json.dumps([rc, getattr(opt, "__file__", None)]))').replace(
        'import sys, types', 'import json, sys, types')
    out = subprocess.run([sys.executable, '-c', code, 'paper-free', '--json', '--seed', '3'],
                         capture_output=True, text=True, timeout=120, check=True)
    plan_json, probe = out.stdout.strip().splitlines()[-2:]
    assert json.loads(probe) == [0, None]       # a module made in memory, no file behind it
    assert json.loads(plan_json)['optimizer'] == 'gwo (auv_planner 0.1.0)'


def test_registry_pairs_alternate_and_both_arms_plan_the_same_path():
    r = startup.measure_registry('paper-free', 2, 3)
    assert [p['first'] for p in r['pairs']] == ['with', 'without']
    assert r['same_path'] is True
    assert all(p['cpu_s_with'] > 0 and p['cpu_s_without'] > 0 for p in r['pairs'])
    diffs = sorted(p['cpu_s_with'] - p['cpu_s_without'] for p in r['pairs'])
    assert r['cpu_diff_s']['median'] == (diffs[0] + diffs[1]) / 2
    text = startup.registry_markdown(r)
    assert 'same path in every pair: yes' in text and text.count('\n| ') == 3


def test_a_bad_registry_scenario_is_one_line_exit_2(capsys):
    assert startup.main(['--registry', '--registry-scenario', 'paper-nowhere']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        "auv-bench startup: --registry-scenario 'paper-nowhere': ")
