"""Monte Carlo campaigns: a base scenario, distributions over its keys, and the plan of runs.

A campaign file (config/campaigns/*.yaml)::

    name: paper_faults
    base: ../paper.yaml            # the base scenario, relative to the campaign file
    runs: 1000                     # samples
    seed: 2026                     # the campaign's root seed
    set:                           # fixed overrides of every run (dotted keys, as --set)
      faults: [{agent: quav1, time_s: 10.0, factors: [0.5, 0.5, 0.5, 0.5]}]
    sample:                        # per-sample draws, in this order
      faults.0.agent: {choice: [quav1, quav2, quav3, quav4]}
      faults.0.time_s: {uniform: [5.0, 50.0]}
      faults.0.factors: {uniform: [0.3, 0.9], size: 4}
    grid:                          # every sample runs at every combination (shared draws)
      controller.type: [nussbaum, pid, afo]

More keys: ``windows: [[lo, hi], ...]`` the scoring windows [s], each inside every run (a
window past the end of a run is refused; default: those of quav_sim.run.metrics.DEFAULT_WINDOWS_S
inside the shortest run, or the whole run when none is), ``shape_after_s`` where the formation shape error
starts (default 10 s), ``report: [network, conditions, floor, survival, agent_loss]`` the report's extra
sections (quav_sim.study.network_report, conditions_report, floor_report, survival_report,
loss_report; ``calibration: {fraction,
margin}`` for the floor). A grid entry whose value is
a mapping of keys to lists of one length is a zipped axis: its keys take their n-th values
together (``coupling: {controller.formation.omega2: [...], controller.formation.omega4:
[...]}``); the grid key ``base`` takes scenario files (relative to the campaign file), each
run built from its own.

Distributions: ``uniform: [lo, hi]``, ``normal: [mean, std]``, ``log_uniform: [lo, hi]``
(0 < lo < hi), ``choice: [values]`` (optional ``weights``), ``integers: [lo, hi]`` (hi
excluded; noise seeds), ``index: start`` (no draw: sample s takes start + s, e.g. the seeds
1000, 1001, ...); ``size: N`` draws a list of N. Grid values: a list, or ``linspace:
[lo, hi, n]`` or ``geomspace: [lo, hi, n]``. A run is one sample at one grid point: run id
``sample * grid_points + grid_index``; ``trace_runs: [ids]`` keeps those runs' traces
(``traces/run-NNNNN.npz``; no other run keeps one). Sample s draws from
``Generator(PCG64(SeedSequence(seed, spawn_key=(s,))))``, so a run's values depend on the
campaign seed and its sample index only (never on the number of runs, workers or batches).

Each run is the base scenario with its overrides (``RunSpec.overrides``: ``key=value`` texts
in the ``--set`` language, exact for floats), so ``run_formation.py --in-process --config BASE
--set ...`` replays it alone (``replay_command``).
"""

import dataclasses
from dataclasses import dataclass
import itertools
import json
import os
import shlex

import numpy as np

from quav_core import yaml_text
from quav_core.config import apply_override, read_yaml, scenario_from_dict, Scenario
from quav_core.errors import ConfigError, UnknownKeyError
from quav_sim.run.metrics import DEFAULT_WINDOWS_S

DISTRIBUTIONS = ('uniform', 'normal', 'log_uniform', 'choice', 'integers', 'index')
GRID_FORMS = ('linspace', 'geomspace')
TOP_KEYS = ('name', 'base', 'runs', 'seed', 'set', 'sample', 'grid', 'description',
            'trace_runs', 'windows', 'shape_after_s', 'report', 'calibration')
