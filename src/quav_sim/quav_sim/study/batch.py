"""Many runs stepped together as one fleet: the batches of a Monte Carlo campaign.

Runs whose fleet-wide settings agree (``batch_key``: timing, vehicle, controller type and its
weights, detector gains, guard, limits, sensor channels, wind, rotors, ...) are merged into one
scenario (``merge``): each run's agents a block of their own, named ``r<j>_<name>``, its graph
a diagonal block of the fleet's adjacency (no edge between runs), its faults, rotor faults,
disturbances and sensor overrides renamed onto its agents, and each agent's random streams
keyed by its own run's seed and index (quav_sim.world.sensors.stream_keys_of); the controller gains
and the detector floor may differ between runs (per-agent rows of their kernels' parameters).
The merged fleet runs through the very roles of the in-process engine, vectorised across every
agent of the batch; the arithmetic of each agent is that of its run alone (sums over
neighbours run over a run's own edges, in the same order), so a run of a batch equals the same
run alone.

A run that diverges stops alone (``BatchedEngine``): the guard of a batch collects each run's
first divergence instead of raising (quav_sim.world.guard.DivergenceCollector), its summary keeps
the steps before it (those the run alone completes), and its agents are parked for the rest of
the batch (held at their reference at rest, hover thrust), out of every check and score.
Scores are computed online per run (quav_sim.run.metrics.StreamingSummary); traces only for the
runs asked for.
"""

import dataclasses
import gc
import json
import time
from typing import Callable, Sequence

import numpy as np

from quav_controller.controller_role import ControllerRole
from quav_controller.factory import controller_class
from quav_controller.network_inbox import network_links
from quav_core.agent_vehicles import agent_bodies, agent_gains
from quav_core.config import (EdgeOverride, LinkLoss, Network, resolve_delay, Scenario,
                              scenario_to_dict)
from quav_core import trace_layout
from quav_core.errors import DivergenceError
from quav_core.state_layout import EULER0, POS0, STATE_SIZE
from quav_core.trace_store import ChunkBuffer, MemorySink
from quav_fault_detector.detector_role import DetectorRole
from quav_fault_detector.factory import detector_class
from quav_sim.run.engine import RunResult, summary_extra, summary_for, warm_up_kernels
from quav_sim.world.guard import DivergenceCollector
from quav_sim.run.metrics import DEFAULT_WINDOWS_S, SHAPE_AFTER_S
from quav_sim.world.simulator_role import SimulatorRole

# The parts of a scenario that may differ between the runs of one batch: per-agent data.
# Everything else is the batch's (``batch_key``); ``distributed`` does not act in process.
PER_RUN_KEYS = ('name', 'agents', 'graph', 'faults', 'rotor_faults', 'disturbances', 'seed',
                'distributed')
# Per-run values inside a section of the batch's: each agent gets its run's (set_gains,
# set_floor of the controller and the detector).
PER_RUN_FIELDS = (('controller', 'gains'), ('detector', 'floor'))
# With the network model on: what each run's links take from its network section (merged as
# explicit per-link edges; its delay timing.neighbour_delay_steps too).
PER_RUN_NETWORK_KEYS = ('loss', 'jitter_steps', 'edges', 'cuts')


def batch_key(scenario: Scenario, controller: str | None = None) -> str | None:
    """What runs must share to be stepped as one fleet (a JSON text), or None for a scenario
    that runs alone: a plugin controller without a ``divergence`` slot (a run of a batch that
    diverges must stop alone: docs/plugins.md). A plugin without ``set_gains`` (controller) or
    ``set_floor`` (detector) batches only with runs of the same gains or floor. With the
    network model on, each run's links (delay, jitter, loss, cuts: ``network_links``) are its
    own; the batch shares the policy, the age limit, the ordering and the times of the graph
    switches."""
    ctrl_cls = controller_class(scenario, controller)
    if not hasattr(ctrl_cls, 'divergence'):
        return None
    per_run = {('controller', 'gains'): hasattr(ctrl_cls, 'set_gains'),
               ('detector', 'floor'): hasattr(detector_class(scenario), 'set_floor')}
    sc = resolve_delay(scenario, distributed=False)
    raw = scenario_to_dict(sc)
    for key in PER_RUN_KEYS:
        raw.pop(key)
    raw['sensors'].pop('agents')
    for section, key in PER_RUN_FIELDS:
        if per_run[(section, key)]:
            raw[section].pop(key)
    raw['controller']['type'] = controller or sc.controller.type
    if sc.network.enabled:
        net = raw['network']
        for key in PER_RUN_NETWORK_KEYS:
            net.pop(key)
        net['graphs'] = [g['time_s'] for g in net['graphs']]
        raw['timing'].pop('neighbour_delay_steps')
    return json.dumps(raw, sort_keys=True)


