"""Campaign files: which missions to fly, how often, under which channels and faults.

Schema (unknown keys are errors; every bad value is one line naming the key, as in mission
files)::

    name: dropout-sweep              # optional title (default: the file's stem)
    missions: [paper-rich-different-sources, ../tests/data/tiny-mission.yaml]
    seeds: [1, 2, 3]                 # or {count: 8}: seeds 1..8 (default [1])
    dropout: [0.0, 0.2, 0.4]         # comms.dropout values, each in [0, 1]
                                     # (draws only: also {min: 0.0, max: 0.6})
    model: [bernoulli, gilbert-elliott]   # comms.model values; the mission schema decides
                                          # which names exist
    algorithm: [gwo, i-gwo]          # the planner's optimiser (auv-mission --algorithm), any
                                     # name registered in auv_planner.optimizers
    faults:                          # named fault sets, each the generated mission's faults:
      none: []
      slow-follower: [{vehicle: auv1, at: 60.0, kind: thrust, scale: 0.25}]
    navigation:                      # named navigation blocks, each the generated mission's
      truth: {model: truth}          # navigation: (the mission schema's keys and defaults)
      usbl+ranging: {model: ins-dvl, fixes: [usbl, ranging]}
      dead-reckoning: {model: ins-dvl, fixes: []}
    until: 60                        # optional: simulated seconds per run (auv-mission --until)
    timeout: 900                     # wall seconds per run (auv-mission --timeout)
    draws: 20                        # optional: 20 random runs instead of the full grid
    seed: 1                          # seeds the draws and the bootstrap intervals

``dropout``, ``model``, ``faults``, ``navigation`` and ``algorithm`` are optional: left out, each
mission keeps its own value (the fault set and the navigation are then called ``mission``) and
the planner its default optimiser
(``gwo``), or the one the caller names for every run (``auv-campaign --algorithm NAME``, which a
file with an ``algorithm`` axis refuses). An optimiser name that is not registered is refused
before anything flies, with the registered names. Relative mission paths are read from the campaign
file's folder first, then from the current directory, then as shipped mission names.

Every run's mission is the base mission with ``comms.dropout``, ``comms.model``, ``faults`` and
``navigation`` replaced (an empty fault set removes the key), validated by the mission schema
(:func:`auv_planner.mission.parse_mission`) before anything flies: a comms model or a fault
the schema does not know is refused here, naming the campaign key.

Grid mode runs every combination of missions x algorithm x model x dropout x faults x
navigation x seeds.
Draws mode
runs ``draws`` distinct combinations, each value drawn uniformly from its list (dropout from
its range when one is given, rounded to 1e-4 so the file and the id say what flew), with
``numpy.random.default_rng(seed)`` (the optimiser, then the navigation, are drawn last, and
only when the campaign names them, so a campaign without them keeps its draws). A run's id is
made from its parameters (``tiny_bernoulli_p0.4_none_s3``; ``tiny_ga_bernoulli_p0.4_none_s3``
when the campaign names the optimiser, ``tiny_bernoulli_p0.4_none_nav-truth_s3`` when it names
the navigation), so a resumed campaign recognises what is done; two combinations that would
share an id are refused.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from auv_bringup.catalog import find_mission
from auv_planner.errors import ScenarioError
from auv_planner.mission import Mission, parse_mission
from auv_planner.optimizers import Algorithm, is_registered, registered_names
from auv_planner.validate import mapping, number, read_yaml, text

CAMPAIGN_KEYS = {'name', 'missions', 'seeds', 'dropout', 'model', 'faults', 'navigation',
                 'algorithm', 'until', 'timeout', 'draws', 'seed'}
#: The optimiser a run flies when the campaign names none (auv-mission's own default).
DEFAULT_ALGORITHM = Algorithm.GWO.value
#: Name of the fault set of a campaign without ``faults:`` (each mission's own faults).
MISSION_FAULTS = 'mission'
#: Name of the navigation of a campaign without ``navigation:`` (each mission's own).
MISSION_NAVIGATION = 'mission'
DEFAULT_TIMEOUT_S = 900.0
DRAW_DECIMALS = 4
_LABEL = re.compile(r'[A-Za-z0-9][A-Za-z0-9_.+-]*')


class Mode(Enum):
    """How a campaign picks its runs: every combination (grid) or random draws."""
    GRID = 'grid'      # every combination
    DRAWS = 'draws'    # N distinct random combinations


@dataclass(frozen=True)
class DropoutRange:
    """A uniform range of dropout probabilities (draws mode only)."""

    low: float
    high: float


@dataclass(frozen=True)
class BaseMission:
    """A campaign's mission: its name, its file and its raw mapping (as read from YAML)."""

    name: str
    path: Path
    data: Mapping = field(repr=False, compare=False)
    mission: Mission = field(repr=False, compare=False)