# A window may end this much after a run's last step time and still be inside it [s].
_WINDOW_TOLERANCE_S = 1e-9
# A grid key that picks the base scenario (file paths relative to the campaign file).
BASE_KEY = 'base'
# The report sections a campaign file may ask for beside the standard ones
# (quav_sim.study.campaign_report).
REPORT_SECTIONS = ('network', 'conditions', 'floor', 'survival', 'agent_loss')


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: its id, sample and grid indices, and the overrides of the base
    (the fixed ``set``, then its draws, then its grid point)."""

    run: int
    sample: int
    grid: int
    overrides: tuple[str, ...]
    values: tuple[tuple[str, object], ...]     # (key, value) of the draws and the grid point
    base: int = 0                              # index into Campaign.bases


@dataclass(frozen=True)
class Campaign:
    """A parsed, validated campaign file."""

    name: str
    path: str
    base_path: str
    base_raw: dict
    runs: int
    seed: int
    fixed: tuple[str, ...]
    sample: tuple[tuple[str, dict], ...]
    grid: tuple[tuple[str, tuple], ...]        # (key, values) of every grid key
    description: str = ''
    trace_runs: tuple[int, ...] = ()
    # The grid's axes: (keys, rows), a row one value per key (a zipped axis has several keys).
    axes: tuple[tuple[tuple[str, ...], tuple[tuple, ...]], ...] = ()
    bases: tuple[tuple[str, dict], ...] = ()   # (path, raw) of the base scenarios (first: base)
    windows: tuple[tuple[float, float], ...] | None = None   # scoring windows [s] (None: default)
    shape_after_s: float | None = None     # start of the shape error [s] (None: the default)
    report: tuple[str, ...] = ()
    calibration: dict | None = None        # the floor section's fraction and margin

    @property
    def grid_points(self) -> list[tuple[tuple[str, object], ...]]:
        """Every combination of the grid axes' rows, in order (one empty point without a
        grid); the keys of a zipped axis take their values together."""
        axes = self.axes or tuple(((k,), tuple((v,) for v in values))
                                  for k, values in self.grid)
        points = []
        for combo in itertools.product(*[rows for _, rows in axes]):
            points.append(tuple(pair for (keys, _), row in zip(axes, combo)
                                for pair in zip(keys, row)))
        return points

    @property
    def total_runs(self) -> int:
        return self.runs * len(self.grid_points)


def _field(key: str) -> str:
    return f'campaign.{key}'


def _yaml_text(value) -> str:
    """``value`` as the YAML flow text of an override, floats exact (repr, with the '.' that
    YAML 1.1 needs in ``1.0e-05``)."""
    value = _plain(value)
    if isinstance(value, float):
        text = repr(value)
        mantissa, e, exponent = text.partition('e')
        if e and '.' not in mantissa:
            text = f'{mantissa}.0e{exponent}'
        return text
    if isinstance(value, list):
        return '[' + ', '.join(_yaml_text(v) for v in value) + ']'
    if isinstance(value, dict):
        return '{' + ', '.join(f'{json.dumps(str(k))}: {_yaml_text(v)}'
                               for k, v in value.items()) + '}'
    return json.dumps(value)


def _plain(value):
    if isinstance(value, np.generic) or (isinstance(value, np.ndarray) and value.ndim == 0):
        return value.item()
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _numbers(raw, n: int, field: str) -> list[float]:
    if (not isinstance(raw, (list, tuple)) or len(raw) != n
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in raw)
            or not all(np.isfinite(raw))):
        raise ConfigError(field, raw, f'a list of {n} finite numbers')
    return [float(v) for v in raw]


def _check_distribution(key: str, raw) -> dict:
    field = _field(f'sample.{key}')
    if not isinstance(raw, dict):
        raise ConfigError(field, raw, 'a mapping with one of ' + ', '.join(DISTRIBUTIONS))
    kinds = [k for k in raw if k in DISTRIBUTIONS]
    unknown = [k for k in raw if k not in DISTRIBUTIONS + ('size', 'weights')]
    if unknown:
        raise UnknownKeyError(field, unknown[0], DISTRIBUTIONS + ('size', 'weights'))
    if len(kinds) != 1:
        raise ConfigError(field, raw, 'exactly one of ' + ', '.join(DISTRIBUTIONS))
    kind = kinds[0]
    args = raw[kind]
    out = {'kind': kind}
    if kind in ('uniform', 'log_uniform'):
        lo, hi = _numbers(args, 2, f'{field}.{kind}')
        if not lo < hi or (kind == 'log_uniform' and lo <= 0.0):
            raise ConfigError(f'{field}.{kind}', args,
                              '[lo, hi] with lo < hi' + (' and lo > 0' if kind == 'log_uniform'
                                                         else ''))
        out['args'] = (lo, hi)
    elif kind == 'normal':
        mean, std = _numbers(args, 2, f'{field}.normal')
        if std <= 0.0:
            raise ConfigError(f'{field}.normal', args, '[mean, std] with std > 0')
        out['args'] = (mean, std)
    elif kind == 'index':
        if isinstance(args, bool) or not isinstance(args, int) or args < 0:
            raise ConfigError(f'{field}.index', args, 'a whole number >= 0 (the value of '
                              'sample 0; sample s has it + s)')
        out['args'] = int(args)
    elif kind == 'integers':
        if (not isinstance(args, (list, tuple)) or len(args) != 2
                or any(isinstance(v, bool) or not isinstance(v, int) for v in args)
                or not 0 <= args[0] < args[1]):
            raise ConfigError(f'{field}.integers', args, '[lo, hi] integers, 0 <= lo < hi')
        out['args'] = (int(args[0]), int(args[1]))
    else:
        if not isinstance(args, (list, tuple)) or not args:
            raise ConfigError(f'{field}.choice', args, 'a non-empty list of values')
        out['args'] = tuple(_plain(args))
        weights = raw.get('weights')
        if weights is not None:
            w = _numbers(weights, len(args), f'{field}.weights')
            if min(w) < 0 or sum(w) <= 0:
                raise ConfigError(f'{field}.weights', weights,
                                  'weights >= 0 with a positive sum, one per choice')
            out['weights'] = tuple(v / sum(w) for v in w)
    if 'weights' in raw and kind != 'choice':
        raise ConfigError(f'{field}.weights', raw['weights'], 'weights with choice only')
    size = raw.get('size')
    if size is not None and (isinstance(size, bool) or not isinstance(size, int) or size < 1):
        raise ConfigError(f'{field}.size', size, 'an integer >= 1')
    out['size'] = size
    if kind == 'index' and size is not None:
        raise ConfigError(f'{field}.size', size, 'no size with index (one value per sample)')
    return out


def _grid_values(key: str, raw) -> tuple:
    field = _field(f'grid.{key}')
    if isinstance(raw, dict):
        if len(raw) != 1 or next(iter(raw)) not in GRID_FORMS:
            raise ConfigError(field, raw, 'a list of values, or linspace or geomspace: '
                              '[lo, hi, n]')
        form, args = next(iter(raw.items()))
        lo, hi, n = _numbers(args, 3, f'{field}.{form}')
        if n < 1 or n != int(n) or (form == 'geomspace' and (lo <= 0 or hi <= 0)):
            raise ConfigError(f'{field}.{form}', args, '[lo, hi, n] with n a whole number >= 1'
                              + (' and lo, hi > 0' if form == 'geomspace' else ''))
        values = getattr(np, form)(lo, hi, int(n))
        return tuple(float(v) for v in values)
    if not isinstance(raw, (list, tuple)) or not raw:
        raise ConfigError(field, raw, 'a non-empty list of values')
    return tuple(_plain(raw))


def _grid_axis(name: str, raw) -> tuple[tuple[str, ...], tuple[tuple, ...]]:
    """One grid axis: a key and its values, or (a mapping of keys to lists of one length) a
    zipped axis whose keys take their n-th values together."""
    if isinstance(raw, dict) and not (len(raw) == 1 and next(iter(raw)) in GRID_FORMS):
        field = _field(f'grid.{name}')
        if not raw:
            raise ConfigError(field, raw, 'a list of values, linspace or geomspace, or a '
                              'mapping of keys to lists of one length (a zipped axis)')
        columns = {str(k): _grid_values(f'{name}.{k}', v) for k, v in raw.items()}
        lengths = {k: len(v) for k, v in columns.items()}
        if len(set(lengths.values())) != 1:
            key = next(k for k, n in lengths.items() if n != next(iter(lengths.values())))
            raise ConfigError(f'{field}.{key}', raw[key], f'{next(iter(lengths.values()))} '
                              'values, as many as the first key of the zipped axis')
        keys = tuple(columns)
        return keys, tuple(zip(*[columns[k] for k in keys]))
    values = _grid_values(name, raw)
    return (name,), tuple((v,) for v in values)


def _windows(raw) -> tuple[tuple[float, float], ...] | None:
    if raw is None:
        return None
    field = _field('windows')
    if not isinstance(raw, (list, tuple)) or not raw:
        raise ConfigError(field, raw, 'a list of [start_s, end_s] windows')
    out = []
    for k, window in enumerate(raw):
        lo, hi = _numbers(window, 2, f'{field}.{k}')
        if not 0.0 <= lo < hi:
            raise ConfigError(f'{field}.{k}', window, '[start_s, end_s] with 0 <= start < end')
        out.append((lo, hi))
    return tuple(out)


def _shape_after(raw) -> float | None:
    if raw is None:
        return None
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not 0.0 <= raw < np.inf:
        raise ConfigError(_field('shape_after_s'), raw, 'a time >= 0 [s]')
    return float(raw)


def _calibration(raw) -> dict | None:
    if raw is None:
        return None
    field = _field('calibration')
    if not isinstance(raw, dict):
        raise ConfigError(field, raw, 'a mapping with fraction and margin')
    unknown = [k for k in raw if k not in ('fraction', 'margin')]
    if unknown:
        raise UnknownKeyError(field, unknown[0], ('fraction', 'margin'))
    out = {}
    for key, ok, expected in (('fraction', lambda v: 0.0 < v <= 1.0, 'a number in (0, 1]'),
                              ('margin', lambda v: 0.0 < v < np.inf, 'a number > 0')):
        if key in raw:
            value = raw[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not ok(value):
                raise ConfigError(f'{field}.{key}', value, expected)
            out[key] = float(value)
    return out


def _report(raw) -> tuple[str, ...]:
    if raw is None:
        return ()
    field = _field('report')
    if not isinstance(raw, (list, tuple)):
        raise ConfigError(field, raw, 'a list of report sections: ' + ', '.join(REPORT_SECTIONS))
    for k, name in enumerate(raw):
        if name not in REPORT_SECTIONS:
            raise ConfigError(f'{field}.{k}', name, 'one of ' + ', '.join(REPORT_SECTIONS))
    return tuple(raw)


def _scenario_file(campaign_path: str, text, field: str) -> str:
    if not isinstance(text, str):
        raise ConfigError(field, text, 'the path of a scenario file')
    path = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(campaign_path)), text))
    if not os.path.isfile(path):
        raise ConfigError(field, text, f'a scenario file ({path} does not exist)')
    return path


def draw(spec: dict, rng: np.random.Generator):
    """One value of a checked distribution ``spec`` (a list of ``size`` values when given)."""
    n = spec['size']
    shape = () if n is None else (n,)
    kind, args = spec['kind'], spec['args']
    if kind == 'uniform':
        value = rng.uniform(args[0], args[1], shape)
    elif kind == 'normal':
        value = rng.normal(args[0], args[1], shape)
    elif kind == 'log_uniform':
        value = np.exp(rng.uniform(np.log(args[0]), np.log(args[1]), shape))
    elif kind == 'integers':
        value = rng.integers(args[0], args[1], shape)
    else:
        picks = rng.choice(len(args), size=shape, p=spec.get('weights'))
        value = [args[int(i)] for i in np.atleast_1d(picks)]
        return value if n is not None else value[0]
    return _plain(value)


def _duration_s(campaign: Campaign, run: RunSpec) -> float:
    """The duration [s] of ``run``: its last ``timing.duration_s`` override, else its base's."""
    for assignment in reversed(run.overrides):
        key, _, text = assignment.partition('=')
        if key.strip() == 'timing.duration_s':
            return float(yaml_text.safe_load(text))
    timing = base_of(campaign, run)[1].get('timing') or {}
    if 'duration_s' in timing:
        return float(timing['duration_s'])
    return scenario_of(campaign, run).timing.duration_s


