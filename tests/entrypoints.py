"""Console scripts run in the test's own process, the way their wrapper runs them.

A console script is ``sys.exit(main())`` with ``sys.argv`` set; :func:`run_here` does the same
in this process, so that a refusal (exit status, what went to stderr) is checked without the
interpreter start-up of a process per case. What a tool writes to file descriptor 2 (rcl, the
nodes' logging) is read with what Python writes to ``sys.stderr``.
"""

from __future__ import annotations

import signal
import sys
from importlib.metadata import entry_points
from pathlib import Path
from typing import NamedTuple

#: Where the console scripts are (the venv's bin).
BIN = Path(sys.executable).parent


class Outcome(NamedTuple):
    """What a run left: its exit status and everything written to stderr and stdout."""

    returncode: int
    stderr: str
    stdout: str = ''


def exit_status(code) -> tuple[int, str]:
    """The exit status ``sys.exit(code)`` gives a process, and what it prints on stderr
    (a message for a non-integer code)."""
    if code is None:
        return 0, ''
    if isinstance(code, int):
        return code, ''
    return 1, f'{code}\n'


def run_here(tool: str, args, *, monkeypatch, capfd, env: dict | None = None) -> Outcome:
    """Run the console script ``tool`` with ``args`` in this process and return its outcome.

    ``monkeypatch`` and ``capfd`` are the test's fixtures: ``env`` is set on top of the
    environment, ``sys.argv`` is the script's, and ``sys.stdout`` / ``sys.stderr`` write to file
    descriptors 1 and 2, as in a process of its own (what a tool holds back by redirecting a
    descriptor, ``auv_common.node.held_stderr``, is held back here too). An exception other
    than ``SystemExit`` propagates: a process would have printed it as a traceback.
    """
    (point,) = entry_points(group='console_scripts', name=tool)
    main = point.load()
    for key, value in (env or {}).items():
        monkeypatch.setenv(key, value)
    monkeypatch.setattr(sys, 'argv', [str(BIN / tool), *args])
    saved = sys.stdout, sys.stderr
    # a console script's runner ignores stop requests once its work is done (it is about to
    # exit): this process is not, so it gets its handlers back
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    sys.stdout, sys.stderr = (open(fd, 'w', encoding='utf-8', closefd=False,  # noqa: SIM115
                                   buffering=1) for fd in (1, 2))
    capfd.readouterr()
    try:
        try:
            code, said = exit_status(main())
        except SystemExit as exc:
            code, said = exit_status(exc.code)
    finally:
        for stream in (sys.stdout, sys.stderr):
            stream.close()
        sys.stdout, sys.stderr = saved
        for s, handler in handlers.items():
            signal.signal(s, handler)
    seen = capfd.readouterr()
    return Outcome(code, seen.err + said, seen.out)


def mission_refusal(mission: dict, tmp_path: Path, *, monkeypatch, capfd) -> str:
    """Run ``auv-mission`` here on ``mission`` (written as YAML to ``tmp_path``), assert it
    refuses: exit status 2, nothing on stdout, one line on stderr. Returns that line.

    The run takes ``--domain`` from this test's ROS_DOMAIN_ID, which this process holds (a
    process of its own, a child of this one, would share it through the environment)."""
    import os

    import yaml

    f = tmp_path / 'bad.yaml'
    f.write_text(yaml.safe_dump(mission))
    r = run_here('auv-mission', [str(f), '--domain', os.environ['ROS_DOMAIN_ID']],
                 monkeypatch=monkeypatch, capfd=capfd)
    assert r.returncode == 2 and r.stdout == '', r
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]
