"""Every command in README.md's shell code blocks runs as written, from the repository root.

The commands are read from the README's ```sh (or bash, shell) blocks: one command a line,
comments dropped, ``NAME=value`` lines kept as variables of the lines after them in the block.
Each is run by bash once, with ``.venv/bin`` first on PATH; ``bags/`` and ``out/`` at the start
of a word are moved into a fresh temporary folder, so nothing lands in the repository.
:data:`TABLE` says how each command runs: as written, or shortened (a mission flies
``--until``, the recorded one as long as its readers need; a long target is a dry run), and
which commands share a flight (the recorded mission's bag is plotted, replayed, inspected and
cut). The node-by-node graph starts as one, must fly past t = 2 s on ``/clock`` and is then
stopped. A README command the table does not know fails
:func:`test_every_readme_command_is_in_the_table`, saying to add it.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

# one worker runs the whole module (make test: --dist loadgroup): every command runs once
pytestmark = [pytest.mark.slow, pytest.mark.ros, pytest.mark.xdist_group('readme_commands')]

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / 'README.md'
BIN = Path(sys.executable).parent                # the venv's bin (.venv/bin under `make test`)
SHELL_BLOCKS = {'sh', 'bash', 'shell'}
#: Simulated seconds the node-by-node graph must pass on /clock.
GRAPH_FLIES_S = 2.0
#: How much the graph gets (wall seconds) to pass GRAPH_FLIES_S.
GRAPH_WALL_S = 100.0


@dataclass(frozen=True)
class Run:
    """How a README command runs here.

    ``subs``: (text, replacement) pairs applied to the command (``{tmp}``: the temporary
    folder); ``append``: words added at its end; ``replace``: another command run instead
    (a dry run of a long one); ``after``: the command whose output it reads, run first;
    ``graph``: a node of the node-by-node graph (started with the others, stopped once it
    flies); ``code``: the exit status expected; ``note``: why it is shortened.
    """

    note: str = 'as written'
    subs: tuple[tuple[str, str], ...] = ()
    append: str = ''
    replace: str = ''
    after: str = ''
    graph: bool = False
    code: int = 0
    timeout: float = 180.0


#: A node of the graph, stopped with SIGINT: exit 130 (README.md, "Exit codes").
NODE = Run('graph: started with the others, stopped once /clock passes 2 s', graph=True, code=130)
RICH = 'auv-mission paper-rich-different-sources --bag bags/rich --dropout 0.3'
#: The recorded flight: 15 s, as much as its readers take (a window from 5 s to 15 s).
UNTIL = '--until 15'

#: Every README command (as written, without its comment) and how it runs here.
TABLE: dict[str, Run] = {
    'make demo': Run('make -n: the target and its recipe (the demo flies six whole missions)',
                     replace='make -n demo'),
    'make test': Run('make -n: the target and its recipe (the suite this test belongs to)',
                     replace='make -n test'),
    'auv-plan paper-rich --algorithm gwo --seed 3 --json --plot rich.png':
        Run('the figure goes to the temporary folder', subs=(('rich.png', '{tmp}/rich.png'),)),
    RICH: Run(f'{UNTIL}; its bag feeds the four commands below', append=UNTIL),
    'auv-mission paper-rich-same-source-acoustic --dropout 0.3 --json':
        Run('--until 5', append='--until 5'),
    'auv-mission paper-rich-same-source --foxglove --realtime':
        Run('--until 2 (real time: 2 s wall); any free port, not 8765',
            subs=(('--foxglove', '--foxglove 0'),), append='--until 2'),
    'auv-plot bags/rich --out bags/rich-figures': Run('the 15 s recording', after=RICH),
    'auv-replay bags/rich --rate 5 --start-offset 100 --playback-duration 60':
        Run('the 15 s recording: from 5 s, 10 s of it',
            subs=(('--start-offset 100 --playback-duration 60',
                   '--start-offset 5 --playback-duration 10'),), after=RICH),
    'auv-bag info bags/rich': Run('the 15 s recording', after=RICH),
    "auv-bag convert bags/rich -o bags/rich-cut --start 100 --end 200 --exclude '.*/comms/.*'":
        Run('the 15 s recording: 5 s to 15 s', subs=(('--start 100 --end 200',
                                                       '--start 5 --end 15'),), after=RICH),
    'auv-campaign ros2_ws/src/auv_bringup/config/example-campaign.yaml --out out/campaign':
        Run('--dry-run: the campaign is checked and its runs listed (4 runs of 90 s)',
            append='--dry-run'),
    'auv-planner --ros-args -p mission:=paper-moderate-same-source': NODE,
    'auv-comms --ros-args --params-file $P': NODE,
    'auv-sim --ros-args -r __ns:=/auv0 --params-file $P': NODE,
    'auv-controller --ros-args -r __ns:=/auv0 --params-file $P': NODE,
    'auv-formation --ros-args -r __ns:=/auv0 --params-file $P': NODE,
    'auv-vehicle --vehicles auv1 auv2 --ros-args --params-file $P': NODE,
    'auv-clock --ros-args --params-file $P': NODE,
    'auv-record -o bags/live --use-sim-time --max-bag-duration 300': NODE,
    'auv-foxglove --port 8765': Run(f'{NODE.note}; any free port, not 8765',
                                    subs=(('--port 8765', '--port 0'),), graph=True, code=130),
    'auv-bench --help': Run(),
    'make bench': Run('make -n: the target and its recipe (four benchmarks, hours)',
                      replace='make -n bench'),
    'make bench-peers': Run('make -n: the target and its recipe (its own venv, then the peers)',
                            replace='make -n bench-peers'),
}


@dataclass(frozen=True)
class Command:
    """A README command: its text, the README line, and the variables set before it."""

    text: str
    line: int
    variables: tuple[tuple[str, str], ...] = ()


ASSIGNMENT = re.compile(r'^([A-Za-z_]\w*)=(\S+)$')


def readme_commands(text: str) -> list[Command]:
    """The commands of every shell code block of ``text``, in order."""
    out: list[Command] = []
    block: str | None = None
    variables: dict[str, str] = {}
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if line.startswith('```'):
            if block is None:
                block, variables = line[3:].strip().lower(), {}
            else:
                block = None
            continue
        if block not in SHELL_BLOCKS:
            continue
        command = strip_comment(line)
        if not command:
            continue
        m = ASSIGNMENT.match(command)
        if m:
            variables[m[1]] = m[2]
            continue
        out.append(Command(command, n, tuple(variables.items())))
    return out


def strip_comment(line: str) -> str:
    """``line`` without a trailing shell comment (a ``#`` at a word's start, outside quotes)."""
    quote = ''
    for i, ch in enumerate(line):
        if quote:
            quote = '' if ch == quote else quote
        elif ch in '\'"':
            quote = ch
        elif ch == '#' and (i == 0 or line[i - 1].isspace()):
            return ' '.join(line[:i].split())
    return ' '.join(line.split())


COMMANDS = readme_commands(README.read_text())
OUTPUT_PREFIX = re.compile(r'(?<![\w./-])(bags|out)/')


def shell_line(cmd: Command, run: Run, tmp: Path) -> str:
    """What bash runs for ``cmd``: shortened as :data:`TABLE` says, outputs moved into tmp."""
    text = run.replace or cmd.text
    for old, new in run.subs:
        assert old in text, f'{cmd.text!r}: TABLE substitutes {old!r}, which it no longer has'
        text = text.replace(old, new.format(tmp=tmp))
    if run.append:
        text = f'{text} {run.append}'
    return OUTPUT_PREFIX.sub(lambda m: f'{tmp}/{m[1]}/', text)


@dataclass
class Result:
    """What one command did: the line bash ran, its exit status, its output, its wall time."""

    line: str
    code: int | None = None
    output: str = ''
    wall_s: float = 0.0
    problem: str = ''
    extra: dict = field(default_factory=dict)


def environment(cmd: Command, domain: int) -> dict[str, str]:
    """The command's environment: ours, the venv first on PATH, its own ROS domain, the
    block's variables."""
    env = dict(os.environ)
    env['PATH'] = f'{BIN}{os.pathsep}{env.get("PATH", "")}'
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    env.update(dict(cmd.variables))
    return env


def run_one(cmd: Command, run: Run, tmp: Path, domain: int) -> Result:
    """Run a command to its end (``run.timeout`` at most)."""
    line = shell_line(cmd, run, tmp)
    t0 = time.monotonic()
    try:
        proc = subprocess.run(['bash', '-c', line], cwd=ROOT, env=environment(cmd, domain),
                              stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              timeout=run.timeout, check=False, start_new_session=True)
    except subprocess.TimeoutExpired as exc:
        return Result(line, None, f'{exc.stdout or ""}{exc.stderr or ""}',
                      time.monotonic() - t0, f'still running after {run.timeout:g} s')
    return Result(line, proc.returncode, proc.stdout + proc.stderr, time.monotonic() - t0)


def clock_passes(domain: int, seconds: float, timeout: float, alive) -> float:
    """The /clock time first seen at or past ``seconds`` (-1.0: not within ``timeout``, or
    ``alive()`` turned false)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    latest = [-1.0]
    try:
        node = rclpy.create_node('readme_probe', context=ctx)
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(
            Clock, '/clock',
            lambda m: latest.__setitem__(0, m.clock.sec + m.clock.nanosec * 1e-9), qos)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + timeout
        while latest[0] < seconds and time.monotonic() < deadline and alive():
            ex.spin_once(timeout_sec=0.2)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return latest[0]


def run_graph(cmds: list[Command], tmp: Path, domain: int) -> dict[str, Result]:
    """Start the graph's commands together, wait for /clock past GRAPH_FLIES_S, stop them
    (SIGINT, as Ctrl-C in each terminal) and collect their exit statuses."""
    logs = tmp / 'graph-logs'
    logs.mkdir()
    procs: dict[str, tuple[subprocess.Popen, Path, str, float]] = {}
    t0 = time.monotonic()
    try:
        for k, cmd in enumerate(cmds):
            line = shell_line(cmd, TABLE[cmd.text], tmp)
            log = logs / f'{k}.log'
            with log.open('w') as f:
                proc = subprocess.Popen(['bash', '-c', f'exec {line}'], cwd=ROOT,
                                        env=environment(cmd, domain), stdin=subprocess.DEVNULL,
                                        stdout=f, stderr=subprocess.STDOUT,
                                        start_new_session=True)
            procs[cmd.text] = (proc, log, line, time.monotonic())
        flew = clock_passes(domain, GRAPH_FLIES_S, GRAPH_WALL_S,
                            lambda: all(p.poll() is None for p, *_ in procs.values()))
    finally:
        stopped = {}
        for text, (proc, *_rest) in procs.items():
            if proc.poll() is None:
                stopped[text] = True
                os.killpg(proc.pid, signal.SIGINT)
        for proc, *_rest in procs.values():
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
    out = {}
    for text, (proc, log, line, started) in procs.items():
        r = Result(line, proc.returncode, log.read_text(), time.monotonic() - started)
        if not stopped.get(text):
            r.problem = 'ended by itself before the graph flew'
        elif flew < GRAPH_FLIES_S:
            r.problem = (f'the graph did not fly past t = {GRAPH_FLIES_S:g} s within '
                         f'{GRAPH_WALL_S:g} s wall (last /clock: {flew:.1f} s)')
        r.extra = {'flew_to_s': flew, 'graph_wall_s': time.monotonic() - t0}
        out[text] = r
    return out


@pytest.fixture(scope='module')
def results(tmp_path_factory) -> dict[str, Result]:
    """Every README command the table knows, run once: independent ones side by side (three
    at a time), a flight's readers after it, the graph as one."""
    from auv_common.domain import allocate

    tmp = tmp_path_factory.mktemp('readme')
    known = [c for c in COMMANDS if c.text in TABLE]
    graph = [c for c in known if TABLE[c.text].graph]
    readers: dict[str, list[Command]] = {}
    alone = []
    for c in known:
        run = TABLE[c.text]
        if run.graph:
            continue
        if run.after:
            readers.setdefault(run.after, []).append(c)
        else:
            alone.append(c)
    by_text = {c.text: c for c in known}
    out: dict[str, Result] = {}
    lock = threading.Lock()
    t0 = time.monotonic()

    def chain(cmd: Command) -> None:
        with allocate() as lease:
            r = run_one(cmd, TABLE[cmd.text], tmp, lease.id)
            with lock:
                out[cmd.text] = r
            for reader in readers.get(cmd.text, []):
                rr = run_one(reader, TABLE[reader.text], tmp, lease.id)
                if r.code != TABLE[cmd.text].code:
                    rr.problem = f'what it reads failed: {cmd.text!r} (exit {r.code})'
                with lock:
                    out[reader.text] = rr

    def whole_graph() -> None:
        with allocate() as lease:
            rs = run_graph(graph, tmp, lease.id)
        with lock:
            out.update(rs)

    for after in readers:
        assert after in by_text, f'TABLE: {after!r} (read by others) is not a README command'
    # the longest first: the recorded flight and its readers, the graph, the other missions
    order = sorted(alone, key=lambda c: (c.text != RICH, 'auv-mission' not in c.text))
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = []
        futures.append(pool.submit(chain, order[0]))
        if graph:
            futures.append(pool.submit(whole_graph))
        futures += [pool.submit(chain, c) for c in order[1:]]
        for f in futures:
            f.result()
    wall = time.monotonic() - t0
    print(f'\nREADME commands: {len(out)} in {wall:.1f} s wall', file=sys.stderr)
    for text, r in sorted(out.items(), key=lambda kv: -kv[1].wall_s):
        print(f'  {r.wall_s:6.1f} s  exit {r.code}  {text}', file=sys.stderr)
    return out


# ---------------------------------------------------------------------------------- the tests


def test_the_readme_has_commands_and_the_graph_is_there():
    texts = {c.text for c in COMMANDS}
    assert len(COMMANDS) >= 10, 'README.md: no shell code blocks found'
    assert any(TABLE[t].graph for t in texts if t in TABLE), 'the node-by-node graph is gone'


def test_every_readme_command_is_in_the_table():
    unknown = [f'README.md:{c.line}: {c.text}' for c in COMMANDS if c.text not in TABLE]
    assert not unknown, ('README commands the table does not know; add each to TABLE in '
                         'tests/test_readme_commands.py (Run() to run it as written, or how to '
                         'shorten it):\n' + '\n'.join(unknown))


def test_the_table_holds_no_command_the_readme_has_dropped():
    texts = [c.text for c in COMMANDS]
    stale = sorted(set(TABLE) - set(texts))
    assert not stale, f'TABLE entries no longer in README.md (remove them): {stale}'
    twice = sorted({t for t in texts if texts.count(t) > 1})
    assert not twice, f'README.md shows these twice (each runs once): {twice}'


def test_the_example_params_file_is_what_the_launcher_writes(tmp_path):
    """config/example-params.yaml is node_parameters' output for its mission, the clock
    waiting for no launcher monitor (as its top comment makes it)."""
    import yaml

    from auv_bringup.graph import GraphOptions, node_parameters, write_params_file
    from auv_planner.mission import load_mission

    shipped = ROOT / 'ros2_ws' / 'src' / 'auv_bringup' / 'config' / 'example-params.yaml'
    doc = yaml.safe_load(shipped.read_text())
    mission = Path(doc['/planner']['ros__parameters']['mission'])
    assert not mission.is_absolute() and (ROOT / mission).is_file(), mission
    params = node_parameters(load_mission(ROOT / mission), mission, GraphOptions())
    params['/clock']['listener_nodes'] = []
    made = write_params_file(params, tmp_path / 'params.yaml').read_text()
    body = ''.join(ln for ln in shipped.read_text().splitlines(keepends=True)
                   if not ln.startswith('#'))
    assert body == made, 'example-params.yaml differs from what its top comment makes'


@pytest.mark.parametrize('cmd', COMMANDS, ids=[c.text for c in COMMANDS])
def test_the_readme_command_runs(results, cmd):
    run = TABLE.get(cmd.text)
    if run is None:
        pytest.fail(f'README.md:{cmd.line}: {cmd.text!r} is not in TABLE: add it')
    r = results[cmd.text]
    where = f'README.md:{cmd.line}: {cmd.text}\n  ran: {r.line}\n'
    assert not r.problem, f'{where}  {r.problem}\n{r.output[-3000:]}'
    if run.graph:
        assert r.extra['flew_to_s'] >= GRAPH_FLIES_S
        assert 'Traceback' not in r.output, f'{where}{r.output[-3000:]}'
    assert r.code == run.code, f'{where}  exit {r.code}\n{r.output[-3000:]}'