def checked_windows(campaign: Campaign, windows, field: str):
    """The campaign's scoring windows: ``windows`` (or the file's) checked to lie inside every
    run (ConfigError ``field`` naming the window and the run), or, when none are given, the
    default windows inside the shortest run (the whole run when none is). None stands for the
    default windows themselves (every run long enough for them)."""
    durations = {}
    for run in plan(campaign):
        durations.setdefault(_duration_s(campaign, run), run.run)
    shortest = min(durations)
    if windows is None:
        inside = tuple(w for w in DEFAULT_WINDOWS_S if w[1] <= shortest + _WINDOW_TOLERANCE_S)
        if inside == DEFAULT_WINDOWS_S:
            return None
        return inside or ((0.0, shortest),)
    for k, (lo, hi) in enumerate(windows):
        if hi > shortest + _WINDOW_TOLERANCE_S:
            raise ConfigError(f'{field}.{k}', [lo, hi], f'a window inside the runs: run '
                              f'{durations[shortest]} lasts {shortest:g} s')
    return tuple(windows)


def load_campaign(path: str, windows=None) -> Campaign:
    """Read and check a campaign file (ConfigError naming the field); ``windows``: scoring
    windows ``[(lo, hi), ...]`` [s] instead of the file's (the command line's)."""
    raw = read_yaml(path)
    unknown = [k for k in raw if k not in TOP_KEYS]
    if unknown:
        raise UnknownKeyError('campaign', unknown[0], TOP_KEYS)
    for key in ('name', 'base', 'runs'):
        if key not in raw:
            raise ConfigError(_field(key), None, 'a value (the key is missing)')
    name = raw['name']
    if not isinstance(name, str) or not name:
        raise ConfigError(_field('name'), name, 'a non-empty text')
    base_path = _scenario_file(path, raw['base'], _field('base'))
    runs = raw['runs']
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ConfigError(_field('runs'), runs, 'an integer >= 1')
    seed = raw.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(_field('seed'), seed, 'an integer >= 0')
    base_raw = read_yaml(base_path)
    fixed_raw = raw.get('set') or {}
    if not isinstance(fixed_raw, dict):
        raise ConfigError(_field('set'), fixed_raw, 'a mapping of dotted keys to values')
    fixed = tuple(f'{k}={_yaml_text(v)}' for k, v in fixed_raw.items())
    sample_raw = raw.get('sample') or {}
    if not isinstance(sample_raw, dict):
        raise ConfigError(_field('sample'), sample_raw, 'a mapping of dotted keys to '
                          'distributions')
    sample = tuple((str(k), _check_distribution(str(k), v)) for k, v in sample_raw.items())
    grid_raw = raw.get('grid') or {}
    if not isinstance(grid_raw, dict):
        raise ConfigError(_field('grid'), grid_raw, 'a mapping of dotted keys to value lists')
    axes = tuple(_grid_axis(str(k), v) for k, v in grid_raw.items())
    grid = tuple((key, tuple(row[c] for row in rows)) for keys, rows in axes
                 for c, key in enumerate(keys))
    seen: set = set()
    for key, _ in grid:
        if key in seen:
            raise ConfigError(_field(f'grid.{key}'), None, 'a key on one grid axis only')
        seen.add(key)
    both = set(k for k, _ in sample) & set(k for k, _ in grid)
    if both:
        key = sorted(both)[0]
        raise ConfigError(_field(f'grid.{key}'), dict(grid)[key], 'a key not also sampled')
    if BASE_KEY in dict(sample):
        raise ConfigError(_field(f'sample.{BASE_KEY}'), None, 'a grid key (the base '
                          'scenario is not drawn)')
    bases = [(base_path, base_raw)]
    for text in dict(grid).get(BASE_KEY, ()):
        where = _scenario_file(path, text, _field(f'grid.{BASE_KEY}'))
        if where not in [p for p, _ in bases]:
            bases.append((where, read_yaml(where)))
    description = raw.get('description', '')
    campaign = Campaign(name=name, path=os.path.abspath(path), base_path=base_path,
                        base_raw=base_raw, runs=runs, seed=seed, fixed=fixed, sample=sample,
                        grid=grid, description=str(description), axes=axes,
                        bases=tuple(bases), windows=_windows(raw.get('windows')),
                        shape_after_s=_shape_after(raw.get('shape_after_s')),
                        report=_report(raw.get('report')),
                        calibration=_calibration(raw.get('calibration')))
    campaign = dataclasses.replace(campaign, trace_runs=check_trace_runs(
        campaign, raw.get('trace_runs') or [], _field('trace_runs')))
    # Every key must be one of the scenario's: the first run's overrides, checked.
    scenario_of(campaign, plan(campaign, limit=1)[0])
    if windows is not None:
        given, field = _windows([list(w) for w in windows]), '--windows'
    else:
        given, field = campaign.windows, _field('windows')
    return dataclasses.replace(campaign, windows=checked_windows(campaign, given, field))


