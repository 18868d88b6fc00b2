"""Every broken scenario file and command line exits 2 with one line naming the field, in both
modes, before any process is started.

The broken scenario files are made at test time, each from a fresh copy of config/paper.yaml as
it is now with one small edit (CONFIG_CASES), so they cannot drift from it. An edit says which
keys of the parsed mapping it changes, as dotted keys with list indices (``faults[0].factors``,
``graph.adjacency[1][2]``): a new value for a key paper.yaml has, DELETE, Add(value) for a key it
must not have yet, or RenameTo(new_key). An edit whose key is gone from paper.yaml, or that
leaves the file unchanged, fails its case instead of testing the unchanged file.
"""

import copy
from dataclasses import dataclass
import os
import re
import subprocess
import sys
from typing import Any, NamedTuple

import pytest
import yaml

from conftest import PAPER_YAML, ROOT, run_forked

HERE = os.path.dirname(os.path.abspath(__file__))

DELETE = type('Delete', (), {'__repr__': lambda self: 'DELETE'})()   # remove the key or item


@dataclass(frozen=True)
class Add:
    """A key that paper.yaml must not have yet, set to ``value``."""
    value: Any


@dataclass(frozen=True)
class RenameTo:
    """The key renamed to ``key``, with its value and in its place."""
    key: str


@dataclass(frozen=True)
class Document:
    """The whole file is ``text`` (a case that is not an edit of paper.yaml)."""
    text: str


class Case(NamedTuple):
    name: str                   # test id
    field: str                  # what the one line on stderr must name
    edits: dict | Document      # dotted key of paper.yaml -> new value, DELETE, Add or RenameTo


NAN = float('nan')
INF = float('inf')

