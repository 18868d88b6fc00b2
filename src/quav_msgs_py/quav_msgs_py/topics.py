"""Which topics a run records, with their types and QoS (from names and qos, nowhere else)."""

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from quav_msgs_py import names
from quav_msgs_py.qos import CONTROL_QOS, LATCHED_QOS, TELEMETRY_QOS


@dataclass(frozen=True)
class TopicSpec:
    """A topic as the recorder subscribes to it."""

    name: str
    msg_class: type
    type_name: str          # 'nav_msgs/msg/Odometry'
    qos: QoSProfile
    stamped: bool           # the serialized message starts with a stamp (Header or Time)


def _spec(name: str, cls: type, qos: QoSProfile, stamped: bool = True) -> TopicSpec:
    package = cls.__module__.split('.')[0]
    return TopicSpec(name, cls, f'{package}/msg/{cls.__name__}', qos, stamped)


# What the recorder records: nothing, the telemetry, or also the control-loop topics.
RECORD_MODES = ('', 'telemetry', 'all')


def recorded_topic_names(agents: tuple[str, ...], mode: str, diagnosis: bool = False,
                         agent_loss: bool = False) -> set[str]:
    """Names of the topics a recorder of ``mode`` (RECORD_MODES) subscribes to (``diagnosis``:
    with the detectors' fault_diagnosis; ``agent_loss``: with /formation/lost)."""
    if mode not in RECORD_MODES:
        raise ValueError(f'record mode: got {mode!r}, expected one of '
                         + ', '.join(repr(m) for m in RECORD_MODES))
    if not mode:
        return set()
    return {spec.name for spec in recorded_topics(agents, mode == 'all', diagnosis,
                                                  agent_loss)}


def recorded_topics(agents: tuple[str, ...], record_all: bool = False,
                    diagnosis: bool = False, agent_loss: bool = False) -> list[TopicSpec]:
    """Telemetry, alarms, diagnostics, ground truth, the formation's markers and clock; with
    ``record_all`` also the full-rate control-loop topics; with ``diagnosis``
    (detector.diagnosis) the detectors' fault_diagnosis; with ``agent_loss``
    (distributed.on_agent_loss continue) the simulator's /formation/lost."""
    specs = [_spec(names.CLOCK, Clock, TELEMETRY_QOS),
             _spec(names.MARKERS, MarkerArray, TELEMETRY_QOS, stamped=False),
             _spec(names.DIAGNOSTICS, DiagnosticArray, TELEMETRY_QOS),
             _spec(names.RUN_STATUS, DiagnosticStatus, LATCHED_QOS, stamped=False)]
    if agent_loss:
        specs.append(_spec(names.FORMATION_LOST, DiagnosticArray, LATCHED_QOS, stamped=False))
    for agent in agents:
        topic = lambda t: names.agent_topic(agent, t)  # noqa: E731
        specs += [_spec(topic(names.RESIDUAL), JointState, TELEMETRY_QOS),
                  _spec(topic(names.CONTROLLER_STATE), JointState, TELEMETRY_QOS),
                  _spec(topic(names.REFERENCE), PoseStamped, TELEMETRY_QOS),
                  _spec(topic(names.FAULT_TRUTH), JointState, LATCHED_QOS),
                  _spec(topic(names.GROUND_TRUTH), Odometry, TELEMETRY_QOS),
                  _spec(topic(names.FAULT_ALARM), DiagnosticStatus, LATCHED_QOS, stamped=False)]
        if diagnosis:
            specs.append(_spec(topic(names.FAULT_DIAGNOSIS), DiagnosticStatus, LATCHED_QOS,
                               stamped=False))
        if record_all:
            specs += [_spec(topic(names.STATE), Odometry, CONTROL_QOS),
                      _spec(topic(names.COMMAND), WrenchStamped, CONTROL_QOS),
                      _spec(topic(names.FORMATION_ERROR), JointState, CONTROL_QOS)]
    return specs
