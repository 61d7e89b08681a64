"""Once until recovered: one line per (input, reason) in a burst, one when the input is valid."""

from auv_common.badinput import DETAIL_LIMIT, BadInput


def make():
    warn, info = [], []
    return BadInput(warn.append, info.append), warn, info


def test_a_burst_is_one_line_and_its_end_another():
    log, warn, info = make()
    assert log.valid('odom') == 0 and not warn and not info      # nothing bad: silent
    logged = [log.bad('odom', 'not finite', 'zero thrust', f'x=nan at step {k}')
              for k in range(5)]
    assert logged == [True, False, False, False, False]
    assert warn == ['odom: not finite (x=nan at step 0); zero thrust '
                    '(logged once until odom is valid again)']
    assert log.pending('odom') == 5
    assert log.valid('odom') == 5
    assert info == ['odom valid again after 5 bad messages (not finite: 5)']
    assert log.valid('odom') == 0 and len(info) == 1              # recovered once only
    assert log.pending('odom') == 0 and log.total == {'odom': 5}


def test_a_later_burst_is_logged_again():
    log, warn, info = make()
    log.bad('/clock', 'went backwards', 'ignored')
    log.valid('/clock')
    log.bad('/clock', 'went backwards', 'ignored')
    assert len(warn) == 2 and warn[0] == warn[1] == (
        '/clock: went backwards; ignored (logged once until /clock is valid again)')
    assert log.valid('/clock') == 1
    assert info[-1] == '/clock valid again after 1 bad message (went backwards: 1)'
    assert log.total == {'/clock': 2}


def test_each_reason_and_each_input_is_logged_on_its_own():
    log, warn, info = make()
    for _ in range(3):
        log.bad('path', 'not finite', 'kept the last valid path')
        log.bad('path', 'no poses', 'kept the last valid path')
        log.bad('reference', 'not finite', 'kept the last valid reference')
    assert [w.split(';')[0] for w in warn] == ['path: not finite', 'path: no poses',
                                               'reference: not finite']
    log.valid('reference')                       # another input's recovery leaves path bad
    assert info == ['reference valid again after 3 bad messages (not finite: 3)']
    log.bad('path', 'no poses', 'kept the last valid path')
    assert len(warn) == 3                        # path's burst goes on: nothing new
    log.valid('path')
    assert info[-1] == 'path valid again after 7 bad messages (not finite: 3, no poses: 4)'


def test_one_log_function_serves_both():
    lines = []
    log = BadInput(lines.append)
    log.bad('thrust', 'beyond the limits', 'saturated')
    log.valid('thrust')
    assert len(lines) == 2 and lines[1].startswith('thrust valid again after 1 bad message')


def test_a_long_detail_is_cut():
    log, warn, _ = make()
    log.bad('path', 'not finite', 'ignored', 'x' * 1000)
    assert f'({"x" * (DETAIL_LIMIT - 3)}...); ignored' in warn[0]
    assert len(warn[0]) < DETAIL_LIMIT + 100


def test_a_reason_that_keeps_coming_back_backs_off_to_powers_of_ten():
    log, warn, info = make()
    for _ in range(250):                          # a rogue message between every two real ones
        log.bad('imu', 'stamp off its schedule', 'ignored')
        log.valid('imu')
    bursts = [1, 2, 3, 10, 100]
    assert len(warn) == len(info) == len(bursts)
    assert warn[:3] == ['imu: stamp off its schedule; ignored (logged once until imu is valid '
                        'again)'] * 3
    assert warn[3].endswith('(logged once until imu is valid again; burst 10 of it, the next '
                            'logged is the 100th)')
    assert 'burst 100 of it, the next logged is the 1000th' in warn[4]
    assert all(line == 'imu valid again after 1 bad message (stamp off its schedule: 1)'
               for line in info)
    assert log.total == {'imu': 250}
    # another reason on the same input starts its own count
    log.bad('imu', 'non-finite value', 'ignored')
    assert len(warn) == 6 and warn[-1].startswith('imu: non-finite value; ignored')
