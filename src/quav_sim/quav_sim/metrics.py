"""Scores of a run computed from trace arrays: detection, false alarms, tracking errors.

Works on plain arrays (the in-process trace, or arrays read from a bag), never on ROS objects.
"""

import numpy as np

from quav_core.rigid_body import wrap_angle

DEFAULT_WINDOWS_S: tuple[tuple[float, float], ...] = (
    (0.0, 10.0), (5.0, 10.0), (10.0, 30.0), (30.0, 40.0), (40.0, 60.0), (50.0, 60.0))


def position_error_m(trace: dict) -> np.ndarray:
    """|x1 - x1d| per step and agent, ``(T, n)`` [m]."""
    return np.linalg.norm(trace['pos_w_m'] - trace['pos_ref_w_m'], axis=-1)


def attitude_error_rad(trace: dict) -> np.ndarray:
    """|x3 - x3c| per step and agent, against the filtered attitude reference, ``(T, n)``."""
    return np.linalg.norm(wrap_angle(trace['euler_rad'] - trace['euler_ref_rad']), axis=-1)


def window_label(window: tuple[float, float]) -> str:
    """'5-10' for (5.0, 10.0)."""
    return '-'.join(f'{v:g}' for v in window)


def parse_windows(text: str) -> tuple[tuple[float, float], ...]:
    """'0-10,5-10' -> ((0, 10), (5, 10)); raises ValueError on bad input."""
    out = []
    for part in text.split(','):
        lo_hi = part.strip().split('-')
        if len(lo_hi) != 2:
            raise ValueError(f'window {part!r} is not LO-HI')
        lo, hi = float(lo_hi[0]), float(lo_hi[1])
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
            raise ValueError(f'window {part!r} needs 0 <= LO < HI')
        out.append((lo, hi))
    return tuple(out)


def window_stats(t_s: np.ndarray, err: np.ndarray, window: tuple[float, float]
                 ) -> tuple[np.ndarray, np.ndarray] | None:
    """(RMS, max) over ``window[0] <= t < window[1]`` per agent, or None without samples."""
    mask = (t_s >= window[0] - 1e-9) & (t_s < window[1] - 1e-9)
    if not np.any(mask):
        return None
    sel = err[mask]
    return np.sqrt(np.mean(sel ** 2, axis=0)), np.max(sel, axis=0)


def first_time(t_s: np.ndarray, flags: np.ndarray) -> float | None:
    """Time of the first True in ``flags``, or None."""
    hits = np.flatnonzero(flags)
    return float(t_s[hits[0]]) if hits.size else None


def count_false_alarms(t_s: np.ndarray, exceeded: np.ndarray, onset_s: float | None) -> int:
    """Threshold crossings (rising edges) before the fault onset, or at all with no fault."""
    rising = exceeded & ~np.concatenate(([False], exceeded[:-1]))
    if onset_s is not None:
        rising = rising & (t_s < onset_s - 1e-9)
    return int(np.count_nonzero(rising))


def summarize(trace: dict, agent_names: tuple[str, ...], onsets_s: list[float | None],
              windows: tuple[tuple[float, float], ...] = DEFAULT_WINDOWS_S) -> dict:
    """Per-agent scores: ``{name: {fault_onset_s, detected_s, detection_delay_s, false_alarms,
    windows: {label: {pos_rms_m, pos_max_m, att_rms_rad, att_max_rad}}}}``."""
    t = trace['t_s']
    pos_err = position_error_m(trace)
    att_err = attitude_error_rad(trace)
    agents = {}
    for i, name in enumerate(agent_names):
        onset = onsets_s[i]
        detected = first_time(t, trace['alarm'][:, i])
        delay = (detected - onset if detected is not None and onset is not None
                 and detected >= onset - 1e-9 else None)
        per_window = {}
        for window in windows:
            pos = window_stats(t, pos_err[:, i], window)
            att = window_stats(t, att_err[:, i], window)
            per_window[window_label(window)] = {
                'pos_rms_m': None if pos is None else float(pos[0]),
                'pos_max_m': None if pos is None else float(pos[1]),
                'att_rms_rad': None if att is None else float(att[0]),
                'att_max_rad': None if att is None else float(att[1]),
            }
        agents[name] = {
            'fault_onset_s': onset,
            'detected_s': detected,
            'detection_delay_s': delay,
            'false_alarms': count_false_alarms(t, trace['exceeded'][:, i], onset),
            'windows': per_window,
        }
    return agents
