"""What every benchmark does the same way: progress lines, sample statistics, the report."""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from auv_common.stats import quartiles


def commit() -> str:
    """The short hash of the checkout the benchmarks run from ('unknown' outside git)."""
    try:
        return subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True,
                              text=True, check=True, cwd=Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'


#: Wall seconds a graph flight may take before it is given up.
GRAPH_TIMEOUT_S = 3600.0


def auv_mission(mission: str, seed: int, options: Sequence[str] = (), *,
                cwd: Path | None = None,
                run: Callable[..., subprocess.CompletedProcess] = subprocess.run
                ) -> dict[str, Any]:
    """``auv-mission MISSION --seed S --json --timeout T [OPTIONS]`` as a user runs it, a
    subprocess (a sweep's worker thread cannot take the launcher's signal handlers), in a ROS
    domain it leases itself, DDS on loopback; its JSON summary. ``run`` stands in for
    :func:`subprocess.run` in tests.

    Raises
    ------
    RuntimeError
        If auv-mission printed no summary.
    """
    from auv_campaign.runner import parse_summary

    exe = Path(sys.executable).parent / 'auv-mission'
    args = [str(exe), mission, '--seed', str(seed), '--json', '--timeout',
            f'{GRAPH_TIMEOUT_S:g}', *options]
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}  # lease its own
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    out = run(args, capture_output=True, text=True, cwd=cwd, env=env,
              timeout=GRAPH_TIMEOUT_S + 120.0)
    summary = parse_summary(out.stdout)
    if summary is None:
        raise RuntimeError(f'auv-mission exited {out.returncode} without a summary: '
                           f'{(out.stderr.strip().splitlines() or [""])[-1]}')
    return summary


def fly_document(doc: dict[str, Any], seed: int, folder: Path, name: str, *,
                 bag: Path | None = None) -> dict[str, Any]:
    """Fly mission document ``doc`` through the real graph: written to ``folder/name.yaml``,
    then :func:`auv_mission` on it (``--bag BAG`` with ``bag``) from ``folder``; its JSON
    summary. Raises RuntimeError if auv-mission printed no summary."""
    import yaml

    path = folder / f'{name}.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return auv_mission(str(path), seed, () if bag is None else ('--bag', str(bag)), cwd=folder)


def children_cpu_s() -> float:
    """User + system CPU seconds of every child of this process that has been waited for
    (the kernel's accounting; a run's share is the difference around it when runs are
    sequential)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def json_safe(obj):
    """``obj`` with every non-finite float as None (JSON has no NaN or infinity) and numpy
    scalars as Python ones, through dicts, lists and tuples (tuples become lists).

    Returns
    -------
    object
        What ``json.dumps(..., allow_nan=False)`` takes.
    """
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.bool_ | np.floating | np.integer):
        return json_safe(obj.item())
    return obj


def progress(suite: str, msg: str) -> None:
    """One progress line on stderr: ``[bench SUITE] msg``."""
    print(f'[bench {suite}] {msg}', file=sys.stderr, flush=True)


def stats(values) -> dict:
    """Median, quartiles, min, max and size of a sample (:mod:`auv_common.stats`)."""
    v = np.asarray(values, dtype=float)
    med, q1, q3 = quartiles(v)
    return {'median': med, 'q1': q1, 'q3': q3, 'min': float(v.min()),
            'max': float(v.max()), 'n': len(v)}


def finish(report: dict, text: str, *, name: str, out: Path | None, as_json: bool) -> int:
    """Write ``<out>/<name>.json`` and ``.md`` (if ``out``), print the text or the JSON (strict
    JSON: a non-finite figure is null, :func:`json_safe`), and return the exit status: 0 when
    every target of ``report['targets']`` holds."""
    if out is not None:
        write(report, text, name=name, out=out)
    print(json.dumps(json_safe(report), allow_nan=False) if as_json else text)
    return 0 if all(t['ok'] for t in report.get('targets', [])) else 1


def write(report: dict, text: str, *, name: str, out: Path) -> None:
    """``<out>/<name>.json`` and ``.md``: both written aside and synced first, then renamed
    into place, so a kill leaves whole files (the previous pair, the new one, or between the
    two renames the new JSON beside the previous text), never a torn one."""
    out.mkdir(parents=True, exist_ok=True)
    files = [(out / f'{name}.json', json.dumps(json_safe(report), indent=2, allow_nan=False)),
             (out / f'{name}.md', text)]
    for path, body in files:
        with open(path.with_name(path.name + '.tmp'), 'w') as f:
            f.write(body + '\n')
            f.flush()
            os.fsync(f.fileno())
    for path, _ in files:
        path.with_name(path.name + '.tmp').replace(path)
