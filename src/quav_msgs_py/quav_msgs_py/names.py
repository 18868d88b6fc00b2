"""Every topic and node name of the distributed system, and nowhere else.

Agent topics live in the agent's namespace ``/<agent>`` (``/quav1``...); the simulator lives in
the root namespace and addresses agent topics by their absolute names.
"""

# Nodes
SIMULATOR_NODE = 'simulator'
CONTROLLER_NODE = 'controller'
DETECTOR_NODE = 'fault_detector'
RECORDER_NODE = 'recorder'

# Per-agent topics (relative to /<agent>)
STATE = 'state'                       # nav_msgs/Odometry, control rate, simulator: the measured
                                      #   state (the true one when sensors are exact)
GROUND_TRUTH = 'ground_truth'         # nav_msgs/Odometry, telemetry rate, simulator: true state
COMMAND = 'command'                   # geometry_msgs/WrenchStamped, control rate, controller
COMMAND_APPLIED = 'command_applied'   # geometry_msgs/WrenchStamped, control rate, simulator
                                      #   in real time: the command the plant integrated
FORMATION_ERROR = 'formation_error'   # sensor_msgs/JointState, control rate, controller
CONTROLLER_STATE = 'controller_state'  # sensor_msgs/JointState, telemetry rate, controller
REFERENCE = 'reference'               # geometry_msgs/PoseStamped, telemetry rate, controller
RESIDUAL = 'residual'                 # sensor_msgs/JointState, telemetry rate, detector
FAULT_ALARM = 'fault_alarm'           # diagnostic_msgs/DiagnosticStatus, on change, latched
FAULT_DIAGNOSIS = 'fault_diagnosis'   # diagnostic_msgs/DiagnosticStatus, on change, latched
                                      #   (detector.diagnosis: which actuator, how much left)
FAULT_TRUTH = 'fault_truth'           # sensor_msgs/JointState, on change, latched, simulator

# Global topics
CLOCK = '/clock'                      # rosgraph_msgs/Clock, clock rate, simulator
DIAGNOSTICS = '/diagnostics'          # diagnostic_msgs/DiagnosticArray, on change
RUN_STATUS = '/quav_sim/run_status'   # diagnostic_msgs/DiagnosticStatus, on change, latched
READY = '/quav_sim/ready'             # std_msgs/String, once per node, latched
MARKERS = '/formation/markers'        # visualization_msgs/MarkerArray, telemetry rate, simulator
FORMATION_LOST = '/formation/lost'    # diagnostic_msgs/DiagnosticArray, on change, latched,
                                      #   simulator: every agent lost so far (on_agent_loss)
RECORDER_PROGRESS = '/recorder/progress'  # std_msgs/Header, recorder: the sim time up to which
                                      #   it has taken every sample (the simulator bounds its lag)

# Services
START = '/simulator/start'            # std_srvs/Trigger, simulator: a paused run's step 0

WORLD_FRAME = 'world'                 # ENU, z up


def agent_topic(agent: str, topic: str) -> str:
    """Absolute name of an agent topic: ``agent_topic('quav1', STATE) == '/quav1/state'``."""
    return f'/{agent}/{topic}'


def body_frame(agent: str) -> str:
    """Body frame (FLU) of an agent: ``quav1/base_link``."""
    return f'{agent}/base_link'


def node_fqn(agent: str | None, node: str) -> str:
    """Fully qualified node name: ``/quav1/controller`` or ``/simulator``."""
    return f'/{agent}/{node}' if agent else f'/{node}'
