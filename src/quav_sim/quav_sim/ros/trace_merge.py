"""The trace of a distributed run from its nodes' parts: each node process writes the fields
of its role (quav_core.trace_store.RawTrace, one directory per node); merged chunk by chunk
into the rows of the in-process engine's layout (quav_core.trace_layout), the summary's metrics
computed online. Memory does not grow with the run's length. A node that died gives the
complete chunks it wrote; a simulator that died leaves the states its controllers received. The
nodes of an agent the simulator lost (its meta ``lost``) stop early: their fields are zero from
then on.
"""

from dataclasses import dataclass
import os

import numpy as np

from quav_msgs_py import names
from quav_core import trace_layout
from quav_core.config import Scenario
from quav_core.state_layout import EULER, OMEGA, POS, VEL
from quav_core.trace_store import ChunkBuffer, every_nth, MemorySink, RawTrace, Sink
from quav_controller.network_inbox import network_links
from quav_sim.run.engine import summary_for
from quav_sim.run.timing_stats import RealTimeRecord, realtime_summary
from quav_sim.run.metrics import StreamingSummary
from quav_sim.world.faults import FaultSchedule

CHUNK_ROWS = 1000                # rows of the trace parts merged at a time


@dataclass
class MergedTrace:
    """What the merge found and made: the parts by directory name, each agent's (index, role)
    part, the simulator's part (None when it died), the steps every node reached, the online
    summary, the rows kept in memory (or None), and the nodes whose part is missing or
    incomplete (fully qualified names)."""

    parts: dict
    agent_parts: dict
    simulator: RawTrace | None
    steps: int
    summary: StreamingSummary
    memory: MemorySink | None
    missing: list


def merge_trace_parts(sc: Scenario, trace_dir: str, windows, trace_every: int = 1,
                      trace_sink: Sink | None = None, keep_trace: bool = True) -> MergedTrace:
    """Merge the parts in ``trace_dir``: every ``trace_every``-th row goes to ``trace_sink``
    and, with ``keep_trace``, into memory."""
    n = sc.n_agents
    parts = {}
    for fname in os.listdir(trace_dir):
        path = os.path.join(trace_dir, fname)
        if os.path.isdir(path):
            try:
                parts[fname] = RawTrace(path)
            except (OSError, ValueError):
                pass               # a node that died before its first chunk
    sim = parts.get(names.SIMULATOR_NODE)
    if sim is not None and sim.meta is None:
        sim = None     # the simulator died: its states come from the controllers' parts
    missing = []
    agent_parts = {}
    role_node = {trace_layout.CONTROLLER: names.CONTROLLER_NODE,
                 trace_layout.DETECTOR: names.DETECTOR_NODE}
    for i, agent in enumerate(sc.agent_names):
        for role, node in role_node.items():
            part = parts.get(f'{agent}__{node}')
            if part is None:
                missing.append(names.node_fqn(agent, node))
            else:
                agent_parts[(i, role)] = part
    # The agents the simulator lost (distributed.on_agent_loss continue): their nodes
    # stopped early, and count neither for the steps reached nor for the shape error from then on.
    lost = ((sim.meta or {}).get('lost') or []) if sim is not None else []
    lost_index = {sc.agent_index(e['agent']) for e in lost}
    staying = [p for (i, _), p in agent_parts.items() if i not in lost_index]
    # The steps every node that ended in order reached; a node that died (no meta.json)
    # gives the complete chunks it wrote, the rest of its fields stay zero.
    ended = [p for p in staying if p.meta is not None]
    for (i, role), part in agent_parts.items():
        if part.meta is None:
            missing.append(names.node_fqn(sc.agent_names[i], role_node[role]))
    reached = ([p.rows for p in ended or staying]
               + ([sim.rows] if sim is not None else []))
    steps = min(reached) if reached else 0
    period = sc.timing.control_period_s
    layout_fields = trace_layout.fields_for(sc)
    shapes = trace_layout.row_shapes(n, layout_fields)
    memory = MemorySink(shapes) if keep_trace else None
    summary = summary_for(sc, windows)
    for e in lost:
        # Scored up to the first row its nodes did not write (a killed node's last chunk).
        i = sc.agent_index(e['agent'])
        rows = [p.rows for (a, _), p in agent_parts.items() if a == i]
        summary.mark_lost(i, float(e['t_s']), e['why'],
                          removed_s=min([float(e['t_s'])] + [r * period for r in rows]))
    sinks = [summary] + [every_nth(s, trace_every) for s in (trace_sink, memory)
                         if s is not None]
    rows = ChunkBuffer(shapes, sinks, chunk_rows=CHUNK_ROWS)
    schedule = None if sim is not None else FaultSchedule(sc)
    for start in range(0, steps, CHUNK_ROWS):
        stop = min(steps, start + CHUNK_ROWS)
        count = stop - start
        chunk = {k: v[:count] for k, v in rows.arrays.items()}
        if sim is not None:
            for name in (trace_layout.TIME_FIELD,) + tuple(
                    f.name for f in trace_layout.role_fields(trace_layout.SIMULATOR,
                                                         layout_fields)):
                chunk[name][:] = sim.read(name, start, stop)
        else:
            # The simulator died: the states its controllers received, the scheduled faults.
            chunk['t_s'][:] = np.arange(start, stop) * period
            chunk['fault_k'][:] = [schedule.factors(k * period) for k in range(start, stop)]
        for (i, role), part in agent_parts.items():
            fields = trace_layout.role_fields(role, layout_fields)
            if sim is None and role == trace_layout.CONTROLLER:
                fields += (trace_layout.RECEIVED_STATE,)
            for f in fields:
                values = part.read(f.name, start, stop)[:, 0]
                if f is trace_layout.RECEIVED_STATE:
                    got = len(values)
                    for name, part_of_state in (('pos_w_m', POS), ('vel_w_m_s', VEL),
                                                ('euler_rad', EULER),
                                                ('omega_b_rad_s', OMEGA)):
                        chunk[name][:got, i] = values[:, part_of_state]
                        chunk[name][got:, i] = 0
                else:
                    chunk[f.name][:len(values), i] = values
                    chunk[f.name][len(values):, i] = 0
        rows.rows = count
        rows.flush()
    return MergedTrace(parts=parts, agent_parts=agent_parts, simulator=sim, steps=steps,
                       summary=summary, memory=memory, missing=missing)


def realtime_block(sc, sim, agent_parts: dict) -> dict | None:
    """The summary's ``realtime`` block (quav_sim.run.timing_stats.realtime_summary) from the
    simulator's record and the controllers' neighbour counts, or None without the record."""
    record = RealTimeRecord.load(sim.directory)
    if record is None:
        return None
    edges = {}
    for (i, role), part in sorted(agent_parts.items()):
        if role != trace_layout.CONTROLLER or 'neighbour_age_steps' not in part.shapes:
            continue
        rows = part.rows
        ages = part.read('neighbour_age_steps', 0, rows)[:, 0]
        missed = part.read('neighbour_missed', max(rows - 1, 0), rows)[:, 0]
        for link in network_links(sc, (i,)):
            j = link.sender
            name = f'{sc.agent_names[j]}->{sc.agent_names[i]}'
            edges[name] = {'ages_steps': ages[:, j], 'lost': int(missed[-1, j]) if rows else 0,
                           'due': rows - link.delay_steps}
    return realtime_summary(record, sc.agent_names, edges)
