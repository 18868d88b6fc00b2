"""The in-process engine: the whole closed loop of a scenario in one process, without ROS.

It composes the three roles for the whole fleet; each control step k at ``t = k * period``, in
the order the distributed system follows (docs/design.md 2.2):

1. the simulator role guards the plant state x_k (its fault factors of t_k come in force);
2. the controller role computes the errors every agent shares and puts them in its inbox;
3. the controller role takes the neighbours' errors of step k - d from the inbox (nothing
   before step d) and computes the commands;
4. the simulator role guards the commands; the detector role evaluates each residual and
   advances its observer;
5. the step's row is recorded; the simulator role integrates to k + 1 with the commands held.

Rows go to a chunk buffer (quav_core.trace_store): the summary's metrics are computed online and
the trace is kept in memory, streamed to disk, or not kept at all, so a run of any length fits
in bounded memory.
"""

from dataclasses import dataclass, field
import gc
import time

import numpy as np
from typing import Callable

from quav_controller.controller_role import ControllerRole
from quav_controller.reduced_attitude import goal_point
from quav_core import jit
from quav_core.config import resolve_delay, Scenario
from quav_core.errors import ConfigError, DivergenceError
from quav_core import trace_layout
from quav_core.trace_store import ChunkBuffer, every_nth, MemorySink, Sink
from quav_fault_detector.detector_role import DetectorRole
from quav_fault_detector.diagnosis import actuator_names
from quav_sim.world.conditions import rotor_faults
from quav_sim.world.faults import FaultSchedule
from quav_sim.run.metrics import DEFAULT_WINDOWS_S, SHAPE_AFTER_S, StreamingSummary
from quav_sim.world.simulator_role import SimulatorRole


@dataclass
class RunResult:
    """What a run produced: its summary scores (``agents``, always), and ``trace`` (the
    completed steps, or None when the trace was not kept in memory)."""

    scenario: Scenario
    controller: str
    steps_done: int
    agents: dict
    wall_s: float
    trace: dict | None = None
    diverged: DivergenceError | None = None
    mode: str = 'in-process'
    extra: dict = field(default_factory=dict)


def fault_onsets_s(scenario: Scenario) -> list[float | None]:
    """The first scheduled fault of each agent [s], on its virtual inputs (``faults``) or on
    a rotor (``rotor_faults``), or None for an agent that stays healthy."""
    schedule, rotor_schedule = FaultSchedule(scenario), rotor_faults(scenario)
    onsets = []
    for i in range(scenario.n_agents):
        times = [t for t in (schedule.onset_s(i), rotor_schedule.onset_s(i)) if t is not None]
        onsets.append(min(times) if times else None)
    return onsets


def summary_for(scenario: Scenario, windows=DEFAULT_WINDOWS_S,
                shape_after_s: float = SHAPE_AFTER_S) -> StreamingSummary:
    """An online summary of ``scenario``'s agents with their scheduled fault onsets and the
    shape error over the edges of its (first) graph from ``shape_after_s`` on."""
    return StreamingSummary(scenario.agent_names, fault_onsets_s(scenario), windows,
                            adjacency=np.asarray(scenario.graph.adjacency),
                            shape_after_s=shape_after_s,
                            actuator_names=actuator_names(scenario.rotors.enabled),
                            three_rotors_leave=(scenario.rotor_loss.enabled
                                                and scenario.rotor_loss.leave_consensus),
                            three_rotors_goal=three_rotors_goal(scenario))


def three_rotors_goal(scenario: Scenario):
    """(goal [m; world], travel time [s]) of an agent on three rotors that switched at a hold
    point, by rotor_loss.action (quav_controller.reduced_attitude.goal_point); None for hold."""
    loss = scenario.rotor_loss
    if not loss.enabled or loss.action == 'hold':
        return None

    def goal(hold_w_m):
        point = goal_point(loss, hold_w_m)
        return point, float(np.linalg.norm(point - hold_w_m)) / loss.transit_speed_m_s
    return goal


def summary_extra(scenario: Scenario, summary: StreamingSummary) -> dict:
    """What the summary says beyond the agents: the formation shape error, and per edge what
    the network model did (with ``network.enabled``)."""
    out = {'formation': summary.formation()}
    union = np.asarray(scenario.graph.adjacency) > 0
    for g in scenario.network.graphs:
        union |= np.asarray(g.adjacency) > 0
    network = summary.network(union)
    if network is not None:
        out['network'] = {'missing_data': scenario.network.missing_data, 'edges': network}
    return out


_WARMED: set[str] = set()