def check_trace_runs(campaign: Campaign, raw, field: str) -> tuple[int, ...]:
    """The run ids whose traces are kept: a list of ids below the campaign's run count."""
    if (not isinstance(raw, (list, tuple))
            or any(isinstance(v, bool) or not isinstance(v, int) for v in raw)
            or any(not 0 <= v < campaign.total_runs for v in raw)):
        raise ConfigError(field, raw, f'a list of run ids in 0..{campaign.total_runs - 1}')
    return tuple(sorted(set(raw)))


def plan(campaign: Campaign, limit: int | None = None) -> list[RunSpec]:
    """The campaign's runs in id order (the first ``limit`` samples' runs when given)."""
    points = campaign.grid_points
    out = []
    samples = campaign.runs if limit is None else min(limit, campaign.runs)
    for s in range(samples):
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
            campaign.seed, spawn_key=(s,))))
        draws = tuple((key, spec['args'] + s if spec['kind'] == 'index' else draw(spec, rng))
                      for key, spec in campaign.sample)
        for g, point in enumerate(points):
            values = draws + point
            overrides = campaign.fixed + tuple(f'{k}={_yaml_text(v)}' for k, v in values
                                               if k != BASE_KEY)
            out.append(RunSpec(run=s * len(points) + g, sample=s, grid=g, overrides=overrides,
                               values=values, base=base_index(campaign, dict(point))))
    return out


