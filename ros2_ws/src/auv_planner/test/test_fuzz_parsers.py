"""Property-based tests of the scenario and mission parsers (Hypothesis).

The property: any file either loads, as the right type with a valid content,
or is refused with :class:`~auv_planner.errors.ScenarioError` (a ``PlannerError`` and a
``ParameterError``) whose message is one line naming a key; no other exception escapes. Inputs:
arbitrary YAML-ish documents (mappings, lists, scalars, None, NaN, infinities, integers beyond
the float range, odd strings and keys), raw text and bytes that are barely YAML, and near-valid
mutations of the shipped scenarios and missions (a key dropped, a type changed, a number
perturbed, a key added, a value nested wrongly; missions also get faults, plant factors and
acoustic comms keys). A few of the inputs these found are then given to ``auv-plan`` and
``auv-mission``: exit 2, one line on stderr, no traceback.

The profile is derandomized (the same examples every run, so CI is stable) and bounded; set
``HYPOTHESIS_PROFILE=fuzz-long`` for a long random search on a workstation.
"""

from __future__ import annotations

import copy
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from auv_common.errors import ParameterError, short_repr
from auv_common.process import find_executable
from auv_planner.errors import PlannerError, ScenarioError
from auv_planner.mission import MISSION_KEYS, Mission, load_mission
from auv_planner.scenario import SCENARIO_KEYS, Scenario, load_scenario, shipped_files
from auv_planner.validate import read_yaml

settings.register_profile(
    'ci', deadline=None, derandomize=True, print_blob=False,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much])
settings.register_profile('fuzz-long', parent=settings.get_profile('ci'), derandomize=False,
                          max_examples=20_000)
PROFILE = settings.get_profile(os.environ.get('HYPOTHESIS_PROFILE', 'ci'))


def _examples(n: int) -> int:
    """``n`` examples under the CI profile; the long profile's own count otherwise."""
    return n if PROFILE.derandomize else PROFILE.max_examples


ROOT = Path(__file__).resolve().parents[4]
SCENARIOS = shipped_files('scenarios', package='auv_planner')
MISSIONS = sorted((ROOT / 'ros2_ws/src/auv_bringup/missions').glob('*.yaml')) + sorted(
    (ROOT / 'tests/data').glob('*mission.yaml'))
BASE_SCENARIOS = [read_yaml(p) for p in SCENARIOS]
BASE_MISSIONS = [read_yaml(p) for p in MISSIONS]


# huge coordinates overflow in norms (inf, then refused or compared): expected here
pytestmark = pytest.mark.filterwarnings('ignore:overflow encountered:RuntimeWarning')


SHM = Path('/dev/shm')


@pytest.fixture(scope='module')
def workdir(tmp_path_factory):
    """Where each example's file is written: a memory file system where there is one (every
    example writes a file and reads it back, and the disk's open and write cost more than
    the parse), the session's temporary folder otherwise."""
    if not (SHM.is_dir() and os.access(SHM, os.W_OK)):
        yield tmp_path_factory.mktemp('fuzz')
        return
    with tempfile.TemporaryDirectory(prefix='auv-fuzz-', dir=SHM) as folder:
        yield Path(folder)


# --------------------------------------------------------------------------- the property


def check_outcome(loader, path: Path, expected_type: type, allowed_roots: set[str] | None):
    """Load ``path``; either a valid object of ``expected_type`` or a one-line ScenarioError
    naming a key: ``file``, or one under a root of ``allowed_roots`` (any key when None).
    Returns what happened."""
    try:
        obj = loader(path)
    except ScenarioError as exc:
        assert isinstance(exc, PlannerError) and isinstance(exc, ParameterError)
        message = str(exc)
        assert len(message.splitlines()) == 1, message
        assert exc.key and f'{exc.key}: ' in message, message
        roots = {'file'} | (allowed_roots if allowed_roots is not None else {exc.key})
        assert any(exc.key == r or exc.key.startswith((f'{r}.', f'{r}[', f'{r} '))
                   for r in roots), (exc.key, message)
        assert len(message) < 2000
        event(f'{loader.__name__}: refused at {exc.key.split(".")[0].split("[")[0][:20]}')
        return exc
    assert type(obj) is expected_type
    event(f'{loader.__name__}: loaded')
    scenario = obj.scenario if isinstance(obj, Mission) else obj
    check_scenario(scenario)
    if isinstance(obj, Mission):
        check_mission(obj)
    return obj