def warm_up_kernels(scenario: Scenario, controller: str | None = None) -> None:
    """Load (or compile) the compiled kernels of a run by stepping a throwaway engine twice.

    Numba loads compiled code at a function's first call, about 2 s for the kernels of a run:
    without this, step 0 of a run would carry it. Once per controller kind and process; does
    nothing when the kernels are built ahead of time or interpreted (quav_core.jit).
    """
    kind = controller or scenario.controller.type
    if not jit.needs_warm_up() or kind in _WARMED:
        return
    _WARMED.add(kind)
    InProcessEngine(scenario, kind).run(duration_s=2 * scenario.timing.control_period_s)


class InProcessEngine:
    """Runs ``scenario`` with the controller ``controller`` (default: the scenario's); its
    constructor loads the compiled kernels (``warm_up_kernels``)."""

    def __init__(self, scenario: Scenario, controller: str | None = None):
        if scenario.distributed.timing != 'lockstep':
            raise ConfigError('distributed.timing', scenario.distributed.timing,
                              "'lockstep' in process (real time is the distributed system's: "
                              'run_formation.py --timing realtime without --in-process)')
        scenario = resolve_delay(scenario, distributed=False)
        self.scenario = scenario
        self.controller_kind = controller or scenario.controller.type
        indices = tuple(range(scenario.n_agents))
        self.simulator = SimulatorRole(scenario)
        self.controllers = ControllerRole(scenario, indices, self.controller_kind)
        self.detectors = DetectorRole(scenario, indices)
        warm_up_kernels(scenario, self.controller_kind)

    @property
    def controller(self):
        """The fleet's controller (quav_controller.interface.FormationController)."""
        return self.controllers.controller

    def run(self, duration_s: float | None = None,
            progress: Callable[[float], None] | None = None,
            progress_every: int = 1000, keep_trace: bool = True, trace_every: int = 1,
            trace_sinks: list[Sink] = (), windows=DEFAULT_WINDOWS_S,
            shape_after_s: float = SHAPE_AFTER_S) -> RunResult:
        """Run to ``duration_s`` (default: the scenario's); never raises DivergenceError.

        ``keep_trace``: return the trace in memory (every ``trace_every``-th step);
        ``trace_sinks``: more receivers of the decimated rows (e.g. a RawTraceWriter).
        """
        sc = self.scenario
        period = sc.timing.control_period_s
        steps = sc.steps if duration_s is None else int(round(duration_s / period))
        shapes = trace_layout.row_shapes(sc.n_agents, trace_layout.fields_for(sc))
        memory = MemorySink(shapes) if keep_trace else None
        summary = summary_for(sc, windows, shape_after_s)
        kept = list(trace_sinks) + ([memory] if memory is not None else [])
        sinks = [summary] + [every_nth(s, trace_every) for s in kept]
        rows = ChunkBuffer(shapes, sinks)
        arrays = rows.arrays
        sim, ctrl, det = self.simulator, self.controllers, self.detectors
        inbox = ctrl.inbox
        diverged = None
        # The long-lived objects made so far (numba's and numpy's modules, the scenario) need
        # no scanning by the cyclic collector: without this, its periodic full collections
        # cost about 15 % of a step.
        gc.freeze()
        start = time.perf_counter()
        k = 0
        try:
            for k in range(steps):
                # The roles' *_arrays entries: every array here is made by a role, C-contiguous
                # float64 of its shape by construction (quav_core.jit.float_array is for
                # arrays from outside).
                x = sim.observe_arrays(k, ctrl.reference_w_m(k))
                own = ctrl.shared_errors_arrays(k, x)
                inbox.put_all(k, own, ctrl.leaving)
                cmd = ctrl.command_arrays(k, x, own)
                sim.accept_arrays(k, cmd.thrust_n, cmd.torque_b_nm)
                sample = det.step_arrays(k, x, cmd.thrust_n, cmd.torque_b_nm)
                r = rows.next_row()
                sim.record(arrays, r, k)
                ctrl.record(arrays, r, k, cmd.thrust_n, cmd.torque_b_nm)
                det.record(arrays, r, sample)
                sim.integrate()
                if progress is not None and (k + 1) % progress_every == 0:
                    progress((k + 1) * period)
            else:
                k = steps
        except DivergenceError as exc:
            diverged = exc
        wall = time.perf_counter() - start
        rows.flush()
        return RunResult(scenario=sc, controller=self.controller_kind, steps_done=k,
                         agents=summary.result(k * period), wall_s=wall,
                         trace=None if memory is None else memory.arrays(), diverged=diverged,
                         extra=summary_extra(sc, summary))
