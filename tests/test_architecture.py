"""ARCHITECTURE.md as a test: allowed package edges, ROS only in node modules, no private names,
and package.xml / setup.py that declare what the code imports.

The package table of ARCHITECTURE.md is the source of truth: its "may import" column lists the
edges. Every installed ``.py`` file of every package is parsed with ``ast``: everything under
``ros2_ws/src/<pkg>/`` but its ``test/`` folder and ``setup.py`` (the package's modules, and
scripts and data folders such as ``auv_viz/foxglove/``). Relative imports are resolved to absolute
ones and checked like them. The package's own tests are read for their <test_depend>s.

Every check is a function of the source root (``ros2_ws/src`` or a planted tree under tmp_path)
that returns the violations it finds; the tests at the end plant one violation of each kind and
assert the checks report it. ``tests/deps.py`` maps import names to package.xml keys and PyPI
distributions.
"""

from __future__ import annotations

import ast
import importlib.metadata
import io
import re
import sys
import textwrap
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import NamedTuple

import deps  # tests/deps.py (pytest.ini's pythonpath)
import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'ros2_ws' / 'src'
# pytest.ini's pythonpath: a package's tests may import these helpers (tests/rostools.py, ...)
TEST_HELPER_DIRS = (ROOT / 'tests',)
ROS_ROOTS = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'rosidl', 'rosgraph_msgs')
COMMON_ROS_MODULES = {'qos', 'convert', 'params', 'node', 'handoff'}
NAMEDTUPLE_API = {'_replace', '_asdict', '_fields', '_make'}
# Underscored but public, documented standard-library API (base name, attribute).
DOCUMENTED_UNDERSCORED = {('os', '_exit')}
EXEC_TAGS = ('depend', 'exec_depend')

# mcap's internals that auv_bag's writer reaches (its _ChunkedWriter packs a message record in
# one call), checked against the installed mcap: written for the version requirements.txt pins.
MCAP_INTERNALS_VERSION = '1.6.0'
MCAP_INTERNALS_FILE = 'auv_bag/auv_bag/writer.py'
MCAP_INTERNALS = {
    '_Writer__chunk_builder': "mcap.writer.Writer's chunk in progress (a ChunkBuilder)",
    '_Writer__statistics': "mcap.writer.Writer's Statistics record",
    '_Writer__maybe_finalize_chunk': 'mcap.writer.Writer: ends the chunk once it is full',
    '_buffer': "mcap.data_stream.RecordBuilder's BytesIO (ChunkBuilder.record_writer)",
}

# Violations let through while they are being fixed elsewhere, each with its reason (none
# today; test_known_violations_are_still_there fails once one is gone). Keyed by (check, file,
# what), without line numbers, so that edits above them do not move them.
KNOWN_VIOLATIONS: dict[tuple[str, str, str], str] = {}


class Violation(NamedTuple):
    file: str        # relative to the source root
    line: int
    what: str
    name: str = ''   # the private name, for the private-access checks

    def __str__(self) -> str:
        return f'{self.file}:{self.line} {self.what}'


class Import(NamedTuple):
    module: str                    # absolute: relative imports resolved
    names: tuple[str, ...]
    line: int
    relative: bool = False
    beyond_top: bool = False       # a relative import above the top-level package
    type_checking: bool = False    # under `if TYPE_CHECKING:`


# --- the tree ------------------------------------------------------------------------------

@cache
def allowed_edges() -> dict[str, set[str]]:
    text = (ROOT / 'ARCHITECTURE.md').read_text()
    table = text.split('<!-- packages:', 1)[1].split('\n\n', 1)[0]
    edges = {}
    for row in table.splitlines():
        cells = [c.strip() for c in row.strip().strip('|').split('|')]
        if len(cells) == 3 and re.fullmatch(r'auv_\w+', cells[0]):
            edges[cells[0]] = {p.strip() for p in cells[2].split(',') if p.strip() != '-'}
    return edges


def packages(src: Path = SRC) -> list[str]:
    return sorted(p.name for p in src.iterdir() if (p / 'package.xml').exists())


def _skipped(rel: Path) -> bool:
    return any(p == '__pycache__' or p.endswith('.egg-info') or p.startswith('.')
               for p in rel.parts)


def installed_files(src: Path, pkg: str) -> list[Path]:
    """Every .py file the package ships: all of <pkg>/ but test/ and setup.py."""
    base = src / pkg
    return [path for path in sorted(base.rglob('*.py'))
            if (rel := path.relative_to(base)).parts[0] != 'test' and rel != Path('setup.py')
            and not _skipped(rel)]


def own_test_files(src: Path, pkg: str) -> list[Path]:
    """The package's own tests (<pkg>/test/): what its <test_depend>s are for."""
    base = src / pkg
    return [p for p in sorted((base / 'test').rglob('*.py')) if not _skipped(p.relative_to(base))]


