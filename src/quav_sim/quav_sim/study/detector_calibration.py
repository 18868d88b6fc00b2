"""Calibrating the detector's floor on fault-free runs: the statistic, the trace sink, the edit.

The detector declares a fault when ``|r(t)| > chi(t) + floor`` (quav_fault_detector.threshold),
and it does not act on the loop: a run's residual is the same whatever the floor. So one run
gives the alarm time of every floor at once: the first step where the *excess*
``e(t) = |r(t)| - chi(t)`` is above the floor. A floor gives no false alarm on a fault-free run
exactly when it is at least ``m = max over t and agents of e(t)``.

:class:`ExcessTracker` is a trace sink (quav_core.trace_store) that keeps, per agent, the
maximum of ``e`` (and when it happened), its maximum before the agent's fault onset, and the
first crossing at or after the onset of each floor of a grid: a few numbers per agent whatever
the run's length. :func:`order_quantile` and :func:`calibrated_floor` turn the per-run maxima
into the floor; :func:`tradeoff` gives false alarms and detection delays over a grid of
floors; :func:`edit_floor_line` writes a floor into a scenario file, changing nothing else.

Imports numpy only (no kernels), so that the command line answers bad input at once.
"""

from dataclasses import dataclass
from decimal import Decimal, ROUND_CEILING
import math
import re
from typing import Sequence

import numpy as np

# As quav_sim.world.faults: a fault scheduled at time_s is in force from the step with t >= time_s.
TIME_TOLERANCE_S = 1e-9
QUANTILE_METHOD = 'inverted_cdf'
CALIBRATION_MARK = '# floor calibrated by scripts/calibrate_detector.py'


def order_quantile(values: Sequence[float], fraction: float) -> tuple[float, int]:
    """The empirical ``fraction``-quantile of ``values`` and its rank (1-based).

    It is the k-th smallest value with ``k = ceil(fraction * N)``: the smallest of the values
    that at least a fraction ``fraction`` of the values do not exceed (numpy's
    ``method='inverted_cdf'``). numpy's ``'higher'`` would give rank
    ``ceil(fraction * (N - 1)) + 1``, the largest value for N = 20 and 0.95: also true, but
    more conservative than the claim needs.
    """
    v = np.sort(np.asarray(values, dtype=float))
    if v.ndim != 1 or v.size == 0:
        raise ValueError('order_quantile: expected a non-empty 1-D sequence')
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f'order_quantile: fraction must be in (0, 1], got {fraction}')
    # The tolerance keeps 0.95 * 20 = 19 (in floating point) rank 19, not 20.
    k = min(v.size, max(1, math.ceil(fraction * v.size - 1e-9)))
    return float(v[k - 1]), k


def round_up(value: float, digits: int = 4) -> float:
    """``value`` rounded up to ``digits`` significant digits (so never below ``value``)."""
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'round_up: expected a positive finite number, got {value}')
    d = Decimal(repr(value))
    step = Decimal(1).scaleb(d.adjusted() - digits + 1)
    rounded = float((d / step).to_integral_value(rounding=ROUND_CEILING) * step)
    return max(rounded, value)


@dataclass(frozen=True)
class Calibration:
    """The floor from the per-run maxima ``m_r``: ``margin`` times their ``fraction``-quantile
    (:func:`order_quantile`), rounded up to 4 significant digits."""

    floor: float
    quantile: float
    rank: int
    runs: int
    fraction: float
    margin: float


def calibrated_floor(run_maxima: Sequence[float], fraction: float, margin: float
                     ) -> Calibration:
    """The :class:`Calibration` of the per-run maxima of the excess (one value per run)."""
    if not math.isfinite(margin) or margin <= 0.0:
        raise ValueError(f'calibrated_floor: margin must be positive, got {margin}')
    q, k = order_quantile(run_maxima, fraction)
    if q <= 0.0:
        raise ValueError(f'the residual never rose above chi(t) on {k} of the runs '
                         f'(quantile {q:.3g}): any positive floor gives them no false alarm')
    return Calibration(floor=round_up(margin * q), quantile=q, rank=k,
                       runs=len(run_maxima), fraction=fraction, margin=margin)


def false_alarms(maxima: np.ndarray, floor: float) -> np.ndarray:
    """Alarms at ``floor`` of the entries of ``maxima`` (maxima of the excess): the detector's
    rule, ``|r| > chi + floor`` at some step, is ``max(|r| - chi) > floor``."""
    return np.asarray(maxima) > floor


