# The draws of rotor_failures.yaml (the same seed and samples: one failed rotor on a random
# agent at a random time after 5 s, realistic.yaml's noise, wind and 20 ms motors) with the
# three-rotor position loop scheduled on the spin: 1.2 rad/s at no spin to 4 rad/s at the
# relaxed hover's spin rate, the wanted primary axis up to 0.5 rad from the vertical, the
# opposite rotor at rho = 0.3 of its neighbours (rotor_loss defaults: 1.2 rad/s throughout,
# 0.25 rad, 0.2), starting from the wind the nominal flight estimated (the default
# disturbance_time_constant_s). It takes back the drift of the tip before the spin builds
# within 2 s. Every controller that flies realistic.yaml (the paper's law diverges at the
# start); rotor_failures_fast_heldout.yaml: nussbaum_sat on draws these gains were not tuned
# on. docs/vehicles.md, flying on three rotors.
name: rotor_failures_fast
description: one failed rotor per run, the three-rotor position loop scheduled on the spin
base: ../realistic.yaml
runs: 100
seed: 2027
windows: [[0.0, 5.0], [5.0, 60.0]]
set:
  timing.duration_s: 60.0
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
grid:
  controller.type: [nussbaum_sat, pid, afo]
