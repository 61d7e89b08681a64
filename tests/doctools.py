"""Helpers for tests of documents (mission and campaign files as parsed YAML; importable:
pytest.ini puts tests/ on sys.path)."""

import copy


def with_value(doc: dict, path: str, value) -> dict:
    """A deep copy of ``doc`` with the dotted ``path`` (list indices as numbers, missing
    mappings made) set to ``value``; ``value`` KeyError removes the key instead."""
    data = copy.deepcopy(doc)
    *head, last = path.split('.')
    node = data
    for k in head:
        node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
    if value is KeyError:
        del node[last]
    else:
        node[int(last) if last.isdigit() else last] = value
    return data
