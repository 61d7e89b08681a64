"""Campaign files: the grid and the draws they expand to, the missions they generate, and the
one-line refusals of bad files (through ``auv-campaign``'s ``main`` in this process; one case,
and the closed pipe, through the real entry point as a process)."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from auv_campaign import Mode, load_campaign
from auv_campaign.campaign import MISSION_FAULTS, algorithm_label, generated_mission, run_id
from auv_campaign.cli import main as cli_main
from auv_planner.errors import ScenarioError
from auv_planner.mission import load_mission, parse_mission
from auv_planner.optimizers import registered_names
from auv_planner.validate import read_yaml

DATA = Path(__file__).resolve().parents[4] / 'tests' / 'data'
TINY = DATA / 'tiny-mission.yaml'
SHORT = DATA / 'short-mission.yaml'
CLI = str(Path(sys.executable).parent / 'auv-campaign')


def write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_the_grid_is_every_combination_once_with_ids_made_of_the_parameters():
    spec = {'missions': [str(TINY), str(SHORT)], 'seeds': [1, 2, 3], 'dropout': [0.0, 0.4],
            'model': ['bernoulli', 'gilbert-elliott'], 'until': 30}
    c = load_campaign(spec)
    runs = c.runs()
    names = [load_mission(TINY).name, load_mission(SHORT).name]
    expected = set(itertools.product(names, spec['model'], spec['dropout'], spec['seeds']))
    assert c.mode is Mode.GRID
    assert len(runs) == len(expected)
    assert {(r.mission, r.model, r.dropout, r.seed) for r in runs} == expected
    assert [r.id for r in runs] == [run_id(r.mission, r.model, r.dropout, r.faults, r.seed)
                                    for r in runs]
    assert len({r.id for r in runs}) == len(runs)
    assert {r.until for r in runs} == {30.0}
    assert load_campaign(spec).fingerprint() == c.fingerprint()  # stable across loads


def test_each_generated_mission_is_the_base_with_comms_and_faults_replaced():
    slow = [{'vehicle': 'auv1', 'at': 10.0, 'kind': 'thrust', 'scale': 0.5}]
    c = load_campaign({'missions': [str(TINY)], 'dropout': [0.6], 'model': ['bernoulli'],
                       'faults': {'none': [], 'slow': slow}})
    base = read_yaml(TINY)
    by_faults = {r.faults: r for r in c.runs()}
    assert set(by_faults) == {'none', 'slow'}
    for name, run in by_faults.items():
        data = yaml.safe_load(run.mission_yaml)
        m = parse_mission(data)
        assert (m.comms.dropout, m.comms.model.value) == (0.6, 'bernoulli')
        assert data.get('faults', []) == ([] if name == 'none' else slow)
        # everything else as in the base mission
        rest = {k: v for k, v in data.items() if k not in {'comms', 'faults'}}
        assert rest == {k: v for k, v in base.items() if k not in {'comms', 'faults'}}
        assert data['comms']['delay'] == base['comms']['delay']
    assert read_yaml(TINY) == base  # the base mapping was copied, not changed


def test_an_empty_fault_set_removes_the_missions_own_faults():
    base = {**read_yaml(TINY), 'faults': [{'vehicle': 'auv1', 'at': 5.0, 'kind': 'lost'}]}
    assert 'faults' not in generated_mission(base, dropout=None, model=None, faults=[])
    assert generated_mission(base, dropout=None, model=None, faults=None)['faults'] == \
        base['faults']


def test_left_out_axes_keep_each_missions_own_values(tmp_path):
    c = load_campaign(write(tmp_path / 'c.yaml', {'missions': [str(TINY)], 'seeds': {'count': 3}}))
    m = load_mission(TINY)
    runs = c.runs()
    assert [r.seed for r in runs] == [1, 2, 3]
    assert {(r.dropout, r.model, r.faults) for r in runs} == \
        {(m.comms.dropout, m.comms.model.value, MISSION_FAULTS)}
    assert c.name == 'c'


def test_relative_mission_paths_are_read_from_the_campaign_files_folder(tmp_path):
    (tmp_path / 'm').mkdir()
    (tmp_path / 'm' / 'tiny.yaml').write_text(TINY.read_text())
    c = load_campaign(write(tmp_path / 'c.yaml', {'missions': ['m/tiny.yaml']}))
    assert c.missions[0].path == (tmp_path / 'm' / 'tiny.yaml').resolve()


def test_draws_are_distinct_seeded_and_drawn_from_the_listed_values():
    spec = {'missions': [str(TINY)], 'seeds': {'count': 50}, 'dropout': [0.0, 0.2, 0.4],
            'model': ['bernoulli', 'gilbert-elliott'], 'draws': 12, 'seed': 7}
    a, b = load_campaign(spec).runs(), load_campaign(spec).runs()
    other = load_campaign({**spec, 'seed': 8}).runs()
    assert [r.id for r in a] == [r.id for r in b]
    assert [r.id for r in a] != [r.id for r in other]
    assert len({r.id for r in a}) == spec['draws']
    assert {r.dropout for r in a} <= set(spec['dropout'])
    assert {r.model for r in a} <= set(spec['model'])
    assert {r.seed for r in a} <= set(range(1, 51))


def test_a_dropout_range_is_drawn_uniformly_within_it_and_rounded():
    c = load_campaign({'missions': [str(TINY)], 'seeds': [1], 'draws': 40, 'seed': 3,
                       'dropout': {'min': 0.1, 'max': 0.5}})
    p = [r.dropout for r in c.runs()]
    assert len(p) == 40 and min(p) >= 0.1 and max(p) <= 0.5
    assert all(round(x, 4) == x for x in p)
    assert max(p) - min(p) > 0.2  # spread over the range, not stuck at one end


def test_more_draws_than_distinct_combinations_are_refused():
    with pytest.raises(ScenarioError, match='draws: more than the 4 distinct'):
        load_campaign({'missions': [str(TINY)], 'seeds': [1, 2], 'dropout': [0.0, 0.1],
                       'draws': 5})


BAD = [
    ({'missions': [str(TINY)], 'sedes': [1]}, 'sedes', 'unknown key'),
    ({'missions': [str(TINY)], 'dropout': [0.0, 1.5]}, 'dropout[1]', '1.5'),
    ({'missions': [str(TINY)], 'dropout': ['lots']}, 'dropout[0]', 'lots'),
    ({'missions': [str(TINY)], 'dropout': {'min': 0.0, 'max': 0.5}}, 'dropout', 'draws'),
    ({'missions': ['no-such-mission']}, 'missions[0]', 'no-such-mission'),
    ({'missions': [str(TINY)], 'model': ['morse']}, 'model[0]', 'morse'),
    ({'missions': [str(TINY)], 'seeds': [1, 1]}, 'seeds[1]', 'duplicate'),
    ({'missions': [str(TINY)], 'seeds': {'count': 0}}, 'seeds.count', '0'),
    ({'missions': [str(TINY)], 'until': -5}, 'until', '-5'),
    ({'missions': [str(TINY)], 'faults': {'slow': 'auv1'}}, 'faults.slow', 'auv1'),
    ({'missions': [str(TINY)], 'faults': {'slow': [{'vehicle': 'auv9', 'at': 1.0,
                                                     'kind': 'lost'}]}}, 'faults.slow', 'auv9'),
    ({'missions': [str(TINY)], 'draws': 0}, 'draws', '0'),
    ({'seeds': [1]}, 'missions', 'missing'),
]


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """``auv-campaign ARGV`` in this process: its exit status, stdout and stderr."""
    capsys.readouterr()
    code = cli_main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(('spec', 'key', 'shown'), BAD, ids=[b[1] for b in BAD])
def test_a_bad_campaign_file_exits_2_with_one_line_naming_the_key(tmp_path, capsys, spec, key,
                                                                  shown):
    path = write(tmp_path / 'bad.yaml', spec)
    code, _, err = run_cli([str(path), '--out', str(tmp_path / 'out')], capsys)
    lines = err.strip().splitlines()
    assert code == 2
    assert len(lines) == 1 and 'Traceback' not in err
    assert lines[0].startswith(f'auv-campaign: {path}: {key}')
    assert shown in lines[0]
    assert not (tmp_path / 'out').exists()  # refused before anything was written


def test_the_process_refuses_a_bad_campaign_file_in_one_line(tmp_path):
    """The process boundary once: exit status 2, one line on stderr, no traceback."""
    spec, key, shown = BAD[0]
    path = write(tmp_path / 'bad.yaml', spec)
    p = subprocess.run([CLI, str(path), '--out', str(tmp_path / 'out')], capture_output=True,
                       text=True, timeout=60)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and p.stdout == ''
    assert len(lines) == 1 and 'Traceback' not in p.stderr
    assert lines[0].startswith(f'auv-campaign: {path}: {key}') and shown in lines[0]
    assert not (tmp_path / 'out').exists()


def test_dry_run_lists_every_run_and_survives_a_closed_pipe(tmp_path, capsys):
    path = write(tmp_path / 'c.yaml', {'missions': [str(TINY)], 'seeds': {'count': 200}})
    code, out, _ = run_cli([str(path), '--dry-run'], capsys)
    assert code == 0 and len(out.splitlines()) == 200
    # the closed pipe is the process's own: the real entry point
    cut = subprocess.run(f'{CLI} {path} --dry-run | head -c 100', shell=True,
                         capture_output=True, text=True, timeout=60)
    assert cut.returncode == 0 and cut.stderr == '' and len(cut.stdout) == 100


def test_the_algorithm_axis_multiplies_the_grid_and_each_run_names_its_optimiser():
    spec = {'missions': [str(TINY)], 'seeds': [1, 2], 'algorithm': ['gwo', 'i-gwo']}
    runs = load_campaign(spec).runs()
    assert [(r.algorithm, r.seed) for r in runs] == [('gwo', 1), ('gwo', 2), ('i-gwo', 1),
                                                      ('i-gwo', 2)]
    for r in runs:
        assert r.params['algorithm'] == r.algorithm
        args = r.mission_args('m.yaml')
        assert args[args.index('--algorithm') + 1] == r.algorithm
        assert r.id == run_id(r.mission, r.model, r.dropout, r.faults, r.seed, r.algorithm)
        assert f'_{r.algorithm}_' in r.id
    assert len({r.id for r in runs}) == 4
    # the same missions whatever the optimiser: it is the planner's choice, not the mission's
    assert len({r.mission_yaml for r in runs}) == 1


def test_without_the_axis_runs_keep_their_ids_and_arguments_and_journal_the_default():
    plain = load_campaign({'missions': [str(TINY)], 'seeds': [1]}).runs()[0]
    assert plain.id == run_id(plain.mission, plain.model, plain.dropout, plain.faults, 1)
    assert '--algorithm' not in plain.mission_args('m.yaml')
    assert plain.params['algorithm'] == 'gwo'
    # --algorithm names the optimiser of every run of a file without the axis
    ga = load_campaign({'missions': [str(TINY)], 'seeds': [1, 2]}, algorithm='ga').runs()
    assert {r.algorithm for r in ga} == {'ga'}
    assert all(r.mission_args('m.yaml')[-2:] == ['--algorithm', 'ga'] for r in ga)
    assert plain.id not in {r.id for r in ga}     # a resumed campaign never mixes the two


def test_an_optimiser_in_a_file_label_is_safe_for_file_names():
    assert algorithm_label('nevergrad:CMA') == 'nevergrad-CMA'
    assert run_id('tiny', 'bernoulli', 0.4, 'none', 3, 'nevergrad:CMA') == \
        'tiny_nevergrad-CMA_bernoulli_p0.4_none_s3'


def test_draws_draw_the_optimiser_from_its_axis():
    spec = {'missions': [str(TINY)], 'seeds': {'count': 20}, 'dropout': [0.0, 0.2],
            'algorithm': ['gwo', 'ga', 'i-gwo'], 'draws': 15, 'seed': 4}
    runs = load_campaign(spec).runs()
    assert len({r.id for r in runs}) == 15
    assert {r.algorithm for r in runs} == set(spec['algorithm'])


#: A bad optimiser axis or option: the file, the command line's extra options, the key named,
#: what the line shows, and whether it lists the registered names.
BAD_OPTIMIZERS = [
    ({'missions': [str(TINY)], 'algorithm': ['gwo', 'no-such-optimizer']}, [],
     'algorithm[1]', "'no-such-optimizer'", True),
    ({'missions': [str(TINY)], 'algorithm': ['ga', 'ga']}, [], 'algorithm[1]', 'duplicate',
     False),
    ({'missions': [str(TINY)], 'algorithm': []}, [], 'algorithm', 'non-empty', False),
    ({'missions': [str(TINY)]}, ['--algorithm', 'no-such-optimizer'], '--algorithm',
     "'no-such-optimizer'", True),
    ({'missions': [str(TINY)], 'algorithm': ['gwo']}, ['--algorithm', 'ga'], 'algorithm',
     '--algorithm ga', False),
]


@pytest.mark.parametrize(('spec', 'extra', 'key', 'shown', 'lists'), BAD_OPTIMIZERS,
                         ids=['unknown', 'duplicate', 'empty', 'option-unknown',
                              'option-and-axis'])
def test_a_bad_optimiser_exits_2_in_one_line_before_anything_flies(tmp_path, capsys, spec, extra,
                                                                     key, shown, lists):
    path = write(tmp_path / 'bad.yaml', spec)
    code, _, err = run_cli([str(path), '--out', str(tmp_path / 'out'), *extra], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and 'Traceback' not in err
    assert lines[0].startswith(f'auv-campaign: {path}: {key}: ')
    assert shown in lines[0]
    assert (f'registered: {", ".join(registered_names())}' in lines[0]) is lists
    assert not (tmp_path / 'out').exists()
