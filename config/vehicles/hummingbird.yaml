# AscTec Hummingbird as RotorS models it (rotors_description/urdf/hummingbird.xacro, its values
# from Wang et al., "Novel dynamic inversion architecture design for quadrocopter control").
# A vehicle preset (docs/vehicles.md). RotorPy's hummingbird_params.py is a lighter variant
# (0.5 kg, inertia 3.65e-3, 3.68e-3, 7.03e-3, 12.5 N rotors).
name: hummingbird
vehicle:
  mass_kg: 0.716                        # 0.68 body + 4 x 0.009 rotors (RotorS)
  gravity_m_s2: 9.81
  inertia_kg_m2: [0.007, 0.007, 0.012]  # RotorS body_inertia
rotors:
  layout: '+'                           # RotorS: front CW, left CCW, back CW, right CCW, the
                                        #   spins of the + layout's PX4 numbering here
  arm_length_m: 0.17                    # RotorS arm_length
  drag_torque_m: 0.016                  # RotorS moment_constant
  max_thrust_n: 6.003                   # motor_constant 8.54858e-6 x (838 rad/s)^2: thrust
                                        #   to weight 3.4
  motor_time_constant_s: 0.025          # RotorS time_constant_down (up: 0.0125; one lag here,
                                        #   the slower)
wind:
  drag_n_s_m: [0.146, 0.146, 0.0]       # RotorS rotor_drag_coefficient 8.06428e-5 times the
                                        #   summed rotor speed at hover (4 x 453 rad/s); none along z
sensors:                                # RotorS's ADIS16448 IMU, motion capture position
  position:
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
    k11: [1.315, 1.315, 1.315]
    k12: [3.315, 3.315, 3.315]
    k21: [19.0, 19.0, 5.843]
    k22: [21.0, 21.0, 7.843]
  auxiliary:
    position_gain: [2.315, 2.315, 2.315]
    attitude_gain: [20.0, 20.0, 6.843]
  nussbaum: {gamma_xi: 0.722, gamma_zeta: 0.722}