@dataclass(frozen=True)
class FaultSet:
    """A named fault set: the faults every run of it flies (None: each mission's own)."""
    name: str
    faults: tuple[Mapping, ...] | None  # None: the mission's own faults, untouched


@dataclass(frozen=True)
class NavigationSet:
    """A named navigation block: the ``navigation:`` every run of it flies (None: each
    mission's own)."""
    name: str
    block: Mapping | None = field(default=None, compare=False)  # None: the mission's own


@dataclass(frozen=True)
class RunSpec:
    """One run: its parameters, the generated mission's YAML and the auv-mission arguments."""

    id: str
    mission: str
    mission_file: str
    seed: int
    dropout: float
    model: str
    faults: str
    until: float | None
    timeout: float
    mission_yaml: str = field(repr=False)
    algorithm: str | None = None  # the optimiser the campaign names (None: auv-mission's own)
    navigation: str = MISSION_NAVIGATION  # the navigation block's name

    @property
    def optimizer(self) -> str:
        """The registered name of the optimiser the run's planner uses."""
        return self.algorithm or DEFAULT_ALGORITHM

    @property
    def params(self) -> dict:
        """The run's journalled parameters: mission, file, seed, dropout, model, faults,
        navigation, until and the optimiser's registered name (``algorithm``)."""
        return {'mission': self.mission, 'mission_file': self.mission_file, 'seed': self.seed,
                'dropout': self.dropout, 'model': self.model, 'faults': self.faults,
                'navigation': self.navigation, 'until': self.until,
                'algorithm': self.optimizer}

    @property
    def mission_sha256(self) -> str:
        """SHA-256 hex digest of the generated mission's YAML text."""
        return hashlib.sha256(self.mission_yaml.encode()).hexdigest()

    def mission_args(self, mission_file: str | Path) -> list[str]:
        """``auv-mission`` arguments that fly this run from ``mission_file``."""
        args = [str(mission_file), '--seed', str(self.seed), '--json',
                '--timeout', f'{self.timeout:g}']
        if self.until is not None:
            args += ['--until', f'{self.until:g}']
        if self.algorithm is not None:
            args += ['--algorithm', self.algorithm]
        return args


