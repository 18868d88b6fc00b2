"""The docs show only what exists: every script a page names is in scripts/, and every flag
shown with a script (on its line, or in a table under a heading that names it) is one its
``--help`` lists. The README stays a front page (at most 15 KB) and links only to pages that
exist."""

import functools
import glob
import os
import re
import subprocess
import sys

import pytest

from conftest import ROOT

PAGES = [os.path.join(ROOT, 'README.md')] + sorted(glob.glob(os.path.join(ROOT, 'docs',
                                                                          '*.md')))
SCRIPT = re.compile(r'scripts/([a-z_]+\.(?:py|sh))')
FLAG = re.compile(r'(?<![\w-])(--[a-z][a-z0-9-]*)')
# Flags of the shell scripts (no --help of theirs lists them).
SHELL_FLAGS = {'test.sh': {'--fast'}, 'main_job.sh': set(), 'setup.sh': set()}


@functools.lru_cache(maxsize=None)
def help_flags(script: str) -> frozenset:
    if script in SHELL_FLAGS:
        return frozenset(SHELL_FLAGS[script])
    proc = subprocess.run([sys.executable, os.path.join(ROOT, 'scripts', script), '--help'],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, (script, proc.stderr)
    return frozenset(FLAG.findall(proc.stdout)) | {'--help'}


def shown():
    """(page, line number, script, flags) of every script the pages name and the flags shown
    with it: in a code block, the flags after the script on its line; in prose, those after
    it in its inline code span, and a span that starts with a flag and its argument (or any
    flag in a table row) under a heading that names a script is that script's."""
    for page in PAGES:
        heading_script = None
        in_code = False
        for n, line in enumerate(open(page, encoding='utf-8'), 1):
            if line.startswith('```'):
                in_code = not in_code
                continue
            if line.startswith('#') and not in_code:
                names = SCRIPT.findall(line)
                heading_script = names[0] if names else None
                continue
            spans = [line] if in_code else re.findall(r'`([^`]+)`', line)
            for span in spans:
                span = span.split('--ros-args')[0]
                pieces = re.split(r'((?<![\w/])scripts/[a-z_]+\.(?:py|sh))', span)
                # A flag with its argument, or any flag in a table row, under the heading of a
                # script is that script's ('the `--set` language' in prose is not).
                lead = span.strip()
                current = heading_script if lead.startswith('--') and (
                    ' ' in lead or line.startswith('|')) else None
                for piece in pieces:
                    match = SCRIPT.fullmatch(piece)
                    if match:
                        current = match.group(1)
                        yield page, n, current, ()
                    elif current is not None and FLAG.findall(piece):
                        yield page, n, current, tuple(FLAG.findall(piece))


def test_every_script_and_flag_the_docs_show_exists():
    wrong = []
    for page, n, script, flags in shown():
        where = f'{os.path.relpath(page, ROOT)}:{n}'
        if not os.path.exists(os.path.join(ROOT, 'scripts', script)):
            wrong.append(f'{where}: scripts/{script} does not exist')
            continue
        for flag in flags:
            if flag not in help_flags(script):
                wrong.append(f'{where}: scripts/{script} has no {flag}')
    assert not wrong, '\n'.join(wrong)


def test_the_readme_is_a_front_page_linking_to_pages_that_exist():
    readme = os.path.join(ROOT, 'README.md')
    assert os.path.getsize(readme) <= 15 * 1024
    text = open(readme, encoding='utf-8').read()
    for target in re.findall(r'\]\(([^)#]+)(?:#[^)]*)?\)', text):
        if not target.startswith('http'):
            assert os.path.exists(os.path.join(ROOT, target)), target


@pytest.mark.parametrize('page', sorted(glob.glob(os.path.join(ROOT, 'docs', '*.md'))),
                         ids=os.path.basename)
def test_the_pages_link_to_what_exists(page):
    text = open(page, encoding='utf-8').read()
    for target in re.findall(r'\]\(([^)#]+)(?:#[^)]*)?\)', text):
        if not target.startswith('http'):
            assert os.path.exists(os.path.join(os.path.dirname(page), target)), target