CONFIG_CASES = [
    Case('unknown_top_key', 'colour', {'colour': Add('red')}),
    Case('unknown_nested_key', 'timing.duration', {'timing.duration_s': RenameTo('duration')}),
    Case('missing_mass', 'vehicle.mass_kg', {'vehicle.mass_kg': DELETE}),
    Case('missing_detector_floor', 'detector.floor', {'detector.floor': DELETE}),
    Case('string_mass', 'vehicle.mass_kg', {'vehicle.mass_kg': 'heavy'}),
    Case('bool_gravity', 'vehicle.gravity_m_s2', {'vehicle.gravity_m_s2': True}),
    Case('nan_gravity', 'vehicle.gravity_m_s2', {'vehicle.gravity_m_s2': NAN}),
    Case('inf_floor', 'detector.floor', {'detector.floor': INF}),
    Case('nan_inertia', 'vehicle.inertia_kg_m2[1]', {'vehicle.inertia_kg_m2[1]': NAN}),
    Case('short_inertia', 'vehicle.inertia_kg_m2', {'vehicle.inertia_kg_m2[2]': DELETE}),
    Case('negative_inertia', 'vehicle.inertia_kg_m2', {'vehicle.inertia_kg_m2[1]': -0.0219}),
    Case('matrix_for_vector', 'controller.gains.k11',
         {'controller.gains.k11': [[0.8], [0.8], [0.8]]}),
    Case('zero_gain', 'controller.gains.k22', {'controller.gains.k22[1]': 0.0}),
    Case('negative_gain', 'controller.gains.k12', {'controller.gains.k12[1]': -0.9}),
    Case('negative_observer_gain', 'detector.q1', {'detector.q1[2]': -40.0}),
    Case('fault_factor_zero', 'faults[0].factors', {'faults[0].factors[0]': 0.0}),
    Case('fault_factor_above_one', 'faults[1].factors', {'faults[1].factors[0]': 1.4}),
    Case('fault_factor_count', 'faults[2].factors', {'faults[2].factors[3]': DELETE}),
    Case('fault_unknown_agent', 'faults[2].agent', {'faults[2].agent': 'quav7'}),
    Case('fault_negative_time', 'faults[0].time_s', {'faults[0].time_s': -1.0}),
    Case('duplicate_agent', 'agents[3].name', {'agents[3].name': 'quav2'}),
    Case('bad_agent_name', 'agents[0].name', {'agents[0].name': 'QUAV-1'}),
    Case('asymmetric_graph', 'graph.adjacency', {'graph.adjacency[0][2]': 1}),
    Case('negative_weight', 'graph.adjacency',
         {'graph.adjacency[1][2]': -1, 'graph.adjacency[2][1]': -1}),
    Case('self_loop', 'graph.adjacency', {'graph.adjacency[0][0]': 1}),
    Case('disconnected_graph', 'graph.adjacency',
         {'graph.adjacency': [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]]}),
    Case('graph_size_mismatch', 'graph.adjacency',
         {'graph.adjacency': [[0, 1, 1], [1, 0, 1], [1, 1, 0]]}),
    Case('ragged_graph', 'graph.adjacency', {'graph.adjacency[1][3]': DELETE}),
    Case('p_identity', 'detector.p', {'detector.p': 1.0}),
    Case('p_negative', 'detector.p', {'detector.p': -0.01}),
    Case('plant_step_too_long', 'timing.plant_step_s', {'timing.plant_step_s': 0.002}),
    Case('plant_step_not_a_fraction', 'timing.plant_step_s', {'timing.plant_step_s': 0.0003}),
    Case('zero_duration', 'timing.duration_s', {'timing.duration_s': 0.0}),
    Case('negative_duration', 'timing.duration_s', {'timing.duration_s': -5.0}),
    Case('float_delay', 'timing.neighbour_delay_steps', {'timing.neighbour_delay_steps': 0.5}),
    Case('unknown_controller', 'controller.type', {'controller.type': 'lqr'}),
    Case('unknown_update', 'controller.nussbaum.update', {'controller.nussbaum.update': 'rk4'}),
    Case('tilted_start', 'agents[1].initial.euler_rad', {'agents[1].initial.euler_rad[0]': 1.5}),
    Case('no_agents', 'agents', {'agents': []}),
    Case('telemetry_faster_than_control', 'distributed.telemetry_period_s',
         {'distributed.telemetry_period_s': 0.0001}),
    Case('markers_faster_than_control', 'distributed.markers_period_s',
         {'distributed.markers_period_s': 0.0001}),
    Case('markers_period_not_a_number', 'distributed.markers_period_s',
         {'distributed.markers_period_s': 'fast'}),
    Case('not_yaml', '--config', Document('name: paper\ntiming: [1, 2\n')),
    Case('top_level_list', '--config', Document('- name: paper\n')),
    # -- real-world conditions (docs/design.md part 3): none of these sections is in paper.yaml
    Case('sensor_unknown_key', 'sensors.position.whitestd',
         {'sensors': Add({'position': {'whitestd': [0.01, 0.01, 0.01]}})}),
    Case('sensor_nan_white_std', 'sensors.velocity.white_std[1]',
         {'sensors': Add({'velocity': {'white_std': [0.002, NAN, 0.002]}})}),
    Case('sensor_negative_noise_density', 'sensors.body_rate.noise_density',
         {'sensors': Add({'body_rate': {'noise_density': [3.39e-4, -3.39e-4, 3.39e-4]}})}),
    Case('sensor_negative_bias_walk', 'sensors.velocity.bias_walk',
         {'sensors': Add({'velocity': {'bias_walk': [0.004, 0.004, -0.004]}})}),
    Case('sensor_white_std_and_density', 'sensors.position.noise_density',
         {'sensors': Add({'position': {'white_std': [0.001, 0.0, 0.0],
                                       'noise_density': [3e-5, 0.0, 0.0]}})}),
    Case('sensor_override_white_std_and_density', 'sensors.agents[0].attitude.noise_density',
         {'sensors': Add({'agents': [{'agent': 'quav2', 'attitude': {
             'white_std': [0.0, 0.0, 0.001], 'noise_density': [1e-5, 1e-5, 1e-5]}}]})}),
    Case('sensor_override_unknown_agent', 'sensors.agents[0].agent',
         {'sensors': Add({'agents': [{'agent': 'quav7',
                                      'position': {'white_std': [0.01, 0.01, 0.01]}}]})}),
    Case('sensor_override_twice', 'sensors.agents[1].agent',
         {'sensors': Add({'agents': [{'agent': 'quav2', 'position': {'bias': [0.1, 0.0, 0.0]}},
                                     {'agent': 'quav2', 'velocity': {'bias': [0.1, 0.0, 0.0]}}]})}),
    Case('negative_drag', 'wind.drag_n_s_m', {'wind': Add({'drag_n_s_m': [0.35, -0.35, 0.5]})}),
    Case('wind_without_drag', 'wind.drag_n_s_m', {'wind': Add({'mean_w_m_s': [2.0, 0.0, 0.0]})}),
    Case('turbulence_without_drag', 'wind.drag_n_s_m',
         {'wind': Add({'mean_w_m_s': [2.0, 0.0, 0.0], 'turbulence': {'enabled': True}})}),
    Case('turbulence_negative_sigma', 'wind.turbulence.sigma_m_s',
         {'wind': Add({'mean_w_m_s': [2.0, 0.0, 0.0], 'drag_n_s_m': [0.35, 0.35, 0.5],
                       'turbulence': {'enabled': True, 'sigma_m_s': [0.4, -0.4, 0.2]}})}),
    Case('turbulence_zero_scale_length', 'wind.turbulence.scale_length_m',
         {'wind': Add({'mean_w_m_s': [2.0, 0.0, 0.0], 'drag_n_s_m': [0.35, 0.35, 0.5],
                       'turbulence': {'enabled': True, 'scale_length_m': [23.0, 23.0, 0.0]}})}),
    Case('disturbance_ends_before_start', 'disturbances[0].end_s',
         {'disturbances': Add([{'agent': 'quav1', 'start_s': 5.0, 'end_s': 4.0,
                                'force_w_n': [1.0, 0.0, 0.0]}])}),
    Case('disturbance_unknown_agent', 'disturbances[0].agent',
         {'disturbances': Add([{'agent': 'quav7', 'start_s': 5.0,
                                'force_w_n': [1.0, 0.0, 0.0]}])}),
    Case('zero_mass_factor', 'model_mismatch.mass_factor',
         {'model_mismatch': Add({'mass_factor': 0.0})}),
    Case('negative_inertia_factor', 'model_mismatch.inertia_factor',
         {'model_mismatch': Add({'inertia_factor': [0.95, -0.95, 0.95]})}),
    # m g / 4 = 3.43 N per rotor for the paper's 1.4 kg
    Case('rotor_limit_below_hover', 'rotors.max_thrust_n',
         {'rotors': Add({'enabled': True, 'max_thrust_n': 3.0})}),
    Case('unknown_rotor_layout', 'rotors.layout',
         {'rotors': Add({'enabled': True, 'layout': 'y'})}),
    Case('negative_motor_time_constant', 'rotors.motor_time_constant_s',
         {'rotors': Add({'enabled': True, 'motor_time_constant_s': -0.02})}),
    Case('rotor_number_5', 'rotor_faults[0].rotor',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 5, 'kind': 'failed', 'time_s': 10.0}])}),
    Case('rotor_fault_without_rotor_model', 'rotors.enabled',
         {'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'failed', 'time_s': 10.0}])}),
    Case('rotor_fault_unknown_agent', 'rotor_faults[0].agent',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav7', 'rotor': 1, 'kind': 'failed', 'time_s': 10.0}])}),
    Case('rotor_loss_factor_above_one', 'rotor_faults[0].factor',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'loss', 'factor': 1.5,
                                'time_s': 10.0}])}),
    Case('rotor_loss_without_factor', 'rotor_faults[0].factor',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'loss', 'time_s': 10.0}])}),
    Case('rotor_failed_with_factor', 'rotor_faults[0].factor',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'failed', 'factor': 0.5,
                                'time_s': 10.0}])}),
    Case('rotor_stuck_without_thrust', 'rotor_faults[0].thrust_n',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'stuck', 'time_s': 10.0}])}),
    Case('rotor_ramp_ends_before_start', 'rotor_faults[0].end_s',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'loss', 'factor': 0.5,
                                'profile': 'ramp', 'time_s': 10.0, 'end_s': 8.0}])}),
    Case('rotor_step_with_end', 'rotor_faults[0].end_s',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'failed', 'time_s': 10.0,
                                'end_s': 12.0}])}),
    Case('rotor_intermittent_without_on_time', 'rotor_faults[0].on_s',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'failed',
                                'profile': 'intermittent', 'time_s': 10.0, 'off_s': 0.5}])}),
    Case('rotor_unknown_fault_kind', 'rotor_faults[0].kind',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'broken', 'time_s': 10.0}])}),
    Case('rotor_unknown_fault_profile', 'rotor_faults[0].profile',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'failed', 'profile': 'sine',
                                'time_s': 10.0}])}),
    Case('negative_e1_ddot_cutoff', 'controller.e1_ddot_cutoff_hz',
         {'controller.e1_ddot_cutoff_hz': Add(-5.0)}),
    Case('negative_seed', 'seed', {'seed': Add(-1)}),
    Case('float_seed', 'seed', {'seed': Add(1.5)}),
    # -- real actuators (allocation, achieved wrench, anti-windup, shaping)
    Case('allocation_without_rotor_model', 'rotors.enabled',
         {'allocation': Add({'enabled': True})}),
    Case('allocation_airmode_not_bool', 'allocation.airmode',
         {'rotors': Add({'enabled': True}), 'allocation': Add({'enabled': True,
                                                               'airmode': 'yes please'})}),
    Case('allocation_unknown_key', 'allocation.priority',
         {'allocation': Add({'enabled': True, 'priority': 'yaw'})}),
    Case('negative_turn_on_bias_std', 'sensors.body_rate.bias_std',
         {'sensors': Add({'body_rate': {'bias_std': [0.001, -0.001, 0.001]}})}),
    Case('turn_on_bias_std_of_two_axes', 'sensors.agents[0].velocity.bias_std',
         {'sensors': Add({'agents': [{'agent': 'quav1', 'velocity': {'bias_std': [0.1, 0.1]}}]})}),
    Case('lag_compensation_negative', 'allocation.motor_lag_compensation_s',
         {'allocation': Add({'motor_lag_compensation_s': -0.01})}),
    Case('lag_compensation_without_allocation', 'allocation.enabled',
         {'rotors': Add({'enabled': True, 'motor_time_constant_s': 0.02}),
          'allocation': Add({'motor_lag_compensation_s': 0.01})}),
    Case('lag_compensation_slower_than_the_motors', 'allocation.motor_lag_compensation_s',
         {'rotors': Add({'enabled': True, 'max_thrust_n': 9.0, 'motor_time_constant_s': 0.02}),
          'allocation': Add({'enabled': True, 'motor_lag_compensation_s': 0.03})}),
    Case('lag_compensation_without_motor_lag', 'allocation.motor_lag_compensation_s',
         {'rotors': Add({'enabled': True, 'max_thrust_n': 9.0}),
          'allocation': Add({'enabled': True, 'motor_lag_compensation_s': 0.01})}),
    Case('lag_compensation_below_the_control_period', 'allocation.motor_lag_compensation_s',
         {'rotors': Add({'enabled': True, 'max_thrust_n': 9.0, 'motor_time_constant_s': 0.02}),
          'allocation': Add({'enabled': True, 'motor_lag_compensation_s': 0.0005})}),
    Case('detector_wrench_unknown', 'detector.wrench', {'detector.wrench': Add('measured')}),
    Case('detector_achieved_without_rotor_model', 'rotors.enabled',
         {'detector.wrench': Add('achieved')}),
    Case('anti_windup_without_rotor_model', 'rotors.enabled',
         {'controller.anti_windup': Add(True)}),
    Case('nussbaum_sat_without_rotor_model', 'rotors.enabled',
         {'controller.type': 'nussbaum_sat'}),
    Case('auxiliary_gain_zero', 'controller.auxiliary.position_gain',
         {'controller.auxiliary': Add({'position_gain': [2.0, 0.0, 2.0]})}),
    Case('negative_blend_time', 'controller.reference_shaping.blend_s',
         {'controller.reference_shaping': Add({'blend_s': -1.0})}),
    Case('unknown_vehicle_preset', 'vehicle.preset', {'vehicle.preset': Add('crazyflie9')}),
    Case('negative_nussbaum_leakage', 'controller.nussbaum.leakage',
         {'controller.nussbaum.leakage': Add(-0.1)}),
    Case('vehicle_preset_not_a_name', 'vehicle.preset', {'vehicle.preset': Add(42)}),
    # The fault diagnosis (detector.diagnosis).
    Case('diagnosis_enabled_not_a_bool', 'detector.diagnosis.enabled',
         {'detector.diagnosis': Add({'enabled': 'yes please'})}),
    Case('diagnosis_negative_memory', 'detector.diagnosis.memory_s',
         {'detector.diagnosis': Add({'enabled': True, 'memory_s': -1.0})}),
    Case('diagnosis_min_loss_zero', 'detector.diagnosis.min_loss',
         {'detector.diagnosis': Add({'enabled': True, 'min_loss': 0.0})}),
    Case('diagnosis_min_loss_above_one', 'detector.diagnosis.min_loss',
         {'detector.diagnosis': Add({'enabled': True, 'min_loss': 1.5})}),
    Case('diagnosis_separation_zero', 'detector.diagnosis.separation_sigma',
         {'detector.diagnosis': Add({'enabled': True, 'separation_sigma': 0.0})}),
    Case('diagnosis_confirm_zero', 'detector.diagnosis.confirm_s',
         {'detector.diagnosis': Add({'enabled': True, 'confirm_s': 0.0})}),
    Case('diagnosis_unknown_key', 'detector.diagnosis',
         {'detector.diagnosis': Add({'enabled': True, 'memory': 1.0})}),
    Case('diagnosis_reconfigure_not_a_bool', 'detector.diagnosis.reconfigure',
         {'detector.diagnosis': Add({'enabled': True, 'reconfigure': 'on'})}),
    Case('diagnosis_negative_rearm', 'detector.diagnosis.rearm_s',
         {'detector.diagnosis': Add({'enabled': True, 'reconfigure': True, 'rearm_s': -1.0})}),
    Case('allocation_use_diagnosis_without_diagnosis', 'allocation.use_diagnosis',
         {'rotors': Add({'enabled': True}),
          'allocation': Add({'enabled': True, 'use_diagnosis': True})}),
    Case('allocation_use_diagnosis_without_allocation', 'allocation.use_diagnosis',
         {'detector.diagnosis': Add({'enabled': True}),
          'allocation': Add({'use_diagnosis': True})}),
    Case('allocation_diagnosis_blend_zero', 'allocation.diagnosis_blend_s',
         {'allocation': Add({'diagnosis_blend_s': 0.0})}),
    Case('diagnosis_of_a_plugin_detector', 'detector.diagnosis.enabled',
         {'detector.diagnosis': Add({'enabled': True}),
          'detector.type': Add('my_package.detectors:Mine')}),
    # Flight on three rotors (rotor_loss) and the body's rotational drag.
    Case('negative_rotational_drag', 'vehicle.rotational_drag_nm_s_rad',
         {'vehicle.rotational_drag_nm_s_rad': Add([0.0, 0.0, -0.01])}),
    Case('rotational_drag_not_three', 'vehicle.rotational_drag_nm_s_rad',
         {'vehicle.rotational_drag_nm_s_rad': Add([0.01])}),
    Case('rotor_loss_without_diagnosis', 'rotor_loss.enabled',
         {'rotor_loss': Add({'enabled': True})}),
    Case('rotor_loss_without_yaw_damping', 'vehicle.rotational_drag_nm_s_rad',
         {'rotors': Add({'enabled': True}), 'detector.diagnosis': Add({'enabled': True}),
          'allocation': Add({'enabled': True, 'use_diagnosis': True}),
          'rotor_loss': Add({'enabled': True})}),
    Case('rotor_loss_rho_zero', 'rotor_loss.rho',
         {'rotors': Add({'enabled': True}), 'detector.diagnosis': Add({'enabled': True}),
          'allocation': Add({'enabled': True, 'use_diagnosis': True}),
          'vehicle.rotational_drag_nm_s_rad': Add([0.0, 0.0, 0.0135]),
          'rotor_loss': Add({'enabled': True, 'rho': 0.0})}),
    Case('rotor_loss_tilt_too_large', 'rotor_loss.max_tilt_rad',
         {'rotors': Add({'enabled': True}), 'detector.diagnosis': Add({'enabled': True}),
          'allocation': Add({'enabled': True, 'use_diagnosis': True}),
          'vehicle.rotational_drag_nm_s_rad': Add([0.0, 0.0, 0.0135]),
          'rotor_loss': Add({'enabled': True, 'max_tilt_rad': 1.2})}),
    Case('rotor_loss_unknown_action', 'rotor_loss.action',
         {'rotor_loss': Add({'action': 'parachute'})}),
    Case('rotor_loss_failed_below_above_one', 'rotor_loss.failed_below',
         {'rotor_loss': Add({'failed_below': 1.5})}),
    Case('rotor_loss_negative_weight', 'rotor_loss.lqr_weights',
         {'rotor_loss': Add({'lqr_weights': [1.0, -100.0, 1.0]})}),
    Case('rotor_loss_leave_without_a_point', 'rotor_loss.leave_to_w_m',
         {'rotor_loss': Add({'action': 'leave'})}),
    Case('rotor_loss_point_without_leave', 'rotor_loss.leave_to_w_m',
         {'rotor_loss': Add({'action': 'land', 'leave_to_w_m': [1.0, 1.0, 1.0]})}),
    Case('rotor_loss_point_of_two', 'rotor_loss.leave_to_w_m',
         {'rotor_loss': Add({'action': 'leave', 'leave_to_w_m': [1.0, 1.0]})}),
    Case('rotor_loss_transit_speed_zero', 'rotor_loss.transit_speed_m_s',
         {'rotor_loss': Add({'transit_speed_m_s': 0.0})}),
    Case('rotor_loss_land_altitude_not_a_number', 'rotor_loss.land_altitude_m',
         {'rotor_loss': Add({'land_altitude_m': 'ground'})}),
    Case('rotor_loss_leave_consensus_not_a_bool', 'rotor_loss.leave_consensus',
         {'rotor_loss': Add({'leave_consensus': 'sometimes'})}),
    Case('rotor_loss_position_freq_at_rest_zero', 'rotor_loss.position_freq_at_rest_rad_s',
         {'rotor_loss': Add({'position_freq_at_rest_rad_s': 0.0})}),
    Case('rotor_loss_negative_disturbance_time_constant',
         'rotor_loss.disturbance_time_constant_s',
         {'rotor_loss': Add({'disturbance_time_constant_s': -1.0})}),
    Case('rotor_loss_disturbance_time_constant_not_a_number',
         'rotor_loss.disturbance_time_constant_s',
         {'rotor_loss': Add({'disturbance_time_constant_s': 'auto'})}),
    # A lost agent in the distributed system.
    Case('unknown_on_agent_loss', 'distributed.on_agent_loss',
         {'distributed.on_agent_loss': 'retry'}),
    # Real time (distributed.timing).
    Case('unknown_timing_mode', 'distributed.timing', {'distributed.timing': Add('fast')}),
    Case('realtime_priority_too_high', 'distributed.realtime_priority',
         {'distributed.realtime_priority': Add(120)}),
    Case('realtime_priority_negative', 'distributed.realtime_priority',
         {'distributed.realtime_priority': Add(-1)}),
    Case('realtime_priority_not_a_number', 'distributed.realtime_priority',
         {'distributed.realtime_priority': Add('high')}),
    Case('rotor_loss_unknown_key', 'rotor_loss',
         {'rotor_loss': Add({'enabled': False, 'hold_point': [0, 0, 1]})}),
    # An agent's own vehicle (agents[k].vehicle).
    Case('unknown_agent_vehicle_preset', 'agents[1].vehicle.preset',
         {'agents[1].vehicle': Add({'preset': 'crazyflie9'})}),
    Case('agent_vehicle_preset_not_a_name', 'agents[1].vehicle.preset',
         {'agents[1].vehicle': Add({'preset': ['hummingbird']})}),
    Case('unknown_agent_vehicle_key', 'agents[1].vehicle',
         {'agents[1].vehicle': Add({'mass': 1.0})}),
    Case('negative_agent_mass', 'agents[1].vehicle.mass_kg',
         {'agents[1].vehicle': Add({'mass_kg': -1.4})}),
    Case('agent_inertia_of_two_axes', 'agents[1].vehicle.inertia_kg_m2',
         {'agents[1].vehicle': Add({'inertia_kg_m2': [0.03, 0.03]})}),
    Case('unknown_agent_rotor_layout', 'agents[1].vehicle.layout',
         {'agents[1].vehicle': Add({'layout': 'h'})}),
    Case('agent_gains_without_k12', 'agents[1].vehicle.gains.k12',
         {'agents[1].vehicle': Add({'gains': {'k11': [1.0, 1.0, 1.0], 'k21': [6.0, 6.0, 6.0],
                                              'k22': [9.0, 9.0, 9.0]}})}),
    # m g / 4 = 3.43 N per rotor for the paper's 1.4 kg, 4.9 N for an agent of 2 kg
    Case('agent_rotor_limit_below_its_hover', 'agents[1].vehicle.max_thrust_n',
         {'rotors': Add({'enabled': True}),
          'agents[1].vehicle': Add({'mass_kg': 2.0, 'max_thrust_n': 4.5})}),
    Case('scenario_rotor_limit_below_an_agents_hover', 'rotors.max_thrust_n',
         {'rotors': Add({'enabled': True, 'max_thrust_n': 4.5}),
          'agents[1].vehicle': Add({'mass_kg': 2.0})}),
    Case('negative_velocity_integral_gain', 'controller.integral.velocity_gain',
         {'controller.integral': Add({'velocity_gain': [1.0, -0.1, 1.0]})}),
    Case('rate_integral_gain_of_two_axes', 'controller.integral.rate_gain',
         {'controller.integral': Add({'rate_gain': [30.0, 30.0]})}),
    Case('rotor_step_with_on_time', 'rotor_faults[0].on_s',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'failed', 'time_s': 10.0,
                                'on_s': 0.5}])}),
    Case('rotor_ramp_with_off_time', 'rotor_faults[0].off_s',
         {'rotors': Add({'enabled': True}),
          'rotor_faults': Add([{'agent': 'quav1', 'rotor': 1, 'kind': 'loss', 'factor': 0.5,
                                'profile': 'ramp', 'time_s': 10.0, 'end_s': 12.0,
                                'off_s': 0.5}])}),
    Case('turbulence_above_low_altitude', 'wind.turbulence.altitude_m',
         {'wind': Add({'mean_w_m_s': [2.0, 0.0, 0.0], 'drag_n_s_m': [0.35, 0.35, 0.5],
                       'turbulence': {'enabled': True, 'altitude_m': 2000.0}})}),
    Case('network_negative_delay', 'network.edges[0].delay_steps',
         {'network': Add({'enabled': True, 'edges': [{'sender': 'quav2', 'receiver': 'quav1',
                                                      'delay_steps': -1}]})}),
    Case('network_fractional_jitter', 'network.jitter_steps',
         {'network': Add({'enabled': True, 'jitter_steps': 1.5})}),
    Case('network_loss_above_one', 'network.loss.probability',
         {'network': Add({'enabled': True, 'loss': {'model': 'independent',
                                                    'probability': 1.5}})}),
    Case('network_unknown_loss_model', 'network.loss.model',
         {'network': Add({'enabled': True, 'loss': {'model': 'bursty'}})}),
    Case('network_cut_not_an_edge', 'network.cuts[0].agents',
         {'network': Add({'enabled': True, 'cuts': [{'agents': ['quav1', 'quav3'],
                                                     'start_s': 1.0, 'end_s': 2.0}]})}),
    Case('network_cut_ends_before_it_starts', 'network.cuts[0].end_s',
         {'network': Add({'enabled': True, 'cuts': [{'agents': ['quav1', 'quav2'],
                                                     'start_s': 2.0, 'end_s': 1.0}]})}),
    Case('network_edge_not_in_graph', 'network.edges[0]',
         {'network': Add({'enabled': True, 'edges': [{'sender': 'quav1', 'receiver': 'quav3',
                                                      'delay_steps': 2}]})}),
    Case('network_switch_isolates_an_agent', 'network.graphs[0].adjacency',
         {'network': Add({'enabled': True, 'graphs': [{'time_s': 10.0, 'adjacency': [
             [0, 1, 0, 0], [1, 0, 1, 0], [0, 1, 0, 0], [0, 0, 0, 0]]}]})}),
    Case('network_switch_asymmetric', 'network.graphs[0].adjacency',
         {'network': Add({'enabled': True, 'graphs': [{'time_s': 10.0, 'adjacency': [
             [0, 1, 0, 1], [0, 0, 1, 0], [0, 1, 0, 1], [1, 0, 1, 0]]}]})}),
    Case('network_unknown_policy', 'network.missing_data',
         {'network': Add({'enabled': True, 'missing_data': 'guess'})}),
    Case('network_model_set_but_off', 'network.enabled',
         {'network': Add({'loss': {'model': 'independent', 'probability': 0.1}})}),
    Case('noise_density_overflows', 'sensors.body_rate.noise_density',
         {'sensors': Add({'body_rate': {'noise_density': [1e307, 0.0, 0.0]}})}),
    Case('turbulence_of_calm_air', 'wind.turbulence.wind_speed_6m_m_s',
         {'wind': Add({'drag_n_s_m': [0.35, 0.35, 0.5], 'turbulence': {'enabled': True}})}),
]


