# The paper's formation flown by four Crazyflie 2.x (config/vehicles/crazyflie2.yaml): a 34 g
# vehicle with 0.14 N rotors (thrust to weight 1.7) and a 72 ms motor lag, in the conditions
# of config/realistic.yaml (its sensors are the preset's), with the allocation, the achieved
# wrench, the blended start and the saturation-aware Nussbaum controller. The faults are the
# paper's agents and times on one rotor each, survivable for this vehicle (one rotor at 0.69 or
# more still hovers with a quarter of its roll/pitch authority left).
# Behind its bare 72 ms motors the attitude loop keeps too little phase margin (7 deg with the
# integral action) for a step loss of a rotor; the rotor commands are therefore overdriven from
# the motor model (allocation.motor_lag_compensation_s: the rotors answer in 20 ms), with gains
# for that, the integral action and leakage of realistic.yaml and its own floor
# (config/campaigns/crazyflie_floor.yaml). The benchmark
# (config/campaigns/rotor_faults_crazyflie.yaml) survives 1,000 of 1,000 random survivable
# rotor losses, steps and ramps (docs/vehicles.md).
name: crazyflie

timing:
  duration_s: 60.0              # [s] Figures 5-11 span 60 s
  control_period_s: 0.001       # [s] 1 kHz control, as the paper's gains need
  plant_step_s: 0.001           # [s] RK4 step, zero-order hold on thrust and torque
  neighbour_delay_steps: auto   # [steps] auto = 0 in-process, 1 distributed

vehicle:
  preset: crazyflie2            # config/vehicles/crazyflie2.yaml

# Table 2 (references) and Table 3 (initial states). Table 2 prints sin(0.5 t + .) in y for
# QUAV2 and QUAV4; 0.2 everywhere gives the square formation of Figure 7 (docs/choices.md). Run the
# printed variant with --set agents.quav2.reference.rate_y_rad_s=0.5 (and quav4).
agents:
  - name: quav1
    initial: {position_w_m: [0.4, 0.0, 0.0], velocity_w_m_s: [0.0, 0.0, 0.0],
              euler_rad: [0.0, 0.0, 0.0], omega_b_rad_s: [0.0, 0.0, 0.0]}
    reference: {center_w_m: [0.0, 0.0, 0.0], radius_m: 0.5, rate_x_rad_s: 0.2,
                rate_y_rad_s: 0.2, phase_rad: 0.0, climb_rate_m_s: 0.1, yaw_rad: 0.3}
  - name: quav2
    initial: {position_w_m: [0.0, 0.4, 0.0], velocity_w_m_s: [0.0, 0.0, 0.0],
              euler_rad: [0.0, 0.0, 0.05], omega_b_rad_s: [0.0, 0.0, 0.0]}
    reference: {center_w_m: [0.0, 0.0, 0.0], radius_m: 0.5, rate_x_rad_s: 0.2,
                rate_y_rad_s: 0.2, phase_rad: 1.5707963267948966, climb_rate_m_s: 0.1,
                yaw_rad: 0.3}
  - name: quav3
    initial: {position_w_m: [-0.4, 0.0, 0.0], velocity_w_m_s: [0.0, 0.0, 0.0],
              euler_rad: [0.0, 0.0, 0.1], omega_b_rad_s: [0.0, 0.0, 0.0]}
    reference: {center_w_m: [0.0, 0.0, 0.0], radius_m: 0.5, rate_x_rad_s: 0.2,
                rate_y_rad_s: 0.2, phase_rad: 3.141592653589793, climb_rate_m_s: 0.1,
                yaw_rad: 0.3}
  - name: quav4
    initial: {position_w_m: [0.0, -0.4, 0.0], velocity_w_m_s: [0.0, 0.0, 0.0],
              euler_rad: [0.0, 0.0, 0.15], omega_b_rad_s: [0.0, 0.0, 0.0]}
    reference: {center_w_m: [0.0, 0.0, 0.0], radius_m: 0.5, rate_x_rad_s: 0.2,
                rate_y_rad_s: 0.2, phase_rad: 4.71238898038469, climb_rate_m_s: 0.1,
                yaw_rad: 0.3}

# Figure 4 is not in the text: the ring 1-2-3-4-1 with unit weights (docs/choices.md).
graph:
  adjacency:
    - [0, 1, 0, 1]
    - [1, 0, 1, 0]
    - [0, 1, 0, 1]
    - [1, 0, 1, 0]

