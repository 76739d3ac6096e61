"""
Every document the code cites is in the repository, and every cited section exists.

- ``MATH.md §N`` / ``§N.M`` (with lists ``§3.1, §5``, ``§3/§4`` and ranges ``§2–§5``,
  ``§5.3–5.4``) cited anywhere in the repository names a numbered heading of docs/MATH.md
  (``## N.`` / ``### N.M``).
- docs/MATH.md keeps its numbering: sections 1 to 9, every subsection numbered within its
  section, every equation numbered (N.k) in order.
- A citation of a docs/DESIGN.md or README section (the document, a comma, the section's
  name) names one of that document's headings.
- Every ``*.md`` file named anywhere exists in the repository.
- Nothing outside ``.ci/run`` refers to the background material outside the repository.
"""

from pathlib import Path
import re
import subprocess
from typing import Dict, Iterator, List, Set, Tuple

import paths
import pytest

REPO = Path(paths.REPO)
MATH = REPO / 'docs' / 'MATH.md'
DESIGN = REPO / 'docs' / 'DESIGN.md'
README = REPO / 'README.md'
MATH_SECTIONS = 9
#: Folders never scanned (virtual environments, build and install trees, caches).
_SKIP_DIRS = {'.git', '.venv', 'build', 'install', 'log', 'out', '__pycache__',
              '.hypothesis', '.pytest_cache'}
#: Spelled in two parts so that this file does not mention them itself.
OUTSIDE = ('..' + '/shared', '/work' + '/shared')
OUTSIDE_ALLOWED = {'.ci/run'}
#: Markdown files the make targets write (git-ignored ``out/``), named but never committed.
GENERATED_OUTPUT = 'out/'
GENERATED_NAMES = {'report.md'}          # make mutation: out/mutation/report.md

_REF = r'§\s?\d+(?:\.\d+)?'
_MATH_CITATION = re.compile(
    r'MATH\.md\)?,?\s*(' + _REF + r'(?:\s*(?:,|/|and|or)\s*' + _REF
    + r'|\s*[–—-]\s*§?\s?\d+(?:\.\d+)?)*)')
_SECTION_NAME = r',\s*(?:"([^"\n]+)"|``([^`\n]+)``|`([^`\n]+)`|([A-Za-z][^)\n;.,"]*))'
_DESIGN_CITATION = re.compile(r'DESIGN\.md' + _SECTION_NAME)
_README_CITATION = re.compile(r'\bREADME(?:\.md)?' + _SECTION_NAME)
_MD_FILE = re.compile(r'(?<![\w./-])((?:[\w.-]+/)*[\w-][\w.-]*\.md)\b')


def repository_files(root: Path = REPO) -> List[Path]:
    """Return the repository's files: git's tracked and untracked-but-not-ignored ones."""
    try:
        out = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard',
                              '-z'], cwd=root, capture_output=True, check=True, timeout=60)
        files = [root / name for name in out.stdout.decode().split('\0') if name]
    except (OSError, subprocess.SubprocessError):
        files = [p for p in root.rglob('*')
                 if p.is_file() and not _SKIP_DIRS & set(p.relative_to(root).parts)]
    return sorted(p for p in files if p.is_file())


def text_files(root: Path = REPO) -> Iterator[Tuple[Path, str]]:
    """Yield ``(path, text)`` of every UTF-8 text file of the repository."""
    for path in repository_files(root):
        try:
            yield path, path.read_text(encoding='utf-8')
        except (UnicodeDecodeError, OSError):
            continue


def _line(text: str, index: int) -> int:
    return text.count('\n', 0, index) + 1


def cited_sections(chain: str) -> List[str]:
    """
    Return the sections a citation chain names: ``'§3.1, §5'`` -> ``['3.1', '5']``.

    Ranges are expanded: ``'§2–§5'`` -> 2, 3, 4, 5; ``'§5.3–5.4'`` -> 5.3, 5.4.
    """
    sections = []
    tokens = re.findall(r'([–—-])?\s*§?\s?(\d+)(?:\.(\d+))?', chain)
    for dash, major, minor in tokens:
        if dash and sections:
            first = sections[-1]
            f_major, _, f_minor = first.partition('.')
            if not minor and not f_minor:
                sections += [str(n) for n in range(int(f_major) + 1, int(major) + 1)]
                continue
            if minor and f_minor and f_major == major:
                sections += [f'{major}.{n}' for n in range(int(f_minor) + 1, int(minor) + 1)]
                continue
        sections.append(f'{major}.{minor}' if minor else major)
    return sections


