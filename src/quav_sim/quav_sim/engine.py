"""The in-process engine: the whole closed loop of a scenario in one process, without ROS.

Each control step k at ``t = k * period``, in the order the distributed system follows
(DESIGN 2.2):

1. guard the plant state x_k;
2. every controller computes the errors it shares (``local_errors``);
3. every controller takes its neighbours' errors of step k - d (zeros before step d) and
   computes its command;
4. guard the command; every detector evaluates its residual and advances its observer;
5. the plant integrates to k + 1 with the command held and the faults in force at t_k.
"""

from collections import deque
from dataclasses import dataclass, field
import gc
import time
from typing import Callable

import numpy as np

from quav_controller.factory import make_controller
from quav_controller.interface import ERROR_ROWS
from quav_controller.neighbour_exchange import NeighbourTable
from quav_fault_detector.detector import FaultDetector
from quav_core.config import resolve_delay, Scenario
from quav_core import jit
from quav_core.errors import DivergenceError
from quav_core.state_layout import EULER, OMEGA, POS, VEL
from quav_sim.faults import FaultSchedule
from quav_sim.guard import check_command, check_state
from quav_sim.plant import advance, initial_state, QuadrotorFleet

# Trace arrays: name -> per-step shape after (n,). Documented in the README.
TRACE_FIELDS: dict[str, tuple[tuple[int, ...], type]] = {
    'pos_w_m': ((3,), float),
    'vel_w_m_s': ((3,), float),
    'euler_rad': ((3,), float),
    'omega_b_rad_s': ((3,), float),
    'pos_ref_w_m': ((3,), float),
    'euler_ref_rad': ((3,), float),
    'thrust_n': ((), float),
    'torque_b_nm': ((3,), float),
    'residual_norm': ((), float),
    'threshold': ((), float),
    'exceeded': ((), bool),
    'alarm': ((), bool),
    'fault_k': ((4,), float),
    'nussbaum_xi': ((3,), float),
    'nussbaum_zeta': ((3,), float),
}


@dataclass
class RunResult:
    """What a run produced. ``trace`` holds the completed steps only."""

    scenario: Scenario
    controller: str
    trace: dict[str, np.ndarray]
    wall_s: float
    diverged: DivergenceError | None = None
    mode: str = 'in-process'
    extra: dict = field(default_factory=dict)

    @property
    def steps_done(self) -> int:
        """Number of control steps completed."""
        return int(self.trace['t_s'].shape[0])


def allocate_trace(steps: int, n: int) -> dict[str, np.ndarray]:
    """Empty trace arrays for ``steps`` steps of ``n`` agents."""
    trace = {'t_s': np.zeros(steps)}
    for name, (shape, dtype) in TRACE_FIELDS.items():
        trace[name] = np.zeros((steps, n) + shape, dtype=dtype)
    return trace


def trim_trace(trace: dict[str, np.ndarray], steps: int) -> dict[str, np.ndarray]:
    """The first ``steps`` rows of every trace array."""
    return {k: v[:steps] for k, v in trace.items()}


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
        scenario = resolve_delay(scenario, distributed=False)
        self.scenario = scenario
        self.controller_kind = controller or scenario.controller.type
        n = scenario.n_agents
        indices = tuple(range(n))
        veh = scenario.vehicle
        self.plant = QuadrotorFleet(veh.mass_kg, veh.gravity_m_s2, np.array(veh.inertia_kg_m2))
        self.substeps = int(round(scenario.timing.control_period_s
                                  / scenario.timing.plant_step_s))
        self.faults = FaultSchedule(scenario)
        self.controller = make_controller(scenario, indices, self.controller_kind)
        self.detector = FaultDetector(scenario, indices)
        self.neighbours = NeighbourTable(np.asarray(scenario.graph.adjacency))
        self.state = initial_state(scenario.agents)
        warm_up_kernels(scenario, self.controller_kind)

    def run(self, duration_s: float | None = None,
            progress: Callable[[float], None] | None = None,
            progress_every: int = 1000) -> RunResult:
        """Run to ``duration_s`` (default: the scenario's); never raises DivergenceError."""
        sc = self.scenario
        period = sc.timing.control_period_s
        steps = sc.steps if duration_s is None else int(round(duration_s / period))
        n = sc.n_agents
        names = sc.agent_names
        delay = sc.timing.neighbour_delay_steps
        history: deque[np.ndarray] = deque(maxlen=delay + 1)
        zeros = np.zeros((n, ERROR_ROWS, 3))
        trace = allocate_trace(steps, n)
        states = np.zeros((steps, n, 12))
        ctrl, det, plant = self.controller, self.detector, self.plant
        diverged = None
        # The long-lived objects made so far (numba's and numpy's modules, the scenario) need
        # no scanning by the cyclic collector: without this, its periodic full collections
        # cost about 15 % of a step.
        gc.freeze()
        start = time.perf_counter()
        k = 0
        try:
            for k in range(steps):
                t = k * period
                x = self.state
                check_state(names, t, x, ctrl.reference_at(t)[0], sc.guard)
                own = ctrl.local_errors(t, x)
                history.append(own)
                shared = history[0] if k >= delay else zeros
                cmd = ctrl.step(t, x, own, self.neighbours.sums(shared))
                check_command(names, t, cmd.thrust_n, cmd.torque_b_nm, sc.guard)
                sample = det.step(t, x, cmd.thrust_n, cmd.torque_b_nm)
                factors = self.faults.factors(t)
                states[k] = x
                self._record(trace, k, t, cmd, sample, factors)
                self.state = advance(plant, x, cmd.thrust_n, cmd.torque_b_nm, factors,
                                     sc.limits, period, self.substeps)
                if progress is not None and (k + 1) % progress_every == 0:
                    progress((k + 1) * period)
            else:
                k = steps
        except DivergenceError as exc:
            diverged = exc
        wall = time.perf_counter() - start
        trace['pos_w_m'], trace['vel_w_m_s'] = states[:, :, POS], states[:, :, VEL]
        trace['euler_rad'], trace['omega_b_rad_s'] = states[:, :, EULER], states[:, :, OMEGA]
        return RunResult(scenario=sc, controller=self.controller_kind,
                         trace=trim_trace(trace, k), wall_s=wall, diverged=diverged)

    def _record(self, trace, k, t, cmd, sample, factors) -> None:
        ctrl = self.controller
        trace['t_s'][k] = t
        trace['pos_ref_w_m'][k] = ctrl.reference_at(t)[0]
        trace['euler_ref_rad'][k] = ctrl.attitude_ref_rad
        trace['thrust_n'][k] = cmd.thrust_n
        trace['torque_b_nm'][k] = cmd.torque_b_nm
        trace['residual_norm'][k] = sample.residual_norm
        trace['threshold'][k] = sample.threshold
        trace['exceeded'][k] = sample.exceeded
        trace['alarm'][k] = sample.alarm
        trace['fault_k'][k] = factors
        trace['nussbaum_xi'][k] = ctrl.nussbaum_xi
        trace['nussbaum_zeta'][k] = ctrl.nussbaum_zeta
