# How the consensus coupling, the neighbour delay, loss and a link cut shape the formation: the
# paper scenario (its Nussbaum controller, its faults, its seed) with 4 agents and on a ring of
# 16, 30 s each, with the network model on, at every combination of
#   the coupling omega2 = omega4 (the paper: 0.001), the delay on every edge [control steps],
#   independent loss per link, the missing-data policy, and the quav1-quav2 link cut both ways
#   over 15-20 s or not:
# 2 x 2 x 3 x 2 x 5 x 5 = 600 runs. The report's network section gives the delay margin at each
# coupling and the coupling from which the shape error (RMS over the edges after 10 s) differs
# from the paper coupling's by more than 10 %, with heat maps (docs/campaigns.md).
name: network_study
description: coupling x delay x loss x policy x cut, 4 and 16 agents
base: ../paper.yaml
runs: 1
seed: 0
set:
  timing.duration_s: 30.0
  network.enabled: true
windows: [[0.0, 30.0], [10.0, 30.0]]
report: [network]
grid:
  fleet:
    base: [../paper.yaml, ../paper_ring16.yaml]
  network.missing_data: [hold, drop]
  network.loss:
    - {model: none}
    - {model: independent, probability: 0.1}
    - {model: independent, probability: 0.5}
  network.cuts:
    - []
    - [{agents: [quav1, quav2], start_s: 15.0, end_s: 20.0, direction: both}]
  coupling:
    controller.formation.omega2: [0.001, 0.01, 0.1, 0.5, 1.0]
    controller.formation.omega4: [0.001, 0.01, 0.1, 0.5, 1.0]
  timing.neighbour_delay_steps: [0, 1, 5, 20, 50]