def math_citations(text: str) -> Iterator[Tuple[int, str, str]]:
    """Yield ``(line, citation text, section)`` for every MATH.md section cited in ``text``."""
    for match in _MATH_CITATION.finditer(text):
        for section in cited_sections(match.group(1)):
            yield _line(text, match.start()), match.group(0).strip(), section


def headings(markdown: str) -> List[Tuple[int, str]]:
    """Return ``(level, title)`` of every ATX heading outside fenced code blocks."""
    found, fenced = [], False
    for line in markdown.splitlines():
        if line.startswith('```'):
            fenced = not fenced
        elif not fenced:
            match = re.match(r'(#{1,6})\s+(.*?)\s*#*\s*$', line)
            if match:
                found.append((len(match.group(1)), match.group(2)))
    return found


def numbered_sections(markdown: str) -> Set[str]:
    """Return the numbers of the ``## N.`` and ``### N.M`` headings: {'1', '1.1', ...}."""
    numbers = set()
    for level, title in headings(markdown):
        match = re.match(r'(\d+)(?:\.(\d+))?\.?\s', title + ' ')
        if match and level in (2, 3):
            numbers.add(match.group(1) if level == 2 else
                        f'{match.group(1)}.{match.group(2)}')
    return numbers


def _normal(name: str) -> str:
    return re.sub(r'\s+', ' ', name.replace('`', '').replace('"', '')).strip().lower()


def names_heading(name: str, titles: List[str]) -> bool:
    """Return whether ``name`` is a heading of ``titles`` or the start of one."""
    want = _normal(name)
    for title in map(_normal, titles):
        if title == want or title.startswith(want + ' ') or title.startswith(want + ' ('):
            return True
    return False


def section_citations(text: str, pattern: re.Pattern) -> Iterator[Tuple[int, str]]:
    """Yield ``(line, section name)`` for every ``<doc>, <section>`` citation in ``text``."""
    for match in pattern.finditer(text):
        name = next(g for g in match.groups() if g is not None).strip()
        if name:
            yield _line(text, match.start()), name


def _relative(path: Path) -> str:
    return path.relative_to(REPO).as_posix()


def test_docs_math_has_sections_1_to_9_each_subsection_numbered_within_its_section():
    section = 0
    expected_sub = 0
    problems = []
    for level, title in headings(MATH.read_text()):
        if level == 2:
            match = re.match(r'(\d+)\. \S', title)
            if not match or int(match.group(1)) != section + 1:
                problems.append(f'section heading {title!r} after section {section}')
                continue
            section, expected_sub = section + 1, 1
        elif level == 3:
            match = re.match(r'(\d+)\.(\d+) \S', title)
            numbers = (int(match.group(1)), int(match.group(2))) if match else None
            if numbers != (section, expected_sub):
                problems.append(f'subsection heading {title!r}: expected {section}.'
                                f'{expected_sub}')
            expected_sub += 1
        elif level > 3:
            problems.append(f'heading {title!r}: only sections and subsections')
    assert section == MATH_SECTIONS, f'docs/MATH.md has {section} sections'
    assert not problems, '\n'.join(problems)


def test_docs_math_numbers_every_equation_in_order_within_its_section():
    section, last, problems = 0, 0, []
    for number, line in enumerate(MATH.read_text().splitlines(), 1):
        heading = re.match(r'## (\d+)\.', line)
        if heading:
            section, last = int(heading.group(1)), 0
            continue
        tag = re.search(r'\((\d+)\.(\d+)\)\s*$', line)
        if line.startswith('    ') and tag:
            major, minor = int(tag.group(1)), int(tag.group(2))
            if (major, minor) != (section, last + 1):
                problems.append(f'docs/MATH.md:{number}: equation ({major}.{minor}), '
                                f'expected ({section}.{last + 1})')
            last = minor
    assert not problems, '\n'.join(problems)