_TOKEN = re.compile(r'(?:^|\.)([^.\[\]]+)|\[(\d+)\]')


def parse_key(dotted: str) -> list[str | int]:
    """``'faults[0].factors'`` -> ``['faults', 0, 'factors']``."""
    tokens, end = [], 0
    for match in _TOKEN.finditer(dotted):
        assert match.start() == end, f'malformed key {dotted!r}'
        name, index = match.groups()
        tokens.append(name if index is None else int(index))
        end = match.end()
    assert tokens and end == len(dotted), f'malformed key {dotted!r}'
    return tokens


def _dump(value: Any) -> str:
    """Text to compare values by (NaN equals NaN here)."""
    return yaml.safe_dump(value, sort_keys=False)


def _has(container: Any, token: str | int) -> bool:
    if isinstance(token, int):
        return isinstance(container, list) and 0 <= token < len(container)
    return isinstance(container, dict) and token in container


def apply_edit(raw: dict, dotted: str, new: Any) -> None:
    """Make one edit in ``raw``; fail loudly if paper.yaml no longer has what it targets."""
    tokens = parse_key(dotted)
    parent = raw
    for depth, token in enumerate(tokens[:-1]):
        if not _has(parent, token):
            pytest.fail(f'{dotted}: config/paper.yaml has no '
                        f'{_render(tokens[:depth + 1])} (edit no longer applies)', pytrace=False)
        parent = parent[token]
    last = tokens[-1]
    if isinstance(new, Add):
        if not isinstance(parent, dict) or last in parent:
            pytest.fail(f'{dotted}: config/paper.yaml already has it, or its parent is not a '
                        f'mapping (Add no longer applies)', pytrace=False)
        parent[last] = copy.deepcopy(new.value)
        return
    if not _has(parent, last):
        pytest.fail(f'{dotted}: config/paper.yaml has no such key (edit no longer applies)',
                    pytrace=False)
    if new is DELETE:
        del parent[last]
    elif isinstance(new, RenameTo):
        if new.key in parent:
            pytest.fail(f'{dotted}: config/paper.yaml already has {new.key!r}', pytrace=False)
        items = [(new.key if k == last else k, v) for k, v in parent.items()]
        parent.clear()
        parent.update(items)
    else:
        if _dump(parent[last]) == _dump(new):
            pytest.fail(f'{dotted}: config/paper.yaml already has {new!r} (edit changes '
                        f'nothing)', pytrace=False)
        parent[last] = copy.deepcopy(new)