def check_scenario(sc: Scenario) -> None:
    for a in (sc.lower, sc.upper, sc.centers, sc.radii, sc.start, sc.goal):
        assert a is not None and np.all(np.isfinite(a)) and not a.flags.writeable
    assert np.all(sc.lower < sc.upper) and np.all(sc.radii > 0) and sc.safety_distance >= 0
    for p in (sc.start, sc.goal):
        assert np.all(sc.lower <= p) and np.all(p <= sc.upper)
    assert isinstance(sc.name, str) and sc.name.strip()


def check_mission(m: Mission) -> None:
    assert m.vehicles and len(set(m.names)) == len(m.names)
    assert 0 < m.timing.dt <= 1 and m.timing.max_time > 0
    assert 0 <= m.comms.dropout <= 1 and 0 <= m.plant_mismatch <= 50
    assert all(0 <= f.at < m.timing.max_time and f.vehicle in m.names for f in m.faults)
    assert all(a in m.names and b in m.names and a != b for a, b in m.formation.edges)


def roots_of(doc: object, schema: set[str]) -> set[str]:
    """The keys an error may name: the schema's, and any a mutation put at the top."""
    if not isinstance(doc, dict):
        return schema
    return schema | {str(k) for k in doc} | {short_repr(k) for k in doc}


def write(path: Path, doc: object) -> Path:
    dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)    # libyaml: 10x faster
    path.write_text(yaml.dump(doc, Dumper=dumper, sort_keys=False, allow_unicode=True))
    return path


# --------------------------------------------------------------------------- strategies

huge_ints = st.integers(min_value=-(10**400), max_value=10**400)
numbers = st.one_of(st.integers(), huge_ints,
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0, -0.0, 1e-320, 5e-324, 1e308, -1e308,
                                     1.7976931348623157e308, math.nan, math.inf, -math.inf,
                                     10**309]))
strings = st.one_of(st.text(max_size=20),
                    st.sampled_from(['', ' ', 'auv0', 'auv1', 'thrust', 'hold', 'lost',
                                     'acoustic', 'bernoulli', 'gilbert-elliott', 'a\nb', '\u2028',
                                     'x' * 200, '2020-13-45', '0x1F', '.nan', '~', 'yes']))
scalars = st.one_of(st.none(), st.booleans(), numbers, strings)
keys = st.one_of(st.sampled_from(sorted(MISSION_KEYS | SCENARIO_KEYS)), strings,
                 st.integers(), st.none(), st.booleans())
yamlish = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=5),
                            st.dictionaries(keys, inner, max_size=5)),
    max_leaves=25)


def paths_in(doc: object, prefix: tuple = ()) -> list[tuple]:
    """Every path (keys and indices) to a value inside ``doc``, the root excluded."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) \
        if isinstance(doc, list) else ()
    for k, v in items:
        out.append((*prefix, k))
        out += paths_in(v, (*prefix, k))
    return out


def get(doc: object, path: tuple) -> object:
    for k in path:
        doc = doc[k]  # type: ignore[index]
    return doc


def perturb(value: object, draw) -> object:
    """A number nudged, scaled, negated or replaced by an extreme; other values retyped."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return draw(st.one_of(scalars, st.just([value]), st.just({'value': value})))
    if not abs(value) < 1e300:                   # an earlier mutation's extreme: replace it
        return draw(st.sampled_from([0, -1, 1.5, 'x', math.nan, None]))
    return draw(st.sampled_from([
        value * 2, value / 3, -value, value + 1e-9, value - 1, 0, value * 1e300, 1e308, 5e-324,
        value + 0.05, float(value), str(value), [value], math.nan, math.inf, 10**400]))


# Mission-only keys worth adding: a valid-looking value, so the mutation gets past the first
# check and reaches the deep ones (faults against timing, acoustic slots against the range...).
fault_entries = st.fixed_dictionaries(
    {'vehicle': st.sampled_from(['auv0', 'auv1', 'auv2', 'nobody']),
     'at': st.one_of(st.floats(-10, 2000), numbers),
     'kind': st.sampled_from(['thrust', 'hold', 'lost', 'crash'])},
    optional={'scale': st.one_of(st.floats(-1, 2), numbers),
              'duration': st.one_of(st.floats(-1, 500), numbers)})
extremes = st.sampled_from([1e308, -1e308, 1.7976931348623157e308, 1e300, 1e-300, 1e-320,
                            5e-324, 0, -0.0, -1, 10**400, math.nan, math.inf, -math.inf])