def modules(src: Path = SRC) -> Iterator[tuple[str, Path]]:
    for pkg in packages(src):
        for path in installed_files(src, pkg):
            yield pkg, path


def package_of(src: Path, path: Path) -> str:
    """The dotted package a file's relative imports start from (its folder under <pkg>/)."""
    rel = path.relative_to(src)
    return '.'.join(rel.parent.parts[1:])


class Nodes(NamedTuple):
    """The nodes of a file the checks look at, each kind in ``ast.walk`` order."""

    imports: tuple[ast.Import | ast.ImportFrom, ...]
    guarded: frozenset[int]           # ids of the nodes under `if TYPE_CHECKING:`
    attributes: tuple[ast.Attribute, ...]   # the private ones (see _is_private)
    classes: frozenset[str]           # every class name, leading underscores stripped
    strings: frozenset[str]           # every string constant


@cache
def _nodes(text: str, filename: str) -> Nodes:
    """One walk of a file's tree for every check (keyed by the text, so a planted file that is
    rewritten is walked again): the walks are what this module spends its time on."""
    imports_, attributes, guarded = [], [], set()
    classes, strings = set(), set()
    for node in ast.walk(_parse_text(text, filename)):
        if isinstance(node, ast.Import | ast.ImportFrom):
            imports_.append(node)
        elif isinstance(node, ast.Attribute):
            if _is_private(node.attr):
                attributes.append(node)
        elif isinstance(node, ast.Constant):
            if isinstance(node.value, str):
                strings.add(node.value)
        elif isinstance(node, ast.ClassDef):
            classes.add(node.name.lstrip('_'))
        elif isinstance(node, ast.If) and (
                (isinstance(node.test, ast.Name) and node.test.id == 'TYPE_CHECKING')
                or (isinstance(node.test, ast.Attribute) and node.test.attr == 'TYPE_CHECKING')):
            guarded |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return Nodes(tuple(imports_), frozenset(guarded), tuple(attributes), frozenset(classes),
                 frozenset(strings))


def _parse(path: Path) -> ast.Module:
    return _parse_text(path.read_text(), str(path))


@cache
def _parse_text(text: str, filename: str) -> ast.Module:
    return ast.parse(text, filename=filename)


def imports(path: Path, package: str = '') -> tuple[Import, ...]:
    """Every import of a file, nested ones included; relative ones resolved from ``package``."""
    return _imports_of_text(path.read_text(), str(path), package)


