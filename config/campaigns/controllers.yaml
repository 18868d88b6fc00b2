# The statistical version of Figure 11: the faults of paper_faults.yaml (same seed, same draws
# for the same sample index) under the Nussbaum, PID and AFO controllers, sample by sample.
name: controllers
description: the same random faults under the Nussbaum, PID and AFO controllers
base: ../paper.yaml
runs: 300
seed: 20250808
set:
  faults: [{agent: quav1, time_s: 10.0, factors: [0.5, 0.5, 0.5, 0.5]}]
sample:
  faults.0.agent: {choice: [quav1, quav2, quav3, quav4]}
  faults.0.time_s: {uniform: [5.0, 55.0]}
  faults.0.factors: {uniform: [0.2, 0.9], size: 4}
grid:
  controller.type: [nussbaum, pid, afo]
