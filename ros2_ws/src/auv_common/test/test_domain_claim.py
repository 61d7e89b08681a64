"""ROS_DOMAIN_ID honoured: a named domain is locked if free, shared with the parent that
holds it, refused when another run holds it; an id from the environment is checked."""

import subprocess
import sys

import pytest

from auv_common import domain as domains

# claims a domain; prints whether it holds the lock itself (False: shared with an ancestor)
HOLD = ('import os, sys, time\nfrom pathlib import Path\nfrom auv_common import domain as d\n'
        'lease = d.claim(int(sys.argv[1]), lock_dir=Path(sys.argv[2]))\n'
        'print(d.holder(lease.id, lock_dir=Path(sys.argv[2])) == os.getpid(), flush=True)\n'
        'time.sleep(float(sys.argv[3]))\n')


def test_a_free_domain_is_claimed_and_locked(tmp_path):
    with domains.claim(7, lock_dir=tmp_path) as lease:
        assert lease.id == 7 and domains.holder(7, lock_dir=tmp_path) is not None
        assert domains.allocate(lock_dir=tmp_path, start=domains.VALID_IDS.index(7)).id != 7
    assert domains.holder(7, lock_dir=tmp_path) is None


def test_a_domain_the_parent_holds_is_shared(tmp_path):
    with domains.claim(9, lock_dir=tmp_path):
        child = subprocess.run([sys.executable, '-c', HOLD, '9', str(tmp_path), '0'],
                               capture_output=True, text=True, timeout=60)
    assert child.stdout.strip() == 'False', child.stderr     # shared, not locked
    with domains.claim(10, lock_dir=tmp_path):                  # a grandchild: refused
        grandchild = subprocess.run(
            ['sh', '-c', f'"{sys.executable}" -c "$0" 10 "{tmp_path}" 0; true', HOLD],
            capture_output=True, text=True, timeout=60)
    assert 'DomainInUseError' in grandchild.stderr


def test_a_domain_another_run_holds_is_refused(tmp_path):
    other = subprocess.Popen([sys.executable, '-c', HOLD, '11', str(tmp_path), '30'],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout.readline().strip() == 'True'
        with pytest.raises(domains.DomainInUseError, match=rf'domain 11 .*pid {other.pid}'):
            domains.claim(11, lock_dir=tmp_path)
        assert domains.hold(11, lock_dir=tmp_path).id == 11    # --domain: taken as asked
    finally:
        other.kill()
        other.wait()


@pytest.mark.parametrize(('env', 'expected'), [({}, None), ({'ROS_DOMAIN_ID': ''}, None),
                                               ({'ROS_DOMAIN_ID': ' 42 '}, 42),
                                               ({'ROS_DOMAIN_ID': '0'}, 0)])
def test_the_domain_of_the_environment(env, expected):
    assert domains.from_environment(env) == expected


@pytest.mark.parametrize('value', ['abc', '102', '-1', '233'])
def test_a_bad_domain_in_the_environment_is_one_line(value):
    with pytest.raises(ValueError, match=f"ROS_DOMAIN_ID must be in 0-101 or 215-232 "
                                         f"\\(got '{value}'\\)"):
        domains.from_environment({'ROS_DOMAIN_ID': value})