def _render(tokens: list[str | int]) -> str:
    return ''.join(f'[{t}]' if isinstance(t, int) else f'.{t}' for t in tokens).lstrip('.')


def broken_config_text(case: Case) -> str:
    """The text of the case's broken file, made now from config/paper.yaml."""
    if isinstance(case.edits, Document):
        return case.edits.text
    with open(PAPER_YAML, encoding='utf-8') as stream:
        paper = yaml.safe_load(stream)
    raw = copy.deepcopy(paper)
    for dotted, new in case.edits.items():
        apply_edit(raw, dotted, new)
    text = _dump(raw)
    assert text != _dump(paper), f'{case.name}: the edits left config/paper.yaml unchanged'
    return f'# config/paper.yaml with {case.edits!r}; expect: {case.field}\n{text}'


@pytest.fixture
def bad_config(case, tmp_path):
    """Path of the case's broken scenario file, written to tmp_path."""
    path = tmp_path / f'{case.name}.yaml'
    path.write_text(broken_config_text(case), encoding='utf-8')
    return str(path)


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
    ('--record-compression', ['--record-compression', 'zstd']),
    ('--record-compression', ['--record', '/tmp/quav_bag_never', '--record-compression',
                              'gzip']),
    ('--record', ['--record', ROOT]),
    ('--domain-id', ['--domain-id', '999']),
    ('--layout', ['--layout', 'everywhere']),
    ('--on-agent-loss', ['--in-process', '--on-agent-loss', 'continue']),
    ('--on-agent-loss', ['--on-agent-loss', 'maybe']),
]


