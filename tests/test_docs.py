"""The documents a user reads: short README, true package count, no narration, links that resolve.

README.md, ARCHITECTURE.md, docs/*.md, every package README and the BENCH files are written
for users, in the present tense: no first person, no story of how a figure came to be, no
tracker numbers. Every benchmark page under docs/ names the commit and the date that produced
its figures.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'ros2_ws' / 'src'
README_MAX_LINES = 300

NUMBER_WORDS = {'one': 1, 'two': 2, 'three': 3, 'four': 4, 'five': 5, 'six': 6, 'seven': 7,
                'eight': 8, 'nine': 9, 'ten': 10, 'eleven': 11, 'twelve': 12, 'thirteen': 13,
                'fourteen': 14, 'fifteen': 15}


def documents() -> list[Path]:
    docs = [ROOT / 'README.md', ROOT / 'ARCHITECTURE.md']
    docs += sorted((ROOT / 'docs').glob('*.md'))
    docs += sorted(SRC.glob('*/README.md'))
    docs += sorted(SRC.glob('*/BENCH-*.md'))
    return [d for d in docs if d.exists()]


def bench_pages() -> list[Path]:
    return sorted((ROOT / 'docs').glob('bench-*.md'))


def rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


# "I" as a pronoun: at the start of a sentence or clause, followed by a word. The planner's
# "I interior waypoints" and "3 I coordinates" (I, the waypoint count) are not at such a start.
FIRST_PERSON_I = re.compile(
    r"(?:^|[.!?;:]\s+|\b(?:and|but|so|then|that|what|which|where|when|why|as|if)\s+)"
    r"I (?:[a-z]|'m|'ve|'d|'ll)|\bI'(?:m|ve|d|ll)\b", re.MULTILINE)
NARRATION = re.compile(
    r'\b(?:this|previous|last)\s+session\b|earlier\s+versions?|this\s+round|'
    r'\bI (?:measured|tested|found|did|have|had|ran|removed|tried|think)\b', re.IGNORECASE)
TRACKER = re.compile(r'\bissues?[ -]?#?\d+|#\d{1,5}\b(?![\d.])', re.IGNORECASE)
# BENCH files quote tool output whose columns say "our GWO" against a peer's; everywhere else
# the project is not "we".
WE = re.compile(r'\b(?:we|our|ours)\b', re.IGNORECASE)


def offending_lines_at(path: Path) -> list[str]:
    """The tracker numbers in ``path``, a file anywhere (:func:`offending_lines`)."""
    text = path.read_text()
    return [f'{path.name}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0).strip()!r}'
            for m in TRACKER.finditer(text)]


def offending_lines(path: Path, pattern: re.Pattern) -> list[str]:
    text = path.read_text()
    bad = []
    for m in pattern.finditer(text):
        line = text.count('\n', 0, m.start()) + 1
        bad.append(f'{rel(path)}:{line}: {m.group(0).strip()!r}')
    return bad


def test_the_readme_is_short():
    lines = (ROOT / 'README.md').read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, f'README.md has {len(lines)} lines'


def architecture_table() -> list[str]:
    text = (ROOT / 'ARCHITECTURE.md').read_text()
    table = text.split('<!-- packages:', 1)[1].split('\n\n', 1)[0]
    names = []
    for row in table.splitlines():
        cells = [c.strip() for c in row.strip().strip('|').split('|')]
        if len(cells) == 3 and re.fullmatch(r'auv_\w+', cells[0]):
            names.append(cells[0])
    return names


def test_architecture_counts_its_packages_right():
    text = (ROOT / 'ARCHITECTURE.md').read_text()
    m = re.search(r'\b(\w+) ament_python packages\b', text)
    assert m, 'ARCHITECTURE.md names no package count ("N ament_python packages")'
    word = m.group(1).lower()
    count = int(word) if word.isdigit() else NUMBER_WORDS.get(word)
    names = architecture_table()
    on_disk = sorted(p.parent.name for p in SRC.glob('*/package.xml'))
    assert count == len(names) == len(on_disk), (word, names, on_disk)
    assert len(set(names)) == len(names), names
    for name in names:
        assert (SRC / name / 'package.xml').exists(), f'{name}: no ros2_ws/src/{name}/package.xml'


@pytest.mark.parametrize('doc', documents(), ids=rel)
def test_no_first_person_or_session_narration(doc):
    bad = offending_lines(doc, FIRST_PERSON_I) + offending_lines(doc, NARRATION)
    if not doc.name.startswith('BENCH-'):
        bad += offending_lines(doc, WE)
    assert not bad, '\n'.join(bad)


@pytest.mark.parametrize('doc', documents(), ids=rel)
def test_no_tracker_numbers(doc):
    bad = offending_lines(doc, TRACKER)
    assert not bad, '\n'.join(bad)


def sources() -> list[Path]:
    """Every Python file of the packages and the suite (build output left out)."""
    files = sorted(SRC.glob('*/**/*.py')) + sorted((ROOT / 'tests').glob('*.py'))
    return [f for f in files if not {'build', 'install', '__pycache__'} & set(f.parts)]


def test_no_tracker_numbers_in_the_code():
    bad = [line for path in sources() for line in offending_lines(path, TRACKER)]
    assert not bad, '\n'.join(bad)


def test_a_planted_tracker_number_is_caught(tmp_path):
    planted = tmp_path / 'planted.py'
    number = 'issue ' + '12'                  # spelt apart: this file is scanned too
    planted.write_text(f'x = 1  # as {number} asks\ncolour = "#00ff00"  # not a tracker\n')
    assert [line.split(': ', 1)[1] for line in offending_lines_at(planted)] == [repr(number)]


LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')


def relative_links(path: Path) -> list[str]:
    text = re.sub(r'```.*?```', '', path.read_text(), flags=re.DOTALL)
    out = []
    for target in LINK.findall(text):
        if re.match(r'[a-z][a-z0-9+.-]*:', target) or target.startswith('#'):
            continue                        # a URL (http:, mailto:) or an anchor in the page
        out.append(target.split('#', 1)[0])
    return out


@pytest.mark.parametrize('doc', [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))],
                         ids=rel)
def test_every_relative_link_resolves(doc):
    links = relative_links(doc)
    if doc.name == 'README.md':
        assert links, 'README.md links nothing'
    missing = [t for t in links if not (doc.parent / t).exists()]
    assert not missing, f'{rel(doc)} links to missing files: {missing}'


COMMIT = re.compile(r'\b(?:commit|at)\s+`?([0-9a-f]{7,40})\b')
DATE = re.compile(r'\b20\d\d-[01]\d-[0-3]\d\b')


def test_there_are_benchmark_pages():
    assert bench_pages(), 'docs/ holds no bench-*.md page'


@pytest.mark.parametrize('page', bench_pages(), ids=rel)
def test_every_benchmark_page_names_its_commit_and_date(page):
    text = page.read_text()
    assert COMMIT.search(text), f'{rel(page)} names no commit (a 7-40 digit hex after "commit")'
    assert DATE.search(text), f'{rel(page)} names no date (YYYY-MM-DD)'
