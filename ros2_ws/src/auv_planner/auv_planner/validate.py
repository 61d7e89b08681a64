"""Reading and validating the project's YAML files (scenarios, missions, campaigns).

:func:`read_yaml` reads one document safely (size-limited, no aliases, no duplicate keys); the
checks below validate one value each and raise :class:`ScenarioError` naming the dotted key and
the value, so every file format of the workspace refuses bad input the same way.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml

from auv_planner.errors import ScenarioError

MAX_FILE_BYTES = 1 << 20


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys (PyYAML would silently keep the last one)."""


def _unique_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in seen:
            raise ScenarioError(str(key), f'duplicate key (line {key_node.start_mark.line + 1})')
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
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                raise ScenarioError('file', 'YAML aliases (*name) are not allowed',
                                    event.anchor, source=src)
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except ScenarioError as exc:
        raise ScenarioError(exc.key, exc.problem, exc.value, source=src) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        at = f' at line {mark.line + 1}' if mark is not None else ''
        problem = getattr(exc, 'problem', None) or 'invalid'
        raise ScenarioError('file', f'not valid YAML{at}: {problem}', source=src) from None
    if data is None:
        raise ScenarioError('file', 'empty', source=src)
    return data


def number(value: object, key: str, *, minimum: float | None = None,
            positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(key, 'must be a number', value)
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(key, 'must be finite', value)
    if positive and x <= 0:
        raise ScenarioError(key, 'must be positive', value)
    if minimum is not None and x < minimum:
        raise ScenarioError(key, f'must be >= {minimum:g}', value)
    return x


def vector(value: object, key: str, n: int) -> np.ndarray:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ScenarioError(key, f'must be a list of {n} numbers', value)
    return np.array([number(v, f'{key}[{i}]') for i, v in enumerate(value)])


def mapping(value: object, key: str, allowed: set[str], required: set[str]) -> Mapping:
    if not isinstance(value, Mapping):
        raise ScenarioError(key or 'file', 'must be a mapping', value)
    prefix = f'{key}.' if key else ''
    for k in value:
        if not isinstance(k, str) or k not in allowed:
            allowed_list = ', '.join(sorted(allowed))
            raise ScenarioError(f'{prefix}{k}', f'unknown key (allowed: {allowed_list})')
    for k in sorted(required):
        if k not in value:
            raise ScenarioError(f'{prefix}{k}', 'missing')
    return value


def text(value: object, key: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ScenarioError(key, 'must be a non-empty string', value)
    return value
