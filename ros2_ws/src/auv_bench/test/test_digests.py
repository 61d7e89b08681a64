"""auv-bench digests: which topics are compared, and what a check reports."""

from auv_bench.digests import compared, differences


def test_the_lockstep_topics_and_the_plan_are_compared_and_the_drawings_are_not():
    for topic in ('/auv0/odom', '/auv1/ground_truth/odom', '/auv2/comms/rx', '/auv0/path',
                  '/clock', '/lockstep/end', '/obstacles', '/auv0/control/error'):
        assert compared(topic), topic
    for topic in ('/tf', '/tf_static', '/scene', '/scene/links', '/comms/stats', '/rosout'):
        assert not compared(topic), topic


def test_a_check_names_each_changed_topic_step_and_mission():
    a = {'m': {'steps': 10, 'topics': {'/auv0/odom': {'count': 10, 'sha256': 'x'},
                                       '/clock': {'count': 9, 'sha256': 'y'}}}}
    assert differences(a, a) == []
    b = {'m': {'steps': 11, 'topics': {'/auv0/odom': {'count': 11, 'sha256': 'z'},
                                       '/auv0/ground_truth/odom': {'count': 11, 'sha256': 'w'},
                                       '/clock': {'count': 9, 'sha256': 'y'}}},
         'n': {'steps': 1, 'topics': {}}}
    found = differences(a, b)
    assert found[0] == 'm: ends at step 11, was 10'
    assert any(line.startswith('m /auv0/odom:') for line in found)
    # a reference older than the truth topic: the odometry it had stands for the truth
    assert any(line.startswith('m /auv0/ground_truth/odom:') and line.endswith(
        "was {'count': 10, 'sha256': 'x'}") for line in found)
    assert not any('/clock' in line for line in found)
    assert 'n: only in after' in found


def test_the_truth_that_keeps_the_old_odometry_bytes_is_no_difference():
    a = {'m': {'steps': 10, 'topics': {'/auv0/odom': {'count': 10, 'sha256': 'x'}}}}
    b = {'m': {'steps': 10, 'topics': {'/auv0/odom': {'count': 10, 'sha256': 'x'},
                                       '/auv0/ground_truth/odom': {'count': 10, 'sha256': 'x'},
                                       '/auv0/comms/rx#travel': {'count': 3, 'sha256': 't'}}}}
    assert differences(a, b) == []
