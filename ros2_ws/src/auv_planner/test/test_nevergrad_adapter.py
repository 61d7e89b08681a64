"""The Nevergrad adapter: reusing the CMA state changes no candidate; plug-ins load when named."""

import json
import subprocess
import sys

import numpy as np
import pytest

from auv_planner import nevergrad_adapter


def _bowl(X):
    """A shifted quadratic with a wall, (S, 6) -> (S,): cheap, and CMA and NGOpt both move."""
    X = np.atleast_2d(X)
    return np.sum((X - 0.3) ** 2, axis=1) + 50.0 * (X[:, 0] > 0.8)


#: Evaluations per run. NGOpt (MetaModel over CMA for 6 dimensions) fits its quadratic
#: surrogate for a candidate once 28 points are told, every 25th ask: 100 evaluations mix such
#: candidates into CMA's at less than half the CPU of 200 (the fits are what a run costs).
BUDGET = {'CMA': 200, 'NGOpt': 100}


def _run(variant):
    lower, upper = np.zeros(6), np.ones(6)
    opt = nevergrad_adapter.nevergrad_family(variant)
    return opt(_bowl, lower, upper, budget=BUDGET[variant], population=10,
               rng=np.random.default_rng(5), x0=np.full((1, 6), 0.5))


# NGOpt's surrogate (MetaModel) warns through numpy on every prediction
@pytest.mark.filterwarnings('ignore::DeprecationWarning')
@pytest.mark.parametrize('variant', ['CMA', 'NGOpt'])
def test_reusing_the_cma_state_changes_no_candidate(variant, monkeypatch):
    pytest.importorskip('nevergrad')
    reused = _run(variant)
    monkeypatch.setattr(nevergrad_adapter, 'reuse_cma_state', lambda opt: 0)
    plain = _run(variant)
    assert reused.nfev == plain.nfev == BUDGET[variant]
    assert np.array_equal(reused.x, plain.x)
    assert np.array_equal(reused.history, plain.history)
    assert reused.fun < _bowl(np.full((1, 6), 0.5))[0]       # it searched, from the start point


@pytest.mark.parametrize(('variant', 'wrapped'), [('CMA', 1), ('NGOpt', 1), ('DE', 0)])
def test_every_cma_inside_an_optimiser_and_nothing_else_is_wrapped(variant, wrapped):
    ng = pytest.importorskip('nevergrad')
    param = ng.p.Array(shape=(6,), lower=np.zeros(6), upper=np.ones(6))
    opt = ng.optimizers.registry[variant](parametrization=param, budget=300, num_workers=10)
    assert nevergrad_adapter.reuse_cma_state(opt) == wrapped
    assert nevergrad_adapter.reuse_cma_state(opt) == 0         # already wrapped: left alone
    cand = opt.ask()                                            # the wrapped one still runs
    opt.tell(cand, float(_bowl(np.asarray(cand.value))[0]))
    assert opt.num_tell == 1


PLUGINS = ('auv_planner.pso_gwo', 'auv_planner.igwo', 'auv_planner.nevergrad_adapter',
           'nevergrad', 'importlib.metadata')


def _loaded_after(code: str) -> list[str]:
    probe = (code + '\nimport sys, json\n'
             f'print(json.dumps(sorted(m for m in sys.modules if m in {PLUGINS!r})))')
    out = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                         timeout=120, check=True)
    return json.loads(out.stdout)


def test_the_registry_imports_no_plugin_and_reads_no_metadata_until_one_is_named():
    assert _loaded_after('import auv_planner.optimizers as o\no.resolve("gwo")\n'
                         'o.resolve("ga")') == []


def test_naming_a_nevergrad_optimiser_imports_nevergrad_and_no_other_plugin():
    pytest.importorskip('nevergrad')
    loaded = _loaded_after('import auv_planner.optimizers as o\no.resolve("nevergrad:CMA")')
    assert 'nevergrad' in loaded and 'auv_planner.nevergrad_adapter' in loaded
    assert 'auv_planner.igwo' not in loaded and 'auv_planner.pso_gwo' not in loaded