@dataclass(frozen=True)
class Campaign:
    """A validated campaign; :meth:`runs` lists its runs in a stable order."""

    name: str
    missions: tuple[BaseMission, ...]
    seeds: tuple[int, ...]
    dropout: tuple[float | None, ...] | DropoutRange
    model: tuple[str | None, ...]
    faults: tuple[FaultSet, ...]
    algorithm: tuple[str | None, ...] = (None,)
    navigation: tuple[NavigationSet, ...] = (NavigationSet(MISSION_NAVIGATION),)
    until: float | None = None
    timeout: float = DEFAULT_TIMEOUT_S
    mode: Mode = Mode.GRID
    draws: int = 0
    seed: int = 1
    source: str = ''

    @cached_property
    def run_specs(self) -> tuple[RunSpec, ...]:
        """The runs, computed once (cached on the frozen instance)."""
        return tuple(self.runs())

    def runs(self) -> list[RunSpec]:
        """Every run in a stable order: the grid's combinations, or the draws (module doc)."""
        if self.mode is Mode.GRID:
            assert not isinstance(self.dropout, DropoutRange)  # refused by the parser
            combos = itertools.product(self.missions, self.algorithm, self.model, self.dropout,
                                       self.faults, self.navigation, self.seeds)
            return unique_ids([self.make_run(m, mod, p, f, s, algorithm=a, navigation=n)
                               for m, a, mod, p, f, n, s in combos])
        return self.draw_runs()

    def draw_runs(self) -> list[RunSpec]:
        """``draws`` distinct runs drawn with ``default_rng(seed)``; ScenarioError if too few."""
        rng = np.random.default_rng(self.seed)
        runs: dict[str, RunSpec] = {}
        attempts = 0
        while len(runs) < self.draws:
            attempts += 1
            if attempts > 1000 * self.draws:
                raise ScenarioError('draws', f'only {len(runs)} distinct runs could be drawn',
                                    self.draws)
            if isinstance(self.dropout, DropoutRange):
                p: float | None = round(float(rng.uniform(self.dropout.low, self.dropout.high)),
                                        DRAW_DECIMALS)
            else:
                p = self.dropout[int(rng.integers(len(self.dropout)))]
            base = self.missions[int(rng.integers(len(self.missions)))]
            model = self.model[int(rng.integers(len(self.model)))]
            faults = self.faults[int(rng.integers(len(self.faults)))]
            seed = self.seeds[int(rng.integers(len(self.seeds)))]
            # drawn last and only when named: a campaign without the axis keeps its draws
            algorithm = (self.algorithm[int(rng.integers(len(self.algorithm)))]
                         if self.algorithm != (None,) else None)
            navigation = (self.navigation[int(rng.integers(len(self.navigation)))]
                          if len(self.navigation) > 1 else self.navigation[0])
            run = self.make_run(base, model, p, faults, seed, algorithm=algorithm,
                                navigation=navigation)
            runs.setdefault(run.id, run)  # a repeated combination would fly the same bytes
        return list(runs.values())

    def make_run(self, base: BaseMission, model: str | None, dropout: float | None,
                 faults: FaultSet, seed: int, *, algorithm: str | None = None,
                 navigation: NavigationSet | None = None) -> RunSpec:
        """The run of one combination (None: the mission's own value; for ``algorithm``, the
        planner's default optimiser), its mission schema-checked.

        Raises ScenarioError naming the combination if the schema refuses the generated mission.
        """
        nav = navigation or NavigationSet(MISSION_NAVIGATION)
        data = generated_mission(base.data, dropout=dropout, model=model, faults=faults.faults,
                                 navigation=nav.block)
        try:
            m = parse_mission(data, source=str(base.path))
        except ScenarioError as exc:
            named = '' if nav.block is None else f', navigation {nav.name}'
            raise ScenarioError(f'runs ({base.name}, model {model}, dropout {dropout}, faults '
                                f'{faults.name}{named})', str(exc)) from None
        p, name = m.comms.dropout, m.comms.model.value
        label = None if nav.block is None else nav.name
        return RunSpec(id=run_id(base.name, name, p, faults.name, seed, algorithm, label),
                       mission=base.name, mission_file=str(base.path), seed=seed, dropout=p,
                       model=name, faults=faults.name, until=self.until, timeout=self.timeout,
                       mission_yaml=mission_yaml(data, base.path), algorithm=algorithm,
                       navigation=nav.name)

    def fingerprint(self) -> list[list]:
        """What identifies the campaign's runs: id, mission digest, until and timeout."""
        return [[r.id, r.mission_sha256, r.until, r.timeout] for r in self.run_specs]


def run_id(mission: str, model: str, dropout: float, faults: str, seed: int,
           algorithm: str | None = None, navigation: str | None = None) -> str:
    """A run's id from its parameters, e.g. ``tiny_bernoulli_p0.4_none_s3``.

    With ``algorithm`` (a campaign that names the optimiser) its label follows the mission:
    ``tiny_nevergrad-CMA_bernoulli_p0.4_none_s3`` (:func:`algorithm_label`); with
    ``navigation`` (a campaign that names navigation blocks) the block's name follows the
    faults: ``tiny_bernoulli_p0.4_none_nav-truth_s3``.
    """
    head = mission if algorithm is None else f'{mission}_{algorithm_label(algorithm)}'
    tail = faults if navigation is None else f'{faults}_nav-{navigation}'
    return f'{head}_{model}_p{dropout:g}_{tail}_s{seed}'


