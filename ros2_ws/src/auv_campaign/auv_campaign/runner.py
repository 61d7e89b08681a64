"""One campaign run on whichever machine a Dask worker runs: ``auv-mission`` as a subprocess.

:func:`fly` is the task the campaign submits. It writes the run's mission into a scratch
folder of its own (``auv-mission`` keeps its node logs under ``bags/`` of its working
directory, so concurrent runs must not share one), starts ``auv-mission FILE --seed S --json
[--until T] --timeout W`` there through :class:`auv_common.process.Supervisor` (own process
group, killed with its worker), waits, and returns the exit code, the summary and the output.
``auv-mission`` leases a ROS domain of its own and keeps DDS on localhost, so runs on one host
never hear each other. Nothing here knows about Dask: the function runs as well in a loop.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from auv_campaign.campaign import RunSpec
from auv_common.process import Supervisor, find_executable

#: Beyond its own --timeout, how long a run may take before it is killed (start-up, summary).
KILL_MARGIN_S = 120.0
#: Output kept from a run (the tail): its progress lines, warnings and the summary.
MAX_LOG_CHARS = 200_000
#: Exit codes of auv-mission that mean "the run went as asked" (3: degraded, survivors home).
OK_EXIT_CODES = (0, 3)
#: Exit codes of auv-mission stopped by a signal (SIGINT, SIGTERM): not an attempt.
INTERRUPTED_EXITS = (130, 143)
#: Scratch folders are named after the worker's pid, so a later run can sweep a dead one's.
SCRATCH_PREFIX = 'auv-campaign-'
#: The environment variable that names the command each run starts instead of ``auv-mission``
#: (a wrapper that adds ``nice`` or a container, say; the tests of the orchestration use a
#: stand-in). It must take auv-mission's arguments and print its ``--json`` summary.
MISSION_COMMAND_ENV = 'AUV_CAMPAIGN_MISSION'


@dataclass(frozen=True)
class RunResult:
    """What one attempt produced. ``summary`` is auv-mission's --json object, if it printed
    one; ``log`` its stdout and stderr."""

    exit_code: int
    summary: dict | None
    log: str
    started_at: float   # Unix time, s
    finished_at: float
    host: str
    error: str = ''     # why there is no exit code (not started, killed), if so

    @property
    def ok(self) -> bool:
        """True if auv-mission exited 0 or 3 and printed its summary: the run went as asked."""
        return self.exit_code in OK_EXIT_CODES and self.summary is not None

    @property
    def interrupted(self) -> bool:
        """True if auv-mission was stopped by a signal (130, 143): not an attempt; ``--resume``
        flies it again."""
        return self.exit_code in INTERRUPTED_EXITS

    def reason(self) -> str:
        """One line: the summary's reason, else the last line auv-mission printed."""
        if self.error:
            return self.error
        said = (self.summary or {}).get('reason') or last_line(self.log)
        if self.ok:
            return said
        return f'exit {self.exit_code}: {said}' if said else f'exit {self.exit_code}'


def fly(spec: RunSpec, *, executable: str | None = None,
        kill_margin: float = KILL_MARGIN_S) -> RunResult:
    """Fly one run to its end; never raises for a failed run (the result says why).

    ``executable`` is the command started (None: ``$AUV_CAMPAIGN_MISSION`` on the worker, else
    ``auv-mission``)."""
    executable = executable or os.environ.get(MISSION_COMMAND_ENV) or 'auv-mission'
    started = time.time()
    host = socket.gethostname()
    sweep_scratch()
    work = Path(tempfile.mkdtemp(prefix=f'{SCRATCH_PREFIX}{os.getpid()}-'))
    # the launcher itself under the normal policy, as a user starts it: its children get
    # batch scheduling and their CPUs from it (auv_common.process)
    sup = Supervisor(work / 'logs', {'PYTHONUNBUFFERED': '1'}, sched='normal')
    try:
        mission_file = work / 'mission.yaml'
        mission_file.write_text(spec.mission_yaml)
        exe = find_executable(executable)
        # env -C: auv-mission's working directory is the scratch folder (the Supervisor starts
        # children in ours); exec keeps the process group and the parent-death signal.
        # -u ROS_DOMAIN_ID: each run leases a domain of its own; one inherited from the worker
        # would be honoured by auv-mission and refused to every concurrent run
        child = sup.start('run', 'env', ['-u', 'ROS_DOMAIN_ID', '-C', str(work), exe,
                                         *spec.mission_args(mission_file)])
        error = ''
        try:
            code = child.proc.wait(spec.timeout + kill_margin)
        except subprocess.TimeoutExpired:
            sup.stop(grace=10.0)
            code = child.proc.wait()
            error = f'killed after {spec.timeout + kill_margin:g} s wall without a summary'
        log = child.log()[-MAX_LOG_CHARS:]
        return RunResult(code, parse_summary(log), log, started, time.time(), host, error)
    except OSError as exc:  # the scratch folder or the executable
        return RunResult(-1, None, '', started, time.time(), host, f'not started: {exc}')
    finally:
        sup.stop(grace=10.0)
        shutil.rmtree(work, ignore_errors=True)


def sweep_scratch(root: Path | None = None) -> None:
    """Remove the scratch folders of workers that died without cleaning up (killed)."""
    for d in Path(root or tempfile.gettempdir()).glob(f'{SCRATCH_PREFIX}*-*'):
        pid = d.name[len(SCRATCH_PREFIX):].split('-', 1)[0]
        if pid.isdigit() and not Path(f'/proc/{pid}').exists():
            shutil.rmtree(d, ignore_errors=True)


def parse_summary(log: str) -> dict | None:
    """auv-mission's --json object: the last output line that is a JSON object with an
    ``outcome`` (progress and warnings go to stderr, which shares the log)."""
    for line in reversed(log.splitlines()):
        line = line.strip()
        if line.startswith('{'):
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(obj, dict) and 'outcome' in obj:
                return obj
    return None


def last_line(log: str) -> str:
    """The last non-empty line that is neither the JSON summary nor a progress line."""
    for line in reversed(log.splitlines()):
        line = line.strip()
        if line and not line.startswith(('{', 't=')):
            return line[:300]
    return ''
