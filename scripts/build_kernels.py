#!/usr/bin/env python3
"""Build the numeric kernels ahead of time into ``quav_core._aot_kernels``.

Every ``@kernel`` function (quav_core.jit) is compiled by numba for the argument types the
in-process engine calls it with (each controller, a few steps, and the simulator's message
fields), then exported under one signature into a C extension module beside
``quav_core/jit.py``, with a manifest of the SHA-256 of every source file that defines
kernels and of the quav modules they import from. Processes then load machine code without
importing numba (about 1 MB instead of ~120 MB, and no compile or load time); a source edited
after the build makes the module unused until it is rebuilt. ``scripts/setup.sh`` runs this
when the manifest is stale.

Usage: build_kernels.py [--check]   (--check: exit 0 when the built module is current, else 1)
"""

import argparse
import json
import os
import sys
import tempfile
import time

os.environ['QUAV_JIT'] = 'numba'       # compile from the numba form, never from an old build

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(ROOT, 'config', 'paper.yaml')
# The paper's plant in real-world conditions: its kernels with wind, drag and disturbances.
REALISTIC = os.path.join(ROOT, 'config', 'realistic.yaml')


def exercise_kernels() -> None:
    """Call every kernel with the types a run uses."""
    import numpy as np
    from quav_core.config import load_scenario
    from quav_core.rigid_body import odometry_fields
    from quav_sim.run.engine import InProcessEngine
    scenario = load_scenario(CONFIG)
    for controller in ('nussbaum', 'nussbaum_sat', 'pid', 'afo'):
        InProcessEngine(scenario, controller).run(
            duration_s=3 * scenario.timing.control_period_s)
    realistic = load_scenario(REALISTIC)
    InProcessEngine(realistic).run(duration_s=3 * realistic.timing.control_period_s)
    # Real actuators: the priority allocation, the achieved wrench, the blended reference.
    actuated = load_scenario(REALISTIC, ['allocation.enabled=true', 'detector.wrench=achieved',
                                         'controller.reference_shaping.blend_s=1.0'])
    InProcessEngine(actuated, 'nussbaum_sat').run(
        duration_s=3 * actuated.timing.control_period_s)
    # The network model's in-process exchange (quav_controller.fleet_exchange).
    network = load_scenario(CONFIG, ['network.enabled=true'])
    InProcessEngine(network).run(duration_s=3 * network.timing.control_period_s)
    odometry_fields(np.zeros((scenario.n_agents, 12)))


def kernel_sources(module) -> list[str]:
    """The files whose content a kernel module's machine code depends on: the module, and the
    quav modules it imports names from (layout constants such as quav_core.state_layout's
    indices and quav_controller.interface's error rows are compiled in)."""
    import ast
    path = os.path.abspath(module.__file__)
    with open(path, encoding='utf-8') as stream:
        tree = ast.parse(stream.read())
    paths = [path]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith('quav_'):
            imported = sys.modules.get(node.module)
            if imported is not None and getattr(imported, '__file__', None):
                paths.append(os.path.abspath(imported.__file__))
    return paths


def export_signature(dispatcher, name: str):
    """The one signature (with return type) to export ``dispatcher`` under."""
    overloads = list(dispatcher.overloads.values())
    if not overloads:
        raise SystemExit(f'build_kernels: {name} was not called by the build workloads; '
                         'add a call to exercise_kernels()')
    signatures = {str(o.signature): o.signature for o in overloads}
    if len(signatures) > 1:
        raise SystemExit(f'build_kernels: {name} was compiled for {len(signatures)} argument '
                         'types (' + '; '.join(signatures) + '): make its callers pass one')
    return next(iter(signatures.values()))


def build() -> None:
    # Compile afresh rather than load numba's cache (set before numba is imported), so that
    # kernels called only by other kernels get their argument types too.
    cache = tempfile.TemporaryDirectory(prefix='quav-build-kernels-')
    os.environ['NUMBA_CACHE_DIR'] = cache.name
    from numba.pycc import CC
    import numpy
    from quav_core import jit
    started = time.monotonic()
    exercise_kernels()
    package_dir = os.path.dirname(os.path.abspath(jit.__file__))
    cc = CC(jit.AOT_MODULE.rpartition('.')[2])
    cc.verbose = False
    exports, sources = {}, {}
    for name, fn in sorted(jit.REGISTRY.items()):
        dispatcher = getattr(sys.modules[fn.__module__], fn.__name__)
        signature = export_signature(dispatcher, name)
        cc.export(name, signature)(fn)
        exports[name] = str(signature)
        for path in kernel_sources(sys.modules[fn.__module__]):
            sources[path] = jit._file_sha(path)
    with tempfile.TemporaryDirectory() as tmp:
        cc.output_dir = tmp
        cc.compile()
        built = [f for f in os.listdir(tmp) if f.startswith(cc.name) and f.endswith('.so')]
        if len(built) != 1:
            raise SystemExit(f'build_kernels: expected one extension module, got {built}')
        target = os.path.join(package_dir, built[0])
        os.replace(os.path.join(tmp, built[0]), target + '.partial')
        os.replace(target + '.partial', target)
    manifest = {'python': sys.version.split()[0], 'numpy': numpy.__version__,
                'sources': sources, 'exports': exports}
    with open(jit.AOT_MANIFEST + '.partial', 'w', encoding='utf-8') as stream:
        json.dump(manifest, stream, indent=1, sort_keys=True)
    os.replace(jit.AOT_MANIFEST + '.partial', jit.AOT_MANIFEST)
    print(f'build_kernels: {len(exports)} kernels from {len(sources)} modules into '
          f'{target} ({time.monotonic() - started:.0f} s)')
    cache.cleanup()


def new_kernel_module() -> str | None:
    """A source file under src/ that defines a kernel but is not in the build (a module that
    had none when the kernels were built), or None."""
    from quav_core import jit
    with open(jit.AOT_MANIFEST, encoding='utf-8') as stream:
        built = set(json.load(stream).get('sources', {}))
    for folder, _, files in os.walk(os.path.join(ROOT, 'src')):
        for name in files:
            path = os.path.abspath(os.path.join(folder, name))
            if not name.endswith('.py') or path in built:
                continue
            with open(path, encoding='utf-8') as stream:
                if any(line.startswith('@kernel') for line in stream):
                    return f'{path} defines kernels the build does not have'
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--check', action='store_true',
                        help='exit 0 when the built module matches the sources, else 1')
    args = parser.parse_args()
    if args.check:
        from quav_core import jit
        why = jit.aot_staleness() or new_kernel_module()
        if why is not None:
            print(f'build_kernels: the built kernels are stale: {why}', file=sys.stderr)
            return 1
        return 0
    build()
    return 0


if __name__ == '__main__':
    sys.exit(main())
