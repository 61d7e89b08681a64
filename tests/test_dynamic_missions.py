"""The shipped dynamic missions: each is its paper mission with obstacles off the chart, a sonar
on every hull and both re-planning layers on; in one of them the world moves."""

import pytest
import yaml

from auv_bringup.catalog import DYNAMIC_MISSIONS, find_mission
from auv_planner.mission import load_mission

LAYER_KEYS = {'sonar', 'replan', 'reactive'}


@pytest.mark.parametrize('name', DYNAMIC_MISSIONS)
def test_a_dynamic_mission_is_its_paper_mission_with_off_chart_obstacles_and_a_sonar(name):
    paper = name.rsplit('-', 1)[0]
    mine = yaml.safe_load(find_mission(name).read_text())
    base = yaml.safe_load(find_mission(paper).read_text())
    assert set(mine) - set(base) == LAYER_KEYS
    for key in set(base) - {'name', 'obstacles'}:
        assert mine[key] == base[key], key
    charted, extra = mine['obstacles'][:len(base['obstacles'])], \
        mine['obstacles'][len(base['obstacles']):]
    assert charted == base['obstacles']
    assert extra and all(o['known'] is False for o in extra)
    m = load_mission(find_mission(name))
    assert m.name == name and m.replan.replan_enabled and m.replan.reactive_enabled
    assert m.sonar is not None and m.sonar.range_m >= 100.0
    # the chart the planner sees is the paper mission's: the others are found on the way
    assert len(m.scenario.radii) == len(base['obstacles'])
    assert len(m.world) == len(mine['obstacles'])


def test_in_one_of_them_the_world_moves():
    extra = [o for name in DYNAMIC_MISSIONS
             for o in yaml.safe_load(find_mission(name).read_text())['obstacles']
             if o.get('known') is False]
    assert any('track' in o for o in extra) and any('appear_at' in o for o in extra)
