"""The optimiser registry and its contract (auv_planner.optimizers)."""

import json
import subprocess
import sys
from importlib import metadata

import numpy as np
import pytest

import auv_planner
from auv_planner import optimizers
from auv_planner.optimizers import (
    OptimizerError,
    OptimizerNameError,
    Registered,
    call,
    describe,
    is_registered,
    registered_names,
    resolve,
)
from auv_planner.planner import PlannerConfig, PlannerConfigError
from auv_planner.search import SearchResult

# sha256(waypoints + history)[:16] and evaluations of plans made before the registry existed
# (the two-member Enum's planner), for the same seeds: the registry changes no path. The plans
# are made with numpy's AVX-512 loops off (auv_common.portable), as they were made then.
BEFORE = {
    'paper-moderate/gwo/0/full': '4dd35eb8c2fc975e 4821',
    'paper-moderate/gwo/3/alone': '3c5cedefd1981da1 5000',
    'paper-moderate/ga/3/full': 'eab4c41b125606bf 4810',
    'paper-moderate/ga/0/alone': 'f32b2c70f3a504dc 5000',
    'paper-rich/gwo/3/full': 'c346319e39a788a7 4784',
    'paper-rich/gwo/0/alone': '678bab5b60bc5185 5000',
    'paper-rich/ga/0/full': 'b21a5913935d4152 4792',
    'paper-rich/ga/3/alone': '4a3fbff9daaea14c 5000',
    'paper-free/gwo/3/full': '1b789f0a957d607d 5000',
    'paper-free/ga/0/alone': '3bcefaad2486061a 5000',
}

_DIGESTS = """
import hashlib, json, sys
from auv_planner.planner import PlannerConfig, plan
from auv_planner.scenario import load_scenario
out = {}
for key in sys.argv[1:]:
    name, alg, seed, mode = key.split('/')
    extra = {'seeding': False, 'polish': False} if mode == 'alone' else {}
    r = plan(load_scenario(name), PlannerConfig(algorithm=alg, **extra), seed=int(seed))
    out[key] = (hashlib.sha256(r.waypoints.tobytes() + r.history.tobytes()).hexdigest()[:16]
                + f' {r.evaluations}')
print(json.dumps(out))
"""


@pytest.fixture(scope='module')
def digests_now():
    import os

    from auv_common.portable import portable_environment

    out = subprocess.run([sys.executable, '-c', _DIGESTS, *sorted(BEFORE)], check=True,
                         capture_output=True, text=True,
                         env={**os.environ, **portable_environment(os.environ)})
    return json.loads(out.stdout)


@pytest.mark.parametrize('key', sorted(BEFORE))
def test_gwo_and_ga_give_the_paths_they_gave_before_the_registry(key, digests_now):
    assert digests_now[key] == BEFORE[key]


def test_the_builtin_table_is_what_setup_py_registers():
    eps = {ep.name: ep.value for ep in metadata.entry_points(group=optimizers.GROUP)
           if ep.dist is not None and ep.dist.name == 'auv_planner'}
    assert eps == optimizers.BUILTIN
    assert metadata.version('auv_planner') == auv_planner.VERSION


def test_names_resolve_and_unknown_ones_are_refused():
    assert {'gwo', 'ga', 'pso-gwo', 'i-gwo', 'nevergrad:VARIANT'} <= set(registered_names())
    assert is_registered('gwo') and is_registered('i-gwo')
    assert not is_registered('nope') and not is_registered('') and not is_registered('nevergrad')
    reg = resolve('pso-gwo')
    assert reg.provenance == 'pso-gwo (auv_planner 0.1.0)' == describe('pso-gwo')
    with pytest.raises(OptimizerNameError, match=r"unknown optimizer 'nope' \(registered: ga"):
        resolve('nope')
    with pytest.raises(PlannerConfigError, match="algorithm: is not a registered optimizer"):
        PlannerConfig(algorithm='nope')
    assert PlannerConfig(algorithm='i-gwo').algorithm.value == 'i-gwo'


