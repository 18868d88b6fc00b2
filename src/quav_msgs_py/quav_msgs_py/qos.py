"""QoS profiles of every stream, chosen for what each stream is.

- Control loop (state, command, formation error): reliable, volatile, deep enough that a
  lagging detector never loses a sample while the simulator bounds its lag.
- Telemetry (residual, controller state, reference, clock): reliable, volatile, as deep as
  the control loop: a sample a reader missed (a shared-memory port that overflowed while its
  process waited for a core) is resent only after the writer's next heartbeat (3 s by
  default), and the writer must still hold it then: at 1 kHz telemetry 100 samples did not
  (the recorder lost two of a run with a core kept busy).
- Neighbour errors in real time (``distributed.timing: realtime``): the neighbours read them
  best effort (the writer stays reliable for the recorder), so that a sample the network
  loses is lost, never resent late; a reader keeps the newest few.
- Progress (the recorder's): reliable, volatile, depth 1: only the newest matters.
- Events (fault alarm, fault truth, run status, ready): reliable, transient local, depth 1 so
  that a late subscriber gets the current state.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

CONTROL_DEPTH = 2000

CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=CONTROL_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
TELEMETRY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=CONTROL_DEPTH,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# A subscriber of a latched topic with many publishers (one per node) keeps them all.
LATCHED_MANY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
NEIGHBOUR_REALTIME_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                    reliability=ReliabilityPolicy.BEST_EFFORT,
                                    durability=DurabilityPolicy.VOLATILE)
PROGRESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
