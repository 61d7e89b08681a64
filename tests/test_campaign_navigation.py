"""Navigation as a campaign axis: named navigation blocks, each the generated mission's
``navigation:``, checked by the mission schema before anything flies, in the run ids, the
journal rows, the cells and the table."""

import json
from pathlib import Path

import pytest
import yaml

from auv_campaign import cli
from auv_campaign.campaign import MISSION_NAVIGATION, parse_campaign
from auv_campaign.execute import describe
from auv_campaign.summary import markdown, metric, summarise
from auv_planner.errors import ScenarioError

DATA = Path(__file__).resolve().parent / 'data'
BLOCKS = {'truth': {'model': 'truth'},
          'usbl': {'model': 'ins-dvl', 'fixes': ['usbl']},
          'dead-reckoning': {'model': 'ins-dvl', 'fixes': []}}


def campaign(**extra):
    return parse_campaign({'missions': ['tiny-mission.yaml'], 'seeds': [1, 2], **extra},
                          base_dir=DATA)


def test_each_block_is_a_run_of_its_own_with_the_block_in_its_mission_and_its_id():
    c = campaign(navigation=BLOCKS)
    runs = c.run_specs
    assert len(runs) == 3 * 2
    assert [r.id for r in runs[:2]] == ['tiny_gilbert-elliott_p0.3_mission_nav-truth_s1',
                                        'tiny_gilbert-elliott_p0.3_mission_nav-truth_s2']
    for r in runs:
        data = yaml.safe_load(r.mission_yaml)
        assert data['navigation'] == BLOCKS[r.navigation]
        assert r.params['navigation'] == r.navigation
        assert data['comms'] == yaml.safe_load((DATA / 'tiny-mission.yaml').read_text())['comms']
    assert describe(c)['navigation'] == BLOCKS


def test_without_the_axis_the_runs_keep_their_ids_and_missions():
    c = campaign()
    assert [r.id for r in c.run_specs] == ['tiny_gilbert-elliott_p0.3_mission_s1',
                                           'tiny_gilbert-elliott_p0.3_mission_s2']
    assert all(r.navigation == MISSION_NAVIGATION for r in c.run_specs)
    assert all('navigation' not in yaml.safe_load(r.mission_yaml) for r in c.run_specs)


def test_draws_pick_the_navigation_too_and_keep_a_campaign_without_it_as_it_was():
    plain = campaign(draws=2, dropout={'min': 0.0, 'max': 0.5}, seed=4)
    one = campaign(draws=2, dropout={'min': 0.0, 'max': 0.5}, seed=4,
                   navigation={'usbl': BLOCKS['usbl']})
    assert [r.dropout for r in plain.run_specs] == [r.dropout for r in one.run_specs]
    several = campaign(draws=6, dropout={'min': 0.0, 'max': 0.5}, navigation=BLOCKS)
    assert {r.navigation for r in several.run_specs} <= set(BLOCKS)
    assert len({r.navigation for r in several.run_specs}) > 1


@pytest.mark.parametrize('navigation, key, words', [
    ([{'model': 'truth'}], 'navigation', 'mapping of named navigation blocks'),
    ({}, 'navigation', 'mapping of named navigation blocks'),
    ({'bad name': {'model': 'truth'}}, 'navigation.bad name', 'letters, digits'),
    ({'x': 'ins-dvl'}, 'navigation.x', 'must be a navigation block'),
    ({'x': {'model': 'gps'}}, 'navigation.x', 'navigation.model'),
    ({'x': {'model': 'ins-dvl', 'fixes': ['ranging']}}, 'navigation.x', 'ranging'),
])
def test_a_bad_block_is_refused_naming_its_key(navigation, key, words):
    with pytest.raises(ScenarioError) as err:
        campaign(navigation=navigation)
    assert err.value.key == key, str(err.value)
    assert words in str(err.value)
    assert '\n' not in str(err.value)