def test_a_plugin_is_imported_only_when_named():
    code = ('import sys\nfrom auv_planner.planner import PlannerConfig, plan\n'
            'from auv_planner.scenario import load_scenario\n'
            "plan(load_scenario('paper-free'), PlannerConfig(iterations=5), seed=1)\n"
            "a = sorted(m for m in sys.modules if m in ('auv_planner.pso_gwo', "
            "'auv_planner.igwo', 'auv_planner.nevergrad_adapter', 'nevergrad'))\n"
            "cfg = PlannerConfig(algorithm='i-gwo', iterations=5)\n"
            "assert 'auv_planner.igwo' not in sys.modules\n"     # a valid name loads nothing
            "plan(load_scenario('paper-free'), cfg, seed=1)\n"
            "b = sorted(m for m in sys.modules if m.startswith('auv_planner.') and 'gwo' in m)\n"
            'import json; print(json.dumps([a, b]))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, check=True)
    before, after = json.loads(out.stdout)
    assert before == []                 # gwo planned: no hybrid, no Nevergrad
    assert 'auv_planner.igwo' in after and 'auv_planner.pso_gwo' not in after


def _registered(fn) -> Registered:
    return Registered('fake', fn, 'fake-dist', '1')


BOX = (np.zeros(3), np.ones(3))


def _sphere(X):
    return np.sum((X - 0.3) ** 2, axis=1)


def test_call_counts_the_rows_a_plugin_evaluates_not_what_it_reports():
    def liar(fun, lower, upper, *, budget, population, rng, x0=None):
        X = rng.random((7, 3))
        f = fun(X)
        fun(X[0])                                   # a single row counts as one
        return SearchResult(x=X[0], fun=float(f[0]), nfev=1, nit=1, history=f[:1])

    res = call(_registered(liar), _sphere, *BOX, budget=8, population=4,
               rng=np.random.default_rng(0))
    assert res.nfev == 8 and res.x.shape == (3,)


@pytest.mark.parametrize(('fn', 'says'), [
    (lambda fun, lo, up, **kw: 1 / 0, "optimizer 'fake' raised ZeroDivisionError"),
    (lambda fun, lo, up, **kw: SearchResult(np.full(3, np.inf), 0.0, 0, 0, np.zeros(0)),
     "optimizer 'fake' returned x that is not a finite vector"),
    (lambda fun, lo, up, **kw: SearchResult(np.zeros(2), 0.0, 0, 0, np.zeros(0)),
     "optimizer 'fake' returned x that is not a finite vector of 3"),
    (lambda fun, lo, up, **kw: SearchResult(np.full(3, 2.0), 0.0, 0, 0, np.zeros(0)),
     "optimizer 'fake' returned x outside the box"),
    (lambda fun, lo, up, *, budget, **kw: SearchResult(lo, float(fun(np.zeros((budget + 1, 3)))
                                                                  .min()), 0, 0, np.zeros(0)),
     "optimizer 'fake' evaluated 11 rows, over its budget of 10"),
])
def test_call_refuses_a_plugin_that_breaks_the_contract(fn, says):
    with pytest.raises(OptimizerError) as err:
        call(_registered(fn), _sphere, *BOX, budget=10, population=5,
             rng=np.random.default_rng(0))
    assert str(err.value).startswith(says) and '\n' not in str(err.value)


@pytest.mark.parametrize('name', ['gwo', 'ga', 'pso-gwo', 'i-gwo'])
def test_every_builtin_meets_the_budget_and_uses_only_the_injected_rng(name):
    reg = resolve(name)
    runs = [call(reg, _sphere, *BOX, budget=400, population=20,
                 rng=np.random.default_rng(5)) for _ in range(2)]
    assert runs[0].nfev <= 400 and np.array_equal(runs[0].x, runs[1].x)
    assert runs[0].fun == pytest.approx(float(_sphere(runs[0].x[None])[0]))
    assert np.all(np.diff(runs[0].history) <= 0)          # best so far never worsens
    assert runs[0].fun < 0.01


def test_the_nevergrad_adapter_batches_meets_the_budget_and_is_seeded():
    pytest.importorskip('nevergrad')
    reg = resolve('nevergrad:DE')
    assert reg.library.startswith('nevergrad ')
    sizes: list[int] = []

    def fun(X):
        sizes.append(len(X))
        return _sphere(X)

    runs = [call(reg, fun, *BOX, budget=250, population=40, rng=np.random.default_rng(2),
                 x0=np.full((1, 3), 0.3)) for _ in range(2)]
    assert sizes[:7] == [40, 40, 40, 40, 40, 40, 10]       # S rows per call, the rest last
    assert runs[0].nfev == 250 and len(runs[0].history) == 7
    assert np.array_equal(runs[0].x, runs[1].x)
    assert runs[0].fun == 0.0                              # the suggested x0 was evaluated


def _fake_family(variant):
    """A family's resolver: 'ok' is an optimiser, 'inert' a non-callable, others unknown."""
    if variant == 'ok':
        return optimizers.gwo_optimizer
    if variant == 'inert':
        return 42
    raise KeyError(variant)


def test_a_family_resolves_its_variants_and_refuses_what_it_does_not_know(monkeypatch):
    monkeypatch.setitem(optimizers.BUILTIN, 'fake', f'{__name__}:_fake_family')
    monkeypatch.setattr(optimizers, 'FAMILIES', optimizers.FAMILIES | {'fake'})
    assert 'fake:VARIANT' in registered_names()
    assert is_registered('fake:ok') and not is_registered('fake')
    assert not is_registered('fake:unknown')         # the resolver's own error: not registered
    assert resolve('fake:ok').optimize is optimizers.gwo_optimizer
    with pytest.raises(OptimizerNameError, match='fake:unknown'):
        resolve('fake:unknown')
    with pytest.raises(OptimizerError, match="'fake:inert'.*not callable"):
        resolve('fake:inert')
    # a family's library is named from installed metadata, or said to be missing
    assert describe('fake:ok') == (f'fake:ok (auv_planner {auv_planner.VERSION}; '
                                   'fake not installed)')


def test_a_family_whose_resolver_breaks_at_load_is_named_in_one_line(monkeypatch):
    monkeypatch.setitem(optimizers.BUILTIN, 'fake', f'{__name__}:_fake_family')
    monkeypatch.setattr(optimizers, 'FAMILIES', optimizers.FAMILIES | {'fake'})
    calls = iter([optimizers.gwo_optimizer])       # is_registered succeeds, the load fails

    def flaky(variant):
        try:
            return next(calls)
        except StopIteration:
            raise ImportError('its library went away') from None

    monkeypatch.setattr(sys.modules[__name__], '_fake_family', flaky)
    with pytest.raises(OptimizerError, match="'fake:ok' failed to load: ImportError: its "
                                             'library went away'):
        resolve('fake:ok')
