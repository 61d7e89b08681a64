"""A recorder that fails while it finishes the bag fails the run (auv_bringup.launcher)."""

from types import SimpleNamespace

import pytest

from auv_bringup.launcher import MissionRun
from auv_bringup.summary import Outcome


def run_with_recorder(returncode):
    """Just what :meth:`MissionRun.judge_recorder` reads: the supervisor's recorder child
    (None: no bag was asked for)."""
    def child(label):
        if returncode is None or label != 'recorder':
            raise StopIteration
        return SimpleNamespace(returncode=returncode,
                               tail=lambda n: 'auv-record: bag_0.mcap: cannot write: File too '
                                              'large; recording stopped after 11187 messages')
    return SimpleNamespace(sup=SimpleNamespace(child=child))


@pytest.mark.parametrize('code', [130, 143, 0])
def test_a_recorder_that_finished_its_bag_leaves_the_outcome(code):
    judged = MissionRun.judge_recorder(run_with_recorder(code), Outcome.COMPLETED, 'arrived')
    assert judged == (Outcome.COMPLETED, 'arrived')


@pytest.mark.parametrize('code, how', [(1, 'exit code 1'), (-9, 'killed by signal 9')])
def test_a_recorder_that_failed_while_finishing_fails_a_good_run(code, how):
    for outcome in (Outcome.COMPLETED, Outcome.PARTIAL, Outcome.DEGRADED):
        judged, reason = MissionRun.judge_recorder(run_with_recorder(code), outcome, 'arrived')
        assert judged is Outcome.FAILED
        assert reason.startswith(f'recorder died while finishing the bag ({how}): ')
        assert 'File too large' in reason and reason.endswith('the run itself: arrived')


def test_a_run_that_failed_already_or_has_no_bag_keeps_its_verdict():
    for outcome in (Outcome.FAILED, Outcome.INTERRUPTED):
        assert MissionRun.judge_recorder(run_with_recorder(1), outcome, 'x') == (outcome, 'x')
    assert (MissionRun.judge_recorder(run_with_recorder(None), Outcome.COMPLETED, 'arrived')
            == (Outcome.COMPLETED, 'arrived'))
