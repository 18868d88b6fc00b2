"""Every broken scenario file and command line exits 2 with one line naming the field, in both
modes, before any process is started."""

import glob
import os
import subprocess
import sys

import pytest

from conftest import ROOT, RUN_FORMATION

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIGS = sorted(glob.glob(os.path.join(HERE, 'bad_configs', '*.yaml')))


def expected_field(path: str) -> str:
    with open(path, encoding='utf-8') as stream:
        first = stream.readline()
    assert first.startswith('# expect: ')
    return first[len('# expect: '):].strip()


def command_cases():
    cases = []
    with open(os.path.join(HERE, 'bad_commands.txt'), encoding='utf-8') as stream:
        for line in stream:
            if line.strip() and not line.startswith('#'):
                field, args = line.split('|', 1)
                cases.append((field.strip(), args.split()))
    return cases


DISTRIBUTED_ONLY = [
    ('--record', ['--in-process', '--record', '/tmp/quav_bag_never']),
    ('--record-all', ['--record-all']),
    ('--record', ['--record', ROOT]),
    ('--domain-id', ['--domain-id', '999']),
    ('--layout', ['--layout', 'everywhere']),
]


def run(args):
    return subprocess.run([sys.executable, RUN_FORMATION, '--no-progress', *args],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)


def assert_one_line_error(proc, field):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert field in lines[0], lines[0]
    assert 'Traceback' not in proc.stderr
    assert 'processes (' not in proc.stderr       # the launcher never started a node


def test_corpus_is_large_enough():
    assert len(CONFIGS) + len(command_cases()) + len(DISTRIBUTED_ONLY) >= 30


@pytest.mark.parametrize('mode', ['in-process', 'distributed'])
@pytest.mark.parametrize('path', CONFIGS, ids=[os.path.basename(p) for p in CONFIGS])
def test_bad_config(path, mode):
    flags = ['--in-process'] if mode == 'in-process' else []
    assert_one_line_error(run([*flags, '--config', path]), expected_field(path))


@pytest.mark.parametrize('mode', ['in-process', 'distributed'])
@pytest.mark.parametrize('field,args', command_cases(), ids=[' '.join(a) for _, a in
                                                            command_cases()])
def test_bad_command_line(field, args, mode):
    flags = ['--in-process'] if mode == 'in-process' else []
    assert_one_line_error(run([*flags, *args]), field)


@pytest.mark.parametrize('field,args', DISTRIBUTED_ONLY, ids=[' '.join(a) for _, a in
                                                             DISTRIBUTED_ONLY])
def test_bad_distributed_command_line(field, args):
    assert_one_line_error(run(args), field)
