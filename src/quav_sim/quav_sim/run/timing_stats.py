"""What a run on the wall clock measured: per agent the latency from a state's stamp to its
command being applied and the deadline misses, per directed edge the age of the neighbour data
used and the samples lost, and the simulator's lateness against the wall clock. Pure numpy, from
the arrays a real-time run keeps per step:

* ``lateness_s`` (steps,): how late [s] the simulator sent state k + 1 (the result of step k,
  from state k) against its time ``t0 + (k + 1) h`` (0 or more);
* ``applied_step`` (steps, n): the stamp (a step) of the newest command each agent's plant had
  when it integrated step k (-1: none yet): on time it is k, the answer to state k, and the run
  is the lockstep run; a **deadline miss** is a step where it is older (``applied_step < k``:
  the command of state k was not there by the next control step, the previous one held);
* ``latency_s`` (steps, n): row k, the wall time from state k's stamp on the wall clock
  (``t0 + k h``, when the simulator was due to send it) to the arrival at the simulator of the
  command answering it (NaN: it never came); under one period ``h`` it was in time;
* per edge, the ages [steps] of the data used (NaN: none) and the samples lost.
"""

import os

import numpy as np

# The percentiles a summary gives of a latency or a lateness.
PERCENTILES = (50.0, 99.0, 99.9)


def spread(values_s) -> dict:
    """p50, p99, p99.9 and max [ms] of the finite ``values_s`` [s], and how many (None where
    there are none)."""
    v = np.asarray(values_s, dtype=float)
    v = v[np.isfinite(v)]
    out = {'count': int(v.size)}
    quantiles = np.percentile(v, PERCENTILES) * 1e3 if v.size else [None] * len(PERCENTILES)
    for p, q in zip(PERCENTILES, quantiles):
        out[f'p{p:g}_ms'] = None if q is None else float(q)
    out['max_ms'] = float(v.max() * 1e3) if v.size else None
    return out


def column_ranks(values_s, quantiles=(0.5, 0.99, 1.0)) -> np.ndarray:
    """Per column of ``values_s`` (steps, m) [s], the nearest-rank quantiles [ms] of its
    finite values (rows: ``quantiles``; NaN where a column has none): one sort, cheap enough
    for a node to call once a second."""
    v = np.asarray(values_s, dtype=float).reshape(len(values_s), -1)
    ordered = np.sort(v, axis=0)                       # NaN last
    count = np.sum(np.isfinite(v), axis=0)
    out = np.full((len(quantiles), v.shape[1]), np.nan)
    for r, q in enumerate(quantiles):
        rank = np.clip(np.ceil(q * count).astype(np.int64) - 1, 0, None)
        has = count > 0
        out[r, has] = ordered[rank[has], np.flatnonzero(has)] * 1e3
    return out


def missed_steps(applied_step: np.ndarray, first_step: int = 0) -> np.ndarray:
    """``(steps, n)`` bool: step ``first_step + row`` was integrated with a command answering
    an older state (a deadline miss, module docstring)."""
    applied = np.asarray(applied_step)
    return applied < np.arange(first_step, first_step + applied.shape[0])[:, None]


def deadline_misses(applied_step: np.ndarray, first_step: int = 0) -> np.ndarray:
    """Per agent (n,), the deadline misses among the rows of ``applied_step`` (steps from
    ``first_step`` on)."""
    return np.sum(missed_steps(applied_step, first_step), axis=0)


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