def run(args):
    """``run_formation.py --no-progress ARGS`` in a process of its own (conftest.run_forked:
    forked after the script's imports, so the corpus's several hundred cases do not each pay
    an interpreter start and half a second of imports)."""
    return run_forked('run_formation', ['--no-progress', *args])


def assert_one_line_error(proc, field):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert field in lines[0], lines[0]
    assert 'Traceback' not in proc.stderr
    assert 'processes (' not in proc.stderr       # the launcher never started a node


def test_corpus_is_large_enough():
    assert len(CONFIG_CASES) + len(command_cases()) + len(DISTRIBUTED_ONLY) >= 30


@pytest.mark.parametrize('mode', ['in-process', 'distributed'])
@pytest.mark.parametrize('case', CONFIG_CASES, ids=[c.name for c in CONFIG_CASES])
def test_bad_config(case, bad_config, mode):
    flags = ['--in-process'] if mode == 'in-process' else []
    assert_one_line_error(run([*flags, '--config', bad_config]), case.field)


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


# An unknown key is blamed as a key, never through its value ("got 'uniform', expected ...").
UNKNOWN_KEY_CASES = [c for c in CONFIG_CASES
                     if c.name in ('unknown_top_key', 'unknown_nested_key', 'sensor_unknown_key')]