def unique_ids(runs: list[RunSpec]) -> list[RunSpec]:
    """``runs`` unchanged; ScenarioError if two of them share an id (two labels that join
    into the same text), since the journal tells runs apart by id."""
    seen: dict[str, RunSpec] = {}
    for run in runs:
        other = seen.setdefault(run.id, run)
        if other is not run:
            raise ScenarioError('runs', 'two combinations share the run id (rename a fault set '
                                'or a navigation block)', run.id)
    return runs


def algorithm_label(name: str) -> str:
    """An optimiser's name as it appears in run ids and file names (``nevergrad:CMA`` ->
    ``nevergrad-CMA``): every character but letters, digits, ``_.+-`` becomes ``-``."""
    return re.sub(r'[^A-Za-z0-9_.+-]', '-', name)


def generated_mission(base: Mapping, *, dropout: float | None, model: str | None,
                      faults: Sequence[Mapping] | None,
                      navigation: Mapping | None = None) -> dict:
    """A deep copy of ``base`` with comms.dropout, comms.model, faults and navigation replaced
    (None keeps the mission's own; an empty fault list removes the key, which means no
    faults)."""
    data = copy.deepcopy(dict(base))
    if navigation is not None:
        data['navigation'] = copy.deepcopy(dict(navigation))
    comms = dict(data.get('comms') or {})
    if dropout is not None:
        comms['dropout'] = float(dropout)
    if model is not None:
        comms['model'] = model
    if comms:
        data['comms'] = comms
    if faults is not None:
        if faults:
            data['faults'] = copy.deepcopy([dict(f) for f in faults])
        else:
            data.pop('faults', None)
    return data


class _NoAliasDumper(yaml.SafeDumper):
    """The workspace's YAML reader refuses aliases, so never write one."""

    def ignore_aliases(self, data) -> bool:
        return True


def mission_yaml(data: Mapping, base: Path) -> str:
    """The generated mission file: a comment naming ``base``, then ``data`` without aliases."""
    head = (f'# Generated by auv-campaign from {base}\n'
            '# (comms.dropout, comms.model, faults and navigation set by the campaign).\n')
    return head + yaml.dump(dict(data), Dumper=_NoAliasDumper, sort_keys=False,
                            default_flow_style=None, width=99)


# ---------------------------------------------------------------------------------- parsing


def load_campaign(source: str | Path | Mapping, *, algorithm: str | None = None) -> Campaign:
    """Read and validate a campaign file (or an already loaded mapping, whose relative
    mission paths are then read from the current directory). Raises ScenarioError.

    ``algorithm``: the optimiser every run flies when the file names none (``auv-campaign
    --algorithm``); a file with an ``algorithm`` axis refuses it.
    """
    if isinstance(source, Mapping):
        return parse_campaign(source, base_dir=Path.cwd(), name='campaign', algorithm=algorithm)
    path = Path(source)
    return parse_campaign(read_yaml(path), base_dir=path.resolve().parent, name=path.stem,
                          source=str(path), algorithm=algorithm)


def parse_campaign(data: object, *, base_dir: Path, name: str = 'campaign',
                   source: str = '', algorithm: str | None = None) -> Campaign:
    """Validate a campaign mapping (module docstring); ScenarioError naming the key and ``source``.

    Relative mission paths are read from ``base_dir`` first; ``name`` is the default title;
    ``algorithm`` as in :func:`load_campaign`.
    """
    try:
        return _parse(data, base_dir, name, source, algorithm)
    except ScenarioError as exc:
        raise ScenarioError(exc.key, exc.problem, exc.value, source=source) from None


