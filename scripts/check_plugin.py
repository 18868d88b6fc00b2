#!/usr/bin/env python3
"""Check a controller or detector plugin against the contract the built-ins pass.

    check_plugin.py package.module:Class [--kind controller|detector] [--config PATH]
                    [--set dotted.key=value ...]

The class is looked for as controller.type or detector.type (--kind; default: whichever
protocol it has) and checked on the scenario (default config/paper.yaml): the protocol's
members and shapes, one-agent instances equal to the fleet's, reproducibility, the alarm's
latch (detectors), a short closed-loop run (quav_sim.plugin_contract). Entry-point names and
the built-in names work too. Exit 0: it honours the contract; 1: it does not (each problem
on a line); 2: bad input.
"""

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='check_plugin.py', description=__doc__.split('\n\n')[0])
    parser.add_argument('plugin', help='package.module:Class, an entry-point name or a built-in')
    parser.add_argument('--kind', choices=['controller', 'detector'],
                        help='which protocol (default: the one the class has)')
    parser.add_argument('--config', default=os.path.join(ROOT, 'config', 'paper.yaml'),
                        help='scenario YAML (default: config/paper.yaml)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='KEY=VALUE', help='override a config value (repeatable)')
    args = parser.parse_args(argv)
    from quav_core.config import load_scenario
    from quav_core.errors import ConfigError
    from quav_core.plugins import (BUILTIN_CONTROLLERS, BUILTIN_DETECTORS, CONTROLLER_GROUP,
                                   DETECTOR_GROUP, load_class)
    from quav_sim.plugin_contract import controller_problems, detector_problems
    try:
        scenario = load_scenario(args.config, args.overrides)
        kind = args.kind
        if kind is None:
            kind = guess_kind(args.plugin, load_class, BUILTIN_CONTROLLERS, BUILTIN_DETECTORS,
                              CONTROLLER_GROUP, DETECTOR_GROUP)
    except ConfigError as exc:
        sys.stderr.write(f'check_plugin.py: error: {exc}\n')
        return 2
    check = controller_problems if kind == 'controller' else detector_problems
    problems = check(args.plugin, scenario)
    if not problems:
        print(f'{args.plugin}: honours the {kind} contract')
        return 0
    for line in problems:
        print(f'{args.plugin}: {line}')
    return 1


def guess_kind(spec, load_class, controllers, detectors, controller_group, detector_group):
    """'controller' or 'detector': the protocol the class ``spec`` has (by its members)."""
    from quav_core.errors import ConfigError
    if spec in controllers:
        return 'controller'
    if spec in detectors:
        return 'detector'
    try:
        cls = load_class('plugin', spec, {}, controller_group)
    except ConfigError:
        cls = load_class('plugin', spec, {}, detector_group)
    if hasattr(cls, 'local_errors'):
        return 'controller'
    if hasattr(cls, 'alarm'):
        return 'detector'
    raise ConfigError('plugin', spec, 'a class with the controller protocol (local_errors, '
                      'step, ...) or the detector protocol (step, alarm, detected_s); or give '
                      '--kind')


if __name__ == '__main__':
    sys.exit(main())
