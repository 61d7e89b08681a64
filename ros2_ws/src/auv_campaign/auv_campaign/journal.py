"""``runs.jsonl``: the campaign's append-only record, one JSON object per finished attempt.

Each row is written, flushed and fsync'ed as soon as its run finishes, so a campaign killed at
any moment loses at most the runs that were in flight. A failed attempt is a row of its own;
its retry is a second row with ``attempt: 2`` (rows are never rewritten: rewriting a file that
must survive SIGKILL is how records get lost). A run is *settled* once it has an ok row or
:data:`MAX_ATTEMPTS` failed ones; the last row of a run is its result.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

#: A failed run is retried once, never more (also across --resume).
MAX_ATTEMPTS = 2


class Journal:
    """The rows of ``path``; :meth:`append` makes each one durable before returning."""

    def __init__(self, path: Path):
        self.path = path

    def read(self, *, repair: bool = False) -> list[dict]:
        """Every complete row. A last line cut short by a kill is dropped (and, with
        ``repair``, cut from the file, so the next row starts on a line of its own)."""
        try:
            raw = self.path.read_bytes()
        except FileNotFoundError:
            return []
        end = raw.rfind(b'\n') + 1
        if repair and end < len(raw):
            with open(self.path, 'r+b') as f:
                f.truncate(end)
                f.flush()
                os.fsync(f.fileno())
        rows = []
        for line in raw[:end].splitlines():
            if line.strip():
                rows.append(json.loads(line))
        return rows

    def append(self, row: dict) -> None:
        """Append ``row`` as one JSON line, flushed and fsync'ed before returning."""
        line = json.dumps(row, allow_nan=False, separators=(',', ':')) + '\n'
        with open(self.path, 'a', encoding='utf-8') as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())


def attempts(rows: Iterable[dict]) -> dict[str, list[dict]]:
    """Rows by run id, in the order they were written."""
    out: dict[str, list[dict]] = {}
    for row in rows:
        out.setdefault(row['id'], []).append(row)
    return out


def is_settled(history: Sequence[dict]) -> bool:
    """True if a run with these rows has an ok row or ``MAX_ATTEMPTS`` rows."""
    return any(r['ok'] for r in history) or len(history) >= MAX_ATTEMPTS


def next_attempt(history: Sequence[dict]) -> int | None:
    """The attempt number to fly next for a run with these rows, or None when settled."""
    return None if is_settled(history) else len(history) + 1


def final_rows(rows: Iterable[dict], ids: Iterable[str] | None = None) -> list[dict]:
    """The result of each run (its last row), in order of ``ids`` (default: first seen);
    runs without a row are left out."""
    by_id = attempts(rows)
    order = list(by_id) if ids is None else [i for i in ids if i in by_id]
    return [by_id[i][-1] for i in order]
