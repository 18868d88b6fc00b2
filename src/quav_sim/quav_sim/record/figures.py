"""The paper's Figures 5-11 from trace arrays (in-process trace or one rebuilt from a bag)."""

import os
import textwrap

import matplotlib
import matplotlib.ticker

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quav_core.rigid_body import wrap_angle  # noqa: E402
from quav_sim.run.timing_stats import missed_steps  # noqa: E402

COLOURS = ['tab:blue', 'tab:orange', 'tab:green', 'tab:red', 'tab:purple', 'tab:brown',
           'tab:pink', 'tab:gray', 'tab:olive', 'tab:cyan']


def _mark_faults(ax, onsets) -> None:
    for k, onset in enumerate(o for o in onsets if o is not None):
        ax.axvline(onset, color='0.4', ls=':', lw=1, label='fault onset' if k == 0 else None)


def _save(fig, out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=110, bbox_inches='tight')
    plt.close(fig)
    return path


def fig5_residuals(trace, agents, onsets, detected, out_dir) -> str:
    """Residual norm against threshold per agent, fault onset and detection marked."""
    n = len(agents)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.0 * n), sharex=True, squeeze=False)
    t = trace['t_s']
    for i, (ax, name) in enumerate(zip(axes[:, 0], agents)):
        ax.semilogy(t, np.maximum(trace['residual_norm'][:, i], 1e-12), lw=0.8,
                    color=COLOURS[i % 10], label='residual |r|')
        ax.semilogy(t, trace['threshold'][:, i], 'k--', lw=1, label='threshold χ + ε')
        if onsets[i] is not None:
            ax.axvline(onsets[i], color='0.4', ls=':', lw=1, label='fault onset')
        if detected[i] is not None:
            ax.axvline(detected[i], color='tab:red', lw=1, alpha=0.6,
                       label=f'detected {detected[i]:.3f} s')
        ax.set_ylabel(f'{name}\n[m/s, rad/s]')
        ax.set_ylim(1e-9, 5.0)
        ax.legend(loc='lower right', fontsize=7, ncol=4)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel('time [s]')
    fig.suptitle('Fig. 5: fault detection, observer residual against threshold')
    return _save(fig, out_dir, 'fig5_residuals.png')


def fig6_trajectories(trace, agents, out_dir) -> str:
    """3-D trajectories with their references."""
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection='3d')
    for i, name in enumerate(agents):
        p, r = trace['pos_w_m'][:, i], trace['pos_ref_w_m'][:, i]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=COLOURS[i % 10], lw=1.2, label=name)
        ax.plot(r[:, 0], r[:, 1], r[:, 2], color=COLOURS[i % 10], ls='--', lw=0.8,
                label=f'{name} reference')
        ax.scatter(*p[0], color=COLOURS[i % 10], marker='o', s=15)
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.legend(fontsize=7, ncol=2, loc='upper left')
    ax.set_title('Fig. 6: three-dimensional trajectories (world ENU), dashed: references')
    return _save(fig, out_dir, 'fig6_trajectories_3d.png')


def fig7_top_view(trace, agents, adjacency, out_dir, instants_s=(0.0, 12.0, 35.0, 50.0)) -> str:
    """Top view with the formation's shape (graph edges) at a few instants."""
    fig, ax = plt.subplots(figsize=(7, 7))
    t = trace['t_s']
    for i, name in enumerate(agents):
        p, r = trace['pos_w_m'][:, i], trace['pos_ref_w_m'][:, i]
        ax.plot(p[:, 0], p[:, 1], color=COLOURS[i % 10], lw=1, label=name)
        ax.plot(r[:, 0], r[:, 1], color=COLOURS[i % 10], ls='--', lw=0.6)
    adj = np.asarray(adjacency)
    styles = ['-', '--', '-.', ':']
    for k, instant in enumerate(s for s in instants_s if s <= t[-1]):
        idx = int(np.argmin(np.abs(t - instant)))
        pts = trace['pos_w_m'][idx]
        for e, (i, j) in enumerate(zip(*np.nonzero(np.triu(adj) > 0))):
            ax.plot(pts[[i, j], 0], pts[[i, j], 1], color='k', lw=1.0, alpha=0.8,
                    ls=styles[k % 4], label=f'shape at t = {t[idx]:.0f} s' if e == 0 else None)
        ax.scatter(pts[:, 0], pts[:, 1], c=[COLOURS[i % 10] for i in range(len(agents))],
                   s=30, zorder=3)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title('Fig. 7: top view; black: formation shape (graph edges) at four instants')
    return _save(fig, out_dir, 'fig7_top_view.png')


