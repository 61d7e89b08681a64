"""auv-bench mission's pieces that need no graph: the fleets it builds and the machine noise
it reports beside each figure."""

import math

import pytest

from auv_bench.mission import cpu_seconds, cpu_ticks, fleet_mission, grid_offsets, steal_share
from auv_planner.mission import load_mission


@pytest.mark.parametrize('n', [1, 3, 10, 25])
def test_a_fleet_is_n_vehicles_on_distinct_slots_leader_first(tmp_path, n):
    offsets = grid_offsets(n)
    assert offsets[0] == [0.0, 0.0, 0.0] and len({tuple(o) for o in offsets}) == n
    mission = load_mission(fleet_mission('paper-rich-same-source', n, tmp_path))
    assert mission.names == [f'auv{k}' for k in range(n)]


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
    full = {'mission': 'rich', 'completed': True, 'reason': 'arrived', 'sim_time_s': 655.0,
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

    scaling = [fleet(3, math.nan), fleet(10, 8.5, ok_unpinned=False)]
    text = markdown({'full': full, 'scaling': scaling, 'targets': targets(full, scaling)})
    assert ('| recorded, normal scheduling (`--sched normal`) (did not complete) | 24.0 | '
            '23.0 | 0 |') in text
    assert '| recorded, vehicles not pinned (`--no-pin`) | 27.0 | 21.0 | 2 |' in text
    rows = [line for line in text.splitlines() if line.startswith(('| 3 |', '| 10 |'))]
    assert rows[0].endswith('| yes | - | - |')
    assert rows[1].endswith('| yes | 8.5 / 35.0 | 9.5 / 33.0 (failed) |')
