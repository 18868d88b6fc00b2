"""Metrics of a recorded run, computed from the bag alone (through RunData arrays).

The controller telemetry carries each agent's position and attitude errors (of the measured
state), Nussbaum variables, attitude reference, thrust and torque; the ground truth the true
position and attitude (used for the errors when the bag has it: the same numbers when the
sensors are exact); the residual telemetry its residual,
threshold and crossing flag; the alarm its exact detection time; the fault truth the onsets.
At the default telemetry rate (100 Hz) the window errors and false-alarm counts are sampled;
with ``distributed.telemetry_period_s`` equal to the control period they are exactly the
run's own.
"""

import json
import math

import numpy as np

from quav_core import yaml_text
from quav_core.graph import components
from quav_sim.record.bag_reader import RunData
from quav_sim.run.metrics import (DEFAULT_WINDOWS_S, edges_in_formation, SHAPE_AFTER_S,
                                  StreamingSummary)
from quav_sim.run.provenance import scenario_label

_NS = 1e9


def _keys(t_s: np.ndarray) -> np.ndarray:
    return np.round(t_s * _NS).astype(np.int64)


def trace_from_run(data: RunData) -> dict[str, np.ndarray]:
    """A trace (the in-process layout, at the telemetry samples) from a bag's arrays."""
    agents = data.agent_names
    lost = {e['agent'] for e in data.lost}
    common = None
    for name in agents:
        if name in lost and len(lost) < len(agents):
            continue            # its telemetry stops when it is lost (lost_times_s)
        a = data.agents[name]
        for series in (a.telemetry, a.residual, a.reference):
            keys = _keys(series.arrays()[0])
            common = keys if common is None else np.intersect1d(common, keys)
    if common is None or common.size == 0:
        raise ValueError('the bag has no common telemetry samples of all agents')
    t = common / _NS
    n, T = len(agents), common.size
    trace = {'t_s': t}
    shapes = {'pos_w_m': 3, 'pos_ref_w_m': 3, 'euler_rad': 3, 'euler_ref_rad': 3,
              'thrust_n': 0, 'torque_b_nm': 3, 'residual_norm': 0, 'threshold': 0,
              'nussbaum_xi': 3, 'nussbaum_zeta': 3}
    for key, width in shapes.items():
        trace[key] = np.zeros((T, n, width) if width else (T, n))
    trace['exceeded'] = np.zeros((T, n), dtype=bool)
    trace['alarm'] = np.zeros((T, n), dtype=bool)
    for i, name in enumerate(agents):
        a = data.agents[name]

        def at(series):
            # A lost agent's last sample holds after its loss (not scored: lost_times_s).
            ts, vals = series.arrays()
            idx = np.minimum(np.searchsorted(_keys(ts), common), len(ts) - 1)
            return vals[idx]
        tel, res, ref = at(a.telemetry), at(a.residual), at(a.reference)
        f = a.telemetry.fields.index
        trace['pos_ref_w_m'][:, i] = ref
        trace['pos_w_m'][:, i] = ref + tel[:, f('e1_x'):f('e1_z') + 1]
        trace['euler_ref_rad'][:, i] = tel[:, f('roll_ref'):f('yaw_ref') + 1]
        trace['euler_rad'][:, i] = (trace['euler_ref_rad'][:, i]
                                    + tel[:, f('e3_roll'):f('e3_yaw') + 1])
        truth_t, truth = a.ground_truth.arrays()
        if truth_t.size and np.isin(common, _keys(truth_t)).all():
            truth = truth[np.searchsorted(_keys(truth_t), common)]
            trace['pos_w_m'][:, i] = truth[:, :3]
            trace['euler_rad'][:, i] = truth[:, 3:]
        trace['nussbaum_xi'][:, i] = tel[:, f('xi_x'):f('xi_z') + 1]
        trace['nussbaum_zeta'][:, i] = tel[:, f('zeta_x'):f('zeta_z') + 1]
        trace['thrust_n'][:, i] = tel[:, f('thrust')]
        trace['torque_b_nm'][:, i] = tel[:, f('torque_x'):f('torque_z') + 1]
        g = a.residual.fields.index
        trace['residual_norm'][:, i] = res[:, g('norm')]
        trace['threshold'][:, i] = res[:, g('threshold')]
        trace['exceeded'][:, i] = res[:, g('exceeded')] > 0.5
        detected = detected_s(data, name)
        if detected is not None:
            trace['alarm'][:, i] = t >= detected - 1e-9
    return trace


