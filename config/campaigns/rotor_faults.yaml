# The fair realistic benchmark (issue 25): config/realistic.yaml (the 1.4 kg vehicle with
# sensor noise, wind and turbulence, a 5 % model error, 9 N rotors with a 20 ms lag, the
# priority allocation and the achieved wrench) with, instead of its three faults, one random
# rotor loss per run: a random agent, rotor (1-4, PX4 order), effectiveness factor in
# [0.5, 0.9] and onset in [5, 15] s, as a step or as a ramp that reaches the full loss at 17 s.
# Every draw is survivable: one rotor of this vehicle at 0.48 or more still hovers with yaw held
# and a quarter of its roll/pitch authority left (quav_core.attainable). Each draw runs under
# every controller, each profile. The survival section gives, per controller, the share of runs
# that fly to the end with the faulty agent within 0.2 m of its reference from 3 s after the
# fault on (with its Clopper-Pearson interval), the detection delays, the false alarms per
# fault-free agent-hour and the post-fault position error. Runs of 60 s: the 1,000 runs of a
# controller fly about 50 fault-free agent-hours.
name: rotor_faults
description: one random survivable rotor loss per run, every controller on the same draws
base: ../realistic.yaml
runs: 500
seed: 2025
windows: [[0.0, 5.0], [5.0, 60.0]]
report: [survival]
set:
  timing.duration_s: 60.0
  rotor_faults: [{agent: quav1, rotor: 1, kind: loss, factor: 0.7, time_s: 10.0}]
sample:
  seed: {integers: [0, 1000000]}
  rotor_faults.0.agent: {choice: [quav1, quav2, quav3, quav4]}
  rotor_faults.0.rotor: {integers: [1, 5]}
  rotor_faults.0.factor: {uniform: [0.5, 0.9]}
  rotor_faults.0.time_s: {uniform: [5.0, 15.0]}
grid:
  profile:
    rotor_faults.0.profile: [step, ramp]
    rotor_faults.0.end_s: [null, 17.0]
  controller.type: [nussbaum_sat, nussbaum, pid, afo]
