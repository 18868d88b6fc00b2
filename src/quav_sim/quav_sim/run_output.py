"""Files a run leaves behind: the summary JSON and the trace NPZ."""

import json
import os

import numpy as np

from quav_sim.engine import RunResult
from quav_sim.faults import FaultSchedule
from quav_sim.metrics import DEFAULT_WINDOWS_S, summarize


def summary_dict(result: RunResult, windows=DEFAULT_WINDOWS_S) -> dict:
    """The summary of a run in the documented JSON layout."""
    sc = result.scenario
    schedule = FaultSchedule(sc)
    simulated = result.steps_done * sc.timing.control_period_s
    # A fault scheduled after the end of the run never happened in it.
    onsets = [o if o is not None and o < simulated - 1e-9 else None
              for o in (schedule.onset_s(i) for i in range(sc.n_agents))]
    out = {
        'controller': result.controller,
        'mode': result.mode,
        'scenario': sc.name,
        'duration_s': simulated,
        'control_period_s': sc.timing.control_period_s,
        'neighbour_delay_steps': sc.timing.neighbour_delay_steps,
        'wall_s': result.wall_s,
        'real_time_factor': simulated / result.wall_s if result.wall_s > 0 else None,
        'completed': result.diverged is None,
        'diverged': None if result.diverged is None else {
            'agent': result.diverged.agent, 't_s': result.diverged.t_s,
            'what': result.diverged.what},
        'agents': summarize(result.trace, sc.agent_names, onsets, windows),
    }
    out.update(result.extra)
    return out


def _atomic_write(path: str, write) -> None:
    """Write through a temporary file so that a reader never sees half a file."""
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    tmp = f'{path}.partial'
    write(tmp)
    os.replace(tmp, path)


def write_summary(path: str, summary: dict) -> None:
    """Write the summary JSON (indented, UTF-8)."""
    def write(tmp):
        with open(tmp, 'w', encoding='utf-8') as stream:
            json.dump(summary, stream, indent=2)
            stream.write('\n')
    _atomic_write(path, write)


def write_trace(path: str, trace: dict) -> None:
    """Write the trace arrays as an uncompressed ``.npz``."""
    def write(tmp):
        with open(tmp, 'wb') as stream:
            np.savez(stream, **trace)
    _atomic_write(path, write)
