# The detector floor of realistic_unallocated.yaml (and realistic.yaml): 20 fault-free runs of 20 s (seeds 1000-1019, PID: the
# Nussbaum controller does not fly this scenario) give m_r = max over t and agents of
# |r| - chi(t) each; the floor is 1.1 x their 0.95-quantile (the 19th smallest), rounded up to
# 4 digits. The same seeds with the scenario's rotor faults (QUAV1's at 10 s fall within the
# runs) give the trade-off: false alarms and detection delays at 0.3 to 3.4 times the floor.
# scripts/calibrate_detector.py runs this file and, with --write, puts the floor into a
# scenario file (config/realistic.yaml's floor comes from it).
name: detector_floor
description: the detector floor of realistic_unallocated.yaml from fault-free runs (PID)
base: ../realistic_unallocated.yaml
runs: 20
seed: 0
set:
  timing.duration_s: 20.0
  controller.type: pid
sample:
  seed: {index: 1000}
report: [floor]
calibration: {fraction: 0.95, margin: 1.1}
grid:
  rotor_faults:
    - []
    - - {agent: quav1, rotor: 1, kind: loss, factor: 0.4, time_s: 10.0}
      - {agent: quav1, rotor: 2, kind: loss, factor: 0.6, time_s: 10.0}
      - {agent: quav1, rotor: 3, kind: loss, factor: 0.5, time_s: 10.0}
      - {agent: quav1, rotor: 4, kind: loss, factor: 0.3, time_s: 10.0}
      - {agent: quav2, rotor: 1, kind: loss, factor: 0.4, time_s: 30.0}
      - {agent: quav2, rotor: 2, kind: loss, factor: 0.3, time_s: 30.0}
      - {agent: quav2, rotor: 3, kind: loss, factor: 0.6, time_s: 30.0}
      - {agent: quav2, rotor: 4, kind: loss, factor: 0.5, time_s: 30.0}
      - {agent: quav3, rotor: 1, kind: loss, factor: 0.4, time_s: 40.0}
      - {agent: quav3, rotor: 2, kind: loss, factor: 0.5, time_s: 40.0}
      - {agent: quav3, rotor: 3, kind: loss, factor: 0.3, time_s: 40.0}
      - {agent: quav3, rotor: 4, kind: loss, factor: 0.6, time_s: 40.0}
