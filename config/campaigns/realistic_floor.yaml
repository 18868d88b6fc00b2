# The detector floor of realistic.yaml (the achieved wrench, the saturation-aware Nussbaum
# controller): 100 fault-free runs of 60 s, as long as the benchmark's (seeds 3000-3099, 6.7
# agent-hours) give m_r = max over t and agents of |r| - chi(t) each; the floor is 1.1 x their
# largest (fraction 1.0), rounded up to 4 digits: stricter than detector_floor.yaml's
# 0.95-quantile of 20 runs, which allows about one false alarm per agent-hour. The same seeds
# with realistic.yaml's rotor faults give the trade-off of false alarms against detection
# delays over floors.
# scripts/calibrate_detector.py config/campaigns/realistic_floor.yaml --write
# config/realistic.yaml puts the floor into the scenario.
name: realistic_floor
description: the detector floor of realistic.yaml from fault-free runs (nussbaum_sat)
base: ../realistic.yaml
runs: 100
seed: 0
set:
  timing.duration_s: 60.0
sample:
  seed: {index: 3000}
report: [floor]
calibration: {fraction: 1.0, margin: 1.1}
grid:
  rotor_faults:
    - []
    - - {agent: quav1, rotor: 2, kind: loss, factor: 0.6, time_s: 10.0}
      - {agent: quav2, rotor: 1, kind: loss, factor: 0.5, time_s: 30.0}
      - {agent: quav3, rotor: 3, kind: loss, factor: 0.7, profile: ramp, time_s: 40.0, end_s: 42.0}
