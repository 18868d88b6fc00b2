"""Scores of a run computed from trace arrays: detection, false alarms, tracking errors.

Works on plain arrays (the in-process trace, or arrays read from a bag), never on ROS objects.
"""

import numpy as np

from quav_core.graph import components
from quav_core.rigid_body import wrap_angle

DEFAULT_WINDOWS_S: tuple[tuple[float, float], ...] = (
    (0.0, 10.0), (5.0, 10.0), (10.0, 30.0), (30.0, 40.0), (40.0, 60.0), (50.0, 60.0))


# A faulty agent has recovered when its position error stays below RECOVERY_BOUND_M from
# RECOVERY_AFTER_S after its fault onset to the end of the run (quav_sim.study.survival_report).
RECOVERY_AFTER_S = 3.0
# An agent on three rotors is scored on its distance from its hold point from this long after
# its fault onset on.
THREE_ROTOR_HOLD_AFTER_S = 2.0
RECOVERY_BOUND_M = 0.2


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


def count_false_alarms(t_s: np.ndarray, exceeded: np.ndarray, onset_s: float | None) -> int:
    """Threshold crossings (rising edges) before the fault onset, or at all with no fault."""
    rising = exceeded & ~np.concatenate(([False], exceeded[:-1]))
    if onset_s is not None:
        rising = rising & (t_s < onset_s - 1e-9)
    return int(np.count_nonzero(rising))


# The formation shape error is taken after the start transient (the network study's measure).
SHAPE_AFTER_S = 10.0


