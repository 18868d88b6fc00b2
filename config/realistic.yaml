# The paper scenario on real actuators (issue 25): the paper's formation, graph and fault agents
# and times, flown by a vehicle whose rotors have limits and lag, in measured states, wind and
# turbulence, with a 5 % model error. What makes it fly (each off in config/paper.yaml):
# - the vehicle preset config/vehicles/quav_1p4kg.yaml (the paper's 1.4 kg vehicle, 9 N rotors,
#   20 ms motor lag, its drag and sensors) fills the vehicle, rotor, drag and sensor keys;
# - a priority control allocation (PX4's sequential desaturation) between the controllers and
#   the rotors: thrust and roll/pitch before yaw;
# - the saturation-aware Nussbaum controller (nussbaum_sat: the paper's law with the auxiliary
#   systems of Chen, Ge and Ren 2011), fed the wrench the rotors achieve, with a leakage on its
#   Nussbaum variables and integral action in its position loop (the mean wind);
# - a reference that starts at each agent's initial state and blends into the formation over
#   2 s (the paper's start asks 60 times the yaw torque these rotors have);
# - the detector fed the achieved wrench, so that saturation is no fault: armed from step 0;
# - rotor faults the vehicle can survive (quav_core.attainable: hover with yaw held and a
#   quarter of the healthy roll/pitch authority left).
# config/realistic_unallocated.yaml is the same conditions without the first five: nothing
# flies there. Units: SI (REP 103). World frame ENU, z up; body frame FLU; Euler angles ZYX.
name: realistic

timing:
  duration_s: 60.0              # [s] Figures 5-11 span 60 s
  control_period_s: 0.001       # [s] 1 kHz control, as the paper's gains need
  plant_step_s: 0.001           # [s] RK4 step, zero-order hold on thrust and torque
  neighbour_delay_steps: auto   # [steps] auto = 0 in-process, 1 distributed

vehicle:
  preset: quav_1p4kg            # config/vehicles/quav_1p4kg.yaml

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
  # The paper's backstepping gains (scripts/tune_gains.py derives a vehicle's own).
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
    leakage: 0.05               # [1/s] sigma-modification: xi and zeta pulled back to their
                                #   starts, against their drift in turbulence (0: the paper)
  auxiliary:                    # nussbaum_sat: e_d' = -K e_d + du (Chen, Ge, Ren 2011)
    position_gain: [2.0, 2.0, 2.0]      # [1/s] velocity loop
    attitude_gain: [20.0, 20.0, 20.0]   # [1/s] body-rate loop
  integral:                     # integral action where the Nussbaum gains act
    velocity_gain: [1.0, 1.0, 1.0]      # [1/s^2] on e2, against the mean wind: poles
                                        #   -0.67 +- 1.34j, -0.36 with k11, k12
    rate_gain: [30.0, 30.0, 30.0]       # [1/s^2] on e4, against a weak rotor's torque:
                                        #   poles -12, -10.7, -2.35 with k21, k22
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
  p: 0.01                       # P = p I6
  floor: 0.07575                # epsilon [mixed m/s, rad/s]
  # floor calibrated by scripts/calibrate_detector.py on 2026-12-22: 1.1 x the 1-quantile of max(|r| - chi) over 100 fault-free runs of 60 s, seeds 3000-3099, controller nussbaum_sat (config/campaigns/realistic_floor.yaml)
  wrench: achieved              # the observer sees what the rotors make of the command
  arm_after_s: 0.0              # armed from step 0: saturation is no fault any more
  initial_estimate_error: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

# The paper's fault agents and times, each on one rotor, every one survivable (hover with yaw
# held and 25 % of the roll/pitch authority left needs a factor of at least 0.48 on one rotor
# of this vehicle: quav_core.attainable.survivability).
faults: []
rotor_faults:
  - {agent: quav1, rotor: 2, kind: loss, factor: 0.6, time_s: 10.0}
  - {agent: quav2, rotor: 1, kind: loss, factor: 0.5, time_s: 30.0}
  - {agent: quav3, rotor: 3, kind: loss, factor: 0.7, profile: ramp, time_s: 40.0, end_s: 42.0}

rotors:
  enabled: true                 # geometry, limits and lag: the vehicle preset's

allocation:
  enabled: true
  airmode: false                # PX4 MC_AIRMODE 0

guard:
  max_tilt_rad: 1.4
  max_speed_m_s: 50.0
  max_position_error_m: 50.0
  max_body_rate_rad_s: 100.0
  max_thrust_n: 1000.0
  max_torque_nm: 100.0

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
