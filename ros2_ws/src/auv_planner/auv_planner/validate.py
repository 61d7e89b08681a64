"""Reading and validating the project's YAML files (scenarios, missions, campaigns).

:func:`read_yaml` reads one document safely (size-limited, no aliases, no duplicate keys); the
checks below validate one value each and raise :class:`ScenarioError` naming the dotted key and
the value, so every file format of the workspace refuses bad input the same way.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml

from auv_common.errors import short_repr
from auv_planner.errors import ScenarioError

MAX_FILE_BYTES = 1 << 20
#: Flow collections ([...], {...}) nested deeper than this are refused before PyYAML sees them
#: (block collections while it parses: libyaml takes any depth, the constructor does not):
#: its scanner takes time superlinear in that depth (2 s at 2000 levels), and the files of the
#: workspace nest four deep.
MAX_FLOW_DEPTH = 64


#: libyaml's parser when PyYAML was built with it (ten times faster on a mission file), else
#: PyYAML's own: the same documents, the same marks.
_SafeLoader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


class _StrictLoader(_SafeLoader):  # type: ignore[misc, valid-type]
    """A safe loader that refuses duplicate keys (PyYAML would silently keep the last one)."""


def _unique_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            duplicate = key in seen
        except TypeError:       # a list or mapping as a key: construct_mapping refuses it
            continue
        if duplicate:
            raise ScenarioError(key_name(key),
                                f'duplicate key (line {key_node.start_mark.line + 1})')
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def read_yaml(path: str | Path) -> object:
    """Read a YAML file safely: size-limited, aliases refused (no alias bombs), one document."""
    path = Path(path)
    src = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ScenarioError('file', 'no such file', src) from None
    except OSError as exc:
        raise ScenarioError('file', f'cannot read ({exc.strerror})', src) from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError('file', f'larger than {MAX_FILE_BYTES} bytes', len(raw), source=src)
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError:
        raise ScenarioError('file', 'not UTF-8 text', source=src) from None
    if flow_depth(text) > MAX_FLOW_DEPTH:
        raise ScenarioError('file', f'not valid YAML: nested too deeply (more than '
                            f'{MAX_FLOW_DEPTH} levels of [ and {{)', source=src)
    try:
        depth = 0
        for event in yaml.parse(text, Loader=_SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                raise ScenarioError('file', 'YAML aliases (*name) are not allowed',
                                    event.anchor, source=src)
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > MAX_FLOW_DEPTH:      # block nesting: libyaml takes any depth
                    raise ScenarioError('file', f'not valid YAML: nested too deeply (more '
                                        f'than {MAX_FLOW_DEPTH} levels)', source=src)
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except ScenarioError as exc:
        raise ScenarioError(exc.key, exc.problem, exc.value, source=src) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        at = f' at line {mark.line + 1}' if mark is not None else ''
        problem = ' '.join(str(getattr(exc, 'problem', None) or 'invalid').split())
        raise ScenarioError('file', f'not valid YAML{at}: {problem}', source=src) from None
    except RecursionError:
        raise ScenarioError('file', 'not valid YAML: nested too deeply', source=src) from None
    except (ValueError, TypeError, OverflowError) as exc:
        # PyYAML's constructors let these through for well-formed scalars they cannot build:
        # a timestamp like 2020-13-45, `!!int abc`, an integer of more than 4300 digits
        problem = ' '.join(str(exc).split())
        raise ScenarioError('file', f'not valid YAML: {problem}', source=src) from None
    if data is None:
        raise ScenarioError('file', 'empty', source=src)
    return data


def flow_depth(text: str) -> int:
    """An upper bound of how deep flow collections nest in ``text``: brackets inside quotes
    and comments count too (a legitimate file never has dozens unbalanced)."""
    depth = top = 0
    for ch in re.sub(r'[^\[\]{}]', '', text):
        depth = depth + 1 if ch in '[{' else max(0, depth - 1)
        top = max(top, depth)
    return top


def number(value: object, key: str, *, minimum: float | None = None,
            positive: bool = False) -> float:
    """``value`` as a finite float, checked against ``minimum`` (inclusive) and ``positive`` (> 0).

    Booleans and non-numbers are refused; every refusal is a :class:`ScenarioError` naming
    ``key`` and the value.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(key, 'must be a number', value)
    try:
        x = float(value)
    except OverflowError:                   # an integer beyond the float range
        raise ScenarioError(key, 'must be finite', value) from None
    if not math.isfinite(x):
        raise ScenarioError(key, 'must be finite', value)
    if positive and x <= 0:
        raise ScenarioError(key, 'must be positive', value)
    if minimum is not None and x < minimum:
        raise ScenarioError(key, f'must be >= {minimum:g}', value)
    return x


def vector(value: object, key: str, n: int) -> np.ndarray:
    """A list of ``n`` finite numbers under ``key`` as an (n,) float array."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ScenarioError(key, f'must be a list of {n} numbers', value)
    return np.array([number(v, f'{key}[{i}]') for i, v in enumerate(value)])


def mapping(value: object, key: str, allowed: set[str], required: set[str]) -> Mapping:
    """``value``, checked to be a mapping with keys only from ``allowed`` and all of ``required``.

    Returns ``value`` itself. Errors name the dotted key (``key.k``), or ``file`` when a
    top-level ``value`` (``key`` empty) is not a mapping.
    """
    if not isinstance(value, Mapping):
        raise ScenarioError(key or 'file', 'must be a mapping', value)
    prefix = f'{key}.' if key else ''
    for k in value:
        if not isinstance(k, str) or k not in allowed:
            allowed_list = ', '.join(sorted(allowed))
            raise ScenarioError(f'{prefix}{key_name(k)}', f'unknown key (allowed: {allowed_list})')
    for k in sorted(required):
        if k not in value:
            raise ScenarioError(f'{prefix}{k}', 'missing')
    return value


def key_name(key: object) -> str:
    """A mapping key as it may appear in a one-line message: a plain key as is, anything else
    (line breaks, control characters, very long, not a string) as its short repr."""
    if isinstance(key, str) and key.isprintable() and 0 < len(key) <= 80:
        return key
    return short_repr(key)


def text(value: object, key: str) -> str:
    """A non-empty, not all-blank string under ``key``, returned unchanged."""
    if not isinstance(value, str) or not value.strip():
        raise ScenarioError(key, 'must be a non-empty string', value)
    return value