def lost_times_s(data: RunData) -> tuple[np.ndarray, np.ndarray]:
    """Per agent (``data.agent_names``): when the simulator lost it (inf: never) and from
    when its errors are no longer scored (its telemetry's end, or the loss: the earlier)."""
    agents = data.agent_names
    said, scored = np.full(len(agents), np.inf), np.full(len(agents), np.inf)
    for e in data.lost:
        if e['agent'] in agents:
            i = agents.index(e['agent'])
            ts = data.agents[e['agent']].telemetry.arrays()[0]
            said[i] = e['t_s']
            scored[i] = min(e['t_s'], float(ts[-1]) + 1e-6) if ts.size else e['t_s']
    return said, scored


def detected_s(data: RunData, agent: str) -> float | None:
    """Detection time from the agent's latched alarm, or None."""
    alarm = data.agents[agent].alarm
    return float(alarm['detected_s']) if alarm.get('alarm') == 'True' else None


def fault_onset_s(data: RunData, agent: str) -> float | None:
    """First time the ground truth shows a factor below 1, or None."""
    t, k = data.agents[agent].fault_truth.arrays()
    faulty = np.flatnonzero(np.any(k < 1.0, axis=1))
    return float(t[faulty[0]]) if faulty.size else None


def diagnosis_from_messages(messages: list[dict[str, str]],
                            alarms: list[dict[str, str]] = ()) -> dict:
    """An agent's summary ``diagnosis`` from its fault_diagnosis and fault_alarm messages (the
    layout of the run's summary): every actuator isolated and the first time of isolation, every
    detection, and per actuator the estimate of the message with its smallest deviation after
    the last alarm (the messages come at each change and once a second: the run's own summary
    takes every step; ``effectiveness_1s`` is the run's only)."""
    last = messages[-1]
    detections = [float(a['detected_s']) for a in alarms if a.get('alarm') == 'True']
    isolated = []
    first_s = None
    for values in messages:
        for a in values.get('isolated', '').split(','):
            if a and a not in isolated:
                isolated.append(a)
        when = float(values.get('isolated_s', 'nan'))
        if first_s is None and math.isfinite(when):
            first_s = when
    since = detections[-1] if detections else -math.inf
    messages = [v for v in messages if float(v.get('t_s', '-inf')) >= since]
    actuators = [k.split('.', 1)[1] for k in last if k.startswith('effectiveness.')]
    best = {a: (math.inf, None) for a in actuators}
    for values in messages:
        if not values.get('isolated') or values.get('t_s') is None:
            continue                               # the state before any alarm
        for a in actuators:
            std = float(values.get(f'effectiveness_std.{a}', 'nan'))
            if std < best[a][0]:
                best[a] = (std, float(values[f'effectiveness.{a}']))
    found = all(v is not None for _, v in best.values())
    order = [a for a in actuators if a in isolated]
    return {'isolated': order, 'isolated_s': first_s,
            'effectiveness': [best[a][1] for a in actuators] if found else None,
            'effectiveness_std': [best[a][0] for a in actuators] if found else None,
            'effectiveness_1s': None, 'detections_s': detections}


