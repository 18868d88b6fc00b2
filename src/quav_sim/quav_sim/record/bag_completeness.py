"""Whether a bag holds every sample its run published: per topic, what it holds and what it lacks.

A run's periodic topics have a sample at known steps: the control-loop topics (state, command,
formation error) at every step, the telemetry (ground truth, residual, controller state,
reference) every ``distributed.telemetry_period_s``, the markers every
``distributed.markers_period_s`` (a bag written before that key existed holds them at the
telemetry rate: more than expected, none missing), ``/clock`` every
``distributed.clock_period_s``, from step 0 to the last step the run completed (the latched run
status's ``steps_done``; for a run stopped before its end, the newest step in the bag: then a
writer may also lack the samples of the last step or two, which it never got to publish). A bag
written by a complete run holds every one of them (``quav_sim.record.recorder_node``); where a
sample is missing anyway (a process killed, a bag cut short), this says which topic lacks how
many and the first steps missing. Events (alarms, fault truth, diagnostics, run status) have
no expected count. An agent the simulator lost
(/formation/lost, distributed.on_agent_loss continue) publishes on its topics, ground truth
aside, only before the step it was lost at (its nodes stopped). Uses rosbags only: the log time
of a stamped topic is its header stamp, so nothing is decoded but the run status and the losses.
"""

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from quav_msgs_py import names
from quav_core import yaml_text
from quav_core.errors import QuavError
from quav_msgs_py.converters import lost_agents_of
from quav_sim.record.bag_reader import bag_custom_data, TYPESTORE

# Steps between two samples, by the topic's last name part: 'control', 'telemetry', 'clock'
# ('markers': /formation/markers).
_CONTROL = (names.STATE, names.COMMAND, names.FORMATION_ERROR)
_TELEMETRY = (names.GROUND_TRUTH, names.RESIDUAL, names.CONTROLLER_STATE, names.REFERENCE)
# Topics without a stamp (the log time is the newest sim time the recorder had seen): counted.
_UNSTAMPED = (names.MARKERS,)
MISSING_SHOWN = 10          # first missing steps listed per topic
RUN_OVER = ('complete', 'diverged', 'failed')


def topic_rate(topic: str) -> str | None:
    """'control', 'telemetry', 'markers' or 'clock' for a periodic topic of a run, else None
    (events)."""
    if topic == names.CLOCK:
        return 'clock'
    if topic == names.MARKERS:
        return 'markers'
    leaf = topic.rsplit('/', 1)[-1]
    if topic.count('/') == 2 and leaf in _CONTROL:
        return 'control'
    if topic.count('/') == 2 and leaf in _TELEMETRY:
        return 'telemetry'
    return None


@dataclass(frozen=True)
class TopicCompleteness:
    """What one periodic topic of the bag holds against what its run published."""

    topic: str
    rate: str                   # 'control', 'telemetry', 'markers' or 'clock'
    messages: int
    expected: int               # samples the run published on it up to its last completed step
    missing: int
    first_step: int | None      # of the samples held (None: unstamped or empty)
    missing_steps: tuple[int, ...] = ()     # the first MISSING_SHOWN of them

    def as_dict(self) -> dict:
        return {'rate': self.rate, 'messages': self.messages, 'expected': self.expected,
                'missing': self.missing, 'first_step': self.first_step,
                'missing_steps': list(self.missing_steps)}


def check(log_times_ns: dict[str, np.ndarray], steps_done: int, period_s: float,
          every: dict[str, int], lost_at: dict[str, int] | None = None
          ) -> list[TopicCompleteness]:
    """Completeness of every periodic topic of ``log_times_ns`` (topic -> log times [ns]).

    ``every``: steps between two samples per rate ('control', 'telemetry', 'markers',
    'clock');
    ``lost_at``: the step each lost agent was lost at (its topics but ground truth end
    before it). A topic may hold more samples than expected (a residual published when an
    alarm is raised).
    """
    out = []
    for topic in sorted(log_times_ns):
        rate = topic_rate(topic)
        if rate is None:
            continue
        t_ns = np.asarray(log_times_ns[topic], dtype=np.int64)
        end = steps_done
        agent, _, leaf = topic.strip('/').partition('/')
        if lost_at and agent in lost_at and leaf != names.GROUND_TRUTH:
            end = min(end, lost_at[agent])
        expected_steps = np.arange(0, end, every[rate], dtype=np.int64)
        if topic in _UNSTAMPED:
            missing = max(0, expected_steps.size - t_ns.size)
            out.append(TopicCompleteness(topic, rate, int(t_ns.size), int(expected_steps.size),
                                         missing, None))
            continue
        held = np.unique(np.round(t_ns / (period_s * 1e9)).astype(np.int64))
        lacking = np.setdiff1d(expected_steps, held, assume_unique=True)
        out.append(TopicCompleteness(
            topic, rate, int(t_ns.size), int(expected_steps.size), int(lacking.size),
            int(held[0]) if held.size else None,
            tuple(int(k) for k in lacking[:MISSING_SHOWN])))
    return out


