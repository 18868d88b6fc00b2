# The paper's 1.4 kg quadrotor (Yan, Fan, Tang, He 2025, Table 1) with the rotors, drag and
# sensors the project's realistic scenario gives it. A vehicle preset: a scenario names it with
# `vehicle: {preset: quav_1p4kg}` and the preset fills every key the scenario does not give
# (docs/vehicles.md). Units SI (REP 103); body frame FLU.
name: quav_1p4kg
vehicle:
  mass_kg: 1.4                          # paper Table 1
  gravity_m_s2: 9.8                     # paper Table 1
  inertia_kg_m2: [0.0211, 0.0219, 0.0366]   # paper Table 1, diag(Jx, Jy, Jz)
rotors:
  layout: x                             # PX4 quad X (the paper gives no layout)
  arm_length_m: 0.225                   # a 450 mm frame (F450 class, 0.45 m motor to motor)
  drag_torque_m: 0.016                  # rotor drag torque per newton of thrust: RotorS's
                                        #   moment_constant for 10-inch class props
  max_thrust_n: 9.0                     # per rotor: thrust to weight 2.6, a typical 450 frame
  motor_time_constant_s: 0.02           # first-order motor lag of a 2212-class motor
wind:
  drag_n_s_m: [0.35, 0.35, 0.5]         # linear body drag [N s/m] (rotor drag at hover speed)
sensors:                                # motion capture position, an estimator velocity,
  position:                             #   ADIS16448 gyro (RotorS, Flightmare)
    white_std: [0.001, 0.001, 0.001]
  velocity:
    white_std: [0.002, 0.002, 0.002]
    bias_walk: [0.004, 0.004, 0.004]
  attitude:
    white_std: [0.0005, 0.0005, 0.001]
  body_rate:
    noise_density: [3.39e-4, 3.39e-4, 3.39e-4]
    bias: [0.002, -0.001, 0.0015]
    bias_walk: [3.88e-5, 3.88e-5, 3.88e-5]
controller:                             # scripts/tune_gains.py (pole placement against the rotors)
  gains:
    k11: [1.314, 1.314, 1.314]
    k12: [3.314, 3.314, 3.314]
    k21: [21.743, 21.324, 4.476]
    k22: [23.743, 23.324, 6.476]
  auxiliary:
    position_gain: [2.314, 2.314, 2.314]
    attitude_gain: [22.743, 22.324, 5.476]
  nussbaum: {gamma_xi: 1.0, gamma_zeta: 1.0}