def _merged_network(runs: Sequence[Scenario], firsts: list[int]) -> Network:
    """The network section of a batch: every link of every run an explicit edge of the merged
    fleet (its delay, jitter and loss as in its run), the cuts renamed onto the runs' agents,
    each graph switch the block-diagonal join of the runs' graphs at that time."""
    base = runs[0].network
    n = sum(sc.n_agents for sc in runs)
    edges, cuts = [], []
    for j, sc in enumerate(runs):
        names = sc.agent_names
        for link in network_links(sc, tuple(range(sc.n_agents))):
            edges.append(EdgeOverride(
                sender=run_agent_name(j, names[link.sender]),
                receiver=run_agent_name(j, names[link.receiver]),
                delay_steps=link.delay_steps, jitter_steps=link.jitter_steps,
                loss=LinkLoss(model=link.loss, probability=link.loss_probability,
                              good=link.loss_good, bad=link.loss_bad,
                              good_to_bad=link.good_to_bad, bad_to_good=link.bad_to_good)))
        cuts += [dataclasses.replace(c, agents=tuple(run_agent_name(j, a) for a in c.agents))
                 for c in sc.network.cuts]
    graphs = []
    for g, switch in enumerate(base.graphs):
        adjacency = np.zeros((n, n))
        for sc, first in zip(runs, firsts):
            m = sc.n_agents
            adjacency[first:first + m, first:first + m] = np.asarray(
                sc.network.graphs[g].adjacency)
        graphs.append(dataclasses.replace(switch, adjacency=tuple(map(tuple,
                                                                       adjacency.tolist()))))
    # Every link explicit: the defaults (loss, jitter) act on none.
    return dataclasses.replace(base, edges=tuple(edges), cuts=tuple(cuts), graphs=tuple(graphs),
                               loss=LinkLoss(), jitter_steps=0)


def run_agent_name(run: int, name: str) -> str:
    """The name in a merged fleet of agent ``name`` of the batch's run ``run``."""
    return f'r{run}_{name}'


def merge(scenarios: Sequence[Scenario]) -> tuple[Scenario, list[tuple[int, int]]]:
    """One scenario of every agent of ``scenarios`` (each resolved in-process and sharing its
    ``batch_key``; a ValueError otherwise) and each agent's (seed, index) of its random
    streams. Not validated again: each run was, and the merged graph is not connected."""
    if not scenarios:
        raise ValueError('merge needs at least one scenario')
    runs = [resolve_delay(sc, distributed=False) for sc in scenarios]
    keys = {batch_key(sc) for sc in runs}
    if len(keys) != 1 or None in keys:
        raise ValueError('the scenarios of a batch must share their batch_key')
    agents, faults, rotor_faults, disturbances, overrides, streams = [], [], [], [], [], []
    n = sum(sc.n_agents for sc in runs)
    adjacency = np.zeros((n, n), dtype=np.asarray(runs[0].graph.adjacency).dtype)
    first, firsts = 0, []
    for j, sc in enumerate(runs):
        firsts.append(first)
        m = sc.n_agents
        agents += [dataclasses.replace(a, name=run_agent_name(j, a.name)) for a in sc.agents]
        adjacency[first:first + m, first:first + m] = np.asarray(sc.graph.adjacency)
        faults += [dataclasses.replace(f, agent=run_agent_name(j, f.agent)) for f in sc.faults]
        rotor_faults += [dataclasses.replace(f, agent=run_agent_name(j, f.agent))
                         for f in sc.rotor_faults]
        for d in sc.disturbances:
            # A disturbance of every agent acts on every agent of its run only.
            who = sc.agent_names if d.agent is None else (d.agent,)
            disturbances += [dataclasses.replace(d, agent=run_agent_name(j, a)) for a in who]
        overrides += [dataclasses.replace(o, agent=run_agent_name(j, o.agent))
                      for o in sc.sensors.agents]
        streams += [(sc.seed, i) for i in range(m)]
        first += m
    base = runs[0]
    merged = dataclasses.replace(
        base, name=f'batch of {len(runs)}', agents=tuple(agents),
        graph=dataclasses.replace(base.graph, adjacency=tuple(map(tuple, adjacency.tolist()))),
        faults=tuple(faults), rotor_faults=tuple(rotor_faults),
        disturbances=tuple(disturbances),
        sensors=dataclasses.replace(base.sensors, agents=tuple(overrides)))
    if base.network.enabled:
        merged = dataclasses.replace(merged, network=_merged_network(runs, firsts))
    return merged, streams


