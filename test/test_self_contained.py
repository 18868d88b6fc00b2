"""The repository stands on its own: nothing in it refers to files outside it.

Every text file of the tree (sources, configs, docs, tests, scripts) is searched for references
to documents that are not in the repository (a design or style file of the developers, the
paper's extracted text, a path on a developer's machine), every relative link of the Markdown
pages must resolve inside the tree, and every "design.md N.N" reference must name a section
that docs/design.md has.
"""

import os
from pathlib import Path
import re
import subprocess

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP_DIRS = {'.git', '.venv', 'out', 'build', 'install', 'log', '__pycache__', '.pytest_cache'}
TEXT_SUFFIXES = {'.py', '.md', '.yaml', '.yml', '.sh', '.toml', '.cfg', '.txt', '.json', '.xml'}

# What a reference to something outside the repository looks like.
OUTSIDE = {
    'a design file outside the tree (use docs/design.md)': re.compile(r'\bDESIGN(\.md|\s+\d|\s+part)'),
    'a style guide outside the tree': re.compile(r'\bSTYLE(\.md|\s+\d)'),
    'the developers\' shared folder': re.compile(r'\.\./shared\b|/shared/(paper|DESIGN|STYLE)'),
    'a path on a developer\'s machine': re.compile(r'(?<![\w.])/(work|root|home)/\w'),
}
LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)\)')
DESIGN_REF = re.compile(r'design\.md(?:\]\([^)]*\))?\s+(?:§)?(\d\.\d)')


def _text_files():
    """The tree's files as git sees them (tracked, or new and not ignored: build outputs and
    the kernels' manifest are not the project's text); without git, a walk of the tree."""
    try:
        listed = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
                                cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        listed = None
    if listed is not None:
        for name in listed.splitlines():
            path = ROOT / name
            if path.is_file() and (path.suffix in TEXT_SUFFIXES or path.name in ('run', 'README')):
                yield path
        return
    for dirpath, dirnames, filenames in os.walk(ROOT):
        dirnames[:] = [d for d in dirnames if d not in SKIP_DIRS and not d.endswith('.egg-info')]
        for name in filenames:
            path = Path(dirpath) / name
            if path.suffix in TEXT_SUFFIXES or name in ('run', 'README'):
                yield path


def _read(path):
    try:
        return path.read_text(encoding='utf-8')
    except UnicodeDecodeError:
        return ''


FILES = sorted(_text_files())
THIS = Path(__file__).resolve()


def test_the_tree_has_files_to_search():
    names = {p.relative_to(ROOT).as_posix() for p in FILES}
    assert {'README.md', 'docs/design.md', 'config/paper.yaml', '.ci/run'} <= names


def test_nothing_refers_to_files_outside_the_repository():
    found = []
    for path in FILES:
        if path == THIS:
            continue
        for number, line in enumerate(_read(path).splitlines(), 1):
            for what, pattern in OUTSIDE.items():
                if pattern.search(line):
                    found.append(f'{path.relative_to(ROOT)}:{number}: {what}: {line.strip()[:100]}')
    assert not found, '\n'.join(found)


@pytest.mark.parametrize('page', [p for p in FILES if p.suffix == '.md'],
                         ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_of_a_page_resolves_inside_the_tree(page):
    broken = []
    for target in LINK.findall(_read(page)):
        if re.match(r'[a-z]+:', target) or target.startswith('#'):
            continue                                    # a URL or an anchor on the page
        resolved = (page.parent / target.split('#')[0]).resolve()
        if not resolved.is_relative_to(ROOT) or not resolved.exists():
            broken.append(target)
    assert not broken, f'{page.relative_to(ROOT)}: {broken}'


def test_every_design_reference_names_a_section_that_exists():
    sections = set(re.findall(r'^###\s+(\d\.\d)\s', _read(ROOT / 'docs' / 'design.md'), re.M))
    assert {'1.1', '1.6', '2.2', '3.4', '4.3'} <= sections
    missing = []
    for path in FILES:
        for number, line in enumerate(_read(path).splitlines(), 1):
            for section in DESIGN_REF.findall(line):
                if section not in sections:
                    missing.append(f'{path.relative_to(ROOT)}:{number}: design.md {section}')
    assert not missing, '\n'.join(missing)
