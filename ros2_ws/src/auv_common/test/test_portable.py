"""auv_common.portable: the environment that turns numpy's AVX-512 loops off in a child."""

import json
import subprocess
import sys

from auv_common import portable


def test_the_environment_adds_every_avx512_feature_to_the_users_own():
    features = portable.avx512_features()
    assert all(f.startswith('AVX512') for f in features)
    env = portable.portable_environment({portable.VARIABLE: 'FMA3,AVX512F'})
    if not features:                       # numpy dispatches to no AVX-512 loop here
        assert env == {}
        return
    names = env[portable.VARIABLE].split()
    assert names[:2] == ['FMA3', 'AVX512F'] and len(names) == len(set(names))
    assert set(features) <= set(names) and 'AVX2' not in names
    assert portable.portable_environment({})[portable.VARIABLE].split() == features


def test_a_child_started_with_it_runs_no_avx512_loop():
    code = ('import json\nfrom numpy.lib.introspect import opt_func_info\n'
            "print(json.dumps(opt_func_info(func_name='power|exp|sin')))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, env=portable.portable_environment({}))
    current = {(f, t): loop['current'] for f, types in json.loads(out.stdout).items()
               for t, loop in types.items()}
    assert ('exp', 'dd') in current and ('sin', 'dd') in current
    assert not [k for k, target in current.items() if target.startswith('AVX512')]