# every numeric setting of a mission outside the geometry, to be set to an extreme
NUMERIC_SETTINGS = [('timing', 'dt'), ('timing', 'max_time'), ('formation', 'range'),
                    ('formation', 'speed'), ('plant_mismatch',), ('safety_distance',),
                    ('current', 'time_constant'), *[('comms', k) for k in (
                        'dropout', 'delay', 'period', 'burst_length', 'bitrate', 'sound_speed',
                        'slot', 'critical_range', 'max_range')]]
fault_lists = st.tuples(st.just(('faults',)), st.lists(fault_entries, max_size=4))
mission_additions = st.one_of(
    st.tuples(st.sampled_from(NUMERIC_SETTINGS), extremes), fault_lists, fault_lists, fault_lists,
    st.tuples(st.just(('plant_mismatch',)), st.one_of(st.floats(-10, 80), numbers)),
    st.tuples(st.just(('vehicles', 0, 'plant')),
              st.dictionaries(st.sampled_from(['mass', 'added_mass', 'damping', 'inertia']),
                              st.one_of(st.floats(0, 5), numbers), max_size=3)),
    st.tuples(st.just(('vehicles', -1, 'plant')), yamlish),
    st.tuples(st.just(('comms',)),
              st.dictionaries(st.sampled_from(['model', 'loss', 'bitrate', 'sound_speed',
                                               'slot', 'critical_range', 'max_range', 'dropout',
                                               'delay', 'period', 'burst_length']),
                              st.one_of(st.sampled_from(['acoustic', 'bernoulli',
                                                         'gilbert-elliott']),
                                        st.floats(0, 3000), numbers), max_size=6)),
    st.tuples(st.just(('comms', 'model')), st.just('acoustic')),
    st.tuples(st.just(('timing',)),
              st.dictionaries(st.sampled_from(['dt', 'max_time', 'until']),
                              st.one_of(st.floats(0, 2000), numbers), max_size=2)),
    st.tuples(st.just(('formation', 'edges')),
              st.lists(st.lists(st.sampled_from(['auv0', 'auv1', 'auv2', 'x']), max_size=3),
                       max_size=4)),
)


def put(doc: object, path: tuple, value: object) -> None:
    """Set ``doc[path]``, creating mappings on the way (a missing optional section); nothing
    when an earlier mutation left no place for it."""
    target = doc
    for k in path[:-1]:
        if isinstance(target, list) and target and isinstance(k, int):
            target = target[k]
        elif isinstance(target, dict):
            if not isinstance(target.get(k), dict | list):
                target[k] = {}
            target = target[k]
        else:
            return
    if isinstance(target, dict) or (isinstance(target, list) and target
                                    and isinstance(path[-1], int)):
        target[path[-1]] = value


@st.composite
def mutated(draw, bases: list, additions=None) -> object:
    """A shipped document with one to three mutations."""
    doc = copy.deepcopy(draw(st.sampled_from(bases)))
    ops = ['drop', 'retype', 'perturb', 'add', 'nest', 'swap', 'root']
    if additions is not None:
        ops += ['addition'] * 4         # the mission sections the shipped files leave out
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(ops))
        if op == 'root':
            doc = draw(st.sampled_from([[doc], {'scenario': doc}, None, 'text', 3]))
            break
        if op == 'addition':
            path, value = draw(additions)
            put(doc, path, value)
            continue
        if not isinstance(doc, dict) or not doc:
            break
        # a section first, then a place in it: the long obstacle lists do not crowd out the
        # small sections
        top = draw(st.sampled_from(list(doc)))
        path = draw(st.sampled_from([(top,), *paths_in(doc[top], (top,))]))
        parent, last = get(doc, path[:-1]), path[-1]
        value = parent[last]
        if op == 'drop':
            del parent[last]
        elif op == 'retype':
            parent[last] = draw(yamlish)
        elif op == 'perturb':
            parent[last] = perturb(value, draw)
        elif op == 'add':
            target = value if isinstance(value, dict) else doc
            target[draw(keys)] = draw(yamlish)
        elif op == 'nest':
            parent[last] = draw(st.sampled_from([[value], {'value': value}, [[value]],
                                                 {str(last): value}]))
        elif op == 'swap' and isinstance(parent, dict):
            other = draw(st.sampled_from(sorted(map(str, parent))))
            parent[last], parent[other] = parent.get(other), value
    return doc


@st.composite
def with_sections(draw, bases: list, additions) -> object:
    """A shipped document with one to three sections added or replaced and nothing else
    touched, so the checks that run last (faults against timing and the fleet, acoustic slots
    against the range) are reached."""
    doc = copy.deepcopy(draw(st.sampled_from(bases)))
    for path, value in draw(st.lists(additions, min_size=1, max_size=3)):
        put(doc, path, value)
    return doc