class StreamingSummary:
    """The per-agent scores of :func:`summarize`, accumulated chunk by chunk (any run length,
    bounded memory). Feed it consecutive rows with :meth:`add` (a trace_store sink), then
    :meth:`result`.

    Parameters
    ----------
    agent_names : tuple of str
    onsets_s : list of float or None
        Scheduled fault onset of each agent [s]; an onset the run did not reach counts as none.
    windows : tuple of (lo, hi)
        Error windows [s], ``lo <= t < hi``.
    """

    NEEDS = ('t_s', 'pos_w_m', 'pos_ref_w_m', 'euler_rad', 'euler_ref_rad', 'exceeded', 'alarm')

    def __init__(self, agent_names: tuple[str, ...], onsets_s: list[float | None],
                 windows: tuple[tuple[float, float], ...] = DEFAULT_WINDOWS_S,
                 adjacency: np.ndarray | None = None, shape_after_s: float = SHAPE_AFTER_S,
                 actuator_names: tuple[str, ...] = ('actuator 1', 'actuator 2', 'actuator 3',
                                                    'actuator 4'),
                 three_rotors_leave: bool = False, three_rotors_goal=None):
        n = len(agent_names)
        # Agents lost to the formation: when (sim time of the first row out) and why; an
        # agent on three rotors is one with ``three_rotors_leave`` (rotor_loss.leave_consensus),
        # a dead controller node one the launcher marks (``mark_lost``). The shape error then
        # counts only the edges between agents still in.
        self._adjacency = None if adjacency is None else np.asarray(adjacency)
        self._three_rotors_leave = three_rotors_leave
        # (goal [m; world], travel time [s]) of an agent on three rotors from its hold point
        # (rotor_loss.action land or leave); None: it holds where it switched.
        self._three_rotors_goal = three_rotors_goal
        self._lost_t = np.full(n, np.inf)           # the time each loss was reported for
        self._lost_why: list[str | None] = [None] * n
        self.actuator_names = tuple(actuator_names)
        # The formation shape error: edges (i < j) of ``adjacency``, after ``shape_after_s``.
        self._pairs = (None if adjacency is None else
                       np.argwhere(np.triu(np.asarray(adjacency) > 0, k=1)))
        self.shape_after_s = shape_after_s
        self._shape_sq, self._shape_count, self._shape_max = 0.0, 0, 0.0
        self._network: dict | None = None
        self.agent_names = tuple(agent_names)
        self.onsets_s = list(onsets_s)
        self.windows = tuple(windows)
        w = len(self.windows)
        self._count = np.zeros((w, n), dtype=np.int64)
        # Agents taken out of the simulation (``mark_lost(..., removed_s=...)``): their rows
        # from then on are not scored (they stand still, their nodes stopped).
        self._removed_t = np.full(n, np.inf)
        self._pos_sq, self._att_sq = np.zeros((w, n)), np.zeros((w, n))
        self._pos_max, self._att_max = np.full((w, n), -np.inf), np.full((w, n), -np.inf)
        self._detected: list[float | None] = [None] * n
        self._false_alarms = np.zeros(n, dtype=np.int64)
        self._last_exceeded = np.zeros(n, dtype=bool)
        self._onset_t = np.array([np.inf if o is None else o - 1e-9 for o in self.onsets_s])
        # After each agent's onset: the squared position error summed and counted, and its
        # largest value from RECOVERY_AFTER_S after the onset on (post_fault).
        self._post_sq, self._post_count = np.zeros(n), np.zeros(n, dtype=np.int64)
        self._post_max = np.full(n, -np.inf)
        # The fault diagnosis (trace fields effectiveness, effectiveness_std, isolated): the
        # last row's values and the time the last isolation was made (None: no diagnosis).
        self._diagnosis: dict | None = None
        # Flight on three rotors (trace field flight_mode): when each agent switched, where it
        # was then (its hold point, true position) and the largest horizontal and vertical
        # distance from it from THREE_ROTOR_HOLD_AFTER_S after its fault onset (or the switch).
        self._three_rotors: dict | None = None
        self.last_t_s: float | None = None

    def add(self, chunk: dict, first_step: int = 0, rows: int | None = None) -> None:
        """Take the next ``rows`` rows of ``chunk`` (arrays of the trace layout)."""
        rows = len(chunk['t_s']) if rows is None else rows
        if rows == 0:
            return
        t = chunk['t_s'][:rows]
        pos_err = np.linalg.norm(chunk['pos_w_m'][:rows] - chunk['pos_ref_w_m'][:rows], axis=-1)
        att_err = np.linalg.norm(wrap_angle(chunk['euler_rad'][:rows]
                                            - chunk['euler_ref_rad'][:rows]), axis=-1)
        removed = np.isfinite(self._removed_t).any()
        scored = (t[:, None] < self._removed_t[None, :] - 1e-9) if removed else None
        for w, (lo, hi) in enumerate(self.windows):
            mask = (t >= lo - 1e-9) & (t < hi - 1e-9)
            if not mask.any():
                continue
            if removed:
                # Per agent: the rows of the window before it was taken out.
                m = mask[:, None] & scored
                self._count[w] += np.count_nonzero(m, axis=0)
                self._pos_sq[w] += np.sum(np.where(m, pos_err ** 2, 0.0), axis=0)
                self._att_sq[w] += np.sum(np.where(m, att_err ** 2, 0.0), axis=0)
                self._pos_max[w] = np.maximum(self._pos_max[w],
                                              np.max(np.where(m, pos_err, -np.inf), axis=0))
                self._att_max[w] = np.maximum(self._att_max[w],
                                              np.max(np.where(m, att_err, -np.inf), axis=0))
                continue
            self._count[w] += int(np.count_nonzero(mask))
            sel_pos, sel_att = pos_err[mask], att_err[mask]
            self._pos_sq[w] += np.sum(sel_pos ** 2, axis=0)
            self._att_sq[w] += np.sum(sel_att ** 2, axis=0)
            self._pos_max[w] = np.maximum(self._pos_max[w], sel_pos.max(axis=0))
            self._att_max[w] = np.maximum(self._att_max[w], sel_att.max(axis=0))
        if np.isfinite(self._onset_t).any():
            post = t[:, None] >= self._onset_t[None, :]
            if removed:
                post &= scored
            self._post_sq += np.sum(np.where(post, pos_err ** 2, 0.0), axis=0)
            self._post_count += np.count_nonzero(post, axis=0)
            after = t[:, None] >= self._onset_t[None, :] + RECOVERY_AFTER_S
            if removed:
                after &= scored
            self._post_max = np.maximum(self._post_max,
                                        np.max(np.where(after, pos_err, -np.inf), axis=0))
        alarm = chunk['alarm'][:rows]
        exceeded = chunk['exceeded'][:rows]
        for i in range(len(self.agent_names)):
            if self._detected[i] is None:
                hits = np.flatnonzero(alarm[:, i])
                if hits.size:
                    self._detected[i] = float(t[hits[0]])
        previous = np.concatenate((self._last_exceeded[None], exceeded[:-1]))
        rising = exceeded & ~previous & (t[:, None] < self._onset_t[None, :])
        self._false_alarms += np.count_nonzero(rising, axis=0)
        self._last_exceeded = exceeded[-1].copy()
        self.last_t_s = float(t[-1])
        if 'isolated' in chunk:
            self._add_diagnosis(t, chunk, rows)
        if 'flight_mode' in chunk:
            self._add_three_rotors(t, chunk, rows)
            if self._three_rotors_leave:
                for i in np.flatnonzero(np.isinf(self._lost_t)):
                    on = np.flatnonzero(chunk['flight_mode'][:rows, i] != 0)
                    if on.size:
                        self.mark_lost(int(i), float(t[on[0]]), 'flies on three rotors '
                                       '(a failed rotor, rotor_loss)')
        if self._pairs is not None and len(self._pairs):
            late = t >= self.shape_after_s - 1e-9
            if late.any():
                i, j = self._pairs[:, 0], self._pairs[:, 1]
                rel = chunk['pos_w_m'][:rows][late] - chunk['pos_ref_w_m'][:rows][late]
                err = np.linalg.norm(rel[:, i] - rel[:, j], axis=-1)     # (T, edges)
                out_t = np.minimum(self._lost_t, self._removed_t)
                if np.isfinite(out_t).any():
                    err = err[edges_in_formation(t[late], out_t, i, j)]
                if err.size:
                    self._shape_sq += float(np.sum(err ** 2))
                    self._shape_count += err.size
                    self._shape_max = max(self._shape_max, float(err.max()))
        if 'neighbour_missed' in chunk:
            age = chunk['neighbour_age_steps'][:rows]
            net = self._network or {'max_age': np.full(age.shape[1:], -np.inf)}
            net['missed'] = chunk['neighbour_missed'][rows - 1].copy()
            net['stale'] = chunk['neighbour_stale'][rows - 1].copy()
            with np.errstate(invalid='ignore'):
                net['max_age'] = np.fmax(net['max_age'], np.nanmax(
                    np.where(np.isnan(age), -np.inf, age), axis=0))
            self._network = net

    def _add_diagnosis(self, t: np.ndarray, chunk: dict, rows: int) -> None:
        """The diagnosis of the run so far: every actuator isolated (over all alarms) and the
        time of the first isolation, every detection (a re-armed alarm raised again), the
        estimates 1 s after the onset, and per actuator the estimate at its smallest deviation
        over the isolated rows of the last diagnosis (since the last alarm: what is known last,
        each actuator where its excitation supported it best)."""
        n = len(self.agent_names)
        diag = self._diagnosis
        if diag is None:
            diag = self._diagnosis = {
                'isolated_s': [None] * n, 'ever': np.zeros(n, dtype=np.int64),
                'alarm_before': np.zeros(n, dtype=bool), 'detections_s': [[] for _ in range(n)],
                'effectiveness': np.full((n, 4), np.nan),
                'effectiveness_std': np.full((n, 4), np.inf), 'effectiveness_1s': [None] * n}
        isolated = chunk['isolated'][:rows]
        alarm = chunk['alarm'][:rows]
        eff, std = chunk['effectiveness'][:rows], chunk['effectiveness_std'][:rows]
        rising = alarm & ~np.concatenate((diag['alarm_before'][None], alarm[:-1]))
        for i in range(n):
            edges = np.flatnonzero(rising[:, i])
            diag['detections_s'][i] += [float(t[r]) for r in edges]
            first = edges[-1] if edges.size else 0
            if edges.size:                         # a new diagnosis: start its best afresh
                diag['effectiveness'][i] = np.nan
                diag['effectiveness_std'][i] = np.inf
            made = np.flatnonzero(isolated[:, i] != 0)
            if made.size and diag['isolated_s'][i] is None:
                diag['isolated_s'][i] = float(t[made[0]])
            diag['ever'][i] |= np.bitwise_or.reduce(isolated[:, i]) if rows else 0
            use = np.flatnonzero((isolated[first:, i] != 0) & alarm[first:, i]) + first
            if use.size:
                best = use[np.argmin(std[use, i], axis=0)]          # (4,) rows
                best_std = std[best, i, np.arange(4)]
                better = best_std < diag['effectiveness_std'][i]
                diag['effectiveness'][i] = np.where(better, eff[best, i, np.arange(4)],
                                                    diag['effectiveness'][i])
                diag['effectiveness_std'][i] = np.where(better, best_std,
                                                        diag['effectiveness_std'][i])
        diag['alarm_before'] = alarm[-1].copy()
        at = diag['effectiveness_1s']
        for i in np.flatnonzero(np.isfinite(self._onset_t)):
            if at[i] is None:
                rows_after = np.flatnonzero(t >= self._onset_t[i] + 1.0)
                if rows_after.size:
                    at[i] = [float(v) for v in eff[rows_after[0], i]]

    def _add_three_rotors(self, t: np.ndarray, chunk: dict, rows: int) -> None:
        """The switch to three rotors of each agent and its distance from its hold point."""
        n = len(self.agent_names)
        three = self._three_rotors
        if three is None:
            three = self._three_rotors = {
                'switched_s': [None] * n, 'hold_w_m': np.full((n, 3), np.nan),
                'goal_w_m': np.full((n, 3), np.nan), 'from_s': np.full(n, np.inf),
                'horizontal_max_m': np.zeros(n), 'vertical_max_m': np.zeros(n)}
        mode = chunk['flight_mode'][:rows]
        pos = chunk['pos_w_m'][:rows]
        for i in range(n):
            if three['switched_s'][i] is None:
                on = np.flatnonzero(mode[:, i] != 0)
                if not on.size:
                    continue
                switched = three['switched_s'][i] = float(t[on[0]])
                three['hold_w_m'][i] = pos[on[0], i]
                goal, travel_s = ((three['hold_w_m'][i].copy(), 0.0)
                                  if self._three_rotors_goal is None
                                  else self._three_rotors_goal(three['hold_w_m'][i]))
                three['goal_w_m'][i] = goal
                # Scored from 2 s after the fault onset (hold) or after it should be there.
                start = (switched + travel_s if travel_s > 0.0 else self._onset_t[i]
                         if np.isfinite(self._onset_t[i]) else switched)
                three['from_s'][i] = start + THREE_ROTOR_HOLD_AFTER_S
            late = t >= three['from_s'][i] - 1e-9
            if late.any():
                off = pos[late, i] - three['goal_w_m'][i]
                three['horizontal_max_m'][i] = max(three['horizontal_max_m'][i],
                                                   float(np.hypot(off[:, 0], off[:, 1]).max()))
                three['vertical_max_m'][i] = max(three['vertical_max_m'][i],
                                                 float(np.abs(off[:, 2]).max()))

    def _three_rotors_of(self, i: int) -> dict | None:
        """Agent ``i``'s flight on three rotors: None when it never switched."""
        three = self._three_rotors
        if three['switched_s'][i] is None:
            return None
        return {'switched_s': three['switched_s'][i],
                'hold_w_m': [float(v) for v in three['hold_w_m'][i]],
                'goal_w_m': [float(v) for v in three['goal_w_m'][i]],
                'hold_after_s': THREE_ROTOR_HOLD_AFTER_S,
                'scored_from_s': float(three['from_s'][i]),
                'horizontal_max_m': float(three['horizontal_max_m'][i]),
                'vertical_max_m': float(three['vertical_max_m'][i])}

    __call__ = add

    def set_network(self, missed: np.ndarray, stale: np.ndarray, max_age: np.ndarray) -> None:
        """The network counts of the run as of its last row, per (receiver, sender) ``(n, n)``
        (a batch of runs counts them itself instead of recording them in the trace): samples
        lost, steps without fresh data and the largest age used (-inf: none)."""
        self._network = {'missed': np.asarray(missed).copy(), 'stale': np.asarray(stale).copy(),
                         'max_age': np.asarray(max_age, dtype=float).copy()}

    def result(self, simulated_s: float | None = None) -> dict:
        """``{name: {fault_onset_s, detected_s, detection_delay_s, false_alarms, windows}}``;
        an onset at or after ``simulated_s`` (a fault the run never reached) is reported as
        none."""
        agents = {}
        for i, name in enumerate(self.agent_names):
            onset = self.onsets_s[i]
            if onset is not None and simulated_s is not None and onset >= simulated_s - 1e-9:
                onset = None
            detected = self._detected[i]
            delay = (detected - onset if detected is not None and onset is not None
                     and detected >= onset - 1e-9 else None)
            per_window = {}
            for w, window in enumerate(self.windows):
                count = self._count[w, i]
                has = count > 0
                per_window[window_label(window)] = {
                    'pos_rms_m': float(np.sqrt(self._pos_sq[w, i] / count)) if has
                    else None,
                    'pos_max_m': float(self._pos_max[w, i]) if has else None,
                    'att_rms_rad': float(np.sqrt(self._att_sq[w, i] / count)) if has
                    else None,
                    'att_max_rad': float(self._att_max[w, i]) if has else None,
                }
            agents[name] = {
                'fault_onset_s': onset,
                'detected_s': detected,
                'detection_delay_s': delay,
                'false_alarms': int(self._false_alarms[i]),
                'windows': per_window,
            }
            if self._diagnosis is not None:
                agents[name]['diagnosis'] = self._diagnosis_of(i)
            if self._three_rotors is not None:
                agents[name]['three_rotors'] = self._three_rotors_of(i)
        return agents

    def _diagnosis_of(self, i: int) -> dict:
        """Agent ``i``'s diagnosis (``_add_diagnosis``): the actuators isolated (their names),
        when the first was, every detection, each actuator's effectiveness and its standard
        deviation (None without an isolation: before it the estimate is the model's own error,
        not a fault's), and the estimates 1 s after the scheduled fault onset
        (``effectiveness_1s``, None without one or before it)."""
        diag = self._diagnosis
        mask = int(diag['ever'][i])
        known = bool(np.all(np.isfinite(diag['effectiveness_std'][i])))
        return {'isolated': [n for j, n in enumerate(self.actuator_names) if mask >> j & 1],
                'isolated_s': diag['isolated_s'][i],
                'effectiveness': [float(v) for v in diag['effectiveness'][i]] if known
                else None,
                'effectiveness_std': [float(v) for v in diag['effectiveness_std'][i]]
                if known else None,
                'effectiveness_1s': diag['effectiveness_1s'][i],
                'detections_s': list(diag['detections_s'][i])}

    def post_fault(self) -> list[dict]:
        """Per agent, after its fault onset: the RMS position error [m] from the onset on
        (``post_fault_rms_m``) and the largest from RECOVERY_AFTER_S after it on
        (``post_fault_max_m``); None where the run has no such rows."""
        out = []
        for i in range(len(self.agent_names)):
            count = int(self._post_count[i])
            out.append({'post_fault_rms_m': float(np.sqrt(self._post_sq[i] / count))
                        if count else None,
                        'post_fault_max_m': float(self._post_max[i])
                        if np.isfinite(self._post_max[i]) else None})
        return out

    def mark_lost(self, i: int, t_s: float, why: str, removed_s: float | None = None
                  ) -> None:
        """Agent ``i`` lost to the formation from ``t_s`` on (the first report stays); rows
        from then on leave its edges out of the shape error and, from ``removed_s`` on (it was
        taken out of the simulation; its nodes' last rows may come earlier), its own errors
        out of its windows (add the rows after this call)."""
        if np.isinf(self._lost_t[i]):
            self._lost_t[i], self._lost_why[i] = t_s, why
        if removed_s is not None:
            self._removed_t[i] = min(self._removed_t[i], removed_s)

    def formation(self) -> dict:
        """The formation shape error: RMS and max over the graph's edges (i, j) of
        |(x_i - x_i^d) - (x_j - x_j^d)| [m] from ``shape_after_s`` on (None before), an edge
        counted while both its agents are in the formation; the agents lost (``lost``: name,
        ``t_s``, ``why``, in time order) and, when any, the parts of the graph the others
        form (``parts``: lists of names; more than one: the graph fell apart)."""
        has = self._shape_count > 0
        out = {'shape_after_s': self.shape_after_s,
               'shape_rms_m': float(np.sqrt(self._shape_sq / self._shape_count)) if has
               else None,
               'shape_max_m': self._shape_max if has else None}
        lost = np.flatnonzero(np.isfinite(self._lost_t))
        out['lost'] = [{'agent': self.agent_names[i], 't_s': float(self._lost_t[i]),
                        'why': self._lost_why[i]}
                       for i in sorted(lost, key=lambda i: self._lost_t[i])]
        if lost.size and self._adjacency is not None:
            keep = np.isinf(self._lost_t)
            out['parts'] = [[self.agent_names[i] for i in part]
                            for part in components(self._adjacency, keep)]
        return out

    def network(self, adjacency_union: np.ndarray) -> dict | None:
        """Per directed edge ``'sender->receiver'``: samples lost, steps without fresh data and
        the largest age of the errors used [steps] (None without the network model)."""
        if self._network is None:
            return None
        net, names, out = self._network, self.agent_names, {}
        for i, j in np.argwhere(np.asarray(adjacency_union) > 0):
            age = net['max_age'][i, j]
            out[f'{names[j]}->{names[i]}'] = {
                'missed_samples': int(net['missed'][i, j]),
                'stale_steps': int(net['stale'][i, j]),
                'max_age_steps': int(age) if np.isfinite(age) else None}
        return out


def edges_in_formation(t_s: np.ndarray, out_t: np.ndarray, i: np.ndarray,
                       j: np.ndarray) -> np.ndarray:
    """``(T, edges)`` bool: edge (i, j) at the samples ``t_s`` while both its agents are in the
    formation (``out_t`` (n,): when each left it, inf: never)."""
    t = np.asarray(t_s)[:, None]
    return (t < out_t[i][None, :] - 1e-9) & (t < out_t[j][None, :] - 1e-9)


def summarize(trace: dict, agent_names: tuple[str, ...], onsets_s: list[float | None],
              windows: tuple[tuple[float, float], ...] = DEFAULT_WINDOWS_S) -> dict:
    """Per-agent scores of whole trace arrays (:class:`StreamingSummary` in one chunk)."""
    summary = StreamingSummary(agent_names, onsets_s, windows)
    summary.add(trace)
    return summary.result()
