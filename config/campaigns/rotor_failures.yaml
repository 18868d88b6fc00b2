# A failed rotor on the 1.4 kg vehicle of config/realistic.yaml (sensor noise, wind and
# turbulence, a 5 % model error, 9 N rotors with a 20 ms lag, the priority allocation): instead
# of its three faults, one rotor of a random agent fails completely (thrust 0) at a random time
# after 5 s. The detector diagnoses which rotor (detector.diagnosis), the controller allocates
# for it (allocation.use_diagnosis) and, the rotor diagnosed below 0.2 of its thrust, the agent
# gives up yaw and holds where it was on three rotors (rotor_loss; the body's yaw damping
# 0.0135 N m s/rad, docs/vehicles.md). Per run and agent the table says which rotor was isolated
# and when, when the agent switched to three rotors (three_rotors_s) and its largest horizontal
# and vertical distance from its hold point from 2 s after the failure to the end
# (hold_horizontal_max_m, hold_vertical_max_m); the report gives the isolation accuracy, the
# time to isolate and the share of agents held within 0.5 m and 0.3 m, with their
# Clopper-Pearson intervals, per controller.
name: rotor_failures
description: one failed rotor per run on a random agent, flown on three rotors
base: ../realistic.yaml
runs: 100                       # 300 flown runs (nussbaum diverges at the start): the right
                                #   rotor in all would put the 95 % interval above 98.8 %
seed: 2027
windows: [[0.0, 5.0], [5.0, 60.0]]
set:
  timing.duration_s: 60.0
  vehicle.rotational_drag_nm_s_rad: [0.0, 0.0, 0.0135]
  detector.diagnosis.enabled: true
  detector.diagnosis.confirm_s: 0.005   # a failed rotor stands out at once: isolate in 5 ms
  allocation.use_diagnosis: true
  rotor_loss.enabled: true
  rotor_faults: [{agent: quav1, rotor: 1, kind: failed, time_s: 10.0}]
sample:
  seed: {integers: [0, 1000000]}
  rotor_faults.0.agent: {choice: [quav1, quav2, quav3, quav4]}
  rotor_faults.0.rotor: {integers: [1, 5]}
  rotor_faults.0.time_s: {uniform: [5.0, 55.0]}
grid:
  controller.type: [nussbaum_sat, nussbaum, pid, afo]