def base_index(campaign: Campaign, point: dict) -> int:
    """Index into ``campaign.bases`` of the base scenario of a grid point."""
    if BASE_KEY not in point:
        return 0
    where = _scenario_file(campaign.path, point[BASE_KEY], _field(f'grid.{BASE_KEY}'))
    return [p for p, _ in campaign.bases].index(where)


def base_of(campaign: Campaign, run: RunSpec) -> tuple[str, dict]:
    """The (path, raw mapping) of ``run``'s base scenario."""
    return campaign.bases[run.base] if campaign.bases else (campaign.base_path,
                                                            campaign.base_raw)


def scenario_of(campaign: Campaign, run: RunSpec) -> Scenario:
    """The scenario of ``run``: ConfigError naming the run and the field."""
    return scenario_from_overrides(base_of(campaign, run)[1], run.overrides, run.run)


def scenario_from_overrides(base_raw: dict, overrides, run: int | None = None) -> Scenario:
    """The base scenario mapping with ``overrides`` applied, built and validated."""
    raw = json.loads(json.dumps(base_raw))        # a deep copy of plain data
    try:
        for assignment in overrides:
            apply_override(raw, assignment)
        return scenario_from_dict(raw)
    except ConfigError as exc:
        if run is None:
            raise
        raise exc.prefixed(f'run {run}: ') from None


def replay_command(campaign: Campaign, run: RunSpec, cwd: str | None = None) -> str:
    """The command that runs ``run`` alone in process (its summary equals the campaign's)."""
    base = os.path.relpath(base_of(campaign, run)[0], cwd or os.getcwd())
    parts = ['scripts/run_formation.py', '--in-process', '--config', base]
    for assignment in run.overrides:
        parts += ['--set', assignment]
    if campaign.windows is not None:
        parts += ['--windows', ','.join(f'{lo:g}-{hi:g}' for lo, hi in campaign.windows)]
    return shlex.join(parts)