@cache
def _imports_of_text(text: str, filename: str, package: str) -> tuple[Import, ...]:
    nodes = _nodes(text, filename)
    out = []
    for node in nodes.imports:
        tc = id(node) in nodes.guarded
        if isinstance(node, ast.Import):
            out += [Import(a.name, (), node.lineno, type_checking=tc) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append(Import(node.module, tuple(a.name for a in node.names), node.lineno,
                              type_checking=tc))
        elif isinstance(node, ast.ImportFrom):
            parts = package.split('.') if package else []
            up = node.level - 1
            beyond = up >= len(parts)
            base = [] if beyond else parts[:len(parts) - up]
            module = '.'.join(base + ([node.module] if node.module else []))
            names = tuple(a.name for a in node.names)
            if module:
                out.append(Import(module, names, node.lineno, True, beyond, tc))
            else:  # `from .. import x` above the top: x is what is imported
                out += [Import(n, (), node.lineno, True, beyond, tc) for n in names]
    return tuple(out)


def file_imports(src: Path, path: Path) -> tuple[Import, ...]:
    return imports(path, package_of(src, path))


def is_node_module(path: Path) -> bool:
    return path.stem.endswith('_node')


def is_ros(module: str) -> bool:
    root = module.split('.')[0]
    return root.startswith(ROS_ROOTS) or root.endswith(('_msgs', '_srvs'))


def relpath(src: Path, path: Path) -> str:
    return str(path.relative_to(src))


def without_known(check: str, found: list[Violation]) -> list[Violation]:
    return [v for v in found if (check, v.file, v.what) not in KNOWN_VIOLATIONS]


# --- the checks: each takes a source root and returns what it finds ---------------------------

def edge_violations(src: Path, edges: dict[str, set[str]]) -> list[Violation]:
    """Imports between workspace packages that are not edges of the table."""
    ours = set(packages(src))
    out = []
    for pkg, path in modules(src):
        allowed = edges.get(pkg, set()) | {pkg}
        for imp in file_imports(src, path):
            root = imp.module.split('.')[0]
            if root in ours and root not in allowed:
                out.append(Violation(relpath(src, path), imp.line, f'imports {imp.module}'))
    return out


def relative_import_violations(src: Path) -> list[Violation]:
    """Relative imports that climb above their top-level package (an ImportError at run time)."""
    return [Violation(relpath(src, path), imp.line,
                      f'relative import above the top-level package ({imp.module})')
            for _, path in modules(src) for imp in file_imports(src, path) if imp.beyond_top]


def _declared(src: Path, pkg: str, tags: tuple[str, ...]) -> dict[str, int]:
    """package.xml keys with these tags -> line (approximate: the first line naming the key)."""
    xml = src / pkg / 'package.xml'
    lines = xml.read_text().splitlines()
    out = {}
    for e in ET.parse(xml).getroot():
        if e.tag in tags and e.text:
            key = e.text.strip()
            out[key] = next((i for i, ln in enumerate(lines, 1)
                             if f'>{key}</{e.tag}>' in ln), 0)
    return out


def undeclared_edges(src: Path) -> list[Violation]:
    """Workspace packages a package's installed code imports that its package.xml lacks."""
    ours = set(packages(src))
    out = []
    for pkg, path in modules(src):
        declared = _declared(src, pkg, EXEC_TAGS)
        for imp in file_imports(src, path):
            root = imp.module.split('.')[0]
            if root in ours and root != pkg and root not in declared:
                out.append(Violation(f'{pkg}/package.xml', 0,
                                     f'lacks {root} ({relpath(src, path)}:{imp.line})'))
    return sorted(set(out))


def ros_outside_nodes(src: Path) -> list[Violation]:
    out = []
    for pkg, path in modules(src):
        if pkg == 'auv_common' or is_node_module(path):
            continue
        for imp in file_imports(src, path):
            module, names = imp.module, imp.names
            common_ros = module == 'auv_common' and set(names) & COMMON_ROS_MODULES
            common_ros = common_ros or module.removeprefix('auv_common.') in COMMON_ROS_MODULES
            if is_ros(module) or common_ros:
                out.append(Violation(relpath(src, path), imp.line,
                                     f'imports {module} {names or ""}'.rstrip()))
    return out


def common_pure_modules_importing_ros(src: Path) -> list[Violation]:
    return [Violation(relpath(src, path), imp.line, f'imports {imp.module}')
            for pkg, path in modules(src)
            if pkg == 'auv_common' and path.stem not in COMMON_ROS_MODULES
            for imp in file_imports(src, path) if is_ros(imp.module)]


def private_name_imports(src: Path) -> list[Violation]:
    """``from m import _x`` (relative imports resolved): a private name of another module."""
    return [Violation(relpath(src, path), imp.line, f'imports {name} from {imp.module}', name)
            for _, path in modules(src)
            for imp in file_imports(src, path) if imp.module != '__future__'
            for name in imp.names if name.startswith('_')]


def _top_level_names(tree: ast.Module) -> set[str]:
    """Classes, functions and variables the module itself defines at top level."""
    out: set[str] = set()
    for stmt in tree.body:
        if isinstance(stmt, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            out.add(stmt.name)
        elif isinstance(stmt, ast.Assign | ast.AnnAssign | ast.AugAssign):
            targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target]
            out |= {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
    return out


def _is_private(attr: str) -> bool:
    return attr.startswith('_') and not (attr.startswith('__') and attr.endswith('__'))


def _mangled_class(attr: str) -> str | None:
    """``_Writer__chunk`` -> 'Writer': a name mangled for another class's ``__chunk``."""
    found = re.fullmatch(r'_([A-Za-z0-9]\w*?)__\w+', attr)
    return found.group(1) if found and not attr.endswith('__') else None


def _own_base(base: ast.expr, own: set[str]) -> bool:
    """self, cls, super() or a name the module defines."""
    if isinstance(base, ast.Name):
        return base.id in {'self', 'cls'} | own
    return (isinstance(base, ast.Call) and isinstance(base.func, ast.Name)
            and base.func.id == 'super')


def private_accesses(path: Path) -> list[tuple[int, str, str]]:
    """(line, base.attr, attr) of every private attribute reached into another module's object.

    ``x._name`` is fine when x is self, cls, super() or a name the module defines at top level,
    and for the namedtuple API; a name mangled for a class the module does not define
    (``self._Writer__x``) is reaching into that class, whatever the base.
    """
    return list(_private_accesses_of_text(path.read_text(), str(path)))


@cache
def _private_accesses_of_text(text: str, filename: str) -> tuple[tuple[int, str, str], ...]:
    nodes = _nodes(text, filename)
    own = _top_level_names(_parse_text(text, filename))
    classes = nodes.classes
    out = []
    for node in nodes.attributes:
        base = node.value
        mangled = _mangled_class(node.attr)
        foreign_class = mangled is not None and mangled not in classes
        if not foreign_class and (node.attr in NAMEDTUPLE_API or _own_base(base, own)):
            continue
        if isinstance(base, ast.Name) and (base.id, node.attr) in DOCUMENTED_UNDERSCORED:
            continue
        out.append((node.lineno, f'{ast.unparse(base)}.{node.attr}', node.attr))
    return tuple(out)


def private_attribute_violations(src: Path, allowed: dict[str, set[str]] | None = None
                                 ) -> list[Violation]:
    """Private attributes reached into other modules' objects, but ``allowed[file]``'s names."""
    allowed = allowed or {}
    out = []
    for _, path in modules(src):
        rel = relpath(src, path)
        out += [Violation(rel, line, f'reaches {what}', attr)
                for line, what, attr in private_accesses(path)
                if attr not in allowed.get(rel, set())]
    return out


# --- dependencies ------------------------------------------------------------------------------

def _local_modules(path: Path, extra_dirs: tuple[Path, ...] = ()) -> set[str]:
    """Modules importable beside a script (its folder is sys.path[0]) and from extra_dirs."""
    return {p.stem for d in (path.parent, *extra_dirs) if d.is_dir() for p in d.glob('*.py')} | {
        p.name for d in (path.parent, *extra_dirs) if d.is_dir()
        for p in d.iterdir() if (p / '__init__.py').exists()}


def _third_party(src: Path, pkg: str, path: Path, extra_dirs: tuple[Path, ...] = ()
                 ) -> Iterator[tuple[Import, str]]:
    """(import, its root) of every import that is neither stdlib, nor local, nor ``pkg``."""
    local = None
    for imp in file_imports(src, path):
        root = imp.module.split('.')[0]
        if imp.type_checking or root == pkg or root in sys.stdlib_module_names:
            continue
        if local is None:
            in_package = path.relative_to(src / pkg).parts[0] == pkg
            local = set() if in_package and not extra_dirs else _local_modules(path, extra_dirs)
        if root in local and not imp.relative:
            continue
        yield imp, root


def lookup(imp: Import) -> tuple[str, deps.Dep] | None:
    """The deps table's entry for an import (``from backports import zstd``: backports.zstd)."""
    for name in imp.names:
        if (found := deps.lookup(f'{imp.module}.{name}')) is not None:
            return found
    return deps.lookup(imp.module)


def _key_of(imp: Import, root: str, ours: set[str]) -> str | None:
    if root in ours:
        return root
    found = lookup(imp)
    return found[1].key if found else None


def console_scripts(src: Path) -> dict[str, str]:
    """Console script -> workspace package, from each setup.py's entry_points."""
    out = {}
    for pkg in packages(src):
        setup_py = src / pkg / 'setup.py'
        points = setup_keywords(setup_py).get('entry_points', {}) if setup_py.exists() else {}
        for spec in points.get('console_scripts', []) if isinstance(points, dict) else []:
            out[spec.split('=')[0].strip()] = pkg
    return out


def _started_scripts(path: Path, scripts: dict[str, str]) -> set[str]:
    """Workspace packages whose console scripts the file names (a process it starts)."""
    strings = _nodes(path.read_text(), str(path)).strings
    return {scripts[name] for name in strings if name in scripts}


def dependency_violations(src: Path, helper_dirs: tuple[Path, ...] = TEST_HELPER_DIRS
                          ) -> list[Violation]:
    """package.xml against the imports: each one declared, nothing declared that none uses.

    Installed code's imports must be <exec_depend>s (or <depend>s); the package's own tests'
    imports <test_depend>s, or exec ones; a <test_depend> no test imports is unused too. Naming
    another package's console script (``'auv-record'``: a process it starts) in installed code
    uses that package.
    """
    ours = set(packages(src))
    scripts = console_scripts(src)
    out = []
    for pkg in packages(src):
        xml = f'{pkg}/package.xml'
        exec_keys = _declared(src, pkg, EXEC_TAGS)
        test_keys = _declared(src, pkg, ('test_depend',))
        used: dict[str, dict[str, set[str]]] = {'exec_depend': {}, 'test_depend': {}}
        for files, dirs, kind in (
                (installed_files(src, pkg), (), 'exec_depend'),
                (own_test_files(src, pkg), (src / pkg / 'test', *helper_dirs), 'test_depend')):
            for path in files:
                where = relpath(src, path)
                for imp, root in _third_party(src, pkg, path, dirs):
                    key = _key_of(imp, root, ours)
                    if key is None:
                        out.append(Violation(where, imp.line,
                                             f'imports {imp.module}: not in tests/deps.py'))
                    else:
                        used[kind].setdefault(key, set()).add(where)
                if kind == 'exec_depend':
                    for other in _started_scripts(path, scripts) - {pkg}:
                        used[kind].setdefault(other, set()).add(where)
        for kind, keys in used.items():
            known = exec_keys if kind == 'exec_depend' else exec_keys | test_keys
            for key, files in keys.items():
                if key not in known:
                    out.append(Violation(xml, 0, f'lacks <{kind}>{key} '
                                                 f'({", ".join(sorted(files))})'))
        for key, line in exec_keys.items():
            if key not in used['exec_depend']:
                hint = ' (only its tests do: a test_depend)' if key in used['test_depend'] else ''
                out.append(Violation(xml, line, f'declares {key}, unused by its code{hint}'))
        for key, line in test_keys.items():
            if key in exec_keys:
                out.append(Violation(xml, line, f'declares {key} as exec and test depend'))
            elif key not in used['test_depend']:
                out.append(Violation(xml, line, f'declares test_depend {key}, unused by test/'))
    return sorted(set(out))


def setup_keywords(setup_py: Path) -> dict[str, object]:
    """The literal keyword arguments of setup.py's ``setup(...)`` call (parsed, not run)."""
    for node in ast.walk(_parse(setup_py)):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'setup':
            out = {}
            for kw in node.keywords:
                try:
                    out[kw.arg] = ast.literal_eval(kw.value)
                except ValueError:
                    continue
            return out
    return {}


@cache
def requirements_pins() -> dict[str, str]:
    """requirements.txt's ``name==version`` pins, by canonical name."""
    out = {}
    for line in (ROOT / 'requirements.txt').read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            req = Requirement(line)
            pins = [s.version for s in req.specifier if s.operator == '==']
            if pins:
                out[canonicalize_name(req.name)] = pins[0]
    return out


def _installed_version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def setup_violations(src: Path, pins: dict[str, str] | None = None) -> list[Violation]:
    """setup.py's install_requires: exactly the PyPI distributions of package.xml's keys.

    Each as a range (a lower bound, no pin) that holds the version requirements.txt pins (or,
    unpinned there, the installed one); the distributions of ``deps.EXTRAS`` in their extra.
    """
    pins = requirements_pins() if pins is None else pins
    dist_of = {dep.key: dep.dist for dep in deps.KEYS.values()}
    out = []
    for pkg in packages(src):
        rel = f'{pkg}/setup.py'
        if not (src / pkg / 'setup.py').exists():
            out.append(Violation(rel, 0, 'missing'))
            continue
        kw = setup_keywords(src / pkg / 'setup.py')
        requires = kw.get('install_requires', [])
        extras = kw.get('extras_require', {})
        if not isinstance(requires, list) or not isinstance(extras, dict):
            out.append(Violation(rel, 0, 'install_requires/extras_require are not literals'))
            continue
        wanted = {canonicalize_name(d) for key in _declared(src, pkg, EXEC_TAGS)
                  if (d := dist_of.get(key))}
        in_extra = {canonicalize_name(d): extra for d, extra in deps.EXTRAS.items()}
        reqs = [Requirement(r) for r in requires]
        names = {canonicalize_name(r.name) for r in reqs}
        for name in sorted(wanted - names - set(in_extra)):
            out.append(Violation(rel, 0, f'install_requires lacks {name}'))
        for name in sorted(names - wanted):
            out.append(Violation(rel, 0, f'install_requires names {name}, not in package.xml'))
        for name in sorted(wanted & set(in_extra)):
            extra = {canonicalize_name(Requirement(r).name)
                     for r in extras.get(in_extra[name], [])}
            if name not in extra or name in names:
                out.append(Violation(rel, 0, f'{name} belongs in extras_require'
                                             f'[{in_extra[name]!r}] only'))
        for req in reqs:
            name = canonicalize_name(req.name)
            ops = {s.operator for s in req.specifier}
            if ops & {'==', '===', '~='} or not ops & {'>=', '>'}:
                out.append(Violation(rel, 0, f'{req}: a range with a lower bound, not a pin'))
            version = pins.get(name) or _installed_version(req.name)
            if version and not req.specifier.contains(version, prereleases=True):
                out.append(Violation(rel, 0, f'{req} excludes {version} (requirements.txt)'))
    return out


# --- the tree as it is ---------------------------------------------------------------------

def test_the_table_names_every_package_and_only_those():
    assert set(allowed_edges()) == set(packages())
    for pkg, deps_ in allowed_edges().items():
        assert deps_ <= set(packages()) - {pkg}, pkg


def test_every_installed_file_is_read():
    files = {relpath(SRC, p) for _, p in modules()}
    assert {'auv_viz/foxglove/render_scene.py', 'auv_viz/foxglove/make_layouts.py'} <= files
    assert not [f for f in files if f.split('/')[1] == 'test' or f.count('/') == 1]


#: Each rule of the tree: its name in KNOWN_VIOLATIONS and the check that finds its violations.
RULES = {
    'edges': lambda: edge_violations(SRC, allowed_edges()),
    'relative': lambda: relative_import_violations(SRC),
    'declared-edges': lambda: undeclared_edges(SRC),
    'ros': lambda: ros_outside_nodes(SRC),
    'common-ros': lambda: common_pure_modules_importing_ros(SRC),
    'private-import': lambda: private_name_imports(SRC),
    'private-attribute': lambda: private_attribute_violations(
        SRC, {MCAP_INTERNALS_FILE: set(MCAP_INTERNALS)}),
    'dependencies': lambda: dependency_violations(SRC),
    'setup': lambda: setup_violations(SRC),
}
#: What each rule holds, as the test's id says it.
RULE_IDS = {
    'edges': 'imports between packages follow the allowed edges',
    'relative': 'relative imports stay inside their package',
    'declared-edges': 'every package edge is declared in package.xml',
    'ros': 'ROS is imported only by node modules and auv_common',
    'common-ros': "auv_common's pure modules import no ROS",
    'private-import': 'no private name is imported from another module',
    'private-attribute': 'no private attribute of another module is reached',
    'dependencies': 'package.xml declares what the code imports and nothing else',
    'setup': 'setup.py requires the PyPI distributions of package.xml',
}


@cache
def found_in_tree(rule: str) -> tuple[Violation, ...]:
    """What a rule of :data:`RULES` finds in ``ros2_ws/src``, computed once per session."""
    return tuple(RULES[rule]())


@pytest.mark.parametrize('rule', list(RULES), ids=[RULE_IDS[r] for r in RULES])
def test_the_tree_keeps_the_rule(rule):
    bad = without_known(rule, list(found_in_tree(rule)))
    assert not bad, f'{RULE_IDS[rule]}:\n' + '\n'.join(map(str, bad))


def test_the_mcap_internals_allow_list_fits_the_installed_mcap():
    import mcap
    from mcap.writer import Writer

    assert requirements_pins()['mcap'] == MCAP_INTERNALS_VERSION, (
        'requirements.txt pins another mcap than MCAP_INTERNALS was written for: re-check the '
        "list against that mcap's writer and set MCAP_INTERNALS_VERSION")
    assert mcap.__version__ == MCAP_INTERNALS_VERSION, (
        f'mcap is {mcap.__version__}, MCAP_INTERNALS was written for {MCAP_INTERNALS_VERSION}: '
        f're-check the list (and {MCAP_INTERNALS_FILE}) against mcap\'s writer')
    writer = Writer(io.BytesIO())
    writer.start()
    chunk = writer._Writer__chunk_builder  # type: ignore[attr-defined]
    for name in MCAP_INTERNALS:
        owner = chunk.record_writer if name == '_buffer' else writer
        assert hasattr(owner, name), f'mcap {mcap.__version__} has no {name}: re-check the list'
    used = {attr for _, _, attr in private_accesses(SRC / MCAP_INTERNALS_FILE)}
    assert used == set(MCAP_INTERNALS), f'{MCAP_INTERNALS_FILE} reaches {sorted(used)}'


def test_there_are_node_and_core_modules_to_check():
    kinds = {is_node_module(path) for _, path in modules()}
    assert kinds == {True, False}


def test_known_violations_are_still_there():
    """An entry of KNOWN_VIOLATIONS that is fixed must leave the list."""
    found = {rule: found_in_tree(rule) for rule in RULES}
    keys = {(check, v.file, v.what) for check, vs in found.items() for v in vs}
    assert set(KNOWN_VIOLATIONS) <= keys, sorted(set(KNOWN_VIOLATIONS) - keys)
    assert all(reason.strip() for reason in KNOWN_VIOLATIONS.values())


def test_the_deps_table_is_true():
    """Each entry is imported somewhere and names a distribution that provides that import."""
    imported = set()
    for pkg in packages():
        for path in installed_files(SRC, pkg) + own_test_files(SRC, pkg):
            for imp in file_imports(SRC, path):
                if found := lookup(imp):
                    imported.add(found[0])
    assert set(deps.KEYS) == imported, f'unused entries: {sorted(set(deps.KEYS) - imported)}'
    provided = importlib.metadata.packages_distributions()
    for name, dep in deps.KEYS.items():
        root = name.split('.')[0]
        dists = {canonicalize_name(d) for d in provided.get(root, [])}
        if dep.dist is None:
            assert any(d.startswith('ros-') for d in dists), f'{name}: not from a ROS wheel'
            assert dep.key == name
        elif dep.dist not in deps.EXTRAS or _installed_version(dep.dist):
            assert canonicalize_name(dep.dist) in dists, f'{name} is not from {dep.dist}'
        if dep.key.endswith('-pip'):
            assert dep.key == f'python3-{canonicalize_name(dep.dist or "")}-pip', dep
    keys = [dep.key for dep in deps.KEYS.values()]
    assert len(keys) == len(set(keys))


# --- planted violations: the checks catch each kind -------------------------------------------

PLANTED_EDGES = {'auv_common': set(), 'auv_planner': {'auv_common'}, 'auv_viz': {'auv_common'}}


def package_xml(name: str, exec_deps=(), test_deps=()) -> str:
    lines = [f'  <exec_depend>{d}</exec_depend>' for d in exec_deps]
    lines += [f'  <test_depend>{d}</test_depend>' for d in test_deps]
    return '\n'.join(['<?xml version="1.0"?>', '<package format="3">', f'  <name>{name}</name>',
                      *lines, '</package>', ''])


def plant(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return root


@pytest.fixture
def clean_tree(tmp_path):
    """Three packages that break no rule."""
    return plant(tmp_path, {
        'auv_common/package.xml': package_xml('auv_common', ['python3-numpy']),
        'auv_common/auv_common/__init__.py': '',
        'auv_common/auv_common/geometry.py': 'import numpy as np\n\nZERO = np.zeros(3)\n',
        'auv_planner/package.xml': package_xml('auv_planner', ['auv_common'], ['python3-pytest']),
        'auv_planner/auv_planner/__init__.py': '',
        'auv_planner/auv_planner/mission.py': '''\
            from collections import namedtuple
            from typing import TYPE_CHECKING

            from auv_common.geometry import ZERO

            from . import cost
            from .cost import total

            if TYPE_CHECKING:
                import scipy

            Leg = namedtuple('Leg', 'a b')
            _CACHE = {}


            class Mission:
                def __init__(self):
                    self._legs = [Leg(1, 2)._replace(a=ZERO)]
                    self.__total = total(cost.legs(self._legs))
                    _CACHE._hits = Mission._count = 0
            ''',
        'auv_planner/auv_planner/cost.py': 'def total(x):\n    return x\n\n\n'
                                           'def legs(x):\n    return x\n',
        'auv_planner/test/test_mission.py': 'import pytest\n\nfrom auv_planner.mission import '
                                            'Mission\n\nimport helpers\n',
        'auv_planner/test/helpers.py': '',
        'auv_common/setup.py': "setup(install_requires=['numpy>=1.26,<3'])\n",
        'auv_planner/setup.py': 'setup(install_requires=[])\n',
        'auv_viz/package.xml': package_xml('auv_viz', ['auv_common']),
        'auv_viz/auv_viz/__init__.py': '',
        'auv_viz/foxglove/tool.py': 'from auv_common.geometry import ZERO\n\nimport sibling\n',
        'auv_viz/foxglove/sibling.py': '',
        'auv_viz/setup.py': 'from setuptools import setup\n\nsetup()\n',
    })


def run_all(root: Path) -> list[Violation]:
    return (edge_violations(root, PLANTED_EDGES) + relative_import_violations(root)
            + undeclared_edges(root) + private_name_imports(root)
            + private_attribute_violations(root) + dependency_violations(root, ()))


def whats(found: list[Violation]) -> set[str]:
    return {f'{v.file} {v.what}' for v in found}


def test_a_clean_tree_passes_every_check(clean_tree):
    assert run_all(clean_tree) == []
    assert setup_violations(clean_tree, {'numpy': '2.3.5'}) == []


def test_a_forbidden_edge_through_a_script_outside_the_package_is_caught(clean_tree):
    plant(clean_tree, {'auv_viz/foxglove/measure.py': 'from auv_planner.mission import Mission\n'})
    assert [str(v) for v in edge_violations(clean_tree, PLANTED_EDGES)] == [
        'auv_viz/foxglove/measure.py:1 imports auv_planner.mission']
    assert whats(undeclared_edges(clean_tree)) == {
        'auv_viz/package.xml lacks auv_planner (auv_viz/foxglove/measure.py:1)'}


def test_a_relative_import_of_a_forbidden_package_is_caught(clean_tree):
    plant(clean_tree, {'auv_viz/auv_viz/sub/__init__.py': '',
                       'auv_viz/auv_viz/sub/scene.py': 'from ... import auv_planner\n'
                                                        'from ...auv_planner import mission\n'})
    assert [str(v) for v in edge_violations(clean_tree, PLANTED_EDGES)] == [
        'auv_viz/auv_viz/sub/scene.py:1 imports auv_planner',
        'auv_viz/auv_viz/sub/scene.py:2 imports auv_planner']
    assert len(relative_import_violations(clean_tree)) == 2


def test_relative_imports_are_resolved(clean_tree):
    path = clean_tree / 'auv_planner/auv_planner/mission.py'
    got = {(i.module, i.names) for i in file_imports(clean_tree, path) if i.relative}
    assert got == {('auv_planner', ('cost',)), ('auv_planner.cost', ('total',))}
    plant(clean_tree, {'auv_planner/auv_planner/plan.py': 'from .cost import _weights\n'})
    assert whats(private_name_imports(clean_tree)) == {
        'auv_planner/auv_planner/plan.py imports _weights from auv_planner.cost'}


def test_a_private_attribute_of_another_module_is_caught(clean_tree):
    plant(clean_tree, {'auv_viz/auv_viz/scene.py': '''\
        import auv_common.geometry as geometry
        from auv_common import geometry as g


        class Scene(dict):
            def __init__(self, writer):
                super()._check()
                self._own = geometry._ZERO
                self._chunk = self._Writer__chunk
                self.__mine = self._Scene__mine
                writer.stream._buffer.write(g.ZERO._asdict())
        '''})
    assert whats(private_attribute_violations(clean_tree)) == {
        'auv_viz/auv_viz/scene.py reaches geometry._ZERO',
        'auv_viz/auv_viz/scene.py reaches self._Writer__chunk',
        'auv_viz/auv_viz/scene.py reaches writer.stream._buffer'}
    allow = {'auv_viz/auv_viz/scene.py': {'_Writer__chunk', '_buffer'}}
    assert whats(private_attribute_violations(clean_tree, allow)) == {
        'auv_viz/auv_viz/scene.py reaches geometry._ZERO'}


def test_an_undeclared_third_party_import_is_caught(clean_tree):
    plant(clean_tree, {
        'auv_viz/foxglove/tool.py': 'import yaml\nimport frobnicate\n\nimport sibling\n',
        'auv_viz/auv_viz/plot.py': 'def draw():\n    import matplotlib.pyplot\n',
        'auv_viz/auv_viz/scene_node.py': 'from visualization_msgs.msg import MarkerArray\n',
        'auv_planner/test/test_fuzz.py': 'from hypothesis import given\n'})
    assert whats(dependency_violations(clean_tree, ())) == {
        'auv_viz/package.xml lacks <exec_depend>python3-yaml (auv_viz/foxglove/tool.py)',
        'auv_viz/foxglove/tool.py imports frobnicate: not in tests/deps.py',
        'auv_viz/package.xml lacks <exec_depend>python3-matplotlib (auv_viz/auv_viz/plot.py)',
        'auv_viz/package.xml lacks <exec_depend>visualization_msgs '
        '(auv_viz/auv_viz/scene_node.py)',
        'auv_planner/package.xml lacks <test_depend>python3-hypothesis-pip '
        '(auv_planner/test/test_fuzz.py)',
        'auv_viz/package.xml declares auv_common, unused by its code'}


def test_an_unused_declared_dependency_is_caught(clean_tree):
    plant(clean_tree, {
        'auv_viz/package.xml': package_xml('auv_viz', ['auv_common', 'python3-scipy', 'auv_bag'],
                                           ['python3-pytest']),
        'auv_planner/package.xml': package_xml('auv_planner', ['auv_common', 'python3-pytest'])})
    assert whats(dependency_violations(clean_tree, ())) == {
        'auv_viz/package.xml declares python3-scipy, unused by its code',
        'auv_viz/package.xml declares auv_bag, unused by its code',
        'auv_viz/package.xml declares test_depend python3-pytest, unused by test/',
        'auv_planner/package.xml declares python3-pytest, unused by its code '
        '(only its tests do: a test_depend)'}


def test_setup_py_that_differs_from_package_xml_is_caught(clean_tree):
    plant(clean_tree, {
        'auv_common/setup.py': "from setuptools import setup\n\n"
                               "setup(name='auv_common', install_requires=['numpy==2.3.5'])\n",
        'auv_viz/package.xml': package_xml('auv_viz', ['auv_common', 'python3-yaml',
                                                       'python3-mealpy-pip', 'rclpy']),
        'auv_viz/setup.py': "from setuptools import setup\n\n"
                            "setup(name='auv_viz', install_requires=['scipy>=1.11,<2', "
                            "'mealpy>=3'])\n"})
    got = whats(setup_violations(clean_tree, {'numpy': '2.3.5', 'scipy': '1.16.3'}))
    assert got == {
        'auv_common/setup.py numpy==2.3.5: a range with a lower bound, not a pin',
        'auv_viz/setup.py install_requires lacks pyyaml',
        'auv_viz/setup.py install_requires names scipy, not in package.xml',
        "auv_viz/setup.py mealpy belongs in extras_require['peers'] only"}
    plant(clean_tree, {
        'auv_common/setup.py': "setup(install_requires=['numpy>=2.4,<3'])\n",
        'auv_viz/setup.py': "setup(install_requires=['pyyaml>=6,<7'], "
                            "extras_require={'peers': ['mealpy==3.0.3']})\n"})
    assert whats(setup_violations(clean_tree, {'numpy': '2.3.5'})) == {
        'auv_common/setup.py numpy<3,>=2.4 excludes 2.3.5 (requirements.txt)'}


def test_a_package_whose_console_script_is_started_is_a_dependency(clean_tree):
    plant(clean_tree, {
        'auv_bag/package.xml': package_xml('auv_bag'),
        'auv_bag/setup.py': "setup(entry_points={'console_scripts': "
                            "['auv-record = auv_bag.record_node:main']})\n",
        'auv_viz/auv_viz/launch.py': "COMMAND = ['auv-record', '--out', 'bag']\n"})
    assert whats(dependency_violations(clean_tree, ())) == {
        'auv_viz/package.xml lacks <exec_depend>auv_bag (auv_viz/auv_viz/launch.py)'}
    plant(clean_tree, {'auv_viz/package.xml': package_xml('auv_viz', ['auv_common', 'auv_bag'])})
    assert dependency_violations(clean_tree, ()) == []