def summary_from_run(data: RunData, windows=DEFAULT_WINDOWS_S) -> dict:
    """The run summary (same layout as run_formation.py --summary) from a bag's arrays."""
    agents = data.agent_names
    trace = trace_from_run(data)
    onsets = [fault_onset_s(data, a) for a in agents]
    said, scored = lost_times_s(data)
    summary = StreamingSummary(agents, onsets, windows)
    for e in data.lost:
        if e['agent'] in agents:
            i = agents.index(e['agent'])
            summary.mark_lost(i, said[i], e['why'], removed_s=scored[i])
    summary.add(trace)
    per_agent = summary.result()
    for name, onset in zip(agents, onsets):
        detected = detected_s(data, name)
        per_agent[name]['detected_s'] = detected
        per_agent[name]['detection_delay_s'] = (
            detected - onset if detected is not None and onset is not None
            and detected >= onset - 1e-9 else None)
        if data.agents[name].diagnosis:
            per_agent[name]['diagnosis'] = diagnosis_from_messages(
                data.agents[name].diagnosis, data.agents[name].alarms)
    status = data.run_status
    custom = data.custom
    scenario = yaml_text.safe_load(custom['scenario']) if custom.get('scenario') else {}
    period = float(custom.get('control_period_s', 'nan'))
    steps = int(status.get('steps_done', 0))
    wall = float(status['wall_s']) if 'wall_s' in status else None
    duration = steps * period
    diverged = None
    if status.get('message') == 'diverged':
        diverged = {'agent': status.get('agent'), 't_s': float(status.get('diverged_t_s', 'nan')),
                    'what': status.get('what')}
    provenance = json.loads(custom['provenance']) if custom.get('provenance') else None
    out = {
        'controller': custom.get('controller'),
        'mode': 'distributed',
        # named as the run's summary names it (a modified scenario says so)
        'scenario': (scenario_label(provenance) if provenance is not None
                     else scenario.get('name')),
        'duration_s': duration,
        'control_period_s': period,
        'neighbour_delay_steps': int(custom.get('neighbour_delay_steps', -1)),
        'wall_s': wall,
        'real_time_factor': duration / wall if wall else None,
        'completed': status.get('message') == 'complete',
        'diverged': diverged,
        'agents': per_agent,
        'provenance': provenance,
        'telemetry_period_s': float(np.median(np.diff(trace['t_s']))) if trace['t_s'].size > 1
        else None,
    }
    adjacency = (scenario.get('graph') or {}).get('adjacency')
    if adjacency is not None:
        late = trace['t_s'] >= SHAPE_AFTER_S - 1e-9
        edge_err = formation_edge_errors_m({k: v[late] for k, v in trace.items()
                                            if k in ('pos_w_m', 'pos_ref_w_m')}, adjacency,
                                           trace['t_s'][late], scored)
        out['formation'] = {'shape_after_s': SHAPE_AFTER_S,
                            'shape_rms_m': float(np.sqrt(np.mean(edge_err ** 2)))
                            if edge_err.size else None,
                            'shape_max_m': None,
                            'lost': [{'agent': e['agent'], 't_s': e['t_s'], 'why': e['why']}
                                     for e in data.lost]}
        if data.lost:
            keep = np.isinf(said)
            out['formation']['parts'] = [[agents[i] for i in part]
                                         for part in components(adjacency, keep)]
    edges = network_edges(data)
    if edges:
        out['network'] = {'edges': edges}
    return out


def network_edges(data: RunData) -> dict:
    """Per directed edge ``'sender->receiver'``: samples lost and steps without fresh data so
    far, from each receiver's last controller telemetry (at the telemetry rate: the counts of
    the run's last telemetry sample)."""
    out = {}
    for agent in data.agent_names:
        values = data.agents[agent].network
        for key, value in values.items():
            kind, _, sender = key.partition('_')
            entry = out.setdefault(f'{sender}->{agent}', {})
            if kind == 'missed':
                entry['missed_samples'] = int(value)
            elif kind == 'stale':
                entry['stale_steps'] = int(value)
    return out


def _edge_offsets(trace: dict, adjacency) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p_i - p_j) - (p_i,ref - p_j,ref) [m] of every graph edge (i < j) per sample
    ``(T, edges, 3)``, and the edges' i and j."""
    i_idx, j_idx = np.nonzero(np.triu(np.asarray(adjacency)) > 0)
    rel = trace['pos_w_m'][:, i_idx] - trace['pos_w_m'][:, j_idx]
    rel_ref = trace['pos_ref_w_m'][:, i_idx] - trace['pos_ref_w_m'][:, j_idx]
    return rel - rel_ref, i_idx, j_idx


def formation_shape_error_m(trace: dict, adjacency: np.ndarray,
                            lost_t: np.ndarray | None = None) -> np.ndarray:
    """Per sample, RMS over graph edges of | (p_i - p_j) - (p_i,ref - p_j,ref) | [m], (T,);
    with ``lost_t`` (when each agent left the formation, inf: never) over the edges whose
    agents are both in (NaN where none is)."""
    offset, i_idx, j_idx = _edge_offsets(trace, adjacency)
    sq = np.sum(offset ** 2, axis=-1)
    if lost_t is None or not np.isfinite(lost_t).any():
        return np.sqrt(np.mean(sq, axis=1))
    both_in = edges_in_formation(trace['t_s'], lost_t, i_idx, j_idx)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.sqrt(np.where(both_in, sq, 0.0).sum(axis=1) / both_in.sum(axis=1))


def formation_edge_errors_m(trace: dict, adjacency, t_s: np.ndarray,
                            lost_t: np.ndarray) -> np.ndarray:
    """| (p_i - p_j) - (p_i,ref - p_j,ref) | [m] of every graph edge (i < j) at the samples
    ``t_s`` while both its agents are in the formation (``lost_t``: when each was lost, inf:
    never), flat."""
    offset, i_idx, j_idx = _edge_offsets(trace, adjacency)
    return np.linalg.norm(offset, axis=-1)[edges_in_formation(t_s, lost_t, i_idx, j_idx)]


def dumps(summary: dict) -> str:
    """JSON text of a summary."""
    return json.dumps(summary, indent=2)