def _parse(data: object, base_dir: Path, name: str, source: str,
           default_algorithm: str | None) -> Campaign:
    c = mapping(data, '', CAMPAIGN_KEYS, {'missions'})
    mode = Mode.DRAWS if 'draws' in c else Mode.GRID
    draws = _integer(c['draws'], 'draws', minimum=1) if mode is Mode.DRAWS else 0
    missions = _missions(c['missions'], base_dir)
    dropout = _dropout(c.get('dropout'), mode)
    model = _models(c.get('model'))
    faults = _faults(c.get('faults'))
    navigation = _navigation(c.get('navigation'))
    algorithm = _algorithms(c.get('algorithm'), default_algorithm)
    campaign = Campaign(
        name=text(c['name'], 'name') if 'name' in c else name,
        missions=missions, seeds=_seeds(c.get('seeds', [1])), dropout=dropout, model=model,
        faults=faults, algorithm=algorithm, navigation=navigation,
        until=number(c['until'], 'until', positive=True) if 'until' in c else None,
        timeout=number(c.get('timeout', DEFAULT_TIMEOUT_S), 'timeout', positive=True),
        mode=mode, draws=draws, seed=_integer(c.get('seed', 1), 'seed', minimum=0),
        source=source)
    _check_against_schema(campaign)
    if mode is Mode.DRAWS and not isinstance(dropout, DropoutRange):
        combos = (len(missions) * len(campaign.seeds) * len(dropout) * len(model)
                  * len(faults) * len(algorithm) * len(navigation))
        if draws > combos:
            raise ScenarioError('draws', f'more than the {combos} distinct combinations of '
                                'the listed values (use the grid, or a dropout range)', draws)
    campaign.run_specs  # noqa: B018 (every combination through the schema, once)
    return campaign


