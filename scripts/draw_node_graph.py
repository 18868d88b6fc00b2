#!/usr/bin/env python3
"""Draw the node graph of a scenario's distributed system to a PNG (docs/node_graph.png).

    draw_node_graph.py [--config config/paper.yaml] [--out docs/node_graph.png]

Nodes and topics come from quav_msgs_py.names and the scenario's graph, so the picture is
what the launcher starts.
"""

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', default=os.path.join(ROOT, 'config', 'paper.yaml'))
    parser.add_argument('--out', default=os.path.join(ROOT, 'docs', 'node_graph.png'))
    args = parser.parse_args(argv)

    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    from quav_msgs_py import names
    from quav_core.config import load_scenario
    from quav_core.graph import CommunicationGraph

    sc = load_scenario(args.config)
    graph = CommunicationGraph(np.asarray(sc.graph.adjacency, dtype=float))
    n = sc.n_agents
    angles = np.pi / 2 - 2 * np.pi * np.arange(n) / n + np.pi / 4
    ctrl_xy = 2.6 * np.column_stack((np.cos(angles), np.sin(angles)))
    det_xy = 4.6 * np.column_stack((np.cos(angles), np.sin(angles)))
    sim_xy = np.zeros(2)

    fig, ax = plt.subplots(figsize=(10, 10))
    ax.set_aspect('equal')
    ax.axis('off')

    def box(xy, text, colour):
        ax.text(*xy, text, ha='center', va='center', fontsize=9, zorder=3,
                bbox=dict(boxstyle='round,pad=0.4', fc=colour, ec='black'))

    def arrow(a, b, colour, label=None, rad=0.0, shrink=12):
        ax.annotate('', xy=b, xytext=a, zorder=2, arrowprops=dict(
            arrowstyle='-|>', color=colour, lw=1.4, shrinkA=shrink, shrinkB=shrink,
            connectionstyle=f'arc3,rad={rad}'))
        if label:
            mid = (np.asarray(a) + np.asarray(b)) / 2
            ax.text(*mid, label, fontsize=7, color=colour, ha='center', va='center',
                    bbox=dict(fc='white', ec='none', alpha=0.8, pad=0.5), zorder=2.5)

    box(sim_xy, f'/{names.SIMULATOR_NODE}\nplant, faults, lockstep\n'
        f'{names.CLOCK}  {names.RUN_STATUS}', '#ffe9a8')
    for i, agent in enumerate(sc.agent_names):
        box(ctrl_xy[i], names.node_fqn(agent, names.CONTROLLER_NODE), '#cfe8ff')
        box(det_xy[i], names.node_fqn(agent, names.DETECTOR_NODE), '#d8f5d0')
        arrow(sim_xy, ctrl_xy[i], '#1f77b4', names.STATE, rad=0.12)
        arrow(ctrl_xy[i], sim_xy, '#d62728', names.COMMAND, rad=0.12)
        arrow(sim_xy, det_xy[i], '#1f77b4', None, rad=-0.3)
        arrow(ctrl_xy[i], det_xy[i], '#d62728', names.COMMAND, rad=0.0)
        out = det_xy[i] * 1.3
        arrow(det_xy[i], out, '#555555', None, shrink=14)
        ax.text(*(det_xy[i] * 1.38), f'{names.FAULT_ALARM}\n{names.DIAGNOSTICS}', fontsize=8,
                ha='center', va='center', color='#555555')
        for j in graph.neighbours(i):
            arrow(ctrl_xy[i], ctrl_xy[j], '#9467bd', None, rad=0.18)
    ax.text(0, -7.0, f'purple: /<agent>/{names.FORMATION_ERROR} to graph neighbours '
            f'(one step late by default);  blue: /<agent>/{names.STATE};  red: /<agent>/'
            f'{names.COMMAND};\ntelemetry not drawn: {names.RESIDUAL}, {names.CONTROLLER_STATE}, '
            f'{names.REFERENCE}, {names.FAULT_TRUTH}', ha='center', fontsize=8)
    ax.set_xlim(-7.2, 7.2)
    ax.set_ylim(-7.2, 7.2)
    ax.set_title(f'quav-ftc node graph: {sc.name} scenario, {n} agents', fontsize=12)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=90, bbox_inches='tight')
    print(args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
