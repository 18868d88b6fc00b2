# Each controller under each real-world condition, one run each (the scenario's seed):
# realistic_unallocated.yaml (sensor noise, Dryden turbulence, drag, model mismatch, rotors with
# limits and lag, the paper's faults on the rotors: the finding that nothing flies),
# realistic.yaml (the same conditions with the control allocation, the achieved wrench, the
# blended start and survivable rotor faults) and rotor_failure.yaml (one rotor of quav1 fails at
# 10 s), under the Nussbaum, saturation-aware Nussbaum, PID and AFO controllers. The report's
# conditions section is the table of docs/scenarios.md: outcome, detection delays, false alarms,
# the fleet's position error RMS over 5-10 s (before the first fault, at 10 s in each) and the
# largest position error of the run.
name: conditions
description: each controller under each real-world condition
base: ../realistic_unallocated.yaml
runs: 1
seed: 0
windows: [[5.0, 10.0], [0.0, 60.0]]
report: [conditions]
grid:
  fleet:
    base: [../realistic_unallocated.yaml, ../realistic.yaml, ../rotor_failure.yaml]
  controller.type: [nussbaum, nussbaum_sat, pid, afo]