class ExcessTracker:
    """A trace sink keeping, per agent, what the alarm of any floor needs.

    ``floor``: the scenario's floor in the run (the trace's ``threshold`` is chi + floor);
    ``onsets_s``: each agent's fault onset in the run [s] or None (a healthy agent);
    ``grid``: floors whose first crossing at or after the onset is wanted (faulty agents);
    ``settle_s``: also keep the maximum from this time on.

    After the run: ``max`` (n,) and ``max_t_s`` (n,), the largest excess and its time;
    ``pre_onset_max`` (n,), the largest excess before the agent's onset (the whole run for a
    healthy agent: a floor below it raises a false alarm); ``settled_max`` (n,);
    ``crossing_s`` (n, G), the first time at or after the onset where the excess is above
    each grid floor (NaN: never, or a healthy agent); ``t_end_s``, the last step seen.
    """

    def __init__(self, n_agents: int, floor: float,
                 onsets_s: Sequence[float | None] | None = None,
                 grid: Sequence[float] = (), settle_s: float | None = None):
        onsets = [None] * n_agents if onsets_s is None else list(onsets_s)
        if len(onsets) != n_agents:
            raise ValueError(f'ExcessTracker: {len(onsets)} onsets for {n_agents} agents')
        self.floor = float(floor)
        self.onsets_s = np.array([np.inf if o is None else float(o) for o in onsets])
        self.grid = np.asarray(grid, dtype=float).reshape(-1)
        self.settle_s = settle_s
        self.max = np.full(n_agents, -np.inf)
        self.max_t_s = np.full(n_agents, np.nan)
        self.pre_onset_max = np.full(n_agents, -np.inf)
        self.settled_max = np.full(n_agents, -np.inf)
        self.crossing_s = np.full((n_agents, self.grid.size), np.nan)
        self.t_end_s = np.nan
        self.steps = 0

    def __call__(self, chunk, first_step, rows) -> None:
        if rows == 0:
            return
        t = chunk['t_s'][:rows]
        excess = chunk['residual_norm'][:rows] - (chunk['threshold'][:rows] - self.floor)
        row = np.argmax(excess, axis=0)
        best = excess[row, np.arange(excess.shape[1])]
        higher = best > self.max
        self.max[higher] = best[higher]
        self.max_t_s[higher] = t[row[higher]]
        if self.settle_s is not None:
            settled = t >= self.settle_s - TIME_TOLERANCE_S
            if settled.any():
                self.settled_max = np.maximum(self.settled_max, excess[settled].max(axis=0))
        after = t[:, None] >= self.onsets_s[None, :] - TIME_TOLERANCE_S      # (rows, n)
        before = np.where(after, -np.inf, excess)
        self.pre_onset_max = np.maximum(self.pre_onset_max, before.max(axis=0))
        if self.grid.size:
            for a in np.nonzero(after.any(axis=0))[0]:
                open_ = np.isnan(self.crossing_s[a])
                if not open_.any():
                    continue
                seen = excess[after[:, a], a]
                above = seen[:, None] > self.grid[None, open_]               # (rows', G')
                hit = above.any(axis=0)
                first = np.argmax(above, axis=0)
                times = t[after[:, a]]
                idx = np.nonzero(open_)[0]
                self.crossing_s[a, idx[hit]] = times[first[hit]]
        self.t_end_s = float(t[-1])
        self.steps += rows


