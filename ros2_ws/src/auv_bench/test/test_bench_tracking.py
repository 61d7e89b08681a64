"""auv-bench tracking's plant-mismatch sweep: the JSON rows, what they must show (sgn chatters,
mismatch costs accuracy, the switching term buys the robustness, the 20 % targets), and one short
flight through the real nodes with a mismatched plant that must match the in-process run.

The benchmark flies the whole 260 s manoeuvre; the tests fly its first part. The sweep's
properties (the rows' keys and bounds, sgn's chattering, the error growing with the mismatch)
show from the first seconds after the transient: 40 s of the speed-up. The targets and the
ablation need a flight well past 100 s: 150 s take the speed-up, the cruise and the whole 90
degree turn."""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from auv_bench import tracking as tr
from auv_control.smc import SmcGains, reaching_time_bound

REF = tr.manoeuvre()
INITIAL = np.array(tr.START) + np.array(tr.OFFSET)
SHORT_STEPS = 400                                   # 40 s: 10 s after the transient
LONG_STEPS = 1500                                   # 150 s: through the turn
SHORT = tuple(a[: SHORT_STEPS + 1] for a in REF)
LONG = tuple(a[: LONG_STEPS + 1] for a in REF)


@pytest.fixture(scope='module')
def sweep_rows():
    """Every percent and law of the sweep, on the short flight."""
    return tr.mismatch_sweep(SHORT, INITIAL)


@pytest.fixture(scope='module')
def sweep(sweep_rows):
    return json.loads(json.dumps([r.as_json() for r in sweep_rows]))   # as --json prints them


@pytest.fixture(scope='module')
def long_rows():
    """The rows the targets and the ablation judge (nominal, 20 % with and without K), on
    the long flight, as --json prints them."""
    rows = {'nominal': tr.mismatch_row(LONG, INITIAL, 0, tr.Law.BOUNDARY_LAYER),
            'target': tr.mismatch_row(LONG, INITIAL, tr.TARGET_PERCENT, tr.Law.BOUNDARY_LAYER),
            'ablation': tr.mismatch_ablation(LONG, INITIAL)}
    return json.loads(json.dumps({k: r.as_json() for k, r in rows.items()}))


def rows_of(sweep, law):
    return [tr.row_of(sweep, p, law) for p in tr.PERCENTS]


def test_rows_have_exactly_the_issue_keys_for_every_percent_and_law(sweep):
    assert {(r['percent'], r['law']) for r in sweep} == {
        (p, law) for p in (0, 10, 20, 30) for law in ('boundary-layer', 'sgn')}
    assert len(sweep) == 8
    for r in sweep:
        assert list(r) == ['percent', 'law', 'rms_position_m', 'rms_yaw_rad',
                           'reaching_time_s', 'reaching_bound_s', 'thrust_step_rms_n']
        assert isinstance(r['percent'], int)
        for key in ('rms_position_m', 'rms_yaw_rad', 'thrust_step_rms_n', 'reaching_time_s'):
            assert isinstance(r[key], float) and math.isfinite(r[key]) and r[key] > 0, (r, key)
        # null only where the gains guarantee nothing: beyond the design mismatch
        assert (r['reaching_bound_s'] is None) == (r['percent'] > 20), r


def test_sgn_chatters_where_the_boundary_layer_does_not(sweep):
    for layer, sgn in zip(rows_of(sweep, tr.Law.BOUNDARY_LAYER), rows_of(sweep, tr.Law.SGN),
                          strict=True):
        assert sgn['thrust_step_rms_n'] > 100 * layer['thrust_step_rms_n'], (layer, sgn)
        assert layer['thrust_step_rms_n'] < 5.0                 # N per step


def test_tracking_error_grows_with_the_mismatch(sweep):
    layer = [r['rms_position_m'] for r in rows_of(sweep, tr.Law.BOUNDARY_LAYER)]
    assert all(b > a for a, b in zip(layer, layer[1:], strict=False)), layer
    sgn = [r['rms_position_m'] for r in rows_of(sweep, tr.Law.SGN)]
    assert sgn[-1] > sgn[0], sgn


def test_the_switching_term_is_what_holds_the_vehicle_at_20_percent(long_rows):
    with_k, ablation = long_rows['target'], long_rows['ablation']
    assert list(ablation) == list(with_k)
    assert ablation['rms_position_m'] > 5 * with_k['rms_position_m'], (ablation, with_k)
    assert ablation['rms_yaw_rad'] > 2 * with_k['rms_yaw_rad']
    # without K the surface keeps leaving its layer long after the start (null: still
    # outside at the end of the 150 s flight)
    assert ablation['reaching_time_s'] is None or ablation['reaching_time_s'] > 100.0
    assert ablation['reaching_bound_s'] is None          # eq. 32 needs K > 0


def test_the_issue_targets_at_20_percent_and_the_nominal_bound(long_rows):
    row = long_rows['target']
    assert row['rms_position_m'] <= 0.5
    assert row['reaching_time_s'] <= row['reaching_bound_s']
    # the mismatch's bound is longer than the nominal one, which it reduces to at 0 %
    nominal = long_rows['nominal']
    # s(t_0) needs only the first step: the start and the reference's first sample
    s0 = tr.core_run('sat', tuple(a[:2] for a in REF), INITIAL).surface[0]
    outside = np.abs(s0) > np.array(SmcGains().phi)
    assert nominal['reaching_bound_s'] == pytest.approx(
        float(np.max(reaching_time_bound(SmcGains(), s0)[outside])))
    assert nominal['reaching_time_s'] <= nominal['reaching_bound_s']
    assert row['reaching_bound_s'] > nominal['reaching_bound_s']


def test_reaching_time_is_when_the_surface_enters_its_layer_for_good():
    t = np.arange(6) * 0.1
    phi = (0.1, 0.1, 0.1, 0.1)
    s = np.zeros((6, 4))
    s[:, 2] = [1.0, 0.05, 0.5, 0.05, 0.0, 0.0]          # in, out again, in for good at t[3]
    assert tr.reaching_time(t, s, phi) == pytest.approx(0.3)
    s[5, 0] = np.nan                                     # a missing last sample: not inside
    assert tr.reaching_time(t, s, phi) == math.inf
    assert tr.reaching_time(t, np.zeros((6, 4)), phi) == 0.0


@pytest.mark.ros
def test_a_mismatched_plant_flown_through_the_nodes_matches_the_core_run(sweep_rows,
                                                                          tmp_path: Path):
    """40 s of the manoeuvre through auv-clock, auv-sim (plant factors as a parameter) and
    auv-controller over DDS: equal to the in-process run of that plant, unlike the nominal."""
    ref = SHORT
    row = next(r for r in sweep_rows if r.percent == 20 and r.law is tr.Law.BOUNDARY_LAYER)
    assert row.worst_corner != tr.NOMINAL
    run = tr.dds_run(int(os.environ['AUV_TEST_DOMAIN_ID']), ref, INITIAL, tmp_path,
                    timeout=60.0, plant=row.worst_corner)
    out = tr.dds_control(ref, INITIAL, run, row)
    assert out['plant'] == list(row.worst_corner)
    assert out['core_max_pose_diff_m'] <= 1e-6
    assert out['nominal_max_pose_diff_m'] > 1e-3            # the plant reached the simulator
    assert out['rms_position_m'] == pytest.approx(out['core']['rms_position_m'], rel=1e-6)
    assert out['thrust_step_rms_n'] == pytest.approx(out['core']['thrust_step_rms_n'],
                                                     rel=1e-6)
