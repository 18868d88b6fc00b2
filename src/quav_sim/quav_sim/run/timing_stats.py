"""What a run on the wall clock measured: per agent the latency from a state's stamp to its
command being applied and the deadline misses, per directed edge the age of the neighbour data
used and the samples lost, and the simulator's lateness against the wall clock. Pure numpy, from
the arrays a real-time run keeps per step:

* ``lateness_s`` (steps,): how late [s] the simulator integrated step k (from state k, out at
  ``t0 + k h``, to state k + 1, due at ``t0 + (k + 1) h``) against that schedule (0 or more);
* ``applied_step`` (steps, n): the stamp (a step) of the newest command each agent's plant had
  when it integrated step k (-1: none yet): on time it is k, the answer to state k, and the run
  is the lockstep run; a **deadline miss** is a step where it is older (``applied_step < k``:
  the command of state k was not there by the next control step, the previous one held);
* ``latency_s`` (steps, n): for a command applied first at step k, the wall time from the
  publication of the state it answers to its arrival at the simulator (NaN at other steps);
* per edge, the ages [steps] of the data used (NaN: none) and the samples lost.
"""

import numpy as np

# The percentiles a summary gives of a latency or a lateness.
PERCENTILES = (50.0, 99.0, 99.9)


def spread(values_s) -> dict:
    """p50, p99, p99.9 and max [ms] of the finite ``values_s`` [s], and how many (None where
    there are none)."""
    v = np.asarray(values_s, dtype=float)
    v = v[np.isfinite(v)]
    out = {'count': int(v.size)}
    for p in PERCENTILES:
        out[f'p{p:g}_ms'] = float(np.percentile(v, p) * 1e3) if v.size else None
    out['max_ms'] = float(v.max() * 1e3) if v.size else None
    return out


def deadline_misses(applied_step: np.ndarray) -> np.ndarray:
    """Per agent (n,), the steps k whose newest command answers a state older than k (module
    docstring)."""
    applied = np.asarray(applied_step)
    return np.sum(applied < np.arange(applied.shape[0])[:, None], axis=0)


def age_histogram(ages_steps, period_s: float) -> dict:
    """The ages [steps] of one edge's data used (NaN: none used at that step) as a histogram:
    ``{'steps': [...], 'count': [...]}`` per whole step, ``ms`` the same ages in
    milliseconds, ``unused`` the steps without data, p50 / p99 / max in steps."""
    a = np.asarray(ages_steps, dtype=float)
    used = a[np.isfinite(a)].astype(np.int64)
    steps, count = np.unique(used, return_counts=True)
    return {'steps': steps.tolist(), 'ms': (steps * period_s * 1e3).tolist(),
            'count': count.tolist(), 'unused': int(a.size - used.size),
            'p50_steps': float(np.percentile(used, 50)) if used.size else None,
            'p99_steps': float(np.percentile(used, 99)) if used.size else None,
            'max_steps': int(used.max()) if used.size else None}


def agent_timing(lateness_s, applied_step, latency_s, agents) -> dict:
    """The per-agent block and the simulator's lateness of a summary:
    ``{'simulator_lateness': spread, 'agents': {name: {'latency': spread, 'deadline_misses':
    int, 'deadline_miss_fraction': float}}}``."""
    applied = np.asarray(applied_step)
    latency = np.asarray(latency_s, dtype=float)
    misses = deadline_misses(applied)
    due = applied.shape[0]
    return {'simulator_lateness': spread(lateness_s),
            'agents': {name: {'latency': spread(latency[:, i]),
                              'deadline_misses': int(misses[i]),
                              'deadline_miss_fraction': (float(misses[i]) / due if due
                                                         else 0.0)}
                       for i, name in enumerate(agents)}}