class ExcessRecords:
    """A trace sink keeping, per agent, what the alarm time of *any* floor needs, without a
    grid of floors given in advance: the largest excess ``e = |r| - chi`` over the run and
    before the agent's fault onset, and after the onset the record points of ``e`` (each time
    its running maximum since the onset rises: ``(t_s, e)``). A floor's first crossing at or
    after the onset is the first record above it (``first_crossing_s``).

    ``floor``: the run's floor (the trace's ``threshold`` is chi + floor); ``onsets_s``: each
    agent's onset [s] or None.
    """

    def __init__(self, n_agents: int, floor: float, onsets_s: Sequence[float | None]):
        self.floor = float(floor)
        self.onsets_s = np.array([np.inf if o is None else float(o) for o in onsets_s])
        self.max = np.full(n_agents, -np.inf)
        self.pre_onset_max = np.full(n_agents, -np.inf)
        self.records: list[list[tuple[float, float]]] = [[] for _ in range(n_agents)]
        self._best = np.full(n_agents, -np.inf)          # running maximum since the onset

    def __call__(self, chunk, first_step, rows) -> None:
        if rows == 0:
            return
        t = chunk['t_s'][:rows]
        excess = chunk['residual_norm'][:rows] - (chunk['threshold'][:rows] - self.floor)
        self.max = np.maximum(self.max, excess.max(axis=0))
        after = t[:, None] >= self.onsets_s[None, :] - TIME_TOLERANCE_S      # (rows, n)
        self.pre_onset_max = np.maximum(self.pre_onset_max,
                                        np.where(after, -np.inf, excess).max(axis=0))
        for a in np.nonzero(after.any(axis=0))[0]:
            seen, times = excess[after[:, a], a], t[after[:, a]]
            running = np.maximum.accumulate(np.concatenate(([self._best[a]], seen)))
            rises = np.nonzero(running[1:] > running[:-1])[0]
            self.records[a] += [(float(times[i]), float(seen[i])) for i in rises]
            self._best[a] = running[-1]

    def first_crossing_s(self, agent: int, floor: float) -> float:
        """The first time at or after the agent's onset with ``e > floor`` (nan: never)."""
        return first_crossing_s(self.records[agent], floor)


def first_crossing_s(records: Sequence[Sequence[float]], floor: float) -> float:
    """The first time of ``records`` (``ExcessRecords.records`` of one agent) whose excess is
    above ``floor``; nan when none is."""
    for t, value in records:
        if value > floor:
            return float(t)
    return math.nan


def tradeoff(grid: Sequence[float], free_maxima: np.ndarray,
             faulty_runs: Sequence[ExcessTracker] = ()) -> dict:
    """False alarms and detection delays at each floor of ``grid``.

    ``free_maxima`` (runs, n): the largest excess of each agent of each fault-free run;
    ``faulty_runs``: the trackers of the runs with faults (built with the same ``grid``).
    Per floor: ``false_alarm_pairs`` (fault-free (run, agent) pairs with an alarm),
    ``faulty_false_alarm_pairs`` (pairs of the faulty runs with an alarm before the agent's
    onset, or at any time on an agent without a fault), ``delays_s`` (one per faulty
    (run, agent) pair: the first crossing at or after the onset minus the onset, inf when it
    never crossed), ``missed``, and ``median_s``, ``min_s``, ``max_s`` of the delays (misses
    counted as infinite: the median is inf once half of them or more are missed).
    """
    grid = np.asarray(grid, dtype=float)
    free = np.asarray(free_maxima, dtype=float)
    out = {'floors': grid.tolist(), 'false_alarm_pairs': [], 'faulty_false_alarm_pairs': [],
           'delays_s': [], 'missed': [], 'median_s': [], 'min_s': [], 'max_s': []}
    for g, floor in enumerate(grid):
        out['false_alarm_pairs'].append(int(false_alarms(free, floor).sum()))
        pre, delays = 0, []
        for tr in faulty_runs:
            pre += int(false_alarms(tr.pre_onset_max, floor).sum())
            for a in np.nonzero(np.isfinite(tr.onsets_s))[0]:
                crossed = tr.crossing_s[a, g]
                delays.append(float(crossed - tr.onsets_s[a]) if np.isfinite(crossed)
                              else math.inf)
        out['faulty_false_alarm_pairs'].append(pre)
        out['delays_s'].append(delays)
        out['missed'].append(sum(1 for d in delays if math.isinf(d)))
        if delays:
            out['median_s'].append(float(np.median(delays)))
            out['min_s'].append(min(delays))
            out['max_s'].append(max(delays))
        else:
            out['median_s'].append(math.nan)
            out['min_s'].append(math.nan)
            out['max_s'].append(math.nan)
    return out


def format_floor(value: float) -> str:
    """A floor as YAML reads it back as the same float (positional: PyYAML reads ``1e-3``
    as a string)."""
    return np.format_float_positional(value, trim='-')


_TOP_KEY = re.compile(r'^(?P<key>[^\s#][^:#]*?)\s*:(?:\s+(?P<rest>.*))?$')
_FLOOR = re.compile(r'^(?P<indent>[ ]+)floor(?P<colon>\s*:\s*)(?P<value>[^\s#][^#]*?)'
                    r'(?P<gap>\s*)(?P<comment>#.*)?$')


