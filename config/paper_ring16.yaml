# The paper scenario with 16 agents on a ring (the network study's N = 16 fleet): agent i flies
# the first agent's circle with phase 2 pi i / 16, starts at 0.8 of its radius at that phase with
# yaw 0.05 (i mod 4) rad and talks to agents i - 1 and i + 1; the paper's three faults stay on
# quav1-quav3. Written by quav_sim.study.fleet_scaling.ring_fleet(config/paper.yaml, 16) with
# every float exact (scripts/make_scenario.py --agents 16 --graph ring makes the same fleet,
# its positions rounded to 12 digits).
name: paper-ring16
timing: {duration_s: 60.0, control_period_s: 0.001, plant_step_s: 0.001, neighbour_delay_steps: auto}
vehicle:
  mass_kg: 1.4
  gravity_m_s2: 9.8
  inertia_kg_m2: [0.0211, 0.0219, 0.0366]
agents:
- name: quav1
  initial:
    position_w_m: [0.4, 0.0, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.0]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 0.0
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav2
  initial:
    position_w_m: [0.36955181300451473, 0.15307337294603593, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.05]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 0.39269908169872414
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav3
  initial:
    position_w_m: [0.28284271247461906, 0.282842712474619, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.1]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 0.7853981633974483
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav4
  initial:
    position_w_m: [0.15307337294603596, 0.36955181300451473, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.15000000000000002]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 1.1780972450961724
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav5
  initial:
    position_w_m: [2.4492935982947065e-17, 0.4, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.0]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 1.5707963267948966
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav6
  initial:
    position_w_m: [-0.1530733729460359, 0.36955181300451473, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.05]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 1.9634954084936207
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav7
  initial:
    position_w_m: [-0.282842712474619, 0.28284271247461906, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.1]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 2.356194490192345
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav8
  initial:
    position_w_m: [-0.36955181300451473, 0.15307337294603596, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.15000000000000002]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 2.748893571891069
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav9
  initial:
    position_w_m: [-0.4, 4.898587196589413e-17, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.0]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 3.141592653589793
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav10
  initial:
    position_w_m: [-0.3695518130045148, -0.15307337294603587, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.05]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 3.5342917352885173
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav11
  initial:
    position_w_m: [-0.28284271247461906, -0.282842712474619, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.1]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 3.9269908169872414
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav12
  initial:
    position_w_m: [-0.15307337294603615, -0.3695518130045146, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.15000000000000002]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 4.319689898685965
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav13
  initial:
    position_w_m: [-7.347880794884119e-17, -0.4, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.0]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 4.71238898038469
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav14
  initial:
    position_w_m: [0.153073372946036, -0.3695518130045147, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.05]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 5.105088062083414
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav15
  initial:
    position_w_m: [0.28284271247461895, -0.28284271247461906, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.1]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 5.497787143782138
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
- name: quav16
  initial:
    position_w_m: [0.3695518130045146, -0.15307337294603618, 0.0]
    velocity_w_m_s: [0.0, 0.0, 0.0]
    euler_rad: [0.0, 0.0, 0.15000000000000002]
    omega_b_rad_s: [0.0, 0.0, 0.0]
  reference:
    center_w_m: [0.0, 0.0, 0.0]
    radius_m: 0.5
    rate_x_rad_s: 0.2
    rate_y_rad_s: 0.2
    phase_rad: 5.890486225480862
    climb_rate_m_s: 0.1
    yaw_rad: 0.3
graph:
  adjacency:
  - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
  - [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0]
  - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
controller:
  type: nussbaum
  params: {}
  formation: {omega1: 1.0, omega2: 0.001, omega3: 1.0, omega4: 0.001}
  command_filter: {natural_freq_rad_s: 40.0, damping: 1.0}
  gains:
    k11: [0.8, 0.8, 0.8]
    k12: [0.9, 0.9, 0.9]
    k21: [10.0, 10.0, 10.0]
    k22: [15.0, 15.0, 15.0]
  nussbaum:
    xi0: [-4.756601769629111, -4.756601769629111, -4.756601769629111]
    zeta0: [-4.756601769629111, -4.756601769629111, -4.756601769629111]
    gamma_xi: 1.0
    gamma_zeta: 1.0
    update: semi_implicit
  pid: {integral_pole_ratio: 0.1}
  afo: {gamma_thrust: 1.0, gamma_torque: 1.0, k_min: 0.1}
  e1_ddot_cutoff_hz: null
detector:
  type: observer
  params: {}
  q1: [40.0, 40.0, 40.0]
  q2: [50.0, 50.0, 50.0]
  p:
  - [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.01, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.01, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.01, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.01, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 0.01]
  floor: 0.01
  initial_estimate_error: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  arm_after_s: 0.0
faults:
- agent: quav1
  time_s: 10.0
  factors: [0.4, 0.6, 0.5, 0.3]
- agent: quav2
  time_s: 30.0
  factors: [0.4, 0.3, 0.6, 0.5]
- agent: quav3
  time_s: 40.0
  factors: [0.4, 0.5, 0.3, 0.6]
guard: {max_tilt_rad: 1.4, max_speed_m_s: 50.0, max_position_error_m: 50.0, max_body_rate_rad_s: 100.0,
  max_thrust_n: 1000.0, max_torque_nm: 100.0}
limits:
  enabled: false
  max_thrust_n: 60.0
  max_torque_nm: [2.0, 2.0, 1.0]
distributed: {lockstep_timeout_s: 10.0, startup_timeout_s: 60.0, telemetry_period_s: 0.01, clock_period_s: 0.01,
  detector_max_lag_steps: 500, busy_wait_s: 0.0, off_path_batch_s: 0.005, cpu_scheduling: batch}
seed: 0
sensors:
  position:
    white_std: [0.0, 0.0, 0.0]
    noise_density: [0.0, 0.0, 0.0]
    bias: [0.0, 0.0, 0.0]
    bias_walk: [0.0, 0.0, 0.0]
  velocity:
    white_std: [0.0, 0.0, 0.0]
    noise_density: [0.0, 0.0, 0.0]
    bias: [0.0, 0.0, 0.0]
    bias_walk: [0.0, 0.0, 0.0]
  attitude:
    white_std: [0.0, 0.0, 0.0]
    noise_density: [0.0, 0.0, 0.0]
    bias: [0.0, 0.0, 0.0]
    bias_walk: [0.0, 0.0, 0.0]
  body_rate:
    white_std: [0.0, 0.0, 0.0]
    noise_density: [0.0, 0.0, 0.0]
    bias: [0.0, 0.0, 0.0]
    bias_walk: [0.0, 0.0, 0.0]
  agents: []
wind:
  mean_w_m_s: [0.0, 0.0, 0.0]
  turbulence: {enabled: false, sigma_m_s: null, scale_length_m: null, altitude_m: 10.0, wind_speed_6m_m_s: null,
    airspeed_m_s: null}
  drag_n_s_m: [0.0, 0.0, 0.0]
disturbances: []
model_mismatch:
  mass_factor: 1.0
  inertia_factor: [1.0, 1.0, 1.0]
rotors: {enabled: false, layout: x, arm_length_m: 0.225, drag_torque_m: 0.016, max_thrust_n: null, motor_time_constant_s: 0.0}
rotor_faults: []
network:
  enabled: false
  jitter_steps: 0
  reorder: false
  loss: {model: none, probability: 0.0, good: 0.0, bad: 1.0, good_to_bad: 0.0, bad_to_good: 1.0}
  edges: []
  cuts: []
  graphs: []
  missing_data: zero
  max_age_steps: null