class RealTimeRecord:
    """The arrays above for a run of ``steps`` steps of ``n`` agents, filled as the real-time
    simulator goes: ``arrived`` when a command comes, ``applied`` when a step is integrated.
    ``latency_s`` is indexed by the step of the state a command answers (NaN: it never came),
    so that a late command is counted whether or not it was ever applied."""

    FILE = 'realtime.npz'

    def __init__(self, steps: int, n: int, period_s: float):
        self.period_s = float(period_s)
        self.lateness_s = np.full(steps, np.nan)
        self.applied_step = np.full((steps, n), -1, dtype=np.int64)
        self.latency_s = np.full((steps, n), np.nan, dtype=np.float32)
        self.steps_done = 0

    def arrived(self, agent: int, step: int, latency_s: float) -> None:
        """The command of ``agent`` answering state ``step`` came ``latency_s`` after that
        state's time on the wall clock."""
        self.latency_s[step, agent] = latency_s

    def applied(self, step: int, applied_step: np.ndarray, lateness_s: float) -> None:
        """Step ``step`` integrated ``lateness_s`` late with the commands of ``applied_step``."""
        self.applied_step[step] = applied_step
        self.lateness_s[step] = lateness_s
        self.steps_done = step + 1

    def window(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lateness, applied_step, latency) of the steps ``start:stop``."""
        return (self.lateness_s[start:stop], self.applied_step[start:stop],
                self.latency_s[start:stop])

    def misses(self, start: int, stop: int) -> np.ndarray:
        """Per agent, the deadline misses among the steps ``start:stop``."""
        return deadline_misses(self.applied_step[start:stop], start)

    def save(self, directory: str) -> str:
        """Write the steps done to ``<directory>/realtime.npz`` (atomically); its path."""
        k = self.steps_done
        path = os.path.join(directory, self.FILE)
        with open(path + '.partial', 'wb') as stream:
            np.savez(stream, period_s=self.period_s, lateness_s=self.lateness_s[:k],
                     applied_step=self.applied_step[:k], latency_s=self.latency_s[:k])
        os.replace(path + '.partial', path)
        return path

    @classmethod
    def load(cls, directory: str) -> 'RealTimeRecord | None':
        """The record a run saved in ``directory``, or None when there is none."""
        path = os.path.join(directory, cls.FILE)
        if not os.path.isfile(path):
            return None
        with np.load(path) as data:
            k, n = data['applied_step'].shape
            record = cls(k, n, float(data['period_s']))
            record.lateness_s[:] = data['lateness_s']
            record.applied_step[:] = data['applied_step']
            record.latency_s[:] = data['latency_s']
        record.steps_done = k
        return record


# A real-time run "kept up" when the simulator's lateness stayed under one control period at
# p99.9 and fewer than this fraction of the commands missed their deadline.
KEPT_UP_MISS_FRACTION = 0.001


def realtime_summary(record: RealTimeRecord, agents, edges: dict) -> dict:
    """The summary's ``realtime`` block of a run: ``simulator_lateness``, per agent ``agents``
    (agent_timing), per directed edge ``'sender->receiver'`` of ``edges`` (its receiver's
    ``ages_steps`` of the data used per step, ``lost`` samples, ``due``: the samples it should
    have had) the age histogram and the loss, and ``kept_up`` with the line that says so."""
    k = record.steps_done
    out = agent_timing(record.lateness_s[:k], record.applied_step[:k], record.latency_s[:k],
                       agents)
    out['steps'] = k
    out['edges'] = {}
    for name, edge in edges.items():
        due = max(int(edge['due']), 0)
        out['edges'][name] = {'age': age_histogram(edge['ages_steps'], record.period_s),
                              'lost': int(edge['lost']), 'due': due,
                              'lost_fraction': int(edge['lost']) / due if due else 0.0}
    misses = sum(a['deadline_misses'] for a in out['agents'].values())
    due = k * len(out['agents'])
    late = out['simulator_lateness']
    p999 = late['p99.9_ms']
    period_ms = record.period_s * 1e3
    out['deadline_miss_fraction'] = misses / due if due else 0.0
    out['kept_up'] = bool(k and p999 is not None and p999 < period_ms
                          and out['deadline_miss_fraction'] < KEPT_UP_MISS_FRACTION)
    out['line'] = realtime_line(out, period_ms)
    return out


def realtime_line(block: dict, period_ms: float) -> str:
    """One line of what a real-time run measured, and whether the host kept up."""
    late = block['simulator_lateness']
    lost = sum(e['lost'] for e in block['edges'].values())
    due = sum(e['due'] for e in block['edges'].values())
    worst = max((a['latency']['p99_ms'] or 0.0 for a in block['agents'].values()),
                default=0.0)
    misses = sum(a['deadline_misses'] for a in block['agents'].values())
    text = (f"real time at {period_ms:g} ms: simulator lateness p99.9 "
            f"{_ms(late['p99.9_ms'])}, max {_ms(late['max_ms'])}; deadline misses {misses} of "
            f"{block['steps'] * len(block['agents'])} ({block['deadline_miss_fraction']:.3%}); "
            f"command latency p99 up to {worst:.2f} ms; neighbour samples lost {lost} of {due}")
    if block['kept_up']:
        return text + ' - the host kept up'
    why = []
    if block['deadline_miss_fraction'] >= KEPT_UP_MISS_FRACTION:
        why.append(f'{block["deadline_miss_fraction"]:.3%} of the commands late, '
                   f'{KEPT_UP_MISS_FRACTION:.1%} allowed: each held the previous one in force')
    if late['p99.9_ms'] is None or late['p99.9_ms'] >= period_ms:
        why.append(f'the simulator fell behind the wall clock by more than a period '
                   f'({_ms(late["p99.9_ms"])} at p99.9)')
    return text + ' - the host did NOT keep up (' + '; '.join(why) + ')'


def _ms(value) -> str:
    return '-' if value is None else f'{value:.2f} ms'
