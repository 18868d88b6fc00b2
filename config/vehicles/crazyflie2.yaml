# Bitcraze Crazyflie 2.x with a motion-capture marker deck. A vehicle preset (docs/vehicles.md).
# Sources: Foerster, "System Identification of the Crazyflie 2.0 Nano Quadrocopter", ETH Zurich
# 2015 (inertia, thrust-to-torque ratio); the parameter sets RotorPy
# (rotorpy/vehicles/crazyflie_params.py) and Crazyswarm2 (crazyflie_sim backend np.py) ship.
name: crazyflie2
vehicle:
  mass_kg: 0.034                        # Crazyswarm2 (RotorPy: 0.030, Foerster: 0.027 bare)
  gravity_m_s2: 9.81
  inertia_kg_m2: [1.657171e-5, 1.6655602e-5, 2.9261652e-5]   # Foerster 2015 (Crazyswarm2
                                        #   the same; RotorPy: 1.43e-5, 1.43e-5, 2.89e-5)
rotors:
  layout: x
  arm_length_m: 0.046                   # centre to motor (Crazyswarm2; RotorPy 0.043)
  drag_torque_m: 0.006                  # thrust to torque 0.006 m (Crazyswarm2; Foerster
                                        #   0.005964552; RotorPy k_m / k_eta = 0.034)
  max_thrust_n: 0.1422                  # per rotor: 14.5 g at 2500 rad/s (RotorPy's k_eta
                                        #   2.3e-8 N/(rad/s)^2): thrust to weight 1.7
  motor_time_constant_s: 0.072          # RotorPy tau_m
wind:
  # Foerster's rotor drag K_aero (-9.1785e-7, -9.1785e-7, -10.311e-7) kg/rad times the summed
  # rotor speed at hover (4 x 1904 rad/s): a linear drag [N s/m].
  drag_n_s_m: [0.0070, 0.0070, 0.0079]
sensors:                                # motion capture position, onboard estimator velocity,
  position:                             #   BMI088 gyro (0.014 deg/s/sqrt(Hz) data sheet)
    white_std: [0.001, 0.001, 0.001]
  velocity:
    white_std: [0.003, 0.003, 0.003]
    bias_walk: [0.004, 0.004, 0.004]
  attitude:
    white_std: [0.001, 0.001, 0.002]
  body_rate:
    noise_density: [2.44e-4, 2.44e-4, 2.44e-4]
    bias: [0.002, -0.001, 0.0015]
    bias_walk: [3.88e-5, 3.88e-5, 3.88e-5]
controller:                             # scripts/tune_gains.py (pole placement against the rotors)
  gains:
    k11: [0.389, 0.389, 0.389]
    k12: [2.389, 2.389, 2.389]
    k21: [5.944, 5.944, 5.944]
    k22: [7.944, 7.944, 7.944]
  auxiliary:
    position_gain: [1.389, 1.389, 1.389]
    attitude_gain: [6.944, 6.944, 6.944]
  nussbaum: {gamma_xi: 0.087, gamma_zeta: 0.087}