controller:
  type: nussbaum_sat            # nussbaum (the paper's law) | nussbaum_sat | pid | afo
  formation: {omega1: 1.0, omega2: 0.001, omega3: 1.0, omega4: 0.001}
  command_filter: {natural_freq_rad_s: 40.0, damping: 1.0}
  # Gains for the motors as the lag compensation below makes them (20 ms instead of 72 ms):
  # the attitude loop's phase margin 37 deg at 17 rad/s with the 20 ms lag, the position loop's
  # 52 deg at 3.9 rad/s (docs/vehicles.md). The preset's gains (tune_gains.py) are for the
  # bare 72 ms motors; the Nussbaum adaptation gains are the preset's.
  gains:
    k11: [1.315, 1.315, 1.315]
    k12: [3.315, 3.315, 3.315]
    k21: [10.0, 10.0, 10.0]
    k22: [16.0, 16.0, 16.0]
  auxiliary:                    # nussbaum_sat's auxiliary systems [1/s]
    position_gain: [2.315, 2.315, 2.315]
    attitude_gain: [11.0, 11.0, 11.0]
  nussbaum:
    xi0: [-4.756601769629111, -4.756601769629111, -4.756601769629111]
    zeta0: [-4.756601769629111, -4.756601769629111, -4.756601769629111]
    update: semi_implicit
    leakage: 0.05               # [1/s] sigma-modification, as realistic.yaml
  integral:                     # integral action where the Nussbaum gains act
    velocity_gain: [1.0, 1.0, 1.0]      # [1/s^2]
    rate_gain: [20.0, 20.0, 20.0]       # [1/s^2]
  anti_windup: true             # the PID integrators, the AFO's observer, xi and zeta held
                                #   while an axis saturates
  reference_shaping:
    blend_s: 2.0                # [s] from the initial state into the formation
  e1_ddot_cutoff_hz: 20.0       # low-pass of the differentiated measured e1'
  pid:
    integral_pole_ratio: 0.1
  afo:
    gamma_thrust: 1.0
    gamma_torque: 1.0
    k_min: 0.1

detector:
  q1: [40.0, 40.0, 40.0]        # [1/s] observer gain, translational
  q2: [50.0, 50.0, 50.0]        # [1/s] observer gain, rotational
  p: 1.0e-8                     # P = p I6: Upsilon needs p < 2 Q2 Jx^2 = 2.7e-8 here
  floor: 0.05703                # epsilon [mixed m/s, rad/s]
  # floor calibrated by scripts/calibrate_detector.py on 2026-12-22: 1.1 x the 1-quantile of max(|r| - chi) over 100 fault-free runs of 60 s, seeds 3000-3099, controller nussbaum_sat (config/campaigns/crazyflie_floor.yaml)
  wrench: achieved              # the observer sees what the rotors make of the command
  arm_after_s: 0.0              # armed from step 0: saturation is no fault any more
  initial_estimate_error: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

# The paper's fault agents and times, each on one rotor, every one survivable for this vehicle
# (quav_core.attainable.survivability).
faults: []
rotor_faults:
  - {agent: quav1, rotor: 2, kind: loss, factor: 0.8, time_s: 10.0}
  - {agent: quav2, rotor: 1, kind: loss, factor: 0.75, time_s: 30.0}
  - {agent: quav3, rotor: 3, kind: loss, factor: 0.85, profile: ramp, time_s: 40.0, end_s: 42.0}

rotors:
  enabled: true                 # geometry, limits and lag: the vehicle preset's

allocation:
  enabled: true
  airmode: false                # PX4 MC_AIRMODE 0
  motor_lag_compensation_s: 0.02  # [s] the rotors overdriven from the 72 ms motor model so
                                #   that their thrust follows the allocation in 20 ms

guard:
  max_tilt_rad: 1.4
  max_speed_m_s: 50.0
  max_position_error_m: 50.0
  max_body_rate_rad_s: 100.0
  max_thrust_n: 10.0
  max_torque_nm: 1.0

seed: 1                         # sensor noise and turbulence streams

wind:                           # drag: the vehicle preset's
  mean_w_m_s: [2.0, 0.0, 0.0]   # [m/s; world] from the west
  turbulence:                   # Dryden, MIL-F-8785C low altitude
    enabled: true
    altitude_m: 3.0
    wind_speed_6m_m_s: 2.0

model_mismatch:                 # the controllers and the observer believe a vehicle 5 % lighter
  mass_factor: 0.95             #   and 5 % less inert than the plant is
  inertia_factor: [0.95, 0.95, 0.95]
