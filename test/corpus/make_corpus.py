#!/usr/bin/env python3
"""Write the broken-scenario corpus: each file is config/paper.yaml with one small edit.

Run once when the schema changes; the files are committed. The first line of each file says
which field the error must name: ``# expect: <field>``.
"""

import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
PAPER = os.path.join(HERE, '..', '..', 'config', 'paper.yaml')

# (file stem, expected field, regex to find, replacement); each applied once to paper.yaml.
EDITS = [
    ('unknown_top_key', 'colour', r'^name: paper$', 'name: paper\ncolour: red'),
    ('unknown_nested_key', 'timing.duration', r'duration_s: 60\.0', 'duration: 60.0'),
    ('missing_mass', 'vehicle.mass_kg', r'  mass_kg: 1\.4 .*\n', ''),
    ('missing_detector_floor', 'detector.floor', r'  floor: 0\.01 .*\n', ''),
    ('string_mass', 'vehicle.mass_kg', r'mass_kg: 1\.4', 'mass_kg: heavy'),
    ('bool_gravity', 'vehicle.gravity_m_s2', r'gravity_m_s2: 9\.8', 'gravity_m_s2: true'),
    ('nan_gravity', 'vehicle.gravity_m_s2', r'gravity_m_s2: 9\.8', 'gravity_m_s2: .nan'),
    ('inf_floor', 'detector.floor', r'floor: 0\.01', 'floor: .inf'),
    ('nan_inertia', 'vehicle.inertia_kg_m2[1]', r'\[0\.0211, 0\.0219, 0\.0366\]',
     '[0.0211, .nan, 0.0366]'),
    ('short_inertia', 'vehicle.inertia_kg_m2', r'\[0\.0211, 0\.0219, 0\.0366\]', '[0.0211, 0.0219]'),
    ('negative_inertia', 'vehicle.inertia_kg_m2', r'\[0\.0211, 0\.0219, 0\.0366\]',
     '[0.0211, -0.0219, 0.0366]'),
    ('matrix_for_vector', 'controller.nussbaum.k11', r'k11: \[0\.8, 0\.8, 0\.8\]',
     'k11: [[0.8], [0.8], [0.8]]'),
    ('zero_gain', 'controller.nussbaum.k22', r'k22: \[15\.0, 15\.0, 15\.0\]',
     'k22: [15.0, 0.0, 15.0]'),
    ('negative_gain', 'controller.nussbaum.k12', r'k12: \[0\.9, 0\.9, 0\.9\]',
     'k12: [0.9, -0.9, 0.9]'),
    ('negative_observer_gain', 'detector.q1', r'q1: \[40\.0, 40\.0, 40\.0\]',
     'q1: [40.0, 40.0, -40.0]'),
    ('fault_factor_zero', 'faults[0].factors', r'factors: \[0\.4, 0\.6, 0\.5, 0\.3\]',
     'factors: [0.0, 0.6, 0.5, 0.3]'),
    ('fault_factor_above_one', 'faults[1].factors', r'factors: \[0\.4, 0\.3, 0\.6, 0\.5\]',
     'factors: [1.4, 0.3, 0.6, 0.5]'),
    ('fault_factor_count', 'faults[2].factors', r'factors: \[0\.4, 0\.5, 0\.3, 0\.6\]',
     'factors: [0.4, 0.5, 0.3]'),
    ('fault_unknown_agent', 'faults[2].agent', r'agent: quav3, time_s: 40\.0',
     'agent: quav7, time_s: 40.0'),
    ('fault_negative_time', 'faults[0].time_s', r'time_s: 10\.0', 'time_s: -1.0'),
    ('duplicate_agent', 'agents[3].name', r'name: quav4', 'name: quav2'),
    ('bad_agent_name', 'agents[0].name', r'name: quav1', 'name: QUAV-1'),
    ('asymmetric_graph', 'graph.adjacency', r'- \[0, 1, 0, 1\]\n', '- [0, 1, 1, 1]\n'),
    ('negative_weight', 'graph.adjacency', r'- \[1, 0, 1, 0\]\n    - \[0, 1, 0, 1\]',
     '- [1, 0, -1, 0]\n    - [0, -1, 0, 1]'),
    ('self_loop', 'graph.adjacency', r'- \[0, 1, 0, 1\]\n', '- [1, 1, 0, 1]\n'),
    ('disconnected_graph', 'graph.adjacency',
     r'- \[0, 1, 0, 1\]\n    - \[1, 0, 1, 0\]\n    - \[0, 1, 0, 1\]\n    - \[1, 0, 1, 0\]',
     '- [0, 1, 0, 0]\n    - [1, 0, 0, 0]\n    - [0, 0, 0, 1]\n    - [0, 0, 1, 0]'),
    ('graph_size_mismatch', 'graph.adjacency',
     r'- \[0, 1, 0, 1\]\n    - \[1, 0, 1, 0\]\n    - \[0, 1, 0, 1\]\n    - \[1, 0, 1, 0\]',
     '- [0, 1, 1]\n    - [1, 0, 1]\n    - [1, 1, 0]'),
    ('ragged_graph', 'graph.adjacency', r'- \[1, 0, 1, 0\]\n', '- [1, 0, 1]\n'),
    ('p_identity', 'detector.p', r'  p: 0\.01 ', '  p: 1.0 '),
    ('p_negative', 'detector.p', r'  p: 0\.01 ', '  p: -0.01 '),
    ('plant_step_too_long', 'timing.plant_step_s', r'plant_step_s: 0\.001', 'plant_step_s: 0.002'),
    ('plant_step_not_a_fraction', 'timing.plant_step_s', r'plant_step_s: 0\.001',
     'plant_step_s: 0.0003'),
    ('zero_duration', 'timing.duration_s', r'duration_s: 60\.0', 'duration_s: 0.0'),
    ('negative_duration', 'timing.duration_s', r'duration_s: 60\.0', 'duration_s: -5.0'),
    ('float_delay', 'timing.neighbour_delay_steps', r'neighbour_delay_steps: auto',
     'neighbour_delay_steps: 0.5'),
    ('unknown_controller', 'controller.type', r'type: nussbaum', 'type: lqr'),
    ('unknown_update', 'controller.nussbaum.update', r'update: semi_implicit', 'update: rk4'),
    ('tilted_start', 'agents[1].initial.euler_rad', r'euler_rad: \[0\.0, 0\.0, 0\.05\]',
     'euler_rad: [1.5, 0.0, 0.05]'),
    ('no_agents', 'agents', r'agents:\n(  - name: quav1\n(.*\n)*?)(?=\n# Figure 4)', 'agents: []\n'),
    ('telemetry_faster_than_control', 'distributed.telemetry_period_s',
     r'telemetry_period_s: 0\.01', 'telemetry_period_s: 0.0001'),
]


def main() -> None:
    text = open(PAPER, encoding='utf-8').read()
    out_dir = os.path.join(HERE, 'bad_configs')
    for old in os.listdir(out_dir):
        os.remove(os.path.join(out_dir, old))
    for stem, field, pattern, repl in EDITS:
        new, count = re.subn(pattern, repl, text, count=1, flags=re.M)
        if count != 1:
            raise SystemExit(f'{stem}: pattern not found')
        with open(os.path.join(out_dir, f'{stem}.yaml'), 'w', encoding='utf-8') as f:
            f.write(f'# expect: {field}\n{new}')
    with open(os.path.join(out_dir, 'not_yaml.yaml'), 'w', encoding='utf-8') as f:
        f.write('# expect: --config\nname: paper\ntiming: [1, 2\n')
    with open(os.path.join(out_dir, 'top_level_list.yaml'), 'w', encoding='utf-8') as f:
        f.write('# expect: --config\n- name: paper\n')
    print(f'{len(EDITS) + 2} files in {out_dir}')


if __name__ == '__main__':
    main()