class _RunSplitter:
    """The trace_store sink of a batch: each run's rows (those before its stop) go to its
    summary and, for the runs asked for, to a trace in memory."""

    def __init__(self, blocks: list[slice], sinks: list[list]):
        self.blocks = blocks
        self.sinks = sinks
        self.stop_step: list[int | None] = [None] * len(blocks)

    def __call__(self, chunk: dict, first_step: int, rows: int) -> None:
        for j, block in enumerate(self.blocks):
            stop = self.stop_step[j]
            limit = rows if stop is None else min(rows, stop - first_step)
            if limit <= 0:
                continue
            part = {name: (a[:limit] if name == trace_layout.TIME_FIELD else a[:limit, block])
                    for name, a in chunk.items()}
            for sink in self.sinks[j]:
                sink(part, first_step, limit)


class BatchedEngine:
    """Runs ``scenarios`` (sharing a ``batch_key``) with the controller ``controller``
    (default: theirs) as one fleet; ``trace_runs``: indices of the runs whose trace is kept."""

    def __init__(self, scenarios: Sequence[Scenario], controller: str | None = None,
                 trace_runs: Sequence[int] = ()):
        self.runs = [resolve_delay(sc, distributed=False) for sc in scenarios]
        self.merged, streams = merge(self.runs)
        self.controller_kind = controller or self.merged.controller.type
        self.trace_runs = set(int(j) for j in trace_runs)
        bad = [j for j in self.trace_runs if not 0 <= j < len(self.runs)]
        if bad:
            raise ValueError(f'trace_runs {bad} not in 0..{len(self.runs) - 1}')
        sc = self.merged
        indices = tuple(range(sc.n_agents))
        self.simulator = SimulatorRole(sc, streams)
        self.controllers = ControllerRole(sc, indices, self.controller_kind, streams)
        self.detectors = DetectorRole(sc, indices)
        self.blocks, first = [], 0
        for run in self.runs:
            self.blocks.append(slice(first, first + run.n_agents))
            first += run.n_agents
        groups = np.concatenate([np.full(run.n_agents, j) for j, run in enumerate(self.runs)])
        self.divergence = DivergenceCollector(groups)
        self.simulator.divergence = self.divergence
        self.controllers.controller.divergence = self.divergence
        # A plugin without set_gains / set_floor batches only runs that share them (batch_key).
        ctrl, det = self.controllers.controller, self.detectors.detector
        for run, block in zip(self.runs, self.blocks):
            if hasattr(ctrl, 'set_gains'):
                ctrl.set_gains(block, run.controller.gains)
                for j in range(run.n_agents):       # an agent's own gains (its own vehicle's)
                    if agent_gains(run, j) is not run.controller.gains:
                        ctrl.set_gains([block.start + j], agent_gains(run, j))
            if hasattr(det, 'set_floor'):
                det.set_floor(block, run.detector.floor)
        self._run_of_agent = groups
        warm_up_kernels(self.runs[0], self.controller_kind)

    def run(self, progress: Callable[[float], None] | None = None, progress_every: int = 1000,
            windows=DEFAULT_WINDOWS_S, shape_after_s: float = SHAPE_AFTER_S,
            run_sinks: Sequence[Sequence] | None = None) -> list[RunResult]:
        """Run every run to its end or its divergence; one RunResult per run, in order (mode
        'batch', ``wall_s`` the batch's wall time, ``extra['batch_runs']`` its size).
        ``run_sinks``: per run, more trace sinks of its own rows (those before its stop)."""
        sc = self.merged
        period = sc.timing.control_period_s
        steps = sc.steps
        # The network counts are kept per slot below, not as (n, n) rows of the whole batch.
        network = sc.network.enabled
        fields = tuple(f for f in trace_layout.fields_for(sc)
                       if f.name not in NETWORK_FIELDS)
        summaries = [summary_for(run, windows, shape_after_s) for run in self.runs]
        memories = {j: MemorySink(trace_layout.row_shapes(self.runs[j].n_agents, fields))
                    for j in self.trace_runs}
        more = [list(v) for v in run_sinks] if run_sinks is not None else [[] for _ in self.runs]
        splitter = _RunSplitter(self.blocks, [[summaries[j]] + ([memories[j]] if j in memories
                                                                 else []) + more[j]
                                              for j in range(len(self.runs))])
        rows = ChunkBuffer(trace_layout.row_shapes(sc.n_agents, fields), [splitter])
        arrays = rows.arrays
        sim, ctrl, det = self.simulator, self.controllers, self.detectors
        inbox = ctrl.inbox
        collector = self.divergence
        diverged: list[DivergenceError | None] = [None] * len(self.runs)
        running = len(self.runs)
        parked = np.zeros(sc.n_agents, dtype=bool)
        hover_n = agent_bodies(sc).weight_n(sc.n_agents)
        yaw_rad = np.array([a.reference.yaw_rad for a in sc.agents])

        counts = (_NetworkCounts(inbox, self.blocks, sorted(self.trace_runs), steps)
                  if network else None)

        def stop(k: int, x_measured: np.ndarray | None) -> int:
            """Stop the runs that diverged at step k; returns how many still run."""
            nonlocal running
            for agent, error in collector.take():
                j = int(self._run_of_agent[agent])
                local = agent - self.blocks[j].start
                diverged[j] = DivergenceError(self.runs[j].agent_names[local], error.t_s,
                                              error.what)
                splitter.stop_step[j] = k
                if counts is not None and k > 0:
                    counts.report(j, summaries[j])
                parked[self.blocks[j]] = True
                running -= 1
            _park(sim.state, parked, ref, yaw_rad)
            if x_measured is not None and x_measured is not sim.state:
                _park(x_measured, parked, ref, yaw_rad)
            return running

        gc.freeze()
        start = time.perf_counter()
        k = 0
        for k in range(steps):
            ref = ctrl.reference_w_m(k)
            if not collector.all_active:
                _park(sim.state, parked, ref, yaw_rad)
            x = sim.observe_arrays(k, ref)
            if collector.found and stop(k, x) == 0:
                break
            own = ctrl.shared_errors_arrays(k, x)
            inbox.put_all(k, own, ctrl.leaving)
            cmd = ctrl.command_arrays(k, x, own)
            thrust, torque = cmd.thrust_n, cmd.torque_b_nm
            if collector.found and stop(k, x) == 0:
                break
            if not collector.all_active:
                thrust, torque = thrust.copy(), torque.copy()
                thrust[parked] = hover_n[parked]
                torque[parked] = 0.0
            sim.accept_arrays(k, thrust, torque)
            if collector.found and stop(k, x) == 0:
                break
            sample = det.step_arrays(k, x, thrust, torque)
            r = rows.next_row()
            sim.record(arrays, r, k)
            ctrl.record(arrays, r, k, thrust, torque)
            det.record(arrays, r, sample)
            if counts is not None:
                counts.take(k)
            sim.integrate()
            if progress is not None and (k + 1) % progress_every == 0:
                progress((k + 1) * period)
        else:
            k = steps
        wall = time.perf_counter() - start
        rows.flush()
        if counts is not None and k > 0:
            for j in range(len(self.runs)):
                if splitter.stop_step[j] is None:
                    counts.report(j, summaries[j])
        results = []
        for j, run in enumerate(self.runs):
            done = splitter.stop_step[j]
            done = k if done is None else done
            results.append(RunResult(
                scenario=run, controller=self.controller_kind, steps_done=done,
                agents=summaries[j].result(done * period), wall_s=wall,
                trace=self._trace(j, memories, counts, done),
                diverged=diverged[j], mode='batch',
                extra={**summary_extra(run, summaries[j]), 'batch_runs': len(self.runs),
                       'post_fault': summaries[j].post_fault()}))
        return results

    @staticmethod
    def _trace(j: int, memories: dict, counts, steps: int) -> dict | None:
        if j not in memories:
            return None
        trace = memories[j].arrays()
        if counts is not None:
            trace.update(counts.trace(j, steps))
        return trace