@pytest.mark.parametrize('case', UNKNOWN_KEY_CASES, ids=[c.name for c in UNKNOWN_KEY_CASES])
def test_unknown_key_is_named_as_a_key(case, bad_config):
    proc = run(['--in-process', '--config', bad_config])
    assert_one_line_error(proc, case.field)
    leaf = case.field.rsplit('.', 1)[-1]
    assert f"unknown key '{leaf}'" in proc.stderr and 'got ' not in proc.stderr, proc.stderr


def test_unknown_set_key_is_named_as_a_key():
    proc = run(['--in-process', '--set', 'timing.nope=1'])
    assert_one_line_error(proc, '--set timing.nope')
    assert "unknown key 'nope'" in proc.stderr and 'control_period_s' in proc.stderr


RUN_CAMPAIGN = os.path.join(ROOT, 'scripts', 'run_campaign.py')
CAMPAIGN = os.path.join(ROOT, 'config', 'campaigns', 'paper_faults.yaml')
# (test id, what the line must name, the unknown key, edits of config/campaigns/paper_faults.yaml)
CAMPAIGN_CASES = [
    ('distribution_key', 'campaign.sample.faults.0.factors.dist', 'dist',
     {'sample.faults.0.factors': {'dist': 'uniform', 'low': 0.2, 'high': 0.9, 'size': 4}}),
    ('top_key', 'campaign.run', 'run', {'run': Add(10)}),
    ('set_key', '--set timing.nope', 'nope', {'set.timing.nope': Add(1.0)}),
]