class FloorLineError(ValueError):
    """The file has no one-line ``floor:`` entry in its top-level ``detector:`` block."""


def edit_floor_line(text: str, value: str, note: str) -> str:
    """``text`` of a scenario file with the value of ``detector.floor`` replaced by ``value``
    and the comment line ``CALIBRATION_MARK note`` after it (replacing such a line left by
    an earlier calibration); every other byte is kept, the floor line's own comment included.

    Raises FloorLineError when there is no block-style top-level ``detector:`` mapping with
    exactly one ``floor: <value>`` line among its direct entries.
    """
    lines = text.splitlines(keepends=True)
    starts = [i for i, line in enumerate(lines)
              if (m := _TOP_KEY.match(line.rstrip('\r\n'))) and m.group('key') == 'detector']
    if len(starts) != 1:
        raise FloorLineError('no top-level "detector:" line' if not starts
                             else 'more than one top-level "detector:" line')
    start = starts[0]
    rest = _TOP_KEY.match(lines[start].rstrip('\r\n')).group('rest')
    if rest and not rest.startswith('#'):
        raise FloorLineError('"detector:" is not a block mapping (its entries are on its line)')
    end, indent = start + 1, None
    while end < len(lines):
        body = lines[end].rstrip('\r\n')
        stripped = body.lstrip(' ')
        if stripped and not stripped.startswith('#'):
            if len(stripped) == len(body):
                break                                   # the next top-level key
            if indent is None:
                indent = len(body) - len(stripped)
        end += 1
    hits = []
    for i in range(start + 1, end):
        m = _FLOOR.match(lines[i].rstrip('\r\n'))
        if m and len(m.group('indent')) == indent:
            hits.append((i, m))
    if len(hits) != 1:
        raise FloorLineError('no "floor: <value>" line in the top-level "detector:" block'
                             if not hits else 'more than one "floor:" line in "detector:"')
    i, m = hits[0]
    line = lines[i]
    ending = line[len(line.rstrip('\r\n')):]
    new = m.group('indent') + 'floor' + m.group('colon') + value
    if m.group('comment'):
        gap = max(1, len(m.group('gap')) - (len(value) - len(m.group('value'))))
        new += ' ' * gap + m.group('comment')
    comment = f'{m.group("indent")}{CALIBRATION_MARK} {note}'
    after = i + 1
    if after < len(lines) and lines[after].lstrip(' ').startswith(CALIBRATION_MARK):
        ending = lines[after][len(lines[after].rstrip('\r\n')):]   # it is the last line now
        after += 1
    if ending:
        edited = [new + ending, comment + ending]
    else:                                       # the file's last line, without a line break
        edited = [new + '\n', comment]
    return ''.join(lines[:i] + edited + lines[after:])


def write_floor(path: str, floor: float, note: str) -> None:
    """Put ``floor`` into the ``detector.floor`` line of the scenario file ``path`` with the
    comment ``CALIBRATION_MARK note`` (``edit_floor_line``), through a temporary file checked
    to load with that floor first; ValueError naming the problem (the file left as it was)."""
    import os
    from quav_core.config import load_scenario
    from quav_core.errors import ConfigError
    value = format_floor(floor)
    try:
        with open(path, encoding='utf-8', newline='') as stream:
            text = stream.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f'cannot read {path}: {getattr(exc, "strerror", exc)}') from None
    new_text = edit_floor_line(text, value, note)
    directory = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(directory, f'.{os.path.basename(path)}.partial')
    try:
        with open(tmp, 'w', encoding='utf-8', newline='') as stream:
            stream.write(new_text)
        try:
            loaded = load_scenario(tmp)
        except ConfigError as exc:
            raise ValueError(f'{path} would not load with the new floor ({exc}); left as it '
                             'was') from None
        if loaded.detector.floor != float(value):
            raise ValueError(f'{path} would read detector.floor = {loaded.detector.floor!r}, '
                             f'not {value}; left as it was')
        try:
            os.chmod(tmp, os.stat(path).st_mode & 0o7777)
        except OSError:
            pass
        os.replace(tmp, path)
    except OSError as exc:
        raise ValueError(f'cannot write {path}: {exc.strerror or exc}') from None
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
