# Which rotor failed, enough times for the interval: the isolation of config/campaigns/
# rotor_failures.yaml (realistic.yaml's noise, wind and 20 ms motors, one rotor of a random
# agent failed completely) without the 60 s of flight after it. The failure comes at a random
# time in 5-10 s and the run ends 1 s after the latest (the isolation takes 20 ms; the flight on
# three rotors that follows is rotor_failures.yaml's subject), so 400 draws cost what 70 of
# rotor_failures.yaml's do. One controller, nussbaum_sat (the isolation is the detector's own
# copy in the controller role; rotor_failures.yaml shows the three controllers alike). The
# report's "isolated right" with its Clopper-Pearson interval, the time to isolate p50 / p99 /
# max: the target is the right rotor within 100 ms in at least 99 % of runs.
name: rotor_isolation
description: the right rotor isolated, 400 failed rotors on a random agent
base: ../realistic.yaml
runs: 400
seed: 2029
windows: [[0.0, 5.0], [5.0, 11.0]]
set:
  timing.duration_s: 11.0
  controller.type: nussbaum_sat
  vehicle.rotational_drag_nm_s_rad: [0.0, 0.0, 0.0135]
  detector.diagnosis.enabled: true
  detector.diagnosis.confirm_s: 0.005
  allocation.use_diagnosis: true
  rotor_loss.enabled: true
  rotor_faults: [{agent: quav1, rotor: 1, kind: failed, time_s: 10.0}]
sample:
  seed: {integers: [0, 1000000]}
  rotor_faults.0.agent: {choice: [quav1, quav2, quav3, quav4]}
  rotor_faults.0.rotor: {integers: [1, 5]}
  rotor_faults.0.time_s: {uniform: [5.0, 10.0]}
