# The fair realistic benchmark on the Crazyflie 2.x (config/crazyflie.yaml: the preset's
# vehicle, rotors and sensors in realistic.yaml's wind, turbulence and 5 % model error): one
# random rotor loss per run, a random agent, rotor (1-4, PX4 order), effectiveness factor in
# [0.7, 0.9] and onset in [5, 15] s, as a step or as a ramp that reaches the full loss at 17 s.
# Every draw is survivable: one rotor of this vehicle at 0.69 or more still hovers with yaw
# held and a quarter of its roll/pitch authority left (quav_core.attainable); the vehicle's
# thrust to weight of 1.7 leaves less room than the 1.4 kg vehicle's 2.6 (0.48 there). The
# saturation-aware Nussbaum controller and the PID baseline on the same draws; the survival
# section as rotor_faults.yaml's. 2,000 runs, 31 min here (docs/campaigns/rotor_faults_crazyflie).
name: rotor_faults_crazyflie
description: one random survivable rotor loss per run on the Crazyflie, nussbaum_sat and PID on the same draws
base: ../crazyflie.yaml
runs: 500
seed: 2025
windows: [[0.0, 5.0], [5.0, 60.0]]
report: [survival]
set:
  timing.duration_s: 60.0
  rotor_faults: [{agent: quav1, rotor: 1, kind: loss, factor: 0.8, time_s: 10.0}]
sample:
  seed: {integers: [0, 1000000]}
  rotor_faults.0.agent: {choice: [quav1, quav2, quav3, quav4]}
  rotor_faults.0.rotor: {integers: [1, 5]}
  rotor_faults.0.factor: {uniform: [0.7, 0.9]}
  rotor_faults.0.time_s: {uniform: [5.0, 15.0]}
grid:
  profile:
    rotor_faults.0.profile: [step, ramp]
    rotor_faults.0.end_s: [null, 17.0]
  controller.type: [nussbaum_sat, pid]
