# 1,000 runs of the paper scenario (60 s, Nussbaum controller), each with one random loss of
# effectiveness: a random agent, a random onset, random factors on thrust and the three torques.
# Run: scripts/run_campaign.py config/campaigns/paper_faults.yaml (quav_sim.study.campaign: format).
name: paper_faults
description: random loss-of-effectiveness faults under the Nussbaum controller
base: ../paper.yaml
runs: 1000
seed: 20250808
set:
  # One fault per run (the paper has three); its fields are drawn below.
  faults: [{agent: quav1, time_s: 10.0, factors: [0.5, 0.5, 0.5, 0.5]}]
sample:
  faults.0.agent: {choice: [quav1, quav2, quav3, quav4]}
  faults.0.time_s: {uniform: [5.0, 55.0]}          # [s] onset
  faults.0.factors: {uniform: [0.2, 0.9], size: 4} # [k1 thrust, k2 k3 k4 torques], the paper's 0.3-0.6 inside