def _integer(value: object, key: str, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(key, 'must be an integer', value)
    if value < minimum:
        raise ScenarioError(key, f'must be >= {minimum}', value)
    return value


def _list(value: object, key: str) -> list:
    if not isinstance(value, list) or not value:
        raise ScenarioError(key, 'must be a non-empty list', value)
    return value


def _unique(values: Sequence, key: str) -> None:
    for i, v in enumerate(values):
        if v in values[:i]:
            raise ScenarioError(f'{key}[{i}]', 'duplicate value', v)


def _missions(raw: object, base_dir: Path) -> tuple[BaseMission, ...]:
    out: list[BaseMission] = []
    for i, entry in enumerate(_list(raw, 'missions')):
        key = f'missions[{i}]'
        entry = text(entry, key)
        local = base_dir / entry
        path = local if local.is_file() else find_mission(entry)
        if not Path(path).is_file():
            raise ScenarioError(key, 'no such mission file or shipped mission', entry)
        try:
            data = read_yaml(path)
            mission = parse_mission(data, source=str(path))
        except ScenarioError as exc:
            raise ScenarioError(key, str(exc)) from None
        assert isinstance(data, Mapping)  # parse_mission refuses anything else
        label = re.sub(r'[^A-Za-z0-9_.+-]', '-', mission.name)
        if label in {m.name for m in out}:
            raise ScenarioError(key, f'another mission is also named {label!r}', entry)
        out.append(BaseMission(label, Path(path).resolve(), data, mission))
    return tuple(out)


def _seeds(raw: object) -> tuple[int, ...]:
    if isinstance(raw, Mapping):
        c = mapping(raw, 'seeds', {'count'}, {'count'})
        return tuple(range(1, _integer(c['count'], 'seeds.count', minimum=1) + 1))
    seeds = [_integer(s, f'seeds[{i}]', minimum=0) for i, s in enumerate(_list(raw, 'seeds'))]
    _unique(seeds, 'seeds')
    return tuple(seeds)


def _probability(value: object, key: str) -> float:
    p = number(value, key, minimum=0.0)
    if p > 1.0:
        raise ScenarioError(key, 'must be in [0, 1]', value)
    return p


def _dropout(raw: object, mode: Mode) -> tuple[float | None, ...] | DropoutRange:
    if raw is None:
        return (None,)
    if isinstance(raw, Mapping):
        if mode is not Mode.DRAWS:
            raise ScenarioError('dropout', 'a {min, max} range needs draws: (the grid takes '
                                'a list)', dict(raw))
        r = mapping(raw, 'dropout', {'min', 'max'}, {'min', 'max'})
        low, high = _probability(r['min'], 'dropout.min'), _probability(r['max'], 'dropout.max')
        if high < low:
            raise ScenarioError('dropout.max', f'must be >= dropout.min ({low:g})', high)
        return DropoutRange(low, high)
    values = [_probability(p, f'dropout[{i}]') for i, p in enumerate(_list(raw, 'dropout'))]
    _unique(values, 'dropout')
    return tuple(values)


def _models(raw: object) -> tuple[str | None, ...]:
    if raw is None:
        return (None,)
    models = [text(m, f'model[{i}]') for i, m in enumerate(_list(raw, 'model'))]
    _unique(models, 'model')
    return tuple(models)


def _algorithms(raw: object, default: str | None) -> tuple[str | None, ...]:
    """The ``algorithm`` axis: registered optimiser names, or ``(default,)`` without one."""
    if raw is None:
        if default is not None and not is_registered(default):
            raise ScenarioError('--algorithm', _unregistered(), default)
        return (default,)
    if default is not None:
        raise ScenarioError('algorithm', f'the file names the optimisers, so --algorithm '
                            f'{default} is refused (drop one of the two)', raw)
    names = [text(a, f'algorithm[{i}]') for i, a in enumerate(_list(raw, 'algorithm'))]
    _unique(names, 'algorithm')
    for i, a in enumerate(names):
        if not is_registered(a):
            raise ScenarioError(f'algorithm[{i}]', _unregistered(), a)
    _unique([algorithm_label(a) for a in names], 'algorithm (as run-id labels)')
    return tuple(names)


def _unregistered() -> str:
    return f'not a registered optimizer (registered: {", ".join(registered_names())})'


def _named(raw: object, key: str, what: str, shape: str) -> list[tuple[str, object]]:
    """The (name, value) pairs of a campaign axis of named entries (``faults``,
    ``navigation``): a non-empty mapping whose names are labels fit for a run id."""
    if not isinstance(raw, Mapping) or not raw:
        raise ScenarioError(key, f'must be a mapping of named {what}s ({shape})', raw)
    for name in raw:
        if not isinstance(name, str) or not _LABEL.fullmatch(name):
            raise ScenarioError(f'{key}.{name}', f"a {what} name is letters, digits, '_', '.', "
                                "'+', '-'", name)
    return list(raw.items())


def _faults(raw: object) -> tuple[FaultSet, ...]:
    if raw is None:
        return (FaultSet(MISSION_FAULTS, None),)
    sets = []
    for name, entries in _named(raw, 'faults', 'fault set', 'name: [fault, ...]'):
        key = f'faults.{name}'
        if not isinstance(entries, list):
            raise ScenarioError(key, 'must be a list of faults (may be empty)', entries)
        for j, entry in enumerate(entries):
            if not isinstance(entry, Mapping):
                raise ScenarioError(f'{key}[{j}]', 'must be a mapping', entry)
        sets.append(FaultSet(name, tuple(entries)))
    return tuple(sets)


def _navigation(raw: object) -> tuple[NavigationSet, ...]:
    if raw is None:
        return (NavigationSet(MISSION_NAVIGATION),)
    blocks = []
    for name, block in _named(raw, 'navigation', 'navigation block',
                              'name: {model: ..., fixes: [...]}'):
        if not isinstance(block, Mapping):
            raise ScenarioError(f'navigation.{name}', 'must be a navigation block (a mapping, '
                                "as under a mission's navigation:)", block)
        blocks.append(NavigationSet(name, dict(block)))
    return tuple(blocks)


def _check_against_schema(c: Campaign) -> None:
    """Each listed value, on each mission, through the mission schema: a model, dropout or
    fault the schema refuses is reported under the campaign key that asked for it."""
    dropout = (None,) if isinstance(c.dropout, DropoutRange) else c.dropout
    checks: list[tuple[str, dict]] = []
    for i, p in enumerate(dropout):
        if p is not None:
            checks.append((f'dropout[{i}]', {'dropout': p}))
    for i, m in enumerate(c.model):
        if m is not None:
            checks.append((f'model[{i}]', {'model': m}))
    if isinstance(c.dropout, DropoutRange):
        checks += [('dropout.min', {'dropout': c.dropout.low}),
                   ('dropout.max', {'dropout': c.dropout.high})]
    for f in c.faults:
        if f.faults is not None:
            checks.append((f'faults.{f.name}', {'faults': f.faults}))
    for n in c.navigation:
        if n.block is not None:
            checks.append((f'navigation.{n.name}', {'navigation': n.block}))
    for base in c.missions:
        for key, change in checks:
            data = generated_mission(base.data, dropout=change.get('dropout'),
                                     model=change.get('model'), faults=change.get('faults'),
                                     navigation=change.get('navigation'))
            try:
                parse_mission(data)
            except ScenarioError as exc:
                raise ScenarioError(key, f'{base.name}: {exc}') from None