def test_every_math_citation_names_a_heading_of_docs_math():
    sections = numbered_sections(MATH.read_text())
    missing, seen = [], 0
    for path, text in text_files():
        if path == MATH:
            continue
        for line, citation, section in math_citations(text):
            seen += 1
            if section not in sections:
                missing.append(f'{_relative(path)}:{line}: {citation!r}: no heading '
                               f'{section} in docs/MATH.md')
    assert seen > 50, f'only {seen} MATH.md citations found: is the scan broken?'
    assert not missing, '\n'.join(missing)


@pytest.mark.parametrize('document, pattern', [(DESIGN, _DESIGN_CITATION),
                                               (README, _README_CITATION)],
                         ids=['DESIGN.md', 'README'])
def test_every_section_citation_names_a_heading_of_the_document(document, pattern):
    titles = [title for _, title in headings(document.read_text())]
    missing = []
    for path, text in text_files():
        for line, name in section_citations(text, pattern):
            if not names_heading(name, titles):
                missing.append(f'{_relative(path)}:{line}: no heading {name!r} in '
                               f'{_relative(document)}')
    assert not missing, '\n'.join(missing)


def test_every_markdown_file_named_in_the_repository_exists():
    files = repository_files()
    by_name: Dict[str, List[Path]] = {}
    for path in files:
        by_name.setdefault(path.name, []).append(path)
    missing = []
    for path, text in text_files():
        for match in _MD_FILE.finditer(text):
            name = match.group(1)
            if name.startswith(GENERATED_OUTPUT) or name in GENERATED_NAMES:
                continue
            if '/' in name:
                found = (REPO / name).is_file() or (path.parent / name).is_file()
            else:
                found = name in by_name
            if not found:
                missing.append(f'{_relative(path)}:{_line(text, match.start())}: {name} is '
                               'not in the repository')
    assert not missing, '\n'.join(missing)


def test_nothing_but_the_ci_script_refers_outside_the_repository():
    offenders = [f'{_relative(path)}:{_line(text, text.index(word))}: {word}'
                 for path, text in text_files() if _relative(path) not in OUTSIDE_ALLOWED
                 for word in OUTSIDE if word in text]
    assert not offenders, '\n'.join(offenders)


# --------------------------------------------------------------------------------------
# The parsers themselves

# 'MATH' + '.md' keeps these samples out of the repository-wide scan above.
_M = 'MATH' + '.md'


@pytest.mark.parametrize('text, sections', [
    (f'({_M} §3.1, §5).', ['3.1', '5']),
    (f'{_M} §2–§5. Conventions', ['2', '3', '4', '5']),
    (f'Trig-free ({_M} §5.3–5.4): half angles', ['5.3', '5.4']),
    (f'the {_M} §3/§4 formulae', ['3', '4']),
    (f'{_M} §7, eqs. (1)-(8).', ['7']),
    (f'{_M} §1–§2): NED', ['1', '2']),
    (f'docs/{_M}, §6.2 and §9', ['6.2', '9']),
    (f'[{_M}]({_M}) §4.5', ['4.5']),
    (f'the {_M} of the project', []),
])
def test_math_citations_are_parsed_with_lists_and_ranges(text, sections):
    assert [s for _, _, s in math_citations(text)] == sections


@pytest.mark.parametrize('text, name', [
    ('(docs/DESIGN.md, ROS interface).', 'ROS interface'),
    ('(see docs/DESIGN.md, "ROS interface"). Topic', 'ROS interface'),
    ('declarations (docs/DESIGN.md, ``simulator_node``).', 'simulator_node'),
    ('see docs/DESIGN.md, Testing.', 'Testing'),
    ('(docs/DESIGN.md names plus the node’s own)', None),
])
def test_design_citations_are_parsed(text, name):
    assert [n for _, n in section_citations(text, _DESIGN_CITATION)] == (
        [name] if name else [])


def test_a_missing_section_is_found_by_the_checks(tmp_path):
    sections = numbered_sections('## 1. One\n### 1.1 A\n## 2. Two\n```\n## 3. code\n```\n')
    assert sections == {'1', '1.1', '2'}
    cited = [s for _, _, s in math_citations(f'{_M} §1.1, §1.2–1.3 and §3')]
    assert [s for s in cited if s not in sections] == ['1.2', '1.3', '3']
    titles = ['Layout', '`simulator_node` (node auv_simulator)', 'ROS interface']
    assert names_heading('simulator_node', titles)
    assert names_heading('ros interface', titles)
    assert not names_heading('Parameters', titles)
