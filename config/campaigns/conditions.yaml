# Each controller under each real-world condition: realistic.yaml (sensor noise, Dryden
# turbulence, drag, model mismatch, the rotor model with rotor faults) and rotor_failure.yaml
# (one rotor of quav1 fails at 10 s), one run each (the scenario's seed) under the Nussbaum,
# PID and AFO controllers. The report's conditions section is the table of docs/scenarios.md:
# outcome, detection delays, false alarms, the fleet's position error RMS over 5-10 s (before
# the first fault, at 10 s in both) and the largest position error of the run.
name: conditions
description: each controller under each real-world condition
base: ../realistic.yaml
runs: 1
seed: 0
windows: [[5.0, 10.0], [0.0, 60.0]]
report: [conditions]
grid:
  fleet:
    base: [../realistic.yaml, ../rotor_failure.yaml]
  controller.type: [nussbaum, pid, afo]
