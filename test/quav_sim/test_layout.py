"""The layout shows the architecture: quav_sim's subpackages import only downward
(world < run < record, study < ros < the API), the algorithm packages never import quav_sim,
no module grows far past 500 lines without a stated reason, and test/quav_sim mirrors the
subpackages."""

import ast
import glob
import os

from conftest import ROOT

SRC = os.path.join(ROOT, 'src')
PKG = os.path.join(SRC, 'quav_sim', 'quav_sim')
# What each part of quav_sim may import (besides itself); the top-level modules (api,
# plugin_contract) may import every part.
ALLOWED = {
    'world': set(),
    'run': {'world'},
    'record': {'world', 'run'},
    'study': {'world', 'run', 'record'},
    'ros': {'world', 'run', 'record', 'study'},
}
# Modules longer than about 500 lines, and why.
LONG_MODULES = {
    'quav_core/config.py': 'the scenario schema: one frozen dataclass per section, its '
                           'converters and cross-field checks; split, a key would be looked '
                           'for in several files',
    'quav_runtime/lockstep_node.py': "the lockstep protocol every node shares: readiness, "
                                     "hand-offs, run status, ending; one state machine",
    'quav_sim/world/rotors.py': 'the rotor model and its allocation: one plant component',
}
LIMIT = 520


def modules(root: str):
    for path in sorted(glob.glob(os.path.join(root, '**', '*.py'), recursive=True)):
        if '.egg-info' not in path and 'setup.py' not in path:
            yield path


def quav_sim_imports(path: str) -> set[str]:
    """The quav_sim parts (world, run, ...) or top-level modules ``path`` imports."""
    tree = ast.parse(open(path, encoding='utf-8').read())
    found = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f'{node.module}.{a.name}' for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split('.')
            if parts[0] == 'quav_sim' and len(parts) > 1:
                found.add(parts[1])
    return found


def test_quav_sim_imports_only_downward():
    wrong = []
    for part, allowed in ALLOWED.items():
        for path in modules(os.path.join(PKG, part)):
            for target in quav_sim_imports(path) - {part}:
                if target not in allowed:
                    wrong.append(f'{os.path.relpath(path, PKG)} imports quav_sim.{target}')
    assert not wrong, wrong


def test_the_algorithm_packages_never_import_quav_sim():
    for pkg in ('quav_controller', 'quav_fault_detector', 'quav_msgs_py'):
        for path in modules(os.path.join(SRC, pkg)):
            assert not quav_sim_imports(path), path


def test_no_module_is_long_without_a_reason():
    long = {}
    for path in modules(SRC):
        lines = sum(1 for _ in open(path, encoding='utf-8'))
        rel = os.path.relpath(path, SRC).split(os.sep, 1)[1].replace(os.sep, '/')
        if lines > LIMIT:
            long[rel] = lines
    assert set(long) <= set(LONG_MODULES), {k: v for k, v in long.items()
                                            if k not in LONG_MODULES}


def test_the_tests_mirror_the_subpackages():
    tests = os.path.join(ROOT, 'test', 'quav_sim')
    for part in ALLOWED:
        for path in glob.glob(os.path.join(tests, part, 'test_*.py')):
            module = os.path.basename(path)[len('test_'):]
            stems = [os.path.basename(p)[:-3] for p in glob.glob(os.path.join(PKG, part,
                                                                               '*.py'))]
            assert any(module.startswith(stem) for stem in stems), path
    assert not glob.glob(os.path.join(tests, 'test_*.py')) or all(
        os.path.basename(p)[5:-3] in ('api', 'plugin_contract', 'layout')
        for p in glob.glob(os.path.join(tests, 'test_*.py')))
