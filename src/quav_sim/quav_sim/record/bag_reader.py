"""Read a run's bag once into numpy arrays; everything after works on arrays.

``read_messages`` is the one generator over ``(topic, t_s, msg)``; ``read_run`` turns a bag into
a :class:`RunData` of per-agent arrays. Uses rosbags only (no rclpy), so it runs anywhere.
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

from quav_msgs_py import names
from quav_msgs_py.converters import (CONTROLLER_FIELDS, FAULT_FIELDS, lost_agents_of,
                                     RESIDUAL_FIELDS)
from quav_core import yaml_text
from quav_core.errors import QuavError
from quav_core.rigid_body import quat_xyzw_to_euler

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def read_messages(bag: str) -> Iterator[tuple[str, float, object]]:
    """Every message of ``bag`` in log-time order: (topic, log time [s], decoded message)."""
    path = Path(bag)
    if not (path / 'metadata.yaml').exists():
        raise QuavError(f'{bag}: no metadata.yaml (not a rosbag2 bag, or its recorder was '
                        'killed: run scripts/reindex_bag.py first)')
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        for conn, timestamp, raw in reader.messages():
            yield conn.topic, timestamp * 1e-9, reader.deserialize(raw, conn.msgtype)


def bag_custom_data(bag: str) -> dict[str, str]:
    """The ``custom_data`` of the bag's metadata (scenario, controller, ...)."""
    with open(Path(bag) / 'metadata.yaml', encoding='utf-8') as stream:
        meta = yaml_text.safe_load(stream)
    return meta['rosbag2_bagfile_information'].get('custom_data') or {}


@dataclass
class Series:
    """Stamped samples of named fields: ``t_s`` (T,), ``values`` (T, F)."""

    fields: list[str]
    t_s: list[float] = field(default_factory=list)
    rows: list[list[float]] = field(default_factory=list)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(t_s, values) sorted by time, duplicates of a stamp dropped."""
        if not self.t_s:
            return np.zeros(0), np.zeros((0, len(self.fields)))
        t = np.asarray(self.t_s)
        v = np.asarray(self.rows, dtype=float)
        order = np.argsort(t, kind='stable')
        t, v = t[order], v[order]
        keep = np.concatenate(([True], np.diff(t) > 0))
        return t[keep], v[keep]


@dataclass
class AgentData:
    """Everything one agent's topics say."""

    telemetry: Series = field(default_factory=lambda: Series(list(CONTROLLER_FIELDS)))
    residual: Series = field(default_factory=lambda: Series(list(RESIDUAL_FIELDS)))
    reference: Series = field(default_factory=lambda: Series(['x', 'y', 'z']))
    state: Series = field(default_factory=lambda: Series(
        ['x', 'y', 'z', 'roll', 'pitch', 'yaw']))
    ground_truth: Series = field(default_factory=lambda: Series(
        ['x', 'y', 'z', 'roll', 'pitch', 'yaw']))
    command: Series = field(default_factory=lambda: Series(
        ['thrust', 'torque_x', 'torque_y', 'torque_z']))
    fault_truth: Series = field(default_factory=lambda: Series(list(FAULT_FIELDS)))
    alarm: dict[str, str] = field(default_factory=dict)
    # The key-values of every fault_alarm message, in order (a re-armed alarm raises again).
    alarms: list[dict[str, str]] = field(default_factory=list)
    # The key-values of every fault_diagnosis message (detector.diagnosis), in order.
    diagnosis: list[dict[str, str]] = field(default_factory=list)
    # The network values of the last controller telemetry (network_fields), by name.
    network: dict[str, float] = field(default_factory=dict)


@dataclass
class RunData:
    """A bag as arrays: per-agent series, run status, clock, topic counts."""

    agents: dict[str, AgentData]
    run_status: dict[str, str]
    clock_s: np.ndarray
    counts: dict[str, int]
    custom: dict[str, str]
    # The agents the simulator lost (/formation/lost, its last message): agent, step, t_s, why.
    lost: list[dict] = field(default_factory=list)

    @property
    def agent_names(self) -> tuple[str, ...]:
        """Agents in the scenario's order when known, else sorted."""
        scenario = self.custom.get('scenario')
        if scenario:
            order = [a['name'] for a in yaml_text.safe_load(scenario)['agents']]
            return tuple(a for a in order if a in self.agents)
        return tuple(sorted(self.agents))


def _values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def read_run(bag: str) -> RunData:
    """Read ``bag`` once into a RunData."""
    agents: dict[str, AgentData] = {}
    run_status: dict[str, str] = {}
    clock: list[float] = []
    counts: dict[str, int] = {}
    lost: list[dict] = []

    def agent(topic: str) -> tuple[str, str]:
        parts = topic.strip('/').split('/')
        if len(parts) != 2:
            return '', ''
        agents.setdefault(parts[0], AgentData())
        return parts[0], parts[1]

    for topic, _t, msg in read_messages(bag):
        counts[topic] = counts.get(topic, 0) + 1
        if topic == names.CLOCK:
            clock.append(_stamp_s(msg.clock))
            continue
        if topic == names.RUN_STATUS:
            run_status = _values(msg)
            run_status['message'] = msg.message
            continue
        if topic == names.DIAGNOSTICS:
            continue
        if topic == names.FORMATION_LOST:
            lost = lost_agents_of(msg)
            continue
        name, kind = agent(topic)
        if not name:
            continue
        data = agents[name]
        if kind == names.CONTROLLER_STATE:
            data.telemetry.t_s.append(_stamp_s(msg.header.stamp))
            width = len(CONTROLLER_FIELDS)
            data.telemetry.rows.append(list(msg.position[:width]))
            if len(msg.name) > width:
                data.network = dict(zip(msg.name[width:], msg.position[width:]))
        elif kind == names.RESIDUAL:
            data.residual.t_s.append(_stamp_s(msg.header.stamp))
            data.residual.rows.append(list(msg.position))
        elif kind == names.REFERENCE:
            p = msg.pose.position
            data.reference.t_s.append(_stamp_s(msg.header.stamp))
            data.reference.rows.append([p.x, p.y, p.z])
        elif kind == names.FAULT_TRUTH:
            data.fault_truth.t_s.append(_stamp_s(msg.header.stamp))
            data.fault_truth.rows.append(list(msg.position))
        elif kind == names.FAULT_ALARM:
            data.alarm = _values(msg)
            data.alarms.append(data.alarm)
        elif kind == names.FAULT_DIAGNOSIS:
            data.diagnosis.append(_values(msg))
        elif kind in (names.STATE, names.GROUND_TRUTH):
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            euler = quat_xyzw_to_euler(np.array([o.x, o.y, o.z, o.w]))
            series = data.state if kind == names.STATE else data.ground_truth
            series.t_s.append(_stamp_s(msg.header.stamp))
            series.rows.append([p.x, p.y, p.z, *euler])
        elif kind == names.COMMAND:
            w = msg.wrench
            data.command.t_s.append(_stamp_s(msg.header.stamp))
            data.command.rows.append([w.force.z, w.torque.x, w.torque.y, w.torque.z])
    return RunData(agents=agents, run_status=run_status, clock_s=np.asarray(clock),
                   counts=counts, custom=bag_custom_data(bag), lost=lost)
