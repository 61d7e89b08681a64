"""The graph of a mission: how many processes a fleet gets, within the discovery limit."""

import pytest

from auv_bringup.graph import PARTICIPANTS, SPARE_PARTICIPANTS, vehicle_groups


@pytest.mark.parametrize('n', [1, 7, 10, 22, 25, 60])
def test_vehicle_groups_keep_every_vehicle_once_within_the_limit(n):
    names = [f'auv{k}' for k in range(n)]
    groups = vehicle_groups(names, others=7)
    assert [v for g in groups for v in g] == names                 # each once, in order
    assert len(groups) + 7 <= PARTICIPANTS - SPARE_PARTICIPANTS    # discovery reaches all
    assert max(map(len, groups)) - min(map(len, groups)) <= max(map(len, groups)) // 2 + 1
    # no more per process than the limit asks: one fewer per process would not fit
    per = max(map(len, groups))
    if per > 1:
        assert -(-n // (per - 1)) + 7 > PARTICIPANTS - SPARE_PARTICIPANTS
