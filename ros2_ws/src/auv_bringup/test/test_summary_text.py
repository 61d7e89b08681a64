"""What a partial or interrupted run's summary says: '-' (text) and null (JSON) where there is
no figure, the signal's exit status; the progress line's two figures along the path."""

import json
import math

import numpy as np
import pytest

from auv_bringup.launcher import path_progress
from auv_bringup.summary import (
    MissionSummary,
    Outcome,
    VehicleSummary,
    figure,
    format_summary,
    format_table,
)

NAN = math.nan


def partial(**changes) -> MissionSummary:
    """A run stopped at t = 5 s, before the formation counts (from 20 s) and any arrival."""
    fields = dict(
        mission='tiny', seed=1, dropout=0.3, outcome=Outcome.PARTIAL, reason='stopped',
        sim_time_s=5.0, wall_time_s=9.0, real_time_factor=NAN, steps=51,
        formation_error_rms_m=NAN, formation_error_max_m=NAN, formed_at_s=20.0,
        counted_from_s=20.0, sync_error_rms_s=0.0, arrival_spread_s=NAN,
        min_separation_m=15.0, min_clearance_m=17.9, safety_distance_m=5.0, bag='',
        vehicles=[VehicleSummary('auv0', 73.6, 0.5, 0.0, 50.19, NAN)])
    return MissionSummary(**{**fields, **changes})


def test_no_figure_is_a_dash_in_text_and_null_in_json():
    text = format_summary(partial())
    assert 'nan' not in text.lower()
    assert '(- real time' in text and 'not arrived' in text
    assert 'formation error - (it counts from t = 20 s; the run ended at 5.0 s)' in text
    d = json.loads(json.dumps(partial().as_dict()))
    assert d['formation_error_rms_m'] is None and d['vehicles'][0]['arrival_time_s'] is None
    assert 'nan' not in format_table([partial()]).lower()


def test_a_fleet_that_never_formed_says_so():
    text = format_summary(partial(formed_at_s=math.inf, counted_from_s=math.inf))
    assert 'formation error - (the fleet never formed)' in text


@pytest.mark.parametrize(('value', 'text'), [(1.234, '1.23 m'), (NAN, '-'), (math.inf, '-'),
                                             (None, '-')])
def test_figure(value, text):
    assert figure(value, '.2f', ' m') == text


@pytest.mark.parametrize(('stopped_by', 'code'), [('SIGINT', 130), ('SIGTERM', 143),
                                                  (None, 130)])
def test_an_interrupted_run_exits_with_its_signal_status(stopped_by, code):
    s = partial(outcome=Outcome.INTERRUPTED, stopped_by=stopped_by)
    assert s.exit_code == code and s.as_dict()['stopped_by'] == stopped_by
    assert partial().exit_code == 0 and partial(outcome=Outcome.DEGRADED).exit_code == 3


def test_progress_share_and_length_ahead_agree_along_the_path():
    # an L-shaped path: 30 m east, then 40 m north (70 m); its end is the goal slot
    path = (np.array([[0.0, 0, 0], [30, 0, 0], [30, 40, 0]]), np.array([0.0, 1, 2]))
    for p, done, ahead in [((0, 0, 0), 0.0, 70.0), ((15, 2, 0), 15 / 70, 55.0),
                           ((30, 10, 0), 40 / 70, 30.0), ((31, 45, 0), 1.0, 0.0)]:
        got = path_progress(path, np.array(p, float))
        assert got == pytest.approx((done, ahead))
        assert got[1] == pytest.approx(70 * (1 - got[0]))    # they tell the same story
    assert math.isnan(path_progress(None, np.zeros(3))[1])
