# rotor_failures_fast.yaml's gains and hand-over flown by nussbaum_sat on 100 other draws
# (seed 2028): draws the three-rotor gains were not tuned on (those of seed 2027 were).
# docs/vehicles.md, flying on three rotors.
name: rotor_failures_fast_heldout
description: rotor_failures_fast on draws its gains were not tuned on
base: ../realistic.yaml
runs: 100
seed: 2028
windows: [[0.0, 5.0], [5.0, 60.0]]
set:
  timing.duration_s: 60.0
  controller.type: nussbaum_sat
  vehicle.rotational_drag_nm_s_rad: [0.0, 0.0, 0.0135]
  detector.diagnosis.enabled: true
  detector.diagnosis.confirm_s: 0.005
  allocation.use_diagnosis: true
  rotor_loss.enabled: true
  rotor_loss.position_freq_rad_s: 4.0
  rotor_loss.position_freq_at_rest_rad_s: 1.2
  rotor_loss.max_tilt_rad: 0.5
  rotor_loss.rho: 0.3
  rotor_faults: [{agent: quav1, rotor: 1, kind: failed, time_s: 10.0}]
sample:
  seed: {integers: [0, 1000000]}
  rotor_faults.0.agent: {choice: [quav1, quav2, quav3, quav4]}
  rotor_faults.0.rotor: {integers: [1, 5]}
  rotor_faults.0.time_s: {uniform: [5.0, 55.0]}