@pytest.mark.parametrize('field,key,edits', [c[1:] for c in CAMPAIGN_CASES],
                         ids=[c[0] for c in CAMPAIGN_CASES])
def test_campaign_unknown_key_is_named_as_a_key(tmp_path, field, key, edits):
    with open(CAMPAIGN, encoding='utf-8') as stream:
        raw = yaml.safe_load(stream)
    for dotted, new in edits.items():
        parent, _, last = dotted.rpartition('.') if not dotted.startswith('sample.') else (
            'sample', '.', dotted[len('sample.'):])
        if dotted.startswith('set.'):
            parent, last = 'set', dotted[len('set.'):]
        container = raw[parent] if parent else raw
        if isinstance(new, Add):
            assert last not in container, f'{dotted}: the campaign has it already'
            container[last] = new.value
        else:
            assert last in container, f'{dotted}: the campaign has no such key any more'
            container[last] = new
    path = tmp_path / 'campaign.yaml'
    raw['base'] = os.path.join(os.path.dirname(CAMPAIGN), raw['base'])
    path.write_text(yaml.safe_dump(raw, sort_keys=False), encoding='utf-8')
    proc = subprocess.run([sys.executable, RUN_CAMPAIGN, str(path), '--out',
                           str(tmp_path / 'out'), '--no-progress'],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], proc.stderr
    assert f"unknown key '{key}'" in lines[0] and 'got ' not in lines[0], lines[0]
    assert not (tmp_path / 'out').exists() or not any((tmp_path / 'out').iterdir())