# YAML text that only just parses, or does not: tags, anchors, complex keys, odd scalars.
yaml_fragments = st.sampled_from([
    'bounds: {min: [0, 0, 0], max: [500, 500, 500]}\n', 'safety_distance: 5.0\n',
    'start: [50, 100, 150]\n', 'goal: [300, 250, 350]\n', 'obstacles:\n',
    '  - {center: [100, 100, 100], radius: 10}\n', 'vehicles: [{name: auv0, start: [1, 1, 1]}]\n',
    'name: !!int abc\n', 'name: !!float x\n', 'name: 2020-13-45\n', 'name: !!binary "%%"\n',
    '? [a, b]\n: 1\n', '? {a: 1}\n: 2\n', 'a: &x 1\nb: *x\n', '<<: {a: 1}\n', '<<: 5\n',
    'name: !!python/object:os.system ls\n', 'x: !!set {a, b}\n', 'x: !!omap [a]\n',
    '---\na: 1\n---\nb: 2\n', '\t', '%YAML 1.1\n---\n', '"\\q"\n', "'unterminated\n",
    '[' * 300 + ']' * 300 + '\n', '{' * 50, '- ' * 1500 + 'x\n', '[' * 60 + ']' * 60,
    'name: "a\\nb"\n', '"a\\u2028b": 1\n',
    'safety_distance: ' + '9' * 400 + '\n', 'safety_distance: ' + '9' * 5000 + '\n',
    'safety_distance: .nan\n', 'safety_distance: -.inf\n', 'name: ~\n', 'bounds: []\n',
    'timing: {dt: 5.0e-324}\n', 'comms: {period: 1.0e+308}\n', '\x85', '\ufeff', '- 1\n',
])
raw_text = st.one_of(st.lists(yaml_fragments, min_size=1, max_size=6).map(''.join),
                     st.text(alphabet=st.sampled_from(list('[]{}:,-?!&*#|>\'"%@` \n\tab01.e+')),
                             max_size=60))


# --------------------------------------------------------------------------- tests

# Example counts: the derandomized 200 of the documents and of both mutations still hold the
# kinds of input the parsers once failed on there (keys that are not strings or hold a line
# break, NaN and infinities) at much the same rates as 300, and refusals at every section; raw
# text (cheap; unhashable keys, bad scalars, deep nesting, integers beyond the float range) and
# the added sections (faults and comms that reach the last checks, the slot and period
# overflows) keep 300.


@settings(PROFILE, max_examples=_examples(200))
@given(doc=yamlish)
def test_any_document_loads_or_is_refused_in_one_line(workdir, doc):
    path = write(workdir / 'doc.yaml', doc)
    check_outcome(load_scenario, path, Scenario, roots_of(doc, SCENARIO_KEYS))
    check_outcome(load_mission, path, Mission, roots_of(doc, MISSION_KEYS))


@settings(PROFILE, max_examples=_examples(300))
@given(text=raw_text, as_bytes=st.booleans(), junk=st.binary(max_size=8))
def test_raw_text_loads_or_is_refused_in_one_line(workdir, text, as_bytes, junk):
    path = workdir / 'raw.yaml'
    path.write_bytes(text.encode('utf-8') + (junk if as_bytes else b''))
    check_outcome(load_scenario, path, Scenario, None)
    check_outcome(load_mission, path, Mission, None)


@settings(PROFILE, max_examples=_examples(200))
@given(doc=mutated(BASE_SCENARIOS))
def test_mutated_scenarios_load_or_are_refused_in_one_line(workdir, doc):
    path = write(workdir / 'scenario.yaml', doc)
    check_outcome(load_scenario, path, Scenario, roots_of(doc, SCENARIO_KEYS))


@settings(PROFILE, max_examples=_examples(200))
@given(doc=mutated(BASE_MISSIONS, mission_additions))
def test_mutated_missions_load_or_are_refused_in_one_line(workdir, doc):
    path = write(workdir / 'mission.yaml', doc)
    check_outcome(load_mission, path, Mission, roots_of(doc, MISSION_KEYS))


@settings(PROFILE, max_examples=_examples(300))
@given(doc=with_sections(BASE_MISSIONS, mission_additions))
def test_missions_with_faults_plants_and_comms_load_or_are_refused_in_one_line(workdir, doc):
    path = write(workdir / 'sections.yaml', doc)
    check_outcome(load_mission, path, Mission, roots_of(doc, MISSION_KEYS))


