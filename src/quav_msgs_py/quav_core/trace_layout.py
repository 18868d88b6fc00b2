"""What a control step records: the one declaration of the trace, per role.

Every field is one row per control step. ``t_s`` has no agent axis; every other field is
``(T, n) + shape`` for n agents. Each field belongs to the role that computes it (the simulator
role: the true state and fault factors; the controller role: references, command, Nussbaum
variables; the detector role: residual, threshold, alarm). The in-process engine records every
field, each ROS node the fields of its role for its agent, and the launcher merges the nodes'
parts by this table. Units are SI, world frame ENU, body frame FLU, Euler angles ZYX
(REP 103); the README documents each field.
"""

from dataclasses import dataclass

import numpy as np

SIMULATOR, CONTROLLER, DETECTOR = 'simulator', 'controller', 'detector'
ROLES = (SIMULATOR, CONTROLLER, DETECTOR)


@dataclass(frozen=True)
class TraceField:
    """One recorded quantity: its name, per-agent shape, dtype and the role computing it."""

    name: str
    shape: tuple[int, ...]
    dtype: type
    role: str


FIELDS: tuple[TraceField, ...] = (
    TraceField('pos_w_m', (3,), np.float64, SIMULATOR),
    TraceField('vel_w_m_s', (3,), np.float64, SIMULATOR),
    TraceField('euler_rad', (3,), np.float64, SIMULATOR),
    TraceField('omega_b_rad_s', (3,), np.float64, SIMULATOR),
    TraceField('pos_ref_w_m', (3,), np.float64, CONTROLLER),
    TraceField('euler_ref_rad', (3,), np.float64, CONTROLLER),
    TraceField('thrust_n', (), np.float64, CONTROLLER),
    TraceField('torque_b_nm', (3,), np.float64, CONTROLLER),
    TraceField('residual_norm', (), np.float64, DETECTOR),
    TraceField('threshold', (), np.float64, DETECTOR),
    TraceField('exceeded', (), np.bool_, DETECTOR),
    TraceField('alarm', (), np.bool_, DETECTOR),
    TraceField('fault_k', (4,), np.float64, SIMULATOR),
    TraceField('nussbaum_xi', (3,), np.float64, CONTROLLER),
    TraceField('nussbaum_zeta', (3,), np.float64, CONTROLLER),
)
# Fields of the models beyond the paper, recorded when their model is on (``fields_for``): the
# state the controllers and detectors measured [the 12 state columns, quav_core.state_layout],
# the wind at each agent [m/s; world] and the rotor thrusts [N; PX4 rotor order 1-4].
MEASURED_STATE = TraceField('state_measured', (12,), np.float64, SIMULATOR)
WIND = TraceField('wind_w_m_s', (3,), np.float64, SIMULATOR)
ROTOR_THRUST = TraceField('rotor_thrust_n', (4,), np.float64, SIMULATOR)
# The fault diagnosis (detector.diagnosis): each actuator's estimated effectiveness, its
# standard deviation, and the isolated actuators (a bit mask: bit j for actuator j; 0: none).
DIAGNOSIS = (TraceField('effectiveness', (4,), np.float64, DETECTOR),
             TraceField('effectiveness_std', (4,), np.float64, DETECTOR),
             TraceField('isolated', (), np.int64, DETECTOR))
# Flight on three rotors (rotor_loss): which controller flies each agent (0: its formation
# controller, 1: the three-rotor controller of quav_controller.reduced_attitude).
FLIGHT_MODE = TraceField('flight_mode', (), np.int64, CONTROLLER)
BY_NAME = {f.name: f for f in FIELDS + (MEASURED_STATE, WIND, ROTOR_THRUST, FLIGHT_MODE)
           + DIAGNOSIS}
TIME_FIELD = 't_s'
# The state as a controller received it: kept in the controller's part so that a run whose
# simulator died still has the states of the steps its agents took (launcher merge).
RECEIVED_STATE = TraceField('state_received', (12,), np.float64, CONTROLLER)
# Wall time between two steps [s], in the simulator's part only (the step time percentiles).
STEP_WALL = 'step_wall_s'


