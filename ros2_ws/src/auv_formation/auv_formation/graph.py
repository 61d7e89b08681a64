"""The communication graph of a fleet: vehicle names (leader first) and undirected edges.

Edges are given as ``'a-b'`` strings (ROS parameters) or (name, name) pairs (mission files); an
empty list means the complete graph, as in a mission file without ``formation.edges``.
"""

from __future__ import annotations

from collections.abc import Sequence

from auv_formation.errors import ConfigError


def check_names(names: Sequence[str]) -> tuple[str, ...]:
    """Fleet names: non-empty, unique, valid ROS name tokens."""
    names = tuple(names)
    if not names:
        raise ConfigError('vehicles', 'must list at least one vehicle', list(names))
    for n in names:
        if not isinstance(n, str) or not n.isidentifier():
            raise ConfigError('vehicles', 'names must be valid ROS names (letters, digits, _)',
                              n)
    if len(set(names)) != len(names):
        raise ConfigError('vehicles', 'repeated vehicle name', list(names))
    return names


def parse_edges(names: Sequence[str], edges: Sequence) -> tuple[tuple[int, int], ...]:
    """Index pairs (i, j) of the undirected edges; ``edges`` empty -> complete graph."""
    names = check_names(names)
    if len(edges) == 0:
        return tuple((i, j) for i in range(len(names)) for j in range(i + 1, len(names)))
    index = {n: i for i, n in enumerate(names)}
    out, seen = [], set()
    for e in edges:
        pair = e.split('-') if isinstance(e, str) else list(e)
        if len(pair) != 2 or pair[0] == pair[1] or any(x not in index for x in pair):
            raise ConfigError('edges', f"each edge is 'a-b' with two different names of "
                              f'{list(names)}', e)
        i, j = index[pair[0]], index[pair[1]]
        key = (min(i, j), max(i, j))
        if key in seen:
            raise ConfigError('edges', 'repeated edge', e)
        seen.add(key)
        out.append((i, j))
    return tuple(out)


def neighbours_of(edges: Sequence[tuple[int, int]], k: int) -> tuple[int, ...]:
    """Fleet indices linked to vehicle ``k``, ascending."""
    return tuple(sorted({b for a, b in edges if a == k} | {a for a, b in edges if b == k}))