def test_two_labels_that_join_into_one_id_are_refused():
    with pytest.raises(ScenarioError, match='share the run id'):
        campaign(faults={'a': [], 'a_nav-b': []},    # a + b_nav-c = a_nav-b + c
                 navigation={'b_nav-c': {'model': 'truth'}, 'c': {'model': 'truth'}},
                 seeds=[1])
    # the plain case of the same labels is fine
    assert len(campaign(faults={'a': []}, navigation={'b': {'model': 'truth'}}).run_specs) == 2


def row(navigation: str, seed: int, errors: list[float] | None) -> dict:
    vehicles = [{'name': f'auv{k}',
                 'navigation': None if errors is None else {'error_rms_m': e}}
                for k, e in enumerate(errors or [0.0, 0.0])]
    return {'id': f'tiny_b_p0_none_nav-{navigation}_s{seed}', 'attempt': 1, 'ok': True,
            'reason': '', 'mission': 'tiny', 'seed': seed, 'dropout': 0.0, 'model': 'bernoulli',
            'faults': 'none', 'navigation': navigation, 'algorithm': 'gwo',
            'summary': {'outcome': 'completed', 'formation_error_rms_m': 0.5,
                        'arrival_spread_s': 1.0, 'min_separation_m': 12.0,
                        'min_clearance_m': 3.0, 'vehicles': vehicles}}


def test_cells_split_by_navigation_and_spread_the_worst_vehicle_s_error():
    rows = ([row('truth', s, None) for s in (1, 2, 3)]
            + [row('usbl', s, [1.0 * s, 2.0 * s]) for s in (1, 2, 3)])
    s = summarise(rows, seed=3)
    assert [(c.navigation, c.runs) for c in s.cells] == [('truth', 3), ('usbl', 3)]
    truth, usbl = s.cells
    assert truth.metrics['navigation_error_rms_m'].n == 0
    assert usbl.metrics['navigation_error_rms_m'].median == pytest.approx(4.0)   # 2, 4, 6
    assert [c['navigation'] for c in s.as_dict()['cells']] == ['truth', 'usbl']
    assert json.loads(json.dumps(s.as_dict(), allow_nan=False))['cells'][1]['runs'] == 3
    md = markdown(s)
    assert '| algorithm | navigation | dropout |' in md and 'navigation error RMS m' in md
    assert '| tiny | bernoulli | none | gwo | usbl | 0 | 3 | 3 | 3 | 100% |' in md
    assert [c.line for c in s.cells] == ['tiny / bernoulli / none / truth',
                                         'tiny / bernoulli / none / usbl']
    assert metric(rows[0]['summary'], 'navigation_error_rms_m') is None
    assert metric(rows[3]['summary'], 'formation_error_rms_m') == 0.5


def test_a_table_without_navigation_has_no_navigation_columns():
    rows = [{**row('truth', s, None), 'navigation': None} for s in (1, 2)]
    md = markdown(summarise(rows))
    assert '| algorithm | dropout |' in md and 'navigation' not in md


def test_auv_campaign_lists_a_navigation_axis_without_flying(tmp_path, capsys):
    """The CLI's dry run on the file as a user writes it: every run named, nothing flown; a
    bad block is one line naming its key, exit 2."""
    path = tmp_path / 'nav.yaml'
    path.write_text(yaml.safe_dump({'missions': [str(DATA / 'tiny-mission.yaml')],
                                    'navigation': BLOCKS, 'until': 5}, sort_keys=False))
    assert cli.main([str(path), '--dry-run']) == 0
    runs = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r['navigation'] for r in runs] == list(BLOCKS)
    assert all(r['id'].endswith(f'nav-{r["navigation"]}_s1') for r in runs)
    bad = path.with_name('bad.yaml')
    bad.write_text(yaml.safe_dump({'missions': [str(DATA / 'tiny-mission.yaml')],
                                   'navigation': {'x': {'model': 'gps'}}}))
    assert cli.main([str(bad), '--dry-run']) == 2
    err = capsys.readouterr().err
    assert err.startswith('auv-campaign: ') and 'navigation.x' in err, err
    assert len(err.strip().splitlines()) == 1