# What a reader of a trace file needs beside the numbers (REP 103): the unit, the frame and
# the meaning of each component of every field. Axis 0 of every field is the control step
# (``t_s``), axis 1 the agent (in the order of the file's ``agents``), the rest the components.
XYZ = ('x', 'y', 'z')
RPY = ('roll', 'pitch', 'yaw')
STATE_COLUMNS = ('x', 'y', 'z', 'vx', 'vy', 'vz', 'roll', 'pitch', 'yaw', 'p', 'q', 'r')
FIELD_META: dict[str, tuple[str, str, tuple[str, ...]]] = {
    TIME_FIELD: ('s', 'sim time of the control step', ()),
    'pos_w_m': ('m', 'world ENU, true position', XYZ),
    'vel_w_m_s': ('m/s', 'world ENU, true velocity', XYZ),
    'euler_rad': ('rad', 'ZYX Euler angles of the body FLU frame in world ENU, true', RPY),
    'omega_b_rad_s': ('rad/s', 'body FLU, true body rates', XYZ),
    'pos_ref_w_m': ('m', 'world ENU, the formation reference', XYZ),
    'euler_ref_rad': ('rad', 'ZYX Euler angles, the command-filtered attitude reference', RPY),
    'thrust_n': ('N', 'along body +z, commanded', ()),
    'torque_b_nm': ('N m', 'body FLU, commanded', XYZ),
    'residual_norm': ('mixed m/s and rad/s', 'norm of the observer residual', ()),
    'threshold': ('mixed m/s and rad/s', 'detection threshold chi + floor', ()),
    'exceeded': ('bool', 'residual above the threshold at this step', ()),
    'alarm': ('bool', 'fault alarm, latched from the first crossing', ()),
    'fault_k': ('1', 'true fault factors in force', ('k1 thrust', 'k2 torque x',
                                                    'k3 torque y', 'k4 torque z')),
    'nussbaum_xi': ('1', 'Nussbaum variables of the position loop (NaN: none)', XYZ),
    'nussbaum_zeta': ('1', 'Nussbaum variables of the attitude loop (NaN: none)', RPY),
    'state_measured': ('m, m/s, rad, rad/s', 'the state the controllers and detectors saw: '
                       'world ENU position and velocity, ZYX Euler angles, body FLU rates',
                       STATE_COLUMNS),
    'wind_w_m_s': ('m/s', 'world ENU, mean wind + turbulence at the agent', XYZ),
    'rotor_thrust_n': ('N', 'rotor thrusts after limits, lag and rotor faults',
                       ('rotor 1', 'rotor 2', 'rotor 3', 'rotor 4')),
    'effectiveness': ('1', 'estimated effectiveness of each actuator relative to the healthy '
                      'baseline (the rotors, or the virtual inputs T, Mx, My, Mz)',
                      ('actuator 1', 'actuator 2', 'actuator 3', 'actuator 4')),
    'effectiveness_std': ('1', 'standard deviation of effectiveness',
                          ('actuator 1', 'actuator 2', 'actuator 3', 'actuator 4')),
    'isolated': ('bit mask', 'the isolated actuators: bit j for actuator j (0: none)', ()),
    'flight_mode': ('mode', 'which controller flies the agent (0: its formation controller, '
                    '1: three rotors, rotor_loss)', ()),
    'neighbour_age_steps': ('control steps', 'age of the errors used, per sender (axis 2: '
                            'the agents in order; NaN: none used)', ()),
    'neighbour_missed': ('samples', 'samples lost so far, per sender', ()),
    'neighbour_stale': ('control steps', 'steps without fresh data so far, per sender', ()),
}


def trace_metadata(agent_names, names) -> dict:
    """The description of a trace file of ``names`` for the agents ``agent_names``: the agents
    in the order of axis 1, and per field its unit, frame or meaning, components and shape
    convention (``FIELD_META``; a field without an entry is named ``unknown``)."""
    fields = {}
    for name in names:
        unit, meaning, components = FIELD_META.get(name, ('unknown', 'unknown', ()))
        fields[name] = {'unit': unit, 'meaning': meaning, 'components': list(components)}
    return {'agents': list(agent_names),
            'axes': 'axis 0: control step (t_s); axis 1: agent (agents); then components',
            'conventions': 'SI units; world frame ENU (z up), body frame FLU; Euler angles '
                           'ZYX (REP 103)',
            'fields': fields}


def network_fields(n_agents: int) -> tuple[TraceField, ...]:
    """The network diagnostics of each receiver, one column per sender (NaN or 0 where no
    edge): the age [control steps] of the errors used (NaN: none used), the samples lost so
    far, the steps without fresh data so far."""
    return (TraceField('neighbour_age_steps', (n_agents,), np.float64, CONTROLLER),
            TraceField('neighbour_missed', (n_agents,), np.int64, CONTROLLER),
            TraceField('neighbour_stale', (n_agents,), np.int64, CONTROLLER))


def fields_for(scenario) -> tuple[TraceField, ...]:
    """The fields a run of ``scenario`` records: FIELDS, and the fields of the models it has on
    (sensor errors: MEASURED_STATE; air loads: WIND; rotor model: ROTOR_THRUST; diagnosis:
    DIAGNOSIS; network model or real time: network_fields)."""
    extra = ()
    if scenario.sensors.enabled:
        extra += (MEASURED_STATE,)
    if scenario.wind.enabled or scenario.disturbances:
        extra += (WIND,)
    if scenario.rotors.enabled:
        extra += (ROTOR_THRUST,)
    if scenario.detector.diagnosis.enabled:
        extra += DIAGNOSIS
    if scenario.rotor_loss.enabled:
        extra += (FLIGHT_MODE,)
    if scenario.network.enabled or scenario.distributed.timing == 'realtime':
        extra += network_fields(scenario.n_agents)
    return FIELDS + extra


def role_fields(role: str, fields=FIELDS) -> tuple[TraceField, ...]:
    """The fields of ``fields`` that ``role`` computes, in declaration order."""
    if role not in ROLES:
        raise ValueError(f'unknown role {role!r}, expected one of {ROLES}')
    return tuple(f for f in fields if f.role == role)


def allocate(rows: int, n_agents: int, fields=FIELDS, with_time: bool = True
             ) -> dict[str, np.ndarray]:
    """Zeroed arrays of ``rows`` rows for ``fields`` (and ``t_s``) of ``n_agents`` agents."""
    out = {TIME_FIELD: np.zeros(rows)} if with_time else {}
    for f in fields:
        out[f.name] = np.zeros((rows, n_agents) + f.shape, dtype=f.dtype)
    return out


def row_shapes(n_agents: int, fields=FIELDS, with_time: bool = True
               ) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Per-row shape and dtype of every array of a trace of ``n_agents`` agents."""
    out = {TIME_FIELD: ((), np.dtype(np.float64))} if with_time else {}
    for f in fields:
        out[f.name] = ((n_agents,) + f.shape, np.dtype(f.dtype))
    return out