def _per_agent_axes(trace, agents, onsets, values, labels, unit, scale, title, out_dir, name):
    n = len(agents)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.0 * n), sharex=True, squeeze=False)
    t = trace['t_s']
    for i, (ax, agent) in enumerate(zip(axes[:, 0], agents)):
        for c in range(values.shape[2]):
            ax.plot(t, values[:, i, c] * scale, lw=0.8, label=labels[c])
        if onsets[i] is not None:
            ax.axvline(onsets[i], color='0.4', ls=':', lw=1, label='fault onset')
        ax.set_ylabel(f'{agent}\n[{unit}]')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=5, loc='upper right')
    axes[-1, 0].set_xlabel('time [s]')
    fig.suptitle(title)
    return _save(fig, out_dir, name)


def fig8_position_errors(trace, agents, onsets, out_dir) -> str:
    """Position errors e1 per agent [mm], from 1 s on (the start transient is 0.1 m)."""
    keep = trace['t_s'] >= 1.0
    sub = {k: v[keep] for k, v in trace.items()}
    err = sub['pos_w_m'] - sub['pos_ref_w_m']
    return _per_agent_axes(sub, agents, onsets, err, ['x', 'y', 'z'], 'mm', 1e3,
                           'Fig. 8: position tracking errors (from 1 s)', out_dir,
                           'fig8_position_errors.png')


def fig9_attitude_errors(trace, agents, onsets, out_dir) -> str:
    """Attitude errors e3 against the filtered reference [mrad], from 1 s on."""
    keep = trace['t_s'] >= 1.0
    sub = {k: v[keep] for k, v in trace.items()}
    err = wrap_angle(sub['euler_rad'] - sub['euler_ref_rad'])
    return _per_agent_axes(sub, agents, onsets, err, ['roll', 'pitch', 'yaw'], 'mrad', 1e3,
                           'Fig. 9: attitude tracking errors (from 1 s)', out_dir,
                           'fig9_attitude_errors.png')


def fig10_inputs(trace, agents, onsets, out_dir) -> str:
    """Thrust [N] and torques [N m] per agent."""
    n = len(agents)
    fig, axes = plt.subplots(n, 2, figsize=(11, 2.0 * n), sharex=True, squeeze=False)
    t = trace['t_s']
    for i, agent in enumerate(agents):
        ax = axes[i, 0]
        ax.plot(t, trace['thrust_n'][:, i], color=COLOURS[i % 10], lw=0.8, label='thrust T')
        _mark_faults(ax, [onsets[i]])
        ax.set_ylabel(f'{agent}\n[N]')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax = axes[i, 1]
        for c, lab in enumerate(['Mx', 'My', 'Mz']):
            ax.plot(t, trace['torque_b_nm'][:, i, c], lw=0.8, label=lab)
        _mark_faults(ax, [onsets[i]])
        ax.set_ylabel('[N m]')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4)
    axes[-1, 0].set_xlabel('time [s]')
    axes[-1, 1].set_xlabel('time [s]')
    fig.suptitle('Fig. 10: control inputs (commanded thrust and body torques)')
    return _save(fig, out_dir, 'fig10_inputs.png')


