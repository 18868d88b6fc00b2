#!/usr/bin/env python3
"""Derive a vehicle's controller gains from what its rotors can give (pole placement).

    tune_gains.py [VEHICLE ...] [--fraction F] [--attitude-error RAD] [--position-error M]
                  [--write]

VEHICLE is a vehicle preset (config/vehicles/<name>.yaml, default: every one) or a path to one.
For each, the backstepping gains K11, K12 (position) and K21, K22 (attitude) put the nominal
closed loop of each axis at a critically damped pair whose frequency asks no more than
--fraction of the rotors' authority at hover for an error of the design size
(quav_controller.gain_design documents the rule); the PID and AFO baselines take the same
gains (quav_controller.pid_controller) and the saturation-aware Nussbaum controller's auxiliary
systems decay at the loops' frequencies; the Nussbaum adaptation gains keep its own loop
within the motor's bandwidth. The table shows the gains, the frequencies and the
authority behind them; --write puts ``controller: {gains, auxiliary}`` into each preset file
(a scenario that names the preset and gives no gains of its own then flies with them).

Exit codes: 0 done, 2 bad input (one line on stderr).
"""

import argparse
import os
import sys

import yaml

EXIT_OK, EXIT_BAD_INPUT = 0, 2
PROG = 'tune_gains.py'
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from run_formation import OneLineParser  # noqa: E402 - the scripts' own CLI parts


def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f'expected a number > 0, got {text!r}')
    return value


def main(argv=None) -> int:
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n')[1])
    parser.add_argument('vehicles', nargs='*', help='vehicle presets (default: every one)')
    parser.add_argument('--fraction', type=positive_float, default=0.5,
                        help='share of the authority an error of the design size may ask')
    parser.add_argument('--attitude-error', type=positive_float, default=0.1,
                        help='design attitude error [rad]')
    parser.add_argument('--position-error', type=positive_float, default=0.5,
                        help='design position error [m]')
    parser.add_argument('--write', action='store_true',
                        help="write the gains into each preset's controller section")
    args = parser.parse_args(argv)
    from quav_controller.gain_design import design_gains
    from quav_core.config import (read_yaml, scenario_from_dict, vehicle_preset_path,
                                  VEHICLES_DIR)
    from quav_core.errors import ConfigError
    if args.fraction > 1.0:
        sys.stderr.write(f'{PROG}: error: --fraction: got {args.fraction}, expected at most 1\n')
        return EXIT_BAD_INPUT
    names = args.vehicles or sorted(f[:-5] for f in os.listdir(VEHICLES_DIR)
                                    if f.endswith('.yaml'))
    paper = read_yaml(os.path.join(ROOT, 'config', 'paper.yaml'))
    designs = []
    try:
        for name in names:
            path = vehicle_preset_path(name)
            raw = dict(paper)
            for key in ('vehicle', 'rotors', 'wind', 'sensors'):
                raw.pop(key, None)
            raw['vehicle'] = {'preset': path}
            raw['rotors'] = {'enabled': True}
            scenario = scenario_from_dict(raw)
            designs.append((name, path, design_gains(
                scenario, args.fraction, args.attitude_error, args.position_error)))
    except ConfigError as exc:
        sys.stderr.write(f'{PROG}: error: {exc}\n')
        return EXIT_BAD_INPUT
    except ValueError as exc:
        sys.stderr.write(f'{PROG}: error: {name}: {exc}\n')
        return EXIT_BAD_INPUT
    print('| vehicle | torque at hover roll/pitch, yaw [N m] | accel margin [m/s^2] | '
          'wn position [rad/s] | wn roll, pitch, yaw [rad/s] | K11, K12 | K21 | K22 | gamma | '
          'phase margin roll, pitch, yaw with the motor lag [deg] |')
    print('|---|---|---:|---:|---|---|---|---|---:|---|')
    for name, _, d in designs:
        wn = ', '.join(f'{w:.2f}' for w in d.attitude_natural_freq_rad_s)
        print(f'| {name} | {d.torque_authority_nm[0]:.4g}, {d.torque_authority_nm[2]:.4g} | '
              f'{d.accel_margin_m_s2:.3g} | {d.position_natural_freq_rad_s:.2f} | {wn} | '
              f'{d.k11[0]}, {d.k12[0]} | {list(d.k21)} | {list(d.k22)} | {d.gamma} | '
              + ', '.join(f'{p:.0f}' for p in d.attitude_phase_margin_deg) + ' |')
    if args.write:
        for name, path, d in designs:
            write_gains(path, d.controller_section())
            print(f'{PROG}: wrote the gains of {name} into {path}')
    return EXIT_OK


def write_gains(path: str, section: dict) -> None:
    """Replace (or add) the ``controller:`` block at the end of the preset file ``path``,
    keeping the rest of the file (its comments) as it is."""
    with open(path, encoding='utf-8') as stream:
        lines = stream.read().splitlines()
    start = next((k for k, line in enumerate(lines) if line.startswith('controller:')), None)
    if start is not None:
        end = next((k for k in range(start + 1, len(lines))
                    if lines[k] and not lines[k].startswith((' ', '#'))), len(lines))
        del lines[start:end]
    block = ['controller:                             # scripts/tune_gains.py (pole placement '
             'against the rotors)']
    block += ['  ' + line for line in yaml.safe_dump(section, default_flow_style=None,
                                                     sort_keys=False).splitlines()]
    tmp = path + '.tmp'
    with open(tmp, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines + block) + '\n')
    os.replace(tmp, path)


if __name__ == '__main__':
    sys.exit(main())