NETWORK_FIELDS = tuple(f.name for f in trace_layout.network_fields(1))


class _NetworkCounts:
    """What the network model did in each run of a batch, as of its last recorded row: per slot
    of the fleet's inbox (receiver, incoming edge) the samples lost, the steps without fresh
    data and the largest age used, handed to a run's summary as its own (n, n) arrays."""

    def __init__(self, inbox, blocks: list[slice], traced: Sequence[int], steps: int):
        self.inbox = inbox
        self.blocks = blocks
        self.missed = inbox.missed.copy()
        self.stale = inbox.stale.copy()
        self.max_age = np.full(inbox.age_steps.shape, -np.inf)
        self._slots = []
        for block in blocks:
            rows, cols = inbox.live_rows, inbox.live_cols
            mine = (rows >= block.start) & (rows < block.stop)
            self._slots.append(((rows[mine], cols[mine]),
                                (rows[mine] - block.start,
                                 inbox.live_senders[mine] - block.start)))
        # The traced runs' trace fields, as a run alone records them (quav_core.trace_layout).
        self.rows = {}
        for j in traced:
            m = blocks[j].stop - blocks[j].start
            self.rows[j] = {f.name: np.zeros((steps, m, m), dtype=f.dtype)
                            for f in trace_layout.network_fields(m)}

    def take(self, k: int) -> None:
        """After row ``k`` is recorded: its counts (the age's maximum ignores NaN: none
        used), and the traced runs' rows."""
        inbox = self.inbox
        np.copyto(self.missed, inbox.missed)
        np.copyto(self.stale, inbox.stale)
        np.fmax(self.max_age, inbox.age_steps, out=self.max_age)
        for j, rows in self.rows.items():
            inbox.write_counts(rows, k, *self._slots[j])

    def trace(self, j: int, steps: int) -> dict:
        """The traced run ``j``'s network fields of its first ``steps`` rows."""
        return {name: a[:steps] for name, a in self.rows[j].items()}

    def report(self, j: int, summary) -> None:
        """Run ``j``'s counts into its summary."""
        block = self.blocks[j]
        m = block.stop - block.start
        src, dest = self._slots[j]
        out = []
        for q, empty in ((self.missed, 0), (self.stale, 0), (self.max_age, -np.inf)):
            local = np.full((m, m), empty, dtype=q.dtype)
            local[dest] = q[src]
            out.append(local)
        summary.set_network(*out)


def _park(state: np.ndarray, parked: np.ndarray, pos_ref_w_m: np.ndarray,
          yaw_rad: np.ndarray) -> None:
    """Hold the parked agents' states at their reference position, at rest, level."""
    if not parked.any():
        return
    held = np.zeros((int(parked.sum()), STATE_SIZE))
    held[:, POS0:POS0 + 3] = pos_ref_w_m[parked]
    held[:, EULER0 + 2] = np.broadcast_to(yaw_rad, parked.shape)[parked]
    state[parked] = held