def fig11_comparison(curves: list[tuple[str, np.ndarray, np.ndarray]], onset_s, agent: str,
                     out_path: str) -> str:
    """Position error norm of one agent under several controllers [mm]."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    colours = {'nussbaum': 'tab:blue', 'pid': 'tab:green', 'afo': 'tab:red'}
    for label, t, err in curves:
        colour = colours.get(label.split()[0], None)
        for ax in axes:
            ax.plot(t, err * 1e3, lw=1, label=label, color=colour)
    for ax in axes:
        if onset_s is not None:
            ax.axvline(onset_s, color='0.4', ls=':', lw=1, label='fault onset')
        ax.grid(alpha=0.3)
        ax.set_ylabel(f'{agent} |e1| [mm]')
    axes[0].set_yscale('log')
    axes[0].legend(fontsize=8)
    axes[1].set_ylim(0, 60)
    axes[1].set_xlabel('time [s]')
    axes[0].set_title(f'Fig. 11: {agent} position error under each controller '
                      '(top: log scale; bottom: linear, 0-60 mm)')
    fig.savefig(out_path, dpi=110, bbox_inches='tight')
    plt.close(fig)
    return out_path


def paper_figures(trace, agents, onsets, detected, adjacency, out_dir) -> list[str]:
    """Figures 5-10 into ``out_dir``; returns their paths."""
    os.makedirs(out_dir, exist_ok=True)
    return [fig5_residuals(trace, agents, onsets, detected, out_dir),
            fig6_trajectories(trace, agents, out_dir),
            fig7_top_view(trace, agents, adjacency, out_dir),
            fig8_position_errors(trace, agents, onsets, out_dir),
            fig9_attitude_errors(trace, agents, onsets, out_dir),
            fig10_inputs(trace, agents, onsets, out_dir)]


def realtime_figure(record, block: dict, agents, out_path: str) -> str:
    """What a real-time run measured (quav_sim.run.timing_stats): the simulator's lateness
    against the wall clock per step, each agent's command latency as a distribution against
    the deadline, the deadline misses per second, and each edge's neighbour data age."""
    k = record.steps_done
    period_ms = record.period_s * 1e3
    t = np.arange(k) * record.period_s
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5))
    ax = axes[0, 0]
    ax.plot(t, record.lateness_s[:k] * 1e3, lw=0.6, color='tab:blue')
    ax.axhline(period_ms, color='tab:red', ls='--', lw=1, label=f'one period ({period_ms:g} ms)')
    late = block['simulator_lateness']
    ax.set_title(f"simulator lateness: p99.9 {late['p99.9_ms'] or 0:.2f} ms, "
                 f"max {late['max_ms'] or 0:.2f} ms", fontsize=10)
    ax.set_xlabel('sim time [s]')
    ax.set_ylabel('integrated late by [ms]')
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    for i, name in enumerate(agents):
        v = np.sort(record.latency_s[:k, i][np.isfinite(record.latency_s[:k, i])]) * 1e3
        if v.size:
            ax.plot(v, 1.0 - np.arange(v.size) / v.size, color=COLOURS[i % len(COLOURS)],
                    lw=1, label=name)
    ax.axvline(period_ms, color='tab:red', ls='--', lw=1, label='deadline (one period)')
    ax.set_xscale('log')
    ax.set_yscale('log')
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel('state stamp to command at the simulator [ms]')
    ax.set_ylabel('fraction of commands later')
    ax.set_title('command latency', fontsize=10)
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    per_second = max(1, int(round(1.0 / record.period_s)))
    seconds = np.arange(0, k, per_second)
    missed = missed_steps(record.applied_step[:k])
    for i, name in enumerate(agents):
        counts = np.add.reduceat(missed[:, i].astype(int), seconds) if k else []
        a = block['agents'][name]
        ax.step(seconds * record.period_s, counts, where='post',
                color=COLOURS[i % len(COLOURS)], lw=1,
                label=f"{name}: {a['deadline_misses']} ({a['deadline_miss_fraction']:.3%})")
    ax.set_ylim(bottom=0)
    ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.set_xlabel('sim time [s]')
    ax.set_ylabel('deadline misses per second')
    ax.set_title(f"deadline misses: {block['deadline_miss_fraction']:.3%} of the commands",
                 fontsize=10)
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    edges = block.get('edges') or {}
    width = 0.8 / max(1, len(edges))
    for e, (name, edge) in enumerate(sorted(edges.items())):
        age = edge['age']
        total = max(1, sum(age['count']))
        ax.bar(np.asarray(age['steps'], dtype=float) + (e - (len(edges) - 1) / 2) * width,
               np.asarray(age['count']) / total, width=width, color=COLOURS[e % len(COLOURS)],
               label=f"{name}: lost {edge['lost']} of {edge['due']}")
    ages = sorted({a for edge in edges.values() for a in edge['age']['steps']})
    ax.set_xticks(ages)
    ax.set_yscale('log')
    ax.set_xlabel(f'neighbour data age at use [steps of {period_ms:g} ms]')
    ax.set_ylabel('fraction of steps')
    ax.set_title('neighbour data age per edge', fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    fig.suptitle(textwrap.fill(block.get('line', ''), 150), fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    fig.savefig(out_path, dpi=110, bbox_inches='tight')
    plt.close(fig)
    return out_path
