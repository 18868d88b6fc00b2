# A formation that goes on without a lost agent. On the 1.4 kg vehicle of config/realistic.yaml
# (sensor noise, wind and turbulence, a 5 % model error, 9 N rotors with a 20 ms lag, the
# priority allocation), rotor 1 of quav1 fails completely at 10 s; the diagnosis isolates it
# and quav1 flies on three rotors, holding where it was (rotor_loss, as in rotor_failures.yaml).
# Two cases per condition, controller and noise seed: quav1 lost that way (it leaves its
# neighbours' consensus: rotor_loss.leave_consensus, the default) and the same run without the
# failure. The conditions: realistic.yaml's, and rotor_failure.yaml's (the paper scenario with
# ideal rotors, no noise: its two seeds give the same run). The formation shape error
# (formation.shape_rms_m, over the edges whose agents are both in the formation) from 12 s on,
# 2 s after the failure: after a loss the others' shape error should stay within twice the
# fault-free run's (docs/scenarios.md, an agent lost).
name: agent_loss
description: the others' formation after an agent is lost, against the same run without it
base: ../realistic.yaml
runs: 4
seed: 2028
windows: [[5.0, 10.0], [12.0, 60.0]]
shape_after_s: 12.0
report: [agent_loss]
set:
  timing.duration_s: 60.0
  vehicle.rotational_drag_nm_s_rad: [0.0, 0.0, 0.0135]
  detector.diagnosis.enabled: true
  detector.diagnosis.confirm_s: 0.005
  allocation.use_diagnosis: true
  rotor_loss.enabled: true
sample:
  seed: {integers: [0, 1000000]}
grid:
  fleet:
    base: [../realistic.yaml, ../rotor_failure.yaml]
  controller.type: [nussbaum_sat, pid, afo]
  rotor_faults: [[{agent: quav1, rotor: 1, kind: failed, time_s: 10.0}], []]
