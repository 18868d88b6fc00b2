"""Files a run leaves behind: the summary JSON and the trace NPZ, and the check before step 0
that every output path can be written (quav_sim.run.output_paths)."""

import json
import os

import numpy as np

from quav_core import jit
from quav_core.trace_layout import trace_metadata
from quav_core.trace_store import raw_to_npz, remove_raw

from quav_sim.run.engine import RunResult


def summary_dict(result: RunResult) -> dict:
    """The summary of a run in the documented JSON layout (its scores computed online)."""
    sc = result.scenario
    simulated = result.steps_done * sc.timing.control_period_s
    out = {
        'controller': result.controller,
        'mode': result.mode,
        'scenario': sc.name,
        'duration_s': simulated,
        'control_period_s': sc.timing.control_period_s,
        'neighbour_delay_steps': sc.timing.neighbour_delay_steps,
        'wall_s': result.wall_s,
        'kernel_backend': jit.backend(),
        'real_time_factor': simulated / result.wall_s if result.wall_s > 0 else None,
        'completed': result.diverged is None,
        'diverged': None if result.diverged is None else {
            'agent': result.diverged.agent, 't_s': result.diverged.t_s,
            'what': result.diverged.what},
        'agents': result.agents,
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


# The entries of a trace file that describe it rather than hold steps (quav_core.trace_layout
# trace_metadata): the agents of axis 1, and the JSON text of the whole description.
AGENTS_ENTRY, METADATA_ENTRY = 'agents', 'metadata_json'
METADATA_ENTRIES = (AGENTS_ENTRY, METADATA_ENTRY)


def metadata_arrays(agent_names, names, provenance: dict | None = None
                    ) -> dict[str, np.ndarray]:
    """The describing entries of a trace of the fields ``names`` (``METADATA_ENTRIES``), with
    the run's provenance (quav_sim.run.provenance) when given."""
    meta = trace_metadata(agent_names, names)
    if provenance is not None:
        meta['provenance'] = provenance
    return {AGENTS_ENTRY: np.array(list(agent_names), dtype=str),
            METADATA_ENTRY: np.array(json.dumps(meta, indent=1))}


def write_trace(path: str, trace: dict, agent_names=None, provenance: dict | None = None
                ) -> None:
    """Write the trace arrays as an uncompressed ``.npz``; with ``agent_names``, also the
    entries that describe it (``metadata_arrays``)."""
    arrays = dict(trace)
    if agent_names is not None:
        arrays.update(metadata_arrays(agent_names, list(trace), provenance))
    def write(tmp):
        with open(tmp, 'wb') as stream:
            np.savez(stream, **arrays)
    _atomic_write(path, write)


def write_outputs(summary: dict, summary_path: str | None = None,
                  trace_path: str | None = None, raw_trace_dir: str | None = None,
                  trace: dict | None = None) -> list[str]:
    """Write the summary and the trace (from the raw rows in ``raw_trace_dir``, else from
    the arrays ``trace``), each on its own: a failure of one does not stop the other. Returns
    one line per file that could not be written, saying what was lost and what was kept."""
    lost = []
    if summary_path:
        try:
            write_summary(summary_path, summary)
        except OSError as exc:
            lost.append(f'the summary could not be written to {summary_path} ({exc}); '
                        'its table follows on stdout')
    if trace_path:
        agents = list(summary.get('agents', {}))
        prov = summary.get('provenance')
        try:
            if raw_trace_dir is not None:
                raw_to_npz(raw_trace_dir, trace_path, extra=lambda names: metadata_arrays(
                    agents, names, prov))
                remove_raw(raw_trace_dir)
            elif trace is not None:
                write_trace(trace_path, trace, agents, prov)
        except OSError as exc:
            kept = (f'; its rows are kept in {raw_trace_dir} (quav_core.trace_store.'
                    'raw_to_npz converts them)' if raw_trace_dir is not None else '')
            lost.append(f'the trace could not be written to {trace_path} ({exc}){kept}')
    return lost
