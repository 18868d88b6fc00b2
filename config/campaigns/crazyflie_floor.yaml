# The detector floor of crazyflie.yaml (the Crazyflie 2.x preset's sensors, the achieved
# wrench, the saturation-aware Nussbaum controller), made as realistic_floor.yaml makes
# realistic.yaml's: 100 fault-free runs of 60 s (seeds 3000-3099, 6.7 agent-hours) give
# m_r = max over t and agents of |r| - chi(t) each; the floor is 1.1 x their largest, rounded
# up to 4 digits. The same seeds with crazyflie.yaml's rotor faults give the trade-off of
# false alarms against detection delays over floors.
# scripts/calibrate_detector.py config/campaigns/crazyflie_floor.yaml --write
# config/crazyflie.yaml puts the floor into the scenario.
name: crazyflie_floor
description: the detector floor of crazyflie.yaml from fault-free runs (nussbaum_sat)
base: ../crazyflie.yaml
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
    - - {agent: quav1, rotor: 2, kind: loss, factor: 0.8, time_s: 10.0}
      - {agent: quav2, rotor: 1, kind: loss, factor: 0.75, time_s: 30.0}
      - {agent: quav3, rotor: 3, kind: loss, factor: 0.85, profile: ramp, time_s: 40.0, end_s: 42.0}
