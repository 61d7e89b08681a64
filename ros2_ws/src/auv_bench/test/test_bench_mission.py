"""auv-bench mission's pieces that need no graph: the fleets it builds, what it refuses before
flying anything, and the machine noise it reports beside each figure."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from auv_bench.mission import (
    FLEET_GOAL,
    FLEET_START,
    FleetError,
    cpu_seconds,
    cpu_ticks,
    fleet_mission,
    grid_offsets,
    steal_share,
)
from auv_planner.mission import load_mission

TINY = Path(__file__).resolve().parents[4] / 'tests' / 'data' / 'tiny-mission.yaml'


# a full mission's record and a fleet's, as one round of the bench gives them
FULL = {'mission': 'rich', 'completed': True, 'reason': 'arrived', 'sim_time_s': 655.0,
        'real_time_factor': 30.0, 'wall_time_s': 21.8, 'worst_tracking_rms_m': 0.01,
        'formation_error_rms_m': 0.5, 'recorder_missing_steps': 0,
        'recorder_empty_topics': [], 'cpu_s': 20.0, 'steal': 0.0,
        'real_time_factor_unrecorded': 50.0, 'cpu_s_unrecorded': 12.0,
        'steal_unrecorded': 0.0, 'real_time_factor_apart': 20.0, 'cpu_s_apart': 40.0,
        'steal_apart': 0.0, 'apart_completed': True,
        'real_time_factor_normal': 24.0, 'cpu_s_normal': 23.0, 'steal_normal': 0.0,
        'normal_completed': False, 'real_time_factor_unpinned': 27.0,
        'cpu_s_unpinned': 21.0, 'steal_unpinned': 0.02, 'unpinned_completed': True}


def fleet(n, rtf_normal, ok_unpinned=True):
    return {'vehicles': n, 'ok': True, 'reason': 'partial', 'processes': n + 4,
            'vehicles_per_process': 1, 'real_time_factor': 11.0, 'steps': 1201,
            'wall_time_s': 11.0, 'cpu_s': 30.0, 'steal': 0.0, 'recorder_missing_steps': 0,
            'real_time_factor_normal': rtf_normal, 'cpu_s_normal': 35.0, 'normal_ok': True,
            'real_time_factor_unpinned': rtf_normal + 1, 'cpu_s_unpinned': 33.0,
            'unpinned_ok': ok_unpinned}


@pytest.mark.parametrize('n', [1, 3, 10, 25])
def test_a_fleet_is_n_vehicles_on_distinct_slots_leader_first(tmp_path, n):
    offsets = grid_offsets(n)
    assert offsets[0] == [0.0, 0.0, 0.0] and len({tuple(o) for o in offsets}) == n
    mission = load_mission(fleet_mission('paper-rich-same-source', n, tmp_path))
    assert mission.names == [f'auv{k}' for k in range(n)]
    # up to 25 vehicles the grid fits where the figures were measured: the same flight
    np.testing.assert_array_equal(mission.vehicles[0].start, FLEET_START)
    np.testing.assert_array_equal(mission.goal_of(0), FLEET_GOAL)


@pytest.mark.parametrize('n', [50, 100])
def test_a_wide_fleet_moves_inward_until_every_start_and_slot_is_inside_the_bounds(tmp_path, n):
    mission = load_mission(fleet_mission('paper-rich-same-source', n, tmp_path))  # validates
    sc = mission.scenario
    points = np.array([p for k, v in enumerate(mission.vehicles)
                       for p in (v.start, mission.goal_of(k))])
    assert len(mission.vehicles) == n
    assert (points >= sc.lower + sc.safety_distance - 1e-9).all()
    assert (points <= sc.upper - sc.safety_distance + 1e-9).all()
    # still a long flight, along the same diagonal
    assert np.linalg.norm(mission.goal_of(0) - np.array(mission.vehicles[0].start)) > 500


def test_a_fleet_the_box_cannot_hold_is_refused_naming_its_width(tmp_path):
    load_mission(fleet_mission(TINY, 3, tmp_path))        # a 100 m box holds three
    with pytest.raises(FleetError, match=r"50 vehicles' slots span 104 m along x"):
        fleet_mission(TINY, 50, tmp_path)
    with pytest.raises(FleetError, match='at least 1 vehicle'):
        fleet_mission(TINY, 0, tmp_path)


@pytest.mark.parametrize(('argv', 'says'), [
    (['--fleets', '3,50', '--mission', str(TINY)], "--fleets 50: 50 vehicles' slots span"),
    (['--fleets', '3', '--control-fleets', '10'], '--control-fleets: [10] not among'),
    (['--fleets', '0'], '--fleets: every fleet needs at least 1 vehicle'),
    (['--fleets', 'x'], '--fleets: not a list of whole numbers'),
    (['--until', '0'], '--until: must be positive'),
    (['--pair-until', 'nan'], '--pair-until: must be positive'),
    (['--mission', 'no-such-mission'], '--mission no-such-mission:'),
    (['--control-fleets', '7'], '--control-fleets: [7] not among --fleets'),
])
def test_what_cannot_fly_is_refused_in_one_line_before_anything_flies(tmp_path, capsys,
                                                                       monkeypatch, argv, says):
    from auv_bench import mission as bench

    def no_flight(*args, **kwargs):
        raise AssertionError('flew before refusing')

    monkeypatch.setattr(bench, 'run_mission', no_flight)
    out = tmp_path / 'out'
    assert bench.main([*argv, '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f'auv-bench mission: {says}'), err
    assert not out.exists() or not any(out.iterdir())     # no half-built round left behind


def test_steal_is_the_stolen_share_of_the_ticks_between_two_readings():
    assert steal_share((10, 1000), (60, 2000)) == pytest.approx(0.05)
    assert math.isnan(steal_share(None, (1, 2))) and math.isnan(steal_share((5, 9), (5, 9)))
    before = cpu_ticks()
    sum(i * i for i in range(200_000))                 # let a few ticks pass
    share = steal_share(before, cpu_ticks())
    assert math.isnan(share) or 0.0 <= share <= 1.0


def test_cpu_seconds_count_this_process_and_its_reaped_children():
    import subprocess
    import sys

    before = cpu_seconds()
    subprocess.run([sys.executable, '-c', 'sum(i * i for i in range(3_000_000))'], check=True)
    assert cpu_seconds() - before > 0.05


def test_rounds_combine_into_medians_with_ranges_and_the_worst_of_what_must_hold():
    from auv_bench.mission import combine, figure

    rounds = [{'vehicles': 10, 'ok': True, 'reason': 'partial', 'real_time_factor': 9.0,
               'recorder_missing_steps': 0, 'recorder_empty_topics': []},
              {'vehicles': 10, 'ok': False, 'reason': 'clock died', 'real_time_factor': 14.0,
               'recorder_missing_steps': 3, 'recorder_empty_topics': ['/auv1/odom']},
              {'vehicles': 10, 'ok': True, 'reason': 'partial', 'real_time_factor': 12.0,
               'recorder_missing_steps': 0, 'recorder_empty_topics': []}]
    x = combine(rounds)
    assert x['vehicles'] == 10 and isinstance(x['vehicles'], int)   # the same in each round
    assert x['real_time_factor'] == 12.0 and x['real_time_factor_range'] == [9.0, 14.0]
    assert x['ok'] is False and x['reason'] == 'clock died'         # a failed round shows
    assert x['recorder_missing_steps'] == 3 and x['recorder_empty_topics'] == ['/auv1/odom']
    assert figure(x, 'real_time_factor') == '12.0 [9.0-14.0]'
    one = combine(rounds[:1])
    assert 'real_time_factor_range' not in one and figure(one, 'real_time_factor') == '9.0'


def test_a_round_of_nan_figures_is_left_out_of_the_median():
    from auv_bench.mission import combine

    x = combine([{'real_time_factor': math.nan}, {'real_time_factor': 20.0},
                 {'real_time_factor': 30.0}])
    assert x['real_time_factor'] == 25.0 and x['real_time_factor_range'] == [20.0, 30.0]
    assert math.isnan(combine([{'steal': math.nan}, {'steal': math.nan}])['steal'])


def test_the_worst_tracking_of_the_rounds_is_nan_if_any_round_has_none_and_fields_must_agree():
    from auv_bench.mission import combine

    for order in ([math.nan, 1.0], [1.0, math.nan]):
        x = combine([{'worst_tracking_rms_m': v} for v in order])
        assert math.isnan(x['worst_tracking_rms_m'])
    assert combine([{'worst_tracking_rms_m': 0.5}, {'worst_tracking_rms_m': 2.0}])[
        'worst_tracking_rms_m'] == 2.0
    with pytest.raises(ValueError, match='disagree'):
        combine([{'a': 1.0}, {'a': 1.0, 'b': 2.0}])


def test_the_report_shows_each_placement_control_where_it_was_flown():
    from auv_bench.mission import CONTROLS, markdown, targets

    assert set(CONTROLS) == {'normal', 'unpinned'}
    full = dict(FULL)

    scaling = [fleet(3, math.nan), fleet(10, 8.5, ok_unpinned=False)]
    text = markdown({'full': full, 'scaling': scaling, 'targets': targets(full, scaling)})
    assert ('| recorded, normal scheduling (`--sched normal`) (did not complete) | 24.0 | '
            '23.0 | 0 |') in text
    assert '| recorded, vehicles not pinned (`--no-pin`) | 27.0 | 21.0 | 2 |' in text
    rows = [line for line in text.splitlines() if line.startswith(('| 3 |', '| 10 |'))]
    assert rows[0].endswith('| yes | - | - |')
    assert rows[1].endswith('| yes | 8.5 / 35.0 | 9.5 / 33.0 (failed) |')


def test_the_controls_fly_the_target_fleet_by_default_only_when_it_is_among_the_fleets():
    from auv_bench.mission import control_fleets

    assert control_fleets(None, [1, 3, 6, 10, 25]) == {10}
    assert control_fleets(None, [50]) == set()          # `--fleets 50` alone: no control runs
    assert control_fleets('3,6', [3, 6]) == {3, 6} and control_fleets('', [10]) == set()


def test_each_control_is_its_mission_without_the_features_blocks(tmp_path):
    from auv_bench.mission import PAIRS, control_pair
    from auv_planner.validate import read_yaml

    assert [p.key for p in PAIRS] == ['sonar', 'traffic', 'navigation']
    for pair in PAIRS:
        on, off = control_pair(tmp_path, pair)
        full, bare = read_yaml(on), read_yaml(off)
        assert set(pair.blocks) <= set(full) and not set(pair.blocks) & set(bare)
        assert {k: v for k, v in full.items() if k not in (*pair.blocks, 'name')} == \
            {k: v for k, v in bare.items() if k != 'name'}
        on_m, off_m = load_mission(on), load_mission(off)
        assert len(off_m.world) == len(on_m.world)        # the same world
        if pair.key in ('sonar', 'traffic'):              # ... unseen
            assert on_m.sonar is not None and off_m.sonar is None
            assert not off_m.replan.replan_enabled
            # perception alone, or with both re-planning layers
            assert on_m.replan.replan_enabled == on_m.replan.reactive_enabled \
                == (pair.key == 'traffic')
        else:                                             # ... flown on the truth
            assert on_m.navigation.active and off_m.navigation is None
            assert off_m.comms == on_m.comms


def test_the_report_gives_each_cost_as_a_paired_ratio_and_judges_it():
    from auv_bench.mission import combine, targets

    rounds = [{'real_time_factor_on': on, 'cpu_s_on': 30.0, 'on_ok': True, 'reason_on': 'x',
               'real_time_factor_off': off, 'cpu_s_off': 20.0, 'off_ok': True,
               'reason_off': 'x', 'ratio': on / off} for on, off in ((9.0, 10.0), (5.0, 10.0),
                                                                    (7.5, 10.0))]
    cost = combine(rounds)
    assert cost['ratio'] == pytest.approx(0.75) and cost['ratio_range'] == [0.5, 0.9]
    full = {'completed': True, 'reason': 'arrived', 'real_time_factor': 30.0,
            'recorder_missing_steps': 0, 'recorder_empty_topics': [],
            'worst_tracking_rms_m': 0.1}
    judged = {t['what'].split()[0]: t for t in targets(
                  full, [], {'sonar': cost, 'traffic': cost, 'navigation': cost})
              if t['what'].startswith(('sonar', 'traffic', 'navigation'))}
    assert not judged['sonar']['ok'] and judged['navigation']['ok']     # 0.8x and 0.7x
    assert judged['traffic']['ok']                                      # 0.6x
    assert judged['sonar']['value'] == pytest.approx(0.75)
    assert [t for t in targets(full, [], {}) if 'paired' in t['what']] == []


def test_each_round_flown_leaves_a_report_of_the_rounds_so_far(tmp_path, monkeypatch):
    import auv_bench.mission as bench

    def cost(on, off):
        return {'real_time_factor_on': on, 'cpu_s_on': 9.0, 'on_ok': True, 'reason_on': 'x',
                'real_time_factor_off': off, 'cpu_s_off': 7.0, 'off_ok': True,
                'reason_off': 'x', 'ratio': on / off}

    flown = []

    def one_round(mission, fleets, until, seed, work, tag, **_):
        if flown:                                        # the machine goes down in round 2
            raise KeyboardInterrupt
        flown.append(tag)
        return {'full': dict(FULL), 'scaling': [fleet(3, math.nan)]}

    monkeypatch.setattr(bench, 'one_round', one_round)
    monkeypatch.setattr(bench, 'pair_round', lambda key, *a, **k: cost(45.0, 50.0))
    out = tmp_path / 'bench'
    with pytest.raises(KeyboardInterrupt):
        bench.main(['--repeat', '2', '--fleets', '3', '--out', str(out)])
    assert flown == ['round 1/2: ']
    saved = json.loads((out / 'mission.json').read_text())
    assert saved['repeat'] == 1 and saved['planned_rounds'] == 2
    assert saved['sonar']['ratio'] == pytest.approx(0.9)
    assert [t['ok'] for t in saved['targets'] if t['what'].startswith('sonar')] == [True]
    text = (out / 'mission.md').read_text()
    assert '(partial: 1 of 2 rounds flown)' in text and '| 3 | 7, a vehicle each |' in text
    assert not list(out.glob('*.tmp'))


def test_a_run_that_dies_in_its_first_round_leaves_no_earlier_report_in_its_place(
        tmp_path, monkeypatch):
    import auv_bench.mission as bench

    out = tmp_path / 'bench'
    out.mkdir()
    for old in ('mission.md', 'mission.json'):
        (out / old).write_text('an earlier run\n')

    def one_round(*_, **__):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, 'one_round', one_round)
    with pytest.raises(KeyboardInterrupt):
        bench.main(['--repeat', '3', '--fleets', '3', '--out', str(out)])
    assert not (out / 'mission.md').exists() and not (out / 'mission.json').exists()


def test_a_pairs_added_cpu_is_split_by_kind_of_process_largest_first():
    from auv_bench.mission import added_cpu_text
    from auv_bringup.summary import cpu_groups, cpu_text

    on = {'auv0/vehicle': 6.0, 'auv1+auv2/vehicle': 9.0, 'recorder': 5.5, 'launcher': 4.0,
          'comms': 1.0}
    assert cpu_groups(on) == {'vehicles': 15.0, 'recorder': 5.5, 'launcher': 4.0, 'comms': 1.0}
    assert cpu_text(on) == ('vehicles 15.0 s (2 processes), recorder 5.5 s, launcher 4.0 s, '
                            'comms 1.0 s (25.5 s)')
    record = {'cpu_added_vehicles': 11.9, 'cpu_added_recorder': 2.6,
              'cpu_added_launcher': 1.8, 'cpu_added_comms': 0.6, 'cpu_added_clock': -0.1,
              'cpu_added_planner': math.nan}
    assert added_cpu_text(record) == ('vehicles +11.9 s, recorder +2.6 s, launcher +1.8 s, '
                                      'comms +0.6 s, clock -0.1 s, planner -')
