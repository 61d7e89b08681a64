"""Nevergrad's ask/tell optimisers under the optimiser contract: ``nevergrad:NAME``.

One entry point, ``nevergrad``, resolves the suffix in Nevergrad's optimizer registry
(``nevergrad:NGOpt``, ``nevergrad:CMA``, ``nevergrad:DE``, ``nevergrad:PSO``, ...). Nevergrad
is an extra (``pip install -e 'ros2_ws/src/auv_planner[optimizers]'``), imported only when a
``nevergrad:`` name is planned with.

How a run is made equal to the others:

* **budget**: Nevergrad's ``budget`` is the contract's, in evaluations (tells); the optimiser is
  built with ``num_workers`` = the population S, and asked S candidates at a time (fewer for
  the last batch), so the vectorised objective is called with S rows per batch and the run
  spends exactly ``budget`` rows. ``history`` holds the best cost after each batch.
* **seed**: the parametrization's ``random_state`` is a ``numpy.random.RandomState`` seeded
  with one 32-bit integer drawn from the injected generator; Nevergrad derives every other
  seed (CMA's included) from it, so the same generator state gives the same run.
* **initial points**: each row of ``x0`` is ``suggest``-ed before the first ask.
* **non-finite costs** are told as 1e300 (some of Nevergrad's optimisers refuse inf).
* **the result**: the best candidate evaluated (not Nevergrad's recommendation, which may be
  a point never evaluated), so ``fun`` is a cost that was paid for.

What a run costs: Nevergrad builds a ``Parameter`` object per candidate and tells one candidate
at a time, so its optimisers run at hundreds of evaluations per second where GWO runs tens of
thousands (``docs/bench-league.md``). Nevergrad 1.0.12's CMA (alone, and inside NGOpt, which
picks ``MetaModel``, a quadratic surrogate over CMA, for this problem's 12 dimensions) also
rebuilds a bounds ``Normalizer`` every time it reaches its CMA state, twice a candidate; the
adapter keeps that state once it exists (:func:`reuse_cma_state`), which changes no candidate
(a test compares runs with and without it, bit for bit).
"""

from __future__ import annotations

import warnings

import numpy as np

from auv_planner.search import SearchResult, check_problem, evaluate

#: The cost told to Nevergrad for a non-finite one.
WORST = 1e300


def nevergrad_family(variant: str):
    """The optimiser of ``nevergrad:variant``.

    Parameters
    ----------
    variant : str
        A name in ``nevergrad.optimizers.registry`` (case as Nevergrad spells it).

    Returns
    -------
    callable
        An optimiser under the contract of :mod:`auv_planner.optimizers`, with ``library``
        naming Nevergrad's version.

    Raises
    ------
    KeyError
        Nevergrad has no optimiser of that name.
    """
    import nevergrad as ng  # type: ignore[import-untyped, import-not-found, unused-ignore]
    if variant not in ng.optimizers.registry:
        raise KeyError(f'nevergrad has no optimizer {variant!r}')

    def optimize(fun, lower, upper, *, budget: int, population: int,
                 rng: np.random.Generator, x0: np.ndarray | None = None) -> SearchResult:
        lower, upper = check_problem(lower, upper)
        param = ng.p.Array(shape=lower.shape, lower=lower, upper=upper)
        param.random_state = np.random.RandomState(int(rng.integers(2**32)))
        opt = ng.optimizers.registry[variant](parametrization=param, budget=int(budget),
                                              num_workers=int(population))
        reuse_cma_state(opt)
        if x0 is not None:
            for row in np.clip(np.atleast_2d(np.asarray(x0, dtype=float)), lower, upper):
                opt.suggest(row)
        with warnings.catch_warnings():
            # NGOpt's line searches (scipy's Brent) overflow on the penalty's steep walls and
            # warn per step; the costs told and the point returned are checked here anyway
            warnings.simplefilter('ignore', RuntimeWarning)
            # pycma's box transformation says so each time a sample lies far outside the
            # box, which it folds back in: hundreds of lines a plan, nothing to act on
            warnings.filterwarnings('ignore', message='elements of z2', category=UserWarning,
                                    module='cma')
            return _run(opt, fun, budget, population, lower, upper)

    optimize.library = f'nevergrad {ng.__version__}'  # type: ignore[attr-defined]
    return optimize


def _cma_state(self):
    """CMA's state, built by Nevergrad's own ``es`` on first use or when it has stopped."""
    es = self._es
    if es is not None and (self._config.fcmaes or not es.stop()):
        return es
    return self._nevergrad_es()


#: The subclass that reuses the CMA state, per Nevergrad class wrapped.
_REUSING: dict[type, type] = {}


def reuse_cma_state(opt) -> int:
    """Make every CMA inside Nevergrad optimiser ``opt`` reuse its state once it exists.

    Nevergrad 1.0.12's ``_CMA.es`` builds a ``p.helpers.Normalizer`` of the parametrization on
    every access (a ``spawn_child`` and a round trip through the bounds), twice a candidate,
    though what it computes (whether the box is fully bounded, hence the initial step) only
    matters when the state is first built or rebuilt after a stop. Each CMA found (``opt``
    itself, or an optimiser it holds, as NGOpt's choice holds its CMA) becomes an instance of a
    subclass whose ``es`` returns the existing state and calls Nevergrad's otherwise. An
    optimiser without such a property is left as it is.

    Parameters
    ----------
    opt : nevergrad.optimization.base.Optimizer
        A freshly built optimiser (NGOpt makes its choice here, as it would at the first ask).

    Returns
    -------
    int
        How many CMA optimisers were wrapped.
    """
    import nevergrad as ng  # type: ignore[import-untyped, import-not-found, unused-ignore]
    Optimizer = ng.optimization.base.Optimizer
    wrapped, stack, seen = 0, [opt], set()
    while stack:
        o = stack.pop()
        if id(o) in seen:
            continue
        seen.add(id(o))
        cls = type(o)
        if isinstance(getattr(cls, 'optim', None), property):
            stack.append(o.optim)
        stack += [v for v in vars(o).values() if isinstance(v, Optimizer)]
        es = getattr(cls, 'es', None)
        if not isinstance(es, property) or '_es' not in vars(o) or cls in _REUSING.values():
            continue
        if cls not in _REUSING:
            _REUSING[cls] = type(cls.__name__, (cls,), {
                'es': property(_cma_state), '_nevergrad_es': es.fget,
                '__module__': cls.__module__, '__qualname__': cls.__qualname__})
        o.__class__ = _REUSING[cls]
        wrapped += 1
    return wrapped


def _run(opt, fun, budget: int, population: int, lower: np.ndarray,
         upper: np.ndarray) -> SearchResult:
    """Ask ``population`` candidates at a time, evaluate them in one call, tell them."""
    best_x, best_f, spent = lower.copy(), np.inf, 0
    history: list[float] = []
    while spent < budget:
        batch = [opt.ask() for _ in range(min(population, budget - spent))]
        X = np.stack([np.asarray(c.value, dtype=float) for c in batch])
        f = evaluate(fun, X)
        spent += len(X)
        for cand, value in zip(batch, f, strict=True):
            opt.tell(cand, float(value) if np.isfinite(value) else WORST)
        i = int(np.argmin(f))
        if not history or f[i] < best_f:
            best_x, best_f = np.clip(X[i], lower, upper), float(f[i])
        history.append(best_f)
    return SearchResult(x=best_x, fun=best_f, nfev=spent, nit=len(history),
                        history=np.asarray(history))
