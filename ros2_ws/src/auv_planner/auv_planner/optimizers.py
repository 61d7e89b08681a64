"""Optimisers as plug-ins: the contract every optimiser meets and the registry that finds one.

An optimiser is a callable found by name in the entry-point group ``auv_planner.optimizers``::

    optimize(fun, lower, upper, *, budget, population, rng, x0=None) -> SearchResult

* ``fun`` maps an (S, N) array of decision vectors to (S,) costs in one call (any S >= 1);
* ``lower``, ``upper``: the (N,) box;
* ``budget``: the most rows ``fun`` may evaluate in all (the planner counts them);
* ``population``: the planner's population size S, the batch a population method uses per
  iteration (the others may batch their asks by it);
* ``rng``: a ``numpy.random.Generator``, the only source of randomness (a library with seeds of
  its own gets them drawn from it);
* ``x0``: optional (k, N) initial points (the seeding's paths, a re-planner's warm start);
* the result (:class:`~auv_planner.search.SearchResult`): ``x`` (N,), ``fun``, ``nfev`` and
  ``history``, the best cost after each iteration.

A name ``family:variant`` (``nevergrad:CMA``) loads the entry point ``family`` and calls it with
``variant``; it returns the optimiser. Names of this package's own optimisers resolve from
:data:`BUILTIN` without reading any distribution's metadata, so the registry costs a process
nothing until a name it does not hold is asked for; only then are the installed entry points
read, and only the named one is imported.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from auv_planner import VERSION
from auv_planner.errors import PlannerError
from auv_planner.ga import GAConfig, ga
from auv_planner.gwo import GWOConfig, gwo
from auv_planner.search import SearchResult

#: The entry-point group an optimiser registers in.
GROUP = 'auv_planner.optimizers'
#: This distribution's own entry points, as its setup.py declares them (a test checks both
#: agree), resolved without a metadata scan.
BUILTIN = {
    'gwo': 'auv_planner.optimizers:gwo_optimizer',
    'ga': 'auv_planner.optimizers:ga_optimizer',
    'pso-gwo': 'auv_planner.pso_gwo:pso_gwo_optimizer',
    'i-gwo': 'auv_planner.igwo:igwo_optimizer',
    'nevergrad': 'auv_planner.nevergrad_adapter:nevergrad_family',
}
DISTRIBUTION = 'auv_planner'
#: Entry points that resolve a ``family:variant`` name rather than being an optimiser.
FAMILIES = frozenset({'nevergrad'})

Optimizer = Callable[..., SearchResult]


class OptimizerNameError(PlannerError, ValueError):
    """No optimiser is registered under a name; the message lists the registered ones."""


class OptimizerError(PlannerError):
    """A plug-in broke the contract: it raised, returned a non-finite or misshapen ``x``, or
    evaluated more rows than its budget. The message names it."""


class Algorithm(str):
    """The registered name of an optimiser (a ``str``).

    ``value`` is the name itself, so code written for the two-member Enum this replaces
    (``Algorithm.GWO.value``) keeps working.
    """

    GWO: Algorithm
    GA: Algorithm

    @property
    def value(self) -> str:
        """The name, as a plain ``str``."""
        return str(self)


Algorithm.GWO = Algorithm('gwo')
Algorithm.GA = Algorithm('ga')


@dataclass(frozen=True)
class Registered:
    """An optimiser found by name.

    Attributes
    ----------
    name : str
        The name it was asked for (``gwo``, ``nevergrad:CMA``).
    optimize : callable
        The optimiser (the contract above).
    distribution, version : str
        The distribution that registered the entry point, and its version.
    library : str
        What the optimiser itself comes from when that is another distribution (an adapter's
        library, as ``nevergrad 1.0.12``); '' otherwise.
    """

    name: str
    optimize: Optimizer
    distribution: str
    version: str
    library: str = ''

    @property
    def provenance(self) -> str:
        """``name (distribution version)``, plus the adapted library: for summaries and rows."""
        lib = f'; {self.library}' if self.library else ''
        return f'{self.name} ({self.distribution} {self.version}{lib})'


def _load(target: str) -> object:
    module, _, attr = target.partition(':')
    return getattr(importlib.import_module(module), attr)


def _entry_point(family: str):
    from importlib.metadata import entry_points
    found = list(entry_points(group=GROUP, name=family))
    return found[0] if found else None


def registered_names() -> list[str]:
    """Every name in the entry-point group, this package's included, sorted.

    A family (``nevergrad``) is listed as ``nevergrad:VARIANT``.
    """
    from importlib.metadata import entry_points
    names = set(BUILTIN) | {ep.name for ep in entry_points(group=GROUP)}
    return sorted(f'{n}:VARIANT' if n in FAMILIES else n for n in names)


def is_registered(name: str) -> bool:
    """True if ``name`` is registered: its entry point exists, and for ``family:variant`` the
    family knows the variant.

    A plain name loads nothing; a ``family:variant`` name loads its family (it is named).
    """
    if not isinstance(name, str) or not name:
        return False
    family, colon, variant = name.partition(':')
    if not (family in BUILTIN or _entry_point(family) is not None):
        return False
    if family in FAMILIES and not (colon and variant):
        return False
    if not colon:
        return True
    try:
        _family_member(family, variant)
    except Exception:  # a variant the family does not know, however it says so
        return False
    return True


def _family_member(family: str, variant: str) -> object:
    obj: Callable[[str], object] = (_load(BUILTIN[family]) if family in BUILTIN  # type: ignore
                                    else _entry_point(family).load())
    return obj(variant)


def resolve(name: str) -> Registered:
    """Load the optimiser registered as ``name`` (``family:variant`` for a family).

    Only the named entry point is imported.

    Raises
    ------
    OptimizerNameError
        Nothing is registered under the name (or its family).
    OptimizerError
        The entry point (or the family's resolver) fails to load.
    """
    if not is_registered(name):
        raise OptimizerNameError(f'unknown optimizer {name!r} (registered: '
                                 f'{", ".join(registered_names())})')
    family, colon, variant = name.partition(':')
    try:
        if family in BUILTIN:
            obj, dist, version = _load(BUILTIN[family]), DISTRIBUTION, VERSION
        else:
            ep = _entry_point(family)
            obj = ep.load()
            dist = ep.dist.name if ep.dist is not None else '?'
            version = ep.dist.version if ep.dist is not None else '?'
        if colon:
            obj = obj(variant)  # type: ignore[operator]
    except PlannerError:
        raise
    except Exception as exc:  # a plug-in's import may fail in any way: one line naming it
        raise OptimizerError(f'optimizer {name!r} failed to load: '
                             f'{type(exc).__name__}: {exc}') from None
    if not callable(obj):
        raise OptimizerError(f'optimizer {name!r}: its entry point is not callable')
    return Registered(name, obj, dist, version, getattr(obj, 'library', ''))


def describe(name: str) -> str:
    """``name (distribution version)`` of a registered optimiser, without importing it.

    For a family's variant the family's library is named too, from its installed metadata
    (``nevergrad:CMA (auv_planner 0.1.0; nevergrad 1.0.12)``).
    """
    from importlib import metadata
    family, colon, _ = name.partition(':')
    if family in BUILTIN:
        dist, version = DISTRIBUTION, VERSION
    else:
        ep = _entry_point(family)
        dist, version = ((ep.dist.name, ep.dist.version) if ep is not None and ep.dist
                         else ('?', '?'))
    lib = ''
    if colon and family in FAMILIES:
        try:
            lib = f'; {family} {metadata.version(family)}'
        except metadata.PackageNotFoundError:
            lib = f'; {family} not installed'
    return f'{name} ({dist} {version}{lib})'


def population_iterations(budget: int, population: int) -> int:
    """Iterations T a population method of S = ``population`` runs on ``budget`` evaluations:
    ``budget // population`` (the initial population is the first), at least 2."""
    return max(2, budget // population)


def call(reg: Registered, fun: Callable[[np.ndarray], np.ndarray], lower: np.ndarray,
         upper: np.ndarray, *, budget: int, population: int, rng: np.random.Generator,
         x0: np.ndarray | None = None, **options) -> SearchResult:
    """Run a registered optimiser under the contract, counting the rows it evaluates.

    Returns
    -------
    SearchResult
        The optimiser's result with ``nfev`` the rows actually evaluated.

    Raises
    ------
    OptimizerError
        The optimiser raised, returned an ``x`` that is not a finite (N,) vector inside the
        box, or evaluated more rows than ``budget``.
    """
    spent = 0

    def counted(X: np.ndarray) -> np.ndarray:
        nonlocal spent
        X = np.asarray(X, dtype=float)
        spent += 1 if X.ndim == 1 else len(X)
        return fun(np.atleast_2d(X))

    try:
        res = reg.optimize(counted, lower, upper, budget=budget, population=population, rng=rng,
                           x0=x0, **options)
    except Exception as exc:  # any failure of a plug-in is its own: one line naming it
        raise OptimizerError(f'optimizer {reg.name!r} raised {type(exc).__name__}: '
                             f'{" ".join(str(exc).split())}') from None
    x = np.asarray(getattr(res, 'x', None), dtype=float)
    if x.shape != lower.shape or not np.all(np.isfinite(x)):
        raise OptimizerError(f'optimizer {reg.name!r} returned x that is not a finite vector '
                             f'of {len(lower)} (shape {x.shape})')
    # a last-bit rounding of an in-bounds point is not a breach
    tol = 1e-9 * np.maximum(1.0, upper - lower)
    if np.any(x < lower - tol) or np.any(x > upper + tol):
        raise OptimizerError(f'optimizer {reg.name!r} returned x outside the box')
    if spent > budget:
        raise OptimizerError(f'optimizer {reg.name!r} evaluated {spent} rows, over its budget '
                             f'of {budget}')
    history = np.asarray(getattr(res, 'history', np.empty(0)), dtype=float).reshape(-1)
    return SearchResult(x=x, fun=float(getattr(res, 'fun', np.nan)), nfev=spent,
                        nit=int(getattr(res, 'nit', len(history))), history=history)


def gwo_optimizer(fun, lower, upper, *, budget: int, population: int,
                  rng: np.random.Generator, x0: np.ndarray | None = None,
                  greedy: bool = False) -> SearchResult:
    """GWO (:func:`auv_planner.gwo.gwo`) under the contract.

    Parameters
    ----------
    fun, lower, upper, rng, x0
        As the contract (module docstring).
    budget : int
        Evaluations; S = ``population`` wolves run T = ``budget // population`` iterations.
    population : int
        S.
    greedy : bool
        GWO's per-wolf greedy selection (a departure, off by default).

    Returns
    -------
    SearchResult
        The best wolf found and the best cost per iteration.
    """
    cfg = GWOConfig(population, population_iterations(budget, population), greedy)
    return gwo(fun, lower, upper, cfg, rng=rng, x0=x0)


def ga_optimizer(fun, lower, upper, *, budget: int, population: int,
                 rng: np.random.Generator, x0: np.ndarray | None = None) -> SearchResult:
    """The GA (:func:`auv_planner.ga.ga`) under the contract: S = ``population`` (even)
    individuals for T = ``budget // population`` generations.

    Returns
    -------
    SearchResult
        The best individual found and the best cost per generation.
    """
    cfg = GAConfig(population, population_iterations(budget, population))
    return ga(fun, lower, upper, cfg, rng=rng, x0=x0)