def _every(scenario: dict) -> tuple[float, dict[str, int]]:
    dt = float(scenario['timing']['control_period_s'])
    dist = scenario.get('distributed') or {}
    telemetry = float(dist.get('telemetry_period_s', 0.01))
    clock = float(dist.get('clock_period_s', 0.01))
    view = float(dist.get('markers_period_s', 0.1))
    return dt, {'control': 1, 'telemetry': max(1, int(round(telemetry / dt))),
                'markers': max(1, int(round(view / dt))),
                'clock': max(1, int(round(clock / dt)))}


def bag_completeness(bag: str) -> dict:
    """The completeness report of a bag written by ``run_formation.py --record``.

    ``{'steps_done', 'phase', 'complete', 'missing_total', 'topics': {topic: {...}}}``;
    raises QuavError for a bag without metadata or without the run's scenario.
    """
    path = Path(bag)
    if not (path / 'metadata.yaml').exists():
        raise QuavError(f'{bag}: no metadata.yaml (its recorder was killed: run '
                        'scripts/reindex_bag.py first)')
    times: dict[str, list[int]] = {}
    status = lost = None
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        for conn in reader.connections:
            times.setdefault(conn.topic, [])
        for conn, timestamp, raw in reader.messages():
            times[conn.topic].append(timestamp)
            if conn.topic == names.RUN_STATUS:
                status = reader.deserialize(raw, conn.msgtype)
            elif conn.topic == names.FORMATION_LOST:
                lost = reader.deserialize(raw, conn.msgtype)
    custom = bag_custom_data(bag)
    if not custom.get('scenario'):
        raise QuavError(f'{bag}: no scenario in its metadata (not written by run_formation.py)')
    period_s, every = _every(yaml_text.safe_load(custom['scenario']))
    if status is None:
        raise QuavError(f'{bag}: no {names.RUN_STATUS} message: the run never started')
    values = {kv.key: kv.value for kv in status.values}
    phase = status.message
    log_times = {t: np.asarray(v, dtype=np.int64) for t, v in times.items()}
    if phase in RUN_OVER:
        steps_done = int(values.get('steps_done', 0))
    else:
        # Stopped before it ended (Ctrl-C, a node killed): every step up to the newest one in
        # the bag was published by the simulator, so every writer should have it.
        newest = [v.max() for t, v in log_times.items()
                  if v.size and topic_rate(t) and t not in _UNSTAMPED]
        steps_done = int(round(max(newest) / (period_s * 1e9))) + 1 if newest else 0
        phase = 'stopped'
    lost_at = ({e['agent']: e['step'] for e in lost_agents_of(lost)} if lost is not None
               else None)
    topics = check(log_times, steps_done, period_s, every, lost_at)
    missing = sum(t.missing for t in topics)
    return {'steps_done': steps_done, 'phase': phase, 'complete': missing == 0,
            'missing_total': missing, 'topics': {t.topic: t.as_dict() for t in topics}}


def format_completeness(report: dict) -> str:
    """One line when nothing is missing, else a line per topic that lacks samples."""
    n = len(report['topics'])
    if report['complete']:
        return (f'bag complete: every sample of its {n} periodic topics up to step '
                f'{report["steps_done"]} (run {report["phase"]})')
    lines = [f'bag INCOMPLETE: {report["missing_total"]} samples missing (run '
             f'{report["phase"]} after {report["steps_done"]} steps)']
    for topic, t in report['topics'].items():
        if t['missing']:
            shown = ', '.join(str(k) for k in t['missing_steps'])
            lines.append(f'  {topic}: {t["missing"]} of {t["expected"]} missing'
                         + (f' (first steps: {shown})' if shown else ''))
    return '\n'.join(lines)


def bag_report(bag: str) -> tuple[str, dict | None]:
    """(a line for the user, the summary's ``bag`` entry) of the run's bag: whether it holds
    every sample of the run (quav_sim.record.bag_completeness), which topic lacks how many."""
    if not os.path.exists(bag):
        return f'no bag written ({bag}): the recorder had not started', None
    if not os.path.exists(os.path.join(bag, 'metadata.yaml')):
        return (f'bag {bag} without metadata.yaml: rebuild it with scripts/reindex_bag.py',
                {'path': bag, 'closed': False})
    size = sum(os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(bag)
               for f in files)
    entry = {'path': bag, 'closed': True, 'size_bytes': size}
    try:
        report = bag_completeness(bag)
    except (QuavError, OSError) as exc:
        return f'bag {bag}: {exc}', entry
    entry.update(complete=report['complete'], missing_total=report['missing_total'],
                 messages={t: v['messages'] for t, v in report['topics'].items()},
                 missing={t: v['missing'] for t, v in report['topics'].items() if v['missing']})
    return f'bag {bag} ({size / 1e6:.1f} MB): {format_completeness(report)}', entry
