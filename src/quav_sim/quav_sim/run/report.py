"""Human-readable tables of a run summary."""


def _mm(value: float | None) -> str:
    return '-' if value is None else f'{value * 1e3:.2f}'


def _s(value: float | None) -> str:
    return '-' if value is None else f'{value:.3f}'


def format_summary(summary: dict) -> str:
    """The summary as a text table: detection per agent, then errors per window."""
    lines = [
        f"{summary['scenario']} | {summary['controller']} | {summary['mode']} | "
        f"{summary['duration_s']:.3f} s simulated in {summary['wall_s']:.2f} s wall "
        f"(real-time factor {summary['real_time_factor'] or 0:.2f})",
    ]
    if summary.get('layout'):
        lines.append(f"layout {summary['layout']}, {summary['processes']} processes, "
                     f"ROS_DOMAIN_ID {summary['domain_id']}, neighbour delay "
                     f"{summary['neighbour_delay_steps']} step(s), per-step wall p50 "
                     f"{summary.get('step_wall_p50_ms', 0):.2f} ms, p99 "
                     f"{summary.get('step_wall_p99_ms', 0):.2f} ms")
    if (summary.get('realtime') or {}).get('line'):
        lines.append(summary['realtime']['line'])
    if summary.get('diverged'):
        d = summary['diverged']
        lines.append(f"DIVERGED: {d['agent']} at t = {d['t_s']:.3f} s: {d['what']}")
    lines.extend(lost_lines(summary.get('formation') or {}))
    lines.append('')
    lines.append(f"{'agent':<8}{'onset s':>9}{'detected s':>12}{'delay ms':>10}"
                 f"{'false alarms':>14}")
    for name, a in summary['agents'].items():
        delay = a['detection_delay_s']
        lines.append(f"{name:<8}{_s(a['fault_onset_s']):>9}{_s(a['detected_s']):>12}"
                     f"{'-' if delay is None else f'{delay * 1e3:.1f}':>10}"
                     f"{a['false_alarms']:>14}")
    lines.append('')
    lines.append(f"{'agent':<8}{'window s':>10}{'pos rms mm':>12}{'pos max mm':>12}"
                 f"{'att rms mrad':>14}{'att max mrad':>14}")
    for name, a in summary['agents'].items():
        for label, w in a['windows'].items():
            lines.append(f"{name:<8}{label:>10}{_mm(w['pos_rms_m']):>12}"
                         f"{_mm(w['pos_max_m']):>12}{_mm(w['att_rms_rad']):>14}"
                         f"{_mm(w['att_max_rad']):>14}")
    return '\n'.join(lines)


def lost_lines(formation: dict) -> list[str]:
    """``LOST: quav3 at t = 2.079 s: why`` per agent lost, then the parts the others form
    (``the graph fell apart`` when more than one)."""
    lines = [f"LOST: {e['agent']} at t = {e['t_s']:.3f} s: {e['why']}"
             for e in formation.get('lost') or ()]
    parts = formation.get('parts')
    if parts is not None:
        named = '; '.join(', '.join(p) for p in parts) or 'none'
        lines.append((f'the graph fell apart into {len(parts)} parts, each its own '
                      f'formation: {named}') if len(parts) > 1
                     else f'the others fly on as one formation: {named}')
    return lines
