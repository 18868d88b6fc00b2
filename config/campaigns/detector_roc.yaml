# The detector's trade-off under sensor noise: 100 noise seeds with a random fault each, every
# one flown at 9 detector floors from 0.02 to 0.5 (the same seed and fault at every floor), so
# that missed detections against false alarms per agent-hour trace the ROC curve of the floor.
# Sensors: realistic.yaml's (motion capture, an accelerometer-grade velocity estimate, ADIS16448
# gyros), with its e1'' low-pass and the alarm armed after 1 s; calm air, exact model.
name: detector_roc
description: the detector floor under sensor noise (Nussbaum controller)
base: ../paper.yaml
runs: 100
seed: 314
set:
  timing.duration_s: 30.0
  sensors:
    position: {white_std: [0.001, 0.001, 0.001]}
    velocity: {white_std: [0.002, 0.002, 0.002], bias_walk: [0.004, 0.004, 0.004]}
    attitude: {white_std: [0.0005, 0.0005, 0.001]}
    body_rate: {noise_density: [3.39e-4, 3.39e-4, 3.39e-4], bias: [0.002, -0.001, 0.0015],
                bias_walk: [3.88e-5, 3.88e-5, 3.88e-5]}
  controller.e1_ddot_cutoff_hz: 20.0
  detector.arm_after_s: 1.0
  faults: [{agent: quav1, time_s: 10.0, factors: [0.5, 0.5, 0.5, 0.5]}]
sample:
  seed: {integers: [0, 1000000000]}                # the sensor noise of the run
  faults.0.agent: {choice: [quav1, quav2, quav3, quav4]}
  faults.0.time_s: {uniform: [5.0, 25.0]}
  faults.0.factors: {uniform: [0.2, 0.9], size: 4}
grid:
  detector.floor: {geomspace: [0.02, 0.5, 9]}