def test_the_mutations_start_from_valid_files():
    """Else every mutation would be refused at once and the deep checks never reached."""
    assert len(SCENARIOS) == 3 and len(MISSIONS) >= 5
    for p in SCENARIOS:
        check_scenario(load_scenario(p))
    for p in MISSIONS:
        m = load_mission(p)
        check_scenario(m.scenario)
        check_mission(m)


# --------------------------------------------------------------------------- the CLIs

_TINY = (ROOT / 'tests/data/tiny-mission.yaml').read_text()
_FREE = SCENARIOS[0].read_text()
# Inputs of the kinds the properties above found (each escaped as a traceback before the
# parsers were fixed), plus two ordinary refusals; (file text, the key the error must name).
CLI_CASES = {
    'unhashable-key': ('? [a, b]\n: 1\n', 'file'),
    'huge-integer': (_FREE.replace('safety_distance: 5.0', 'safety_distance: ' + '9' * 400),
                     'safety_distance'),
    'bad-date': ('name: 2020-13-45\n' + _FREE.split('\n', 2)[2], 'file'),
    'deep-nesting': ('[' * 3000 + ']' * 3000 + '\n', 'file'),
    'deep-block-nesting': ('- ' * 3000 + 'x\n', 'file'),
    'newline-key': ('"a\\nb": 1\n' + _FREE, "'a\\nb'"),
    'mission-period-overflow': (_TINY.replace('burst_length: 3.0}', 'period: 1.0e+308}'),
                                'comms.period'),
}
PLAN_CASES = ['unhashable-key', 'huge-integer', 'bad-date', 'newline-key']
MISSION_CASES = ['deep-nesting', 'deep-block-nesting', 'newline-key',
                 'mission-period-overflow']


def _run(tool: str, path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    return subprocess.run([find_executable(tool), str(path)], capture_output=True, text=True,
                          timeout=120, env=env, check=False)


def test_cli_cases_are_refused_by_the_parsers(workdir):
    """The fixed CLI examples really are refusals naming the expected key (in-process)."""
    for name, (text, key) in CLI_CASES.items():
        path = workdir / f'{name}.yaml'
        path.write_text(text)
        loader = load_mission if name in MISSION_CASES else load_scenario
        with pytest.raises(ScenarioError) as info:
            loader(path)
        assert info.value.key == key, (name, str(info.value))


#: The case of each tool that also runs as a real process (interpreter start-up and exit
#: included); every case runs in this process, as the console script runs it.
END_TO_END = {'auv-plan': 'huge-integer', 'auv-mission': 'mission-period-overflow'}
TOOL_CASES = [('auv-plan', c) for c in PLAN_CASES] + [('auv-mission', c) for c in MISSION_CASES]


def check_refused(tool: str, case: str, returncode: int, stderr: str, stdout: str) -> None:
    """Exit 2, one line on stderr naming the tool and the case's key, no traceback, no
    output."""
    key = CLI_CASES[case][1]
    assert returncode == 2, (returncode, stderr[-2000:])
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in stderr, stderr[-2000:]
    assert lines[0].startswith(f'{tool}: ') and f'{key}: ' in lines[0], lines[0]
    assert stdout == ''


@pytest.mark.timeout(120)
@pytest.mark.parametrize('tool, case', TOOL_CASES)
def test_cli_refuses_with_exit_2_and_one_line(tmp_path, tool, case, monkeypatch, capfd):
    from entrypoints import run_here

    path = tmp_path / f'{case}.yaml'
    path.write_text(CLI_CASES[case][0])
    # no ROS_DOMAIN_ID: this process holds the session's domain, which auv-mission would
    # claim and be refused (its own process shares it with its parent, this one)
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': ''}
    check_refused(tool, case, *run_here(tool, [str(path)], monkeypatch=monkeypatch,
                                        capfd=capfd, env=env))


@pytest.mark.parametrize('tool, case', [tc for tc in TOOL_CASES if END_TO_END[tc[0]] == tc[1]])
def test_cli_refuses_with_exit_2_and_one_line_end_to_end(tmp_path, tool, case):
    path = tmp_path / f'{case}.yaml'
    path.write_text(CLI_CASES[case][0])
    proc = _run(tool, path)
    check_refused(tool, case, proc.returncode, proc.stderr, proc.stdout)


if __name__ == '__main__':
    sys.exit(pytest.main([__file__, '-q']))
