"""The scenario schema: frozen dataclasses loaded from YAML and validated on load.

A scenario file (``config/paper.yaml``) holds every value of a run. :func:`load_scenario` reads
it, applies ``--set dotted.key=value`` overrides, and returns a :class:`Scenario`; anything
wrong raises one :class:`~quav_core.errors.ConfigError` naming the field, the value and what
was expected. Vectors are stored as tuples (the dataclasses are frozen); ask for arrays with
``np.asarray``. Physical checks that need a core model (the detector's P, say) are made by the
core class that owns the model when it is built from the scenario.
"""

import copy
import dataclasses
from dataclasses import dataclass, field, fields, is_dataclass, MISSING
import math
import os
import re
import types
import typing
from typing import Any, Literal, Sequence

import numpy as np
import yaml

from quav_core import yaml_text
from quav_core.errors import ConfigError, UnknownKeyError
from quav_core.graph import is_connected
from quav_core.plugins import (BUILTIN_CONTROLLERS, BUILTIN_DETECTORS, check_name,
                               CONTROLLER_GROUP, DETECTOR_GROUP)

_NOTHING = type('Nothing', (), {'__repr__': lambda self: 'nothing'})()
AGENT_NAME = re.compile(r'^[a-z][a-z0-9_]*$')


def spec(default: Any = MISSING, *, shape: tuple | None = None, check: str | None = None,
         unit: str = '', convert: typing.Callable | None = None,
         default_factory: typing.Callable | Any = MISSING) -> Any:
    """A schema field.

    Parameters
    ----------
    default : optional value used when the key is absent.
    shape : array shape for vector and matrix fields, e.g. ``(3,)``; ``'n'`` is any length.
    check : one of ``'positive'``, ``'nonnegative'``, ``'unit_interval'`` (0 < x <= 1),
        ``'probability'`` (0 <= x <= 1).
    unit : unit shown in error messages.
    convert : custom converter ``f(raw, path) -> value`` that replaces the generic one.
    default_factory : makes the default of a mutable field (a mapping).
    """
    metadata = {'shape': shape, 'check': check, 'unit': unit, 'convert': convert}
    if default_factory is not MISSING:
        return field(default_factory=default_factory, metadata=metadata)
    return field(default=default, metadata=metadata)


def _plain_mapping(raw: Any, path: str) -> dict:
    """A mapping of string keys to plain YAML data (numbers, strings, booleans, lists and
    mappings of them), copied: a plugin's parameters, which the plugin checks itself."""
    if not isinstance(raw, dict):
        raise ConfigError(path, raw, 'a mapping of parameter names to values')

    def plain(value: Any, where: str) -> Any:
        if isinstance(value, dict):
            for k in value:
                if not isinstance(k, str) or not k:
                    raise ConfigError(where, k, 'a non-empty string key')
            return {k: plain(v, f'{where}.{k}') for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v, f'{where}.{j}') for j, v in enumerate(value)]
        if value is None or isinstance(value, (bool, int, float, str)):
            return value
        raise ConfigError(where, value, 'a number, string, boolean, list or mapping')
    return plain(raw, path)


# ---------------------------------------------------------------------------------------------
# The schema


def _convert_delay(raw: Any, path: str) -> int | str:
    """A whole number of steps >= 0, or 'auto' (0 in-process, 1 distributed)."""
    if raw == 'auto':
        return raw
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < 0:
        raise ConfigError(path, raw, "a whole number of control steps >= 0, or 'auto'")
    return raw


@dataclass(frozen=True, kw_only=True)
class Timing:
    """When and how finely the loop runs."""

    duration_s: float = spec(check='positive', unit='s')
    control_period_s: float = spec(check='positive', unit='s')
    plant_step_s: float = spec(check='positive', unit='s')
    neighbour_delay_steps: int | str = spec('auto', convert=_convert_delay)


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """Rigid-body parameters of the fleet's vehicle (an agent may fly its own:
    ``Agent.vehicle``); ``preset`` names the vehicle preset (config/vehicles/<name>.yaml, or a
    path) whose values filled what the scenario did not give (``resolve_vehicle_preset``)."""

    preset: str | None = spec(None)
    mass_kg: float = spec(check='positive', unit='kg')
    gravity_m_s2: float = spec(check='positive', unit='m/s^2')
    inertia_kg_m2: tuple = spec(shape=(3,), check='positive', unit='kg m^2')
    # The aerodynamic torque -D omega_b opposing the body's rotation, D per body axis; only a
    # vehicle that spins on three rotors needs it (docs/design.md 4.8; 0: the paper's plant).
    rotational_drag_nm_s_rad: tuple = spec((0.0, 0.0, 0.0), shape=(3,), check='nonnegative',
                                           unit='N m s/rad')


@dataclass(frozen=True, kw_only=True)
class InitialState:
    """Initial state of one agent (Table 3)."""

    position_w_m: tuple = spec(shape=(3,), unit='m')
    velocity_w_m_s: tuple = spec((0.0, 0.0, 0.0), shape=(3,), unit='m/s')
    euler_rad: tuple = spec((0.0, 0.0, 0.0), shape=(3,), unit='rad')
    omega_b_rad_s: tuple = spec((0.0, 0.0, 0.0), shape=(3,), unit='rad/s')


@dataclass(frozen=True, kw_only=True)
class Reference:
    """Desired trajectory of one agent (Table 2).

    ``x = cx + r cos(wx t + phase)``, ``y = cy + r sin(wy t + phase)``, ``z = cz + vz t``,
    ``yaw = yaw_rad``.
    """

    center_w_m: tuple = spec((0.0, 0.0, 0.0), shape=(3,), unit='m')
    radius_m: float = spec(check='nonnegative', unit='m')
    rate_x_rad_s: float = spec(unit='rad/s')
    rate_y_rad_s: float = spec(unit='rad/s')
    phase_rad: float = spec(0.0, unit='rad')
    climb_rate_m_s: float = spec(0.0, unit='m/s')
    yaw_rad: float = spec(0.0, unit='rad')


@dataclass(frozen=True, kw_only=True)
class AgentVehicle:
    """One agent's own vehicle where it differs from the scenario's (docs/vehicles.md): a vehicle
    preset whose vehicle, rotors, body drag and controller gains fill what the agent does not
    give (``resolve_vehicle_preset``), and single values. What neither gives is the scenario's
    (``vehicle``, ``rotors``, ``wind.drag_n_s_m``, ``controller.gains``); gravity, the rotor
    model's switch and every other section stay the scenario's (quav_core.agent_vehicles)."""

    preset: str | None = spec(None)
    mass_kg: float | None = spec(None, check='positive', unit='kg')
    inertia_kg_m2: tuple | None = spec(None, shape=(3,), check='positive', unit='kg m^2')
    drag_n_s_m: tuple | None = spec(None, shape=(3,), check='nonnegative', unit='N s/m')
    layout: Literal['x', '+'] | None = spec(None)
    arm_length_m: float | None = spec(None, check='positive', unit='m')
    drag_torque_m: float | None = spec(None, check='positive', unit='N m per N')
    max_thrust_n: float | None = spec(None, check='positive', unit='N per rotor')
    motor_time_constant_s: float | None = spec(None, check='nonnegative', unit='s')
    gains: 'ControllerGains | None' = spec(None)


@dataclass(frozen=True, kw_only=True)
class Agent:
    """One QUAV: its name (also its ROS namespace), initial state and reference, and its own
    vehicle where it is not the scenario's (``vehicle``; None: the scenario's)."""

    name: str = spec()
    initial: InitialState = spec()
    reference: Reference = spec()
    vehicle: AgentVehicle | None = spec(None)


@dataclass(frozen=True, kw_only=True)
class Graph:
    """Undirected communication graph: symmetric adjacency with zero diagonal."""

    adjacency: tuple = spec(shape=('n', 'n'), check='nonnegative')


@dataclass(frozen=True, kw_only=True)
class FormationWeights:
    """Weights of the synchronised formation errors (eqs 21, 34)."""

    omega1: float = spec(check='positive')
    omega2: float = spec(check='nonnegative')
    omega3: float = spec(check='positive')
    omega4: float = spec(check='nonnegative')


@dataclass(frozen=True, kw_only=True)
class CommandFilter:
    """Second-order filter giving the attitude references and their derivatives (docs/design.md 1.5)."""

    natural_freq_rad_s: float = spec(check='positive', unit='rad/s')
    damping: float = spec(check='positive')


@dataclass(frozen=True, kw_only=True)
class ControllerGains:
    """Backstepping gains of every controller, one per axis (docs/design.md 1.4-1.5): K11 and K12 of
    the position loop (eqs 24, 27), K21 and K22 of the attitude loop (eqs 37, 40). The
    Nussbaum and AFO controllers use them as they are; the PID gains follow from them."""

    k11: tuple = spec(shape=(3,), check='positive', unit='1/s')
    k12: tuple = spec(shape=(3,), check='positive', unit='1/s')
    k21: tuple = spec(shape=(3,), check='positive', unit='1/s')
    k22: tuple = spec(shape=(3,), check='positive', unit='1/s')


@dataclass(frozen=True, kw_only=True)
class NussbaumGains:
    """Adaptation of the Nussbaum controller and its open choices (docs/design.md 1.4-1.6)."""

    xi0: tuple = spec(shape=(3,))
    zeta0: tuple = spec(shape=(3,))
    gamma_xi: float = spec(1.0, check='positive')
    gamma_zeta: float = spec(1.0, check='positive')
    update: Literal['semi_implicit', 'forward_euler'] = spec('semi_implicit')
    # sigma-modification (Ioannou and Kokotovic): xi' = gamma e u - sigma (xi - xi0), alike
    # for zeta; against the drift of the adaptation under noise. 0: the paper's law.
    leakage: float = spec(0.0, check='nonnegative', unit='1/s')


@dataclass(frozen=True, kw_only=True)
class PidGains:
    """PID baseline: gains follow from controller.gains (see quav_controller.pid_controller)."""

    integral_pole_ratio: float = spec(0.1, check='nonnegative')


@dataclass(frozen=True, kw_only=True)
class AfoGains:
    """AFO baseline: adaptation gains of the fault-factor estimates and their projection floor."""

    gamma_thrust: float = spec(1.0, check='positive')
    gamma_torque: float = spec(1.0, check='positive')
    k_min: float = spec(0.1, check='unit_interval')


@dataclass(frozen=True, kw_only=True)
class AuxiliaryGains:
    """The saturation-aware Nussbaum controller (``nussbaum_sat``): decay rates of its auxiliary
    systems (Chen, Ge, Ren 2011), per axis: ``e_d' = -K e_d + du`` in the velocity loop and
    in the body-rate loop (quav_controller.nussbaum_sat_controller)."""

    position_gain: tuple = spec((2.0, 2.0, 2.0), shape=(3,), check='positive', unit='1/s')
    attitude_gain: tuple = spec((20.0, 20.0, 20.0), shape=(3,), check='positive', unit='1/s')


@dataclass(frozen=True, kw_only=True)
class IntegralAction:
    """Integral action in the backstepping controllers (nussbaum, nussbaum_sat, afo; PID has
    its own): u of eq 27 gets ``- K_iv int e2`` and ua of eq 40 ``- K_ir int e4``, per axis, the
    integrals of the velocity and body-rate errors where the Nussbaum gains act, as a flight
    stack's velocity and rate loops carry one (PX4's MPC_XY_VEL_I_ACC, MC_ROLLRATE_I). A steady
    force (the mean wind) or torque (a weak rotor) is then held with e2 = e4 = 0, where the
    Nussbaum variables stop adapting, instead of by a gain that grows without end. 0 (the
    paper's law) by default (quav_controller.formation_base)."""

    velocity_gain: tuple = spec((0.0, 0.0, 0.0), shape=(3,), check='nonnegative',
                                unit='1/s^2')
    rate_gain: tuple = spec((0.0, 0.0, 0.0), shape=(3,), check='nonnegative', unit='1/s^2')


@dataclass(frozen=True, kw_only=True)
class ReferenceShaping:
    """A feasible start: each agent's reference starts at its initial position and yaw and
    blends into the formation's with the quintic smoothstep over ``blend_s`` (0: off, the
    paper's step onto the reference; quav_controller.reference)."""

    blend_s: float = spec(0.0, check='nonnegative', unit='s')


@dataclass(frozen=True, kw_only=True)
class Controller:
    """Which controller runs, and every controller's parameters."""

    # A built-in (nussbaum, nussbaum_sat, pid, afo), a package.module:Class path or a name
    # registered in
    # the entry-point group quav_ftc.controllers (quav_controller.factory; docs/plugins.md).
    type: str = spec('nussbaum')
    # A plugin's own parameters (any YAML mapping), given to it as scenario.controller.params.
    params: dict = spec(convert=_plain_mapping, default_factory=dict)
    formation: FormationWeights = spec()
    command_filter: CommandFilter = spec()
    gains: ControllerGains = spec()
    nussbaum: NussbaumGains = spec()
    pid: PidGains = spec(PidGains())
    afo: AfoGains = spec(AfoGains())
    auxiliary: AuxiliaryGains = spec(AuxiliaryGains())
    integral: IntegralAction = spec(IntegralAction())
    # Anti-windup (conditional integration) of the built-ins: an adaptive or integral state
    # (Nussbaum xi and zeta, the PID integrators) does not advance on an axis whose allocated
    # input differs from the demanded one, and the AFO's observer runs on the achieved wrench.
    # Needs the rotor model. Off in the paper scenario.
    anti_windup: bool = spec(False)
    reference_shaping: ReferenceShaping = spec(ReferenceShaping())
    # e1'' is a backward difference of the measured e1', which amplifies sensor noise by
    # 1/h: a first-order low-pass of this cut-off filters it (absent: the raw difference).
    e1_ddot_cutoff_hz: float | None = spec(None, check='positive', unit='Hz')


def _convert_p(raw: Any, path: str) -> tuple:
    """P may be a number (p I6), 6 numbers (a diagonal) or a 6x6 matrix."""
    if isinstance(raw, (list, tuple)) and raw and isinstance(raw[0], (list, tuple)):
        mat = _array(raw, path, (6, 6))
    elif isinstance(raw, (list, tuple)):
        mat = np.diag(_array(raw, path, (6,)))
    else:
        mat = _number(raw, path) * np.eye(6)
    if not np.allclose(mat, mat.T, rtol=0.0, atol=1e-12):
        raise ConfigError(path, raw, 'a symmetric matrix')
    if np.linalg.eigvalsh(mat).min() <= 0.0:
        raise ConfigError(path, raw, 'a positive definite matrix')
    return tuple(tuple(float(v) for v in row) for row in mat)


@dataclass(frozen=True, kw_only=True)
class Diagnosis:
    """Which actuator failed and how much of it is left, estimated after each alarm
    (quav_fault_detector.diagnosis): the rotors when the rotor model is on, else the virtual
    inputs T, Mx, My, Mz. Off in the paper scenario."""

    enabled: bool = spec(False)
    memory_s: float = spec(1.0, check='positive', unit='s')        # the forgetting
    min_loss: float = spec(0.1, check='unit_interval')             # isolated from this loss on
    separation_sigma: float = spec(3.0, check='positive')          # ... and this far from the next
    confirm_s: float = spec(0.02, check='positive', unit='s')      # ... for this long on end
    # The observer fed the diagnosed effectiveness, so that a diagnosed fault's residual returns
    # under the threshold; the alarm re-armed once it has stayed there rearm_s, for a next fault.
    reconfigure: bool = spec(False)
    rearm_s: float = spec(1.0, check='positive', unit='s')


@dataclass(frozen=True, kw_only=True)
class Detector:
    """Which detector runs, and the auxiliary state observer and threshold (docs/design.md 1.2)."""

    # The built-in Theorem 1 detector (observer), a package.module:Class path or a name
    # registered in the entry-point group quav_ftc.detectors (quav_fault_detector.factory).
    type: str = spec('observer')
    # A plugin's own parameters (any YAML mapping), given to it as scenario.detector.params.
    params: dict = spec(convert=_plain_mapping, default_factory=dict)
    q1: tuple = spec(shape=(3,), check='positive', unit='1/s')
    q2: tuple = spec(shape=(3,), check='positive', unit='1/s')
    p: tuple = spec(convert=_convert_p)
    floor: float = spec(check='positive', unit='mixed m/s and rad/s')
    initial_estimate_error: tuple = spec((0.0,) * 6, shape=(6,), unit='m/s and rad/s')
    # The alarm is armed this long after the first step (the threshold is infinite before):
    # a start transient the threshold does not cover (rotors saturating at take-off, say)
    # raises no alarm. 0: armed from the first step, as the paper.
    arm_after_s: float = spec(0.0, check='nonnegative', unit='s')
    # What the observer is fed: the commanded wrench (the paper), or the wrench the healthy
    # rotors make of it by the vehicle's known limits and motor lag (quav_core.allocation
    # AchievedWrench; needs the rotor model): then saturation is no fault.
    wrench: Literal['commanded', 'achieved'] = spec('commanded')
    diagnosis: Diagnosis = spec(Diagnosis())


@dataclass(frozen=True, kw_only=True)
class Fault:
    """A step in one agent's fault factors [k1 thrust, k2 k3 k4 torques] at ``time_s``."""

    agent: str = spec()
    time_s: float = spec(check='nonnegative', unit='s')
    factors: tuple = spec(shape=(4,), check='unit_interval')


@dataclass(frozen=True, kw_only=True)
class Guard:
    """Divergence guard: leaving any of these bounds stops the run with a DivergenceError."""

    max_tilt_rad: float = spec(1.4, check='positive', unit='rad')
    max_speed_m_s: float = spec(50.0, check='positive', unit='m/s')
    max_position_error_m: float = spec(50.0, check='positive', unit='m')
    max_body_rate_rad_s: float = spec(100.0, check='positive', unit='rad/s')
    max_thrust_n: float = spec(1000.0, check='positive', unit='N')
    max_torque_nm: float = spec(100.0, check='positive', unit='N m')


@dataclass(frozen=True, kw_only=True)
class Limits:
    """Optional actuator saturation applied by the plant (off in the paper scenario)."""

    enabled: bool = spec(False)
    max_thrust_n: float = spec(60.0, check='positive', unit='N')
    max_torque_nm: tuple = spec((2.0, 2.0, 1.0), shape=(3,), check='positive', unit='N m')


# -- beyond the paper (docs/design.md part 3): every model off by default --------------------------


@dataclass(frozen=True, kw_only=True)
class SensorChannel:
    """Errors of one channel group (three axes) of the measured state, in the group's unit u
    (position m, velocity m/s, attitude rad, body rate rad/s): white noise of standard
    deviation ``white_std`` per sample, or of density ``noise_density`` [u/sqrt(Hz)] at the
    control rate (sigma = N / sqrt(h), docs/design.md 3.1; not both), a constant ``bias``, a
    turn-on bias drawn per agent from the seed with standard deviation ``bias_std`` (added to
    ``bias``: a unit's bias at power-up, quav_sim.world.sensors.turn_on_bias) and a bias random
    walk of ``bias_walk`` [u/sqrt(s)]."""

    white_std: tuple = spec((0.0, 0.0, 0.0), shape=(3,), check='nonnegative')
    noise_density: tuple = spec((0.0, 0.0, 0.0), shape=(3,), check='nonnegative')
    bias: tuple = spec((0.0, 0.0, 0.0), shape=(3,))
    bias_std: tuple = spec((0.0, 0.0, 0.0), shape=(3,), check='nonnegative')
    bias_walk: tuple = spec((0.0, 0.0, 0.0), shape=(3,), check='nonnegative')

    @property
    def enabled(self) -> bool:
        """Whether this channel has any error."""
        return any(any(v != 0.0 for v in vec) for vec in
                   (self.white_std, self.noise_density, self.bias, self.bias_std,
                    self.bias_walk))


SENSOR_GROUPS = ('position', 'velocity', 'attitude', 'body_rate')
# The MIL-F-8785C low-altitude turbulence form holds up to 1000 ft.
LOW_ALTITUDE_MAX_M = 304.8


@dataclass(frozen=True, kw_only=True)
class SensorOverride:
    """Sensor channels of one agent that differ from the fleet's (absent = the fleet's)."""

    agent: str = spec()
    position: SensorChannel | None = spec(None)
    velocity: SensorChannel | None = spec(None)
    attitude: SensorChannel | None = spec(None)
    body_rate: SensorChannel | None = spec(None)


@dataclass(frozen=True, kw_only=True)
class Sensors:
    """What the controllers and detectors measure: true state + bias + noise (docs/design.md 3.1),
    per channel group; ``agents`` overrides groups for single agents. Default: exact."""

    position: SensorChannel = spec(SensorChannel())
    velocity: SensorChannel = spec(SensorChannel())
    attitude: SensorChannel = spec(SensorChannel())
    body_rate: SensorChannel = spec(SensorChannel())
    agents: tuple[SensorOverride, ...] = spec(())

    @property
    def enabled(self) -> bool:
        """Whether any agent's measurement differs from its true state."""
        groups = [getattr(self, g) for g in SENSOR_GROUPS]
        groups += [getattr(o, g) for o in self.agents for g in SENSOR_GROUPS
                   if getattr(o, g) is not None]
        return any(c.enabled for c in groups)


@dataclass(frozen=True, kw_only=True)
class Turbulence:
    """Dryden turbulence, MIL-F-8785C low-altitude form (docs/design.md 3.2). Intensities
    ``sigma_m_s`` and scale lengths ``scale_length_m`` [u, v, w] as given, or, when absent,
    from ``altitude_m`` and the wind speed at 6 m (20 ft), ``wind_speed_6m_m_s`` (default:
    the mean wind's speed). ``airspeed_m_s`` is the V of the transfer functions (default: the
    mean wind's speed, at least 1 m/s)."""

    enabled: bool = spec(False)
    sigma_m_s: tuple | None = spec(None, shape=(3,), check='nonnegative', unit='m/s')
    scale_length_m: tuple | None = spec(None, shape=(3,), check='positive', unit='m')
    altitude_m: float = spec(10.0, check='positive', unit='m')
    wind_speed_6m_m_s: float | None = spec(None, check='nonnegative', unit='m/s')
    airspeed_m_s: float | None = spec(None, check='positive', unit='m/s')


@dataclass(frozen=True, kw_only=True)
class Wind:
    """Air-relative velocity v - w with w = mean wind + turbulence, through linear drag in
    the body frame, F = -R diag(c) R^T (v - w) (docs/design.md 3.2). Default: calm air, no drag."""

    mean_w_m_s: tuple = spec((0.0, 0.0, 0.0), shape=(3,), unit='m/s; world')
    turbulence: Turbulence = spec(Turbulence())
    drag_n_s_m: tuple = spec((0.0, 0.0, 0.0), shape=(3,), check='nonnegative',
                             unit='N s/m; body x, y, z')

    @property
    def enabled(self) -> bool:
        """Whether the plant feels any air (a drag coefficient is not zero)."""
        return any(c != 0.0 for c in self.drag_n_s_m)


@dataclass(frozen=True, kw_only=True)
class Disturbance:
    """An external force [N; world] and torque [N m; body] on one agent (or every agent when
    ``agent`` is absent) from ``start_s`` to ``end_s`` (absent: to the end)."""

    agent: str | None = spec(None)
    start_s: float = spec(0.0, check='nonnegative', unit='s')
    end_s: float | None = spec(None, check='nonnegative', unit='s')
    force_w_n: tuple = spec((0.0, 0.0, 0.0), shape=(3,), unit='N; world')
    torque_b_nm: tuple = spec((0.0, 0.0, 0.0), shape=(3,), unit='N m; body')


@dataclass(frozen=True, kw_only=True)
class ModelMismatch:
    """The mass and inertia the controllers and the observer use are the plant's times these
    factors (default 1: an exact model)."""

    mass_factor: float = spec(1.0, check='positive')
    inertia_factor: tuple = spec((1.0, 1.0, 1.0), shape=(3,), check='positive')

    @property
    def enabled(self) -> bool:
        """Whether the model differs from the plant."""
        return self.mass_factor != 1.0 or any(f != 1.0 for f in self.inertia_factor)


@dataclass(frozen=True, kw_only=True)
class Rotors:
    """The rotor model between (T, M) and the plant (docs/design.md 3.3; quav_sim.world.rotors): layout,
    arm length, yaw drag torque per newton of thrust, per-rotor thrust limit (absent: none)
    and first-order motor lag (0: none). Off in the paper scenario."""

    enabled: bool = spec(False)
    layout: Literal['x', '+'] = spec('x')
    arm_length_m: float = spec(0.225, check='positive', unit='m')
    drag_torque_m: float = spec(0.016, check='positive', unit='N m per N')
    max_thrust_n: float | None = spec(None, check='positive', unit='N per rotor')
    motor_time_constant_s: float = spec(0.0, check='nonnegative', unit='s')


@dataclass(frozen=True, kw_only=True)
class Allocation:
    """Control allocation with priorities between the controllers and the rotors (PX4's
    sequential desaturation, quav_core.allocation): thrust and roll/pitch kept before yaw.
    Uses the rotors' geometry and limits. Off in the paper scenario."""

    enabled: bool = spec(False)
    # false: PX4 MC_AIRMODE 0 (thrust only lowered, then roll/pitch scaled); true: MC_AIRMODE
    # 1 (thrust raised or lowered to keep roll and pitch).
    airmode: bool = spec(False)
    # Motor-lag compensation: the rotor commands are overdriven from the known first-order
    # motor model so that each rotor's thrust follows its allocated value with this time
    # constant instead of the motor's (quav_core.allocation.MotorLagCompensation). 0: off.
    motor_lag_compensation_s: float = spec(0.0, check='nonnegative', unit='s')
    # Allocate with the diagnosed rotor effectiveness (detector.diagnosis): the controller's own
    # copy of its agent's detector and diagnosis (the same computation as the detector node's)
    # tells the allocation how much each rotor delivers, from the isolation on.
    use_diagnosis: bool = spec(False)
    # ... blended in from 1 with this time constant: the controller's states, which adapted to
    # the fault before its isolation, unwind as the allocation takes it over.
    diagnosis_blend_s: float = spec(0.3, check='positive', unit='s')


@dataclass(frozen=True, kw_only=True)
class RotorLoss:
    """Flight on three rotors (docs/design.md 4.8; quav_controller.reduced_attitude): an agent
    whose rotor is diagnosed below ``failed_below`` of its thrust gives up yaw, spins about a
    primary axis and holds where it was (``action: hold``) with the relaxed-hover controller of
    Mueller and D'Andrea (ICRA 2014). Needs allocation.use_diagnosis (the controller's own
    diagnosis says which rotor) and the body's yaw damping (vehicle.rotational_drag_nm_s_rad).
    ``action``: ``hold`` the point of the switch, ``land`` (straight down to
    ``land_altitude_m``) or ``leave`` the formation for ``leave_to_w_m``, the target moving at
    ``transit_speed_m_s``. Off in the paper scenario."""

    enabled: bool = spec(False)
    failed_below: float = spec(0.2, check='probability')
    action: Literal['hold', 'land', 'leave'] = spec('hold')
    land_altitude_m: float = spec(0.0, unit='m (world z)')
    leave_to_w_m: tuple | None = spec(None, shape=(3,), unit='m')
    transit_speed_m_s: float = spec(0.3, check='positive', unit='m/s')
    # The relaxed hover: the rotor opposite the failed one at rho times its two neighbours.
    rho: float = spec(0.2, check='probability')
    # LQR of the reduced attitude: Q = diag(rate, rate, axis, axis), R = torque (per N m^2).
    lqr_weights: tuple = spec((1.0, 1000.0, 1.0), shape=(3,), check='positive')
    # The position loop's natural frequency at the relaxed hover's spin rate, and at no spin
    # (None: the same): between them linear in the spin rate (the reduced attitude follows the
    # wanted axis the better the faster the vehicle spins).
    position_freq_rad_s: float = spec(1.2, check='positive', unit='rad/s')
    position_freq_at_rest_rad_s: float | None = spec(None, check='positive', unit='rad/s')
    position_damping: float = spec(0.9, check='positive')
    position_integral_s3: float = spec(0.3, check='nonnegative', unit='1/s^3')
    # The largest tilt of the wanted primary axis from the vertical.
    max_tilt_rad: float = spec(0.25, check='positive', unit='rad')
    # The time constant of the force disturbance (the mean wind) estimated in nominal flight
    # and handed over to the position loop at the switch (quav_controller.disturbance_estimate;
    # 0: none, the integral starts from zero).
    disturbance_time_constant_s: float = spec(1.0, check='nonnegative', unit='s')
    # An agent on three rotors leaves the formation: its neighbours take it out of their
    # consensus (quav_controller.neighbour_inbox).
    leave_consensus: bool = spec(True)


@dataclass(frozen=True, kw_only=True)
class RotorFaultSpec:
    """A fault of one rotor (1-4, PX4 numbering, quav_sim.world.rotors): ``loss`` scales its thrust
    by ``factor``, ``stuck`` holds it at ``thrust_n``, ``failed`` makes it 0; ``step`` from
    ``time_s``, ``ramp`` from ``time_s`` to ``end_s`` (incipient), ``intermittent`` on for
    ``on_s`` and off for ``off_s`` from ``time_s`` (to ``end_s`` when given)."""

    agent: str = spec()
    rotor: int = spec()
    kind: Literal['loss', 'stuck', 'failed'] = spec()
    factor: float | None = spec(None, check='probability')
    thrust_n: float | None = spec(None, check='nonnegative', unit='N')
    profile: Literal['step', 'ramp', 'intermittent'] = spec('step')
    time_s: float = spec(check='nonnegative', unit='s')
    end_s: float | None = spec(None, check='nonnegative', unit='s')
    on_s: float | None = spec(None, check='positive', unit='s')
    off_s: float | None = spec(None, check='positive', unit='s')


def _convert_names(raw: Any, path: str) -> tuple:
    """A list of agent names."""
    if not isinstance(raw, (list, tuple)) or not all(isinstance(v, str) and v for v in raw):
        raise ConfigError(path, raw, 'a list of agent names')
    return tuple(raw)


@dataclass(frozen=True, kw_only=True)
class LinkLoss:
    """Loss of a link (docs/design.md 3.4): ``independent`` (each sample lost with ``probability``) or
    ``gilbert_elliott`` (states good and bad with loss probabilities ``good`` and ``bad``,
    switching good -> bad with ``good_to_bad`` and bad -> good with ``bad_to_good`` per
    sample: mean burst 1 / bad_to_good, stationary loss (good r + bad q) / (q + r))."""

    model: Literal['none', 'independent', 'gilbert_elliott'] = spec('none')
    probability: float = spec(0.0, check='probability')
    good: float = spec(0.0, check='probability')
    bad: float = spec(1.0, check='probability')
    good_to_bad: float = spec(0.0, check='probability')
    bad_to_good: float = spec(1.0, check='probability')


@dataclass(frozen=True, kw_only=True)
class EdgeOverride:
    """The link ``sender`` -> ``receiver`` where it differs from the network's defaults."""

    sender: str = spec()
    receiver: str = spec()
    delay_steps: int | None = spec(None, unit='control steps')
    jitter_steps: int | None = spec(None, unit='control steps')
    loss: LinkLoss | None = spec(None)


@dataclass(frozen=True, kw_only=True)
class LinkCut:
    """The link between ``agents`` [a, b] down from ``start_s`` to ``end_s``: ``both``
    directions, or ``forward`` only (a -> b: b hears nothing from a)."""

    agents: tuple = spec(convert=lambda raw, path: _convert_names(raw, path))
    start_s: float = spec(check='nonnegative', unit='s')
    end_s: float = spec(check='nonnegative', unit='s')
    direction: Literal['both', 'forward'] = spec('both')


@dataclass(frozen=True, kw_only=True)
class GraphSwitch:
    """From ``time_s`` on, the communication graph is ``adjacency`` (validated like
    graph.adjacency)."""

    time_s: float = spec(check='positive', unit='s')
    adjacency: tuple = spec(shape=('n', 'n'), check='nonnegative')


@dataclass(frozen=True, kw_only=True)
class Network:
    """The communication network in sim time, per directed edge j -> i (docs/design.md 3.4;
    quav_controller.network_model): every edge's delay is timing.neighbour_delay_steps plus a
    uniform jitter in [0, ``jitter_steps``] (in order unless ``reorder``), with ``loss``;
    ``edges`` override single links; ``cuts`` take links down; ``graphs`` switch the graph.
    Without fresh data (nothing of age <= ``max_age_steps``, default: delay + jitter) a
    controller uses zeros for that neighbour (``zero``, the paper's exchange before step d),
    the latest errors it has (``hold``), or leaves the edge out of the step (``drop``: the
    Laplacian row and X1, X2 of eqs 21, 34 over the edges present). Absent: a perfect network."""

    enabled: bool = spec(False)
    jitter_steps: int = spec(0, check='nonnegative', unit='control steps')
    reorder: bool = spec(False)
    loss: LinkLoss = spec(LinkLoss())
    edges: tuple[EdgeOverride, ...] = spec(())
    cuts: tuple[LinkCut, ...] = spec(())
    graphs: tuple[GraphSwitch, ...] = spec(())
    missing_data: Literal['zero', 'hold', 'drop'] = spec('zero')
    max_age_steps: int | None = spec(None, check='nonnegative', unit='control steps')


@dataclass(frozen=True, kw_only=True)
class Distributed:
    """Settings of the distributed system only (the in-process engine ignores them)."""

    lockstep_timeout_s: float = spec(10.0, check='positive', unit='s (wall)')
    startup_timeout_s: float = spec(60.0, check='positive', unit='s (wall)')
    telemetry_period_s: float = spec(0.01, check='positive', unit='s (sim)')
    clock_period_s: float = spec(0.01, check='positive', unit='s (sim)')
    # /formation/markers (RViz, Foxglove): a view, at a rate of its own (10 Hz: smooth enough
    # to watch, a tenth of the telemetry's bytes in a bag).
    markers_period_s: float = spec(0.1, check='positive', unit='s (sim)')
    detector_max_lag_steps: int = spec(500, check='positive', unit='control steps')
    busy_wait_s: float = spec(0.0, check='nonnegative', unit='s (wall)')
    off_path_batch_s: float = spec(0.005, check='nonnegative', unit='s (wall)')
    cpu_scheduling: Literal['batch', 'normal'] = spec('batch')
    # An agent whose nodes stop answering (dead, or silent past lockstep_timeout_s): 'stop'
    # ends the run (exit 1), 'continue' takes it out of the simulation and of its neighbours'
    # consensus and flies on (/formation/lost says who, when and why).
    on_agent_loss: Literal['stop', 'continue'] = spec('stop')
    # 'lockstep': the simulator integrates a step once every command of it is in (reproducible:
    # the distributed run equals the in-process one); 'realtime': every node on the wall clock,
    # the simulator applying the newest command it has at each step (docs/distributed.md).
    timing: Literal['lockstep', 'realtime'] = spec('lockstep')
    # realtime: the SCHED_FIFO priority of the control loop's processes (the simulator, the
    # controllers; 1-99, where the host allows it), 0: the normal policy.
    realtime_priority: int = spec(10, check='nonnegative', unit='SCHED_FIFO priority')


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One complete run."""

    name: str = spec()
    timing: Timing = spec()
    vehicle: Vehicle = spec()
    agents: tuple[Agent, ...] = spec()
    graph: Graph = spec()
    controller: Controller = spec()
    detector: Detector = spec()
    faults: tuple[Fault, ...] = spec(())
    guard: Guard = spec(Guard())
    limits: Limits = spec(Limits())
    distributed: Distributed = spec(Distributed())
    seed: int = spec(0, check='nonnegative')
    sensors: Sensors = spec(Sensors())
    wind: Wind = spec(Wind())
    disturbances: tuple[Disturbance, ...] = spec(())
    model_mismatch: ModelMismatch = spec(ModelMismatch())
    rotors: Rotors = spec(Rotors())
    allocation: Allocation = spec(Allocation())
    rotor_loss: RotorLoss = spec(RotorLoss())
    rotor_faults: tuple[RotorFaultSpec, ...] = spec(())
    network: Network = spec(Network())

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return len(self.agents)

    @property
    def agent_names(self) -> tuple[str, ...]:
        """Agent names in index order."""
        return tuple(a.name for a in self.agents)

    @property
    def steps(self) -> int:
        """Number of control steps in the run."""
        return int(round(self.timing.duration_s / self.timing.control_period_s))

    def agent_index(self, name: str) -> int:
        """Index of the agent called ``name``."""
        return self.agent_names.index(name)


# ---------------------------------------------------------------------------------------------
# Generic conversion


def _number(raw: Any, path: str, unit: str = '') -> float:
    expected = 'a finite number' + (f' [{unit}]' if unit else '')
    if isinstance(raw, bool):
        raise ConfigError(path, raw, expected)
    if isinstance(raw, str):
        try:
            raw_f = float(raw)
        except ValueError:
            raise ConfigError(path, raw, expected) from None
    elif isinstance(raw, (int, float)):
        raw_f = float(raw)
    else:
        raise ConfigError(path, raw, expected)
    if not math.isfinite(raw_f):
        raise ConfigError(path, raw, expected)
    return raw_f


def _array(raw: Any, path: str, shape: tuple, unit: str = '') -> np.ndarray:
    shape_text = 'x'.join(str(s) for s in shape)
    expected = f'a {shape_text} array of finite numbers' + (f' [{unit}]' if unit else '')
    if len(shape) == 1:
        if not isinstance(raw, (list, tuple)) or (shape[0] != 'n' and len(raw) != shape[0]):
            raise ConfigError(path, raw, expected)
        return np.array([_number(v, f'{path}[{k}]', unit) for k, v in enumerate(raw)])
    if not isinstance(raw, (list, tuple)) or (shape[0] != 'n' and len(raw) != shape[0]):
        raise ConfigError(path, raw, expected)
    rows = [_array(r, f'{path}[{k}]', shape[1:], unit) for k, r in enumerate(raw)]
    if shape[1] == 'n' and rows and any(len(r) != len(rows) for r in rows):
        raise ConfigError(path, raw, f'a square matrix ({len(rows)} rows of {len(rows)})')
    return np.array(rows)


def _check(value: Any, raw: Any, path: str, check: str | None, unit: str) -> None:
    if check is None:
        return
    arr = np.asarray(value, dtype=float)
    suffix = f' [{unit}]' if unit else ''
    if check == 'positive' and not np.all(arr > 0):
        raise ConfigError(path, raw, 'positive value(s)' + suffix)
    if check == 'nonnegative' and not np.all(arr >= 0):
        raise ConfigError(path, raw, 'non-negative value(s)' + suffix)
    if check == 'unit_interval' and not np.all((arr > 0) & (arr <= 1)):
        raise ConfigError(path, raw, 'value(s) in (0, 1]' + suffix)
    if check == 'probability' and not np.all((arr >= 0) & (arr <= 1)):
        raise ConfigError(path, raw, 'value(s) in [0, 1]' + suffix)


def _to_tuple(arr: np.ndarray) -> tuple:
    if arr.ndim == 1:
        return tuple(float(v) for v in arr)
    return tuple(_to_tuple(r) for r in arr)


def _convert(tp: Any, raw: Any, path: str, meta: typing.Mapping) -> Any:
    unit = meta.get('unit', '')
    if meta.get('convert') is not None:
        return meta['convert'](raw, path)
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        # ``X | None``: absent or null is None, anything else must be an X.
        if raw is None:
            return None
        (tp,) = [a for a in typing.get_args(tp) if a is not type(None)]
        return _convert(tp, raw, path, meta)
    if is_dataclass(tp):
        return _build(tp, raw, path)
    if origin is tuple and typing.get_args(tp)[-1] is Ellipsis and is_dataclass(
            typing.get_args(tp)[0]):
        if not isinstance(raw, (list, tuple)):
            raise ConfigError(path, raw, 'a list')
        item = typing.get_args(tp)[0]
        return tuple(_build(item, r, f'{path}[{k}]') for k, r in enumerate(raw))
    if origin is Literal:
        choices = typing.get_args(tp)
        if raw not in choices:
            raise ConfigError(path, raw, 'one of ' + ', '.join(repr(c) for c in choices))
        return raw
    if tp is tuple:
        value = _to_tuple(_array(raw, path, meta['shape'], unit))
    elif tp is float:
        value = _number(raw, path, unit)
    elif tp is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(path, raw, 'an integer' + (f' [{unit}]' if unit else ''))
        value = raw
    elif tp is bool:
        if not isinstance(raw, bool):
            raise ConfigError(path, raw, 'true or false')
        value = raw
    elif tp is str:
        if not isinstance(raw, str) or not raw:
            raise ConfigError(path, raw, 'a non-empty string')
        value = raw
    else:  # pragma: no cover - schema error, not user error
        raise TypeError(f'unsupported schema type {tp!r} at {path}')
    _check(value, raw, path, meta.get('check'), unit)
    return value


def _build(cls: type, raw: Any, path: str) -> Any:
    if not isinstance(raw, dict):
        raise ConfigError(path or '<top level>', raw, 'a mapping of keys to values')
    hints = typing.get_type_hints(cls)
    known = [f.name for f in fields(cls)]
    for key in raw:
        if key not in known:
            raise UnknownKeyError(path, key, known)
    values = {}
    for f in fields(cls):
        where = f'{path}.{f.name}' if path else f.name
        if f.name not in raw:
            if f.default is MISSING and f.default_factory is MISSING:
                raise ConfigError(where, _NOTHING, 'a value (this key is required)')
            continue
        values[f.name] = _convert(hints[f.name], raw[f.name], where, f.metadata)
    return cls(**values)


# ---------------------------------------------------------------------------------------------
# Cross-field checks


def _validate(s: Scenario) -> None:
    check_name('controller.type', s.controller.type, BUILTIN_CONTROLLERS, CONTROLLER_GROUP)
    check_name('detector.type', s.detector.type, BUILTIN_DETECTORS, DETECTOR_GROUP)
    t = s.timing
    if t.plant_step_s > t.control_period_s:
        raise ConfigError('timing.plant_step_s', t.plant_step_s,
                          f'at most the control period ({t.control_period_s} s)')
    if t.plant_step_s > 1e-3 + 1e-15:
        raise ConfigError('timing.plant_step_s', t.plant_step_s, 'at most 0.001 s (RK4 accuracy)')
    ratio = t.control_period_s / t.plant_step_s
    if abs(ratio - round(ratio)) > 1e-9:
        raise ConfigError('timing.plant_step_s', t.plant_step_s,
                          'a whole fraction of timing.control_period_s')
    if t.duration_s < t.control_period_s:
        raise ConfigError('timing.duration_s', t.duration_s,
                          'at least one control period')
    dist = s.distributed
    if not 0 <= dist.realtime_priority <= 99:
        raise ConfigError('distributed.realtime_priority', dist.realtime_priority,
                          'a SCHED_FIFO priority 1-99, or 0 for the normal policy')
    for key in ('telemetry_period_s', 'clock_period_s', 'markers_period_s'):
        value = getattr(dist, key)
        if value < t.control_period_s - 1e-12:
            raise ConfigError(f'distributed.{key}', value, 'at least timing.control_period_s')
    if dist.detector_max_lag_steps > 1000:
        raise ConfigError('distributed.detector_max_lag_steps', dist.detector_max_lag_steps,
                          'at most 1000 (the control topics keep 2000 samples)')
    if dist.telemetry_period_s / t.control_period_s >= dist.detector_max_lag_steps:
        raise ConfigError('distributed.telemetry_period_s', dist.telemetry_period_s,
                          'fewer control steps than distributed.detector_max_lag_steps')
    names = s.agent_names
    if not names:
        raise ConfigError('agents', [], 'at least one agent')
    for k, name in enumerate(names):
        if not AGENT_NAME.match(name):
            raise ConfigError(f'agents[{k}].name', name,
                              'a ROS name: lower case letter, then letters, digits or _')
        if name in names[:k]:
            raise ConfigError(f'agents[{k}].name', name, 'a name no other agent has')
    for k, agent in enumerate(s.agents):
        tilt = np.abs(np.asarray(agent.initial.euler_rad[:2]))
        if np.any(tilt >= s.guard.max_tilt_rad):
            raise ConfigError(f'agents[{k}].initial.euler_rad', agent.initial.euler_rad,
                              f'roll and pitch below guard.max_tilt_rad ({s.guard.max_tilt_rad})')
    adj = np.asarray(s.graph.adjacency)
    n = len(names)
    if adj.shape != (n, n):
        raise ConfigError('graph.adjacency', s.graph.adjacency,
                          f'a {n}x{n} matrix (one row and column per agent)')
    if not np.allclose(adj, adj.T, rtol=0.0, atol=0.0):
        raise ConfigError('graph.adjacency', s.graph.adjacency,
                          'a symmetric matrix (the graph is undirected)')
    if np.any(np.diag(adj) != 0):
        raise ConfigError('graph.adjacency', s.graph.adjacency, 'zeros on the diagonal')
    if not is_connected(adj):
        raise ConfigError('graph.adjacency', s.graph.adjacency, 'a connected graph')
    for k, fault in enumerate(s.faults):
        if fault.agent not in names:
            raise ConfigError(f'faults[{k}].agent', fault.agent,
                              'the name of an agent: one of ' + ', '.join(names))
    _validate_conditions(s)
    _validate_network(s)


def _check_graph(path: str, raw, adj: np.ndarray, n: int) -> None:
    if adj.shape != (n, n):
        raise ConfigError(path, raw, f'a {n}x{n} matrix (one row and column per agent)')
    if not np.allclose(adj, adj.T, rtol=0.0, atol=0.0):
        raise ConfigError(path, raw, 'a symmetric matrix (the graph is undirected)')
    if np.any(np.diag(adj) != 0):
        raise ConfigError(path, raw, 'zeros on the diagonal')
    if not is_connected(adj):
        raise ConfigError(path, raw, 'a connected graph (the consensus needs every agent '
                          'reachable)')


def _validate_network(s: Scenario) -> None:
    """Cross-field checks of the network model (docs/design.md 3.4)."""
    net, names, n = s.network, s.agent_names, s.n_agents
    union = np.asarray(s.graph.adjacency) > 0
    last = 0.0
    for k, g in enumerate(net.graphs):
        path = f'network.graphs[{k}]'
        if g.time_s <= last:
            raise ConfigError(f'{path}.time_s', g.time_s, f'after the previous switch ({last} s)'
                              if k else 'a time after 0 s')
        last = g.time_s
        adj = np.asarray(g.adjacency)
        _check_graph(f'{path}.adjacency', g.adjacency, adj, n)
        union |= adj > 0
    for k, e in enumerate(net.edges):
        path = f'network.edges[{k}]'
        _agent_name(names, f'{path}.sender', e.sender)
        _agent_name(names, f'{path}.receiver', e.receiver)
        if not union[s.agent_index(e.receiver), s.agent_index(e.sender)]:
            raise ConfigError(f'{path}', f'{e.sender} -> {e.receiver}',
                              'an edge of graph.adjacency or of a network.graphs entry')
        for key in ('delay_steps', 'jitter_steps'):
            value = getattr(e, key)
            if value is not None and value < 0:
                raise ConfigError(f'{path}.{key}', value, 'a whole number of steps >= 0')
    for k, c in enumerate(net.cuts):
        path = f'network.cuts[{k}]'
        if len(c.agents) != 2:
            raise ConfigError(f'{path}.agents', list(c.agents), 'two agent names [a, b]')
        for a in c.agents:
            _agent_name(names, f'{path}.agents', a)
        i, j = (s.agent_index(a) for a in c.agents)
        if i == j or not union[i, j]:
            raise ConfigError(f'{path}.agents', list(c.agents),
                              'the two ends of an edge of the graph (graph.adjacency or a '
                              'network.graphs entry)')
        if c.end_s <= c.start_s:
            raise ConfigError(f'{path}.end_s', c.end_s, f'after start_s ({c.start_s} s)')
    if not net.enabled and (net.edges or net.cuts or net.graphs or net.loss.model != 'none'
                            or net.jitter_steps or net.missing_data != 'zero'):
        raise ConfigError('network.enabled', net.enabled, 'true (the network section sets a '
                          'model that is off)')


def _agent_name(names: tuple[str, ...], path: str, name: str) -> None:
    if name not in names:
        raise ConfigError(path, name, 'the name of an agent: one of ' + ', '.join(names))


def _validate_conditions(s: Scenario) -> None:
    """Cross-field checks of the models beyond the paper (sensors, wind, rotors)."""
    names = s.agent_names
    overrides = [('sensors', s.sensors)] + [(f'sensors.agents[{k}]', o)
                                            for k, o in enumerate(s.sensors.agents)]
    for path, holder in overrides:
        for group in SENSOR_GROUPS:
            channel = getattr(holder, group)
            if channel is None:
                continue
            both = [a for a in range(3)
                    if channel.white_std[a] != 0.0 and channel.noise_density[a] != 0.0]
            if both:
                raise ConfigError(f'{path}.{group}.noise_density', channel.noise_density,
                                  'zero where white_std is given (one or the other per axis)')
            sigma = [d / math.sqrt(s.timing.control_period_s) for d in channel.noise_density]
            if not all(math.isfinite(v) for v in sigma):
                raise ConfigError(f'{path}.{group}.noise_density', channel.noise_density,
                                  'a density whose per-sample deviation N / sqrt(h) is finite')
    seen: list[str] = []
    for k, override in enumerate(s.sensors.agents):
        _agent_name(names, f'sensors.agents[{k}].agent', override.agent)
        if override.agent in seen:
            raise ConfigError(f'sensors.agents[{k}].agent', override.agent,
                              'an agent without another entry in sensors.agents')
        seen.append(override.agent)
    wind = s.wind
    moving_air = any(v != 0.0 for v in wind.mean_w_m_s) or wind.turbulence.enabled
    if moving_air and not wind.enabled:
        raise ConfigError('wind.drag_n_s_m', wind.drag_n_s_m,
                          'a non-zero drag coefficient (wind acts on the vehicle through drag)')
    turb = wind.turbulence
    derived = turb.sigma_m_s is None or turb.scale_length_m is None
    if turb.enabled and derived and turb.altitude_m > LOW_ALTITUDE_MAX_M:
        raise ConfigError('wind.turbulence.altitude_m', turb.altitude_m,
                          f'at most {LOW_ALTITUDE_MAX_M} m (1000 ft: the MIL-F-8785C '
                          'low-altitude form), or sigma_m_s and scale_length_m given')
    if (turb.enabled and turb.sigma_m_s is None and turb.wind_speed_6m_m_s is None
            and not any(v != 0.0 for v in wind.mean_w_m_s)):
        raise ConfigError('wind.turbulence.wind_speed_6m_m_s', _NOTHING,
                          'a wind speed at 6 m (or sigma_m_s, or a mean wind): turbulence of '
                          'calm air has no intensity')
    for k, dist in enumerate(s.disturbances):
        if dist.agent is not None:
            _agent_name(names, f'disturbances[{k}].agent', dist.agent)
        if dist.end_s is not None and dist.end_s <= dist.start_s:
            raise ConfigError(f'disturbances[{k}].end_s', dist.end_s,
                              f'after start_s ({dist.start_s} s)')
    rotors = s.rotors
    for k, agent in enumerate(s.agents):
        # Each agent's rotors must hover its own vehicle (its own values, else the scenario's).
        own = agent.vehicle
        mass = s.vehicle.mass_kg if own is None or own.mass_kg is None else own.mass_kg
        hover_n = mass * s.vehicle.gravity_m_s2 / 4.0
        if own is not None and own.max_thrust_n is not None:
            key, limit = f'agents[{k}].vehicle.max_thrust_n', own.max_thrust_n
        else:
            key, limit = 'rotors.max_thrust_n', rotors.max_thrust_n
        if limit is not None and limit <= hover_n:
            whose = f' of {agent.name}' if own is not None else ''
            raise ConfigError(key, limit, f'above the hover thrust per rotor{whose} '
                              f'(m g / 4 = {hover_n:.4g} N)')
    needs_rotors = [('allocation.enabled', s.allocation.enabled, True),
                    ('detector.wrench', s.detector.wrench, 'achieved'),
                    ('controller.anti_windup', s.controller.anti_windup, True),
                    ('controller.type', s.controller.type, 'nussbaum_sat')]
    for key, value, needing in needs_rotors:
        if value == needing and not rotors.enabled:
            raise ConfigError('rotors.enabled', rotors.enabled,
                              f'true: {key} {value} needs the rotor model')
    if s.allocation.use_diagnosis and not (s.allocation.enabled and s.detector.diagnosis.enabled):
        raise ConfigError('allocation.use_diagnosis', True,
                          'false unless allocation.enabled and detector.diagnosis.enabled are '
                          'true: it allocates with the diagnosed rotor effectiveness')
    loss = s.rotor_loss
    if loss.enabled:
        if not s.allocation.use_diagnosis:
            raise ConfigError('rotor_loss.enabled', True,
                              'false unless allocation.use_diagnosis is true: the diagnosis '
                              'says which rotor failed')
        if not s.vehicle.rotational_drag_nm_s_rad[2] > 0.0:
            raise ConfigError('vehicle.rotational_drag_nm_s_rad',
                              s.vehicle.rotational_drag_nm_s_rad,
                              'a yaw damping (third entry) > 0 with rotor_loss.enabled: without '
                              'it a vehicle spinning on three rotors has no equilibrium')
        if not loss.rho > 0.0:
            raise ConfigError('rotor_loss.rho', loss.rho, 'in (0, 1]: the opposite rotor must '
                              'keep some thrust to steer both ways')
        if not loss.max_tilt_rad < 1.0:
            raise ConfigError('rotor_loss.max_tilt_rad', loss.max_tilt_rad,
                              'below 1 rad (the primary axis near the vertical)')
    if (loss.action == 'leave') != (loss.leave_to_w_m is not None):
        raise ConfigError('rotor_loss.leave_to_w_m', loss.leave_to_w_m,
                          'a point [x, y, z] in m (world) with rotor_loss.action leave, and '
                          'none otherwise')
    if s.detector.diagnosis.enabled and s.detector.type != 'observer':
        raise ConfigError('detector.diagnosis.enabled', True,
                          "false with a detector.type other than 'observer': the diagnosis "
                          "reads the built-in observer's residual")
    compensation_s = s.allocation.motor_lag_compensation_s
    if compensation_s > 0.0:
        if not s.allocation.enabled:
            raise ConfigError('allocation.enabled', s.allocation.enabled,
                              'true: allocation.motor_lag_compensation_s '
                              f'{compensation_s} compensates the allocated rotor thrusts')
        if not rotors.enabled:
            raise ConfigError('rotors.enabled', rotors.enabled,
                              'true: allocation.motor_lag_compensation_s needs the rotor model')
        lags = [('rotors.motor_time_constant_s', rotors.motor_time_constant_s)] + [
            (f'agents[{k}].vehicle.motor_time_constant_s', a.vehicle.motor_time_constant_s)
            for k, a in enumerate(s.agents)
            if a.vehicle is not None and a.vehicle.motor_time_constant_s is not None]
        for key, tau in lags:
            if not compensation_s < tau:
                raise ConfigError('allocation.motor_lag_compensation_s', compensation_s,
                                  f'below {key} ({tau} s): it speeds the motors up; '
                                  '0 turns it off')
        if not compensation_s >= s.timing.control_period_s:
            raise ConfigError('allocation.motor_lag_compensation_s', compensation_s,
                              'at least the control period '
                              f'({s.timing.control_period_s} s), or 0 (off)')
    for k, fault in enumerate(s.rotor_faults):
        path = f'rotor_faults[{k}]'
        if not rotors.enabled:
            raise ConfigError('rotors.enabled', rotors.enabled, f'true: {path} needs the '
                              'rotor model')
        _agent_name(names, f'{path}.agent', fault.agent)
        if not 1 <= fault.rotor <= 4:
            raise ConfigError(f'{path}.rotor', fault.rotor, 'a rotor number 1..4 (PX4 order)')
        if fault.kind == 'loss':
            if fault.factor is None:
                raise ConfigError(f'{path}.factor', _NOTHING, 'an effectiveness factor in '
                                  "[0, 1] (kind 'loss')")
        elif fault.factor is not None:
            raise ConfigError(f'{path}.factor', fault.factor, "nothing (only for kind 'loss')")
        if fault.kind == 'stuck' and fault.thrust_n is None:
            raise ConfigError(f'{path}.thrust_n', _NOTHING,
                              "the thrust [N] the rotor is stuck at (kind 'stuck')")
        if fault.kind != 'stuck' and fault.thrust_n is not None:
            raise ConfigError(f'{path}.thrust_n', fault.thrust_n,
                              "nothing (only for kind 'stuck')")
        if fault.profile == 'ramp' and (fault.end_s is None or fault.end_s <= fault.time_s):
            raise ConfigError(f'{path}.end_s', fault.end_s if fault.end_s is not None
                              else _NOTHING, f'the end of the ramp, after time_s '
                              f'({fault.time_s} s)')
        if fault.profile == 'intermittent':
            for key in ('on_s', 'off_s'):
                if getattr(fault, key) is None:
                    raise ConfigError(f'{path}.{key}', _NOTHING,
                                      'a positive duration [s] (profile intermittent)')
            if fault.end_s is not None and fault.end_s <= fault.time_s:
                raise ConfigError(f'{path}.end_s', fault.end_s,
                                  f'after time_s ({fault.time_s} s)')
        if fault.profile != 'intermittent':
            for key in ('on_s', 'off_s'):
                if getattr(fault, key) is not None:
                    raise ConfigError(f'{path}.{key}', getattr(fault, key),
                                      "nothing (only for profile 'intermittent')")
        if fault.profile == 'step' and fault.end_s is not None:
            raise ConfigError(f'{path}.end_s', fault.end_s, "nothing (a step fault stays; "
                              "use profile 'ramp' or 'intermittent')")


# ---------------------------------------------------------------------------------------------
# Loading


def read_yaml(path: str) -> dict:
    """Read a YAML mapping; unreadable or malformed files raise ConfigError."""
    try:
        with open(path, encoding='utf-8') as stream:
            raw = yaml_text.safe_load(stream)
    except OSError as exc:
        raise ConfigError('--config', path, f'a readable file ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        raise ConfigError('--config', path, f'valid YAML{where}') from None
    except UnicodeDecodeError:
        raise ConfigError('--config', path, 'a UTF-8 text file') from None
    if not isinstance(raw, dict):
        raise ConfigError('--config', path, 'a YAML mapping at the top level')
    return raw


def _schema_type_at(tokens: Sequence[str]) -> Any:
    """Schema type reached by following ``tokens`` from the Scenario, or None."""
    tp: Any = Scenario
    for tok in tokens:
        if typing.get_origin(tp) in (typing.Union, types.UnionType):
            tp = next(a for a in typing.get_args(tp) if a is not type(None))   # X | None: X
        if tp is dict or tp is Any:
            tp = Any                   # a free mapping (a plugin's params): any key
        elif is_dataclass(tp):
            hints = typing.get_type_hints(tp)
            if tok not in hints:
                return None
            tp = hints[tok]
        elif typing.get_origin(tp) is tuple and is_dataclass(typing.get_args(tp)[0]):
            tp = typing.get_args(tp)[0]
        else:
            return None
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
    return tp


def apply_override(raw: dict, assignment: str) -> None:
    """Apply one ``dotted.key=value`` to a raw scenario mapping, in place.

    List items are addressed by index (``agents.0``) or, for agents, by name
    (``agents.quav2.initial.position_w_m``). The value is parsed as YAML. A key that is neither
    in the mapping nor in the schema raises ConfigError.
    """
    if '=' not in assignment:
        raise ConfigError('--set', assignment, 'dotted.key=value')
    key, text = assignment.split('=', 1)
    key = key.strip()
    tokens = key.split('.')
    if not key or any(not t for t in tokens):
        raise ConfigError('--set', assignment, 'dotted.key=value with a non-empty key')
    try:
        value = yaml_text.safe_load(text)
    except yaml.YAMLError:
        raise ConfigError(f'--set {key}', text, 'a YAML value') from None
    node: Any = raw
    walked: list[str] = []
    for depth, tok in enumerate(tokens):
        last = depth == len(tokens) - 1
        if isinstance(node, list):
            index = None
            if tok.isdigit() and int(tok) < len(node):
                index = int(tok)
            else:
                matches = [k for k, item in enumerate(node)
                           if isinstance(item, dict) and item.get('name') == tok]
                index = matches[0] if matches else None
            if index is None:
                named = sorted({item['name'] for item in node
                                if isinstance(item, dict) and 'name' in item})
                where = ".".join(walked) or "<top level>"
                raise ConfigError(f'--set {key}', tok,
                                  f'an index below {len(node)} in {where}'
                                  + (f' or a name of its items ({", ".join(named)})' if named
                                     else ' (its items have no name: address them by index)'))
            walked.append(tok)
            if last:
                node[index] = value
            else:
                node = node[index]
            continue
        if not isinstance(node, dict):
            raise ConfigError(f'--set {key}', tok, f'{".".join(walked)} to be a mapping')
        if tok not in node:
            if _schema_type_at(walked + [tok]) is None:
                parent = _schema_type_at(walked)
                known = ([f.name for f in fields(parent)] if is_dataclass(parent)
                         else sorted(str(k) for k in node))
                raise UnknownKeyError(f'--set {".".join(walked)}' if walked else '--set ', tok,
                                      known)
            node[tok] = {}
        if last:
            node[tok] = value
        else:
            node = node[tok]
        walked.append(tok)


def model_vehicle(scenario: Scenario) -> Vehicle:
    """The vehicle the controllers and the observer believe in: the plant's mass and inertia
    times ``model_mismatch``'s factors (the scenario's own Vehicle when they are 1)."""
    mismatch = scenario.model_mismatch
    if not mismatch.enabled:
        return scenario.vehicle
    veh = scenario.vehicle
    return dataclasses.replace(
        veh, mass_kg=veh.mass_kg * mismatch.mass_factor,
        inertia_kg_m2=tuple(j * f for j, f in zip(veh.inertia_kg_m2, mismatch.inertia_factor)))


def resolve_delay(scenario: Scenario, distributed: bool) -> Scenario:
    """The scenario with ``timing.neighbour_delay_steps: auto`` made a number: 0 in-process
    (the paper's ideal exchange), 1 distributed (a network delivers a neighbour's errors one
    step late)."""
    if scenario.timing.neighbour_delay_steps != 'auto':
        return scenario
    timing = dataclasses.replace(scenario.timing, neighbour_delay_steps=1 if distributed else 0)
    return dataclasses.replace(scenario, timing=timing)


VEHICLES_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__))))), 'config', 'vehicles')
# What a vehicle preset may give: these sections, filled into the scenario where it is silent.
PRESET_SECTIONS = ('vehicle', 'rotors', 'wind', 'sensors', 'controller')


def vehicle_preset_path(name: str, key: str = 'vehicle.preset') -> str:
    """The file of the vehicle preset ``name``: config/vehicles/<name>.yaml, or ``name``
    itself when it is a path to a YAML file (ConfigError ``key`` when neither exists)."""
    if not isinstance(name, str) or not name:
        raise ConfigError(key, name, 'the name of a vehicle preset')
    if name.endswith(('.yaml', '.yml')) or os.sep in name:
        path = name
    else:
        path = os.path.join(VEHICLES_DIR, f'{name}.yaml')
    if not os.path.isfile(path):
        known = sorted(f[:-5] for f in os.listdir(VEHICLES_DIR) if f.endswith('.yaml'))
        raise ConfigError(key, name,
                          'a preset of config/vehicles (' + ', '.join(known) + ') or a YAML path')
    return path


def _fill(preset: Any, given: Any) -> Any:
    """``given`` with what it does not say taken from ``preset`` (mappings merged by key;
    anything else: ``given`` wins)."""
    if isinstance(preset, dict) and isinstance(given, dict):
        out = {k: copy.deepcopy(v) for k, v in preset.items()}
        for k, v in given.items():
            out[k] = _fill(preset.get(k), v) if k in preset else v
        return out
    return given


# What an agent's own preset gives it (agents[k].vehicle.preset): AgentVehicle's key, from
# the preset's section and key.
AGENT_PRESET_KEYS = (('mass_kg', 'vehicle', 'mass_kg'),
                     ('inertia_kg_m2', 'vehicle', 'inertia_kg_m2'),
                     ('drag_n_s_m', 'wind', 'drag_n_s_m'),
                     ('layout', 'rotors', 'layout'),
                     ('arm_length_m', 'rotors', 'arm_length_m'),
                     ('drag_torque_m', 'rotors', 'drag_torque_m'),
                     ('max_thrust_n', 'rotors', 'max_thrust_n'),
                     ('motor_time_constant_s', 'rotors', 'motor_time_constant_s'),
                     ('gains', 'controller', 'gains'))


def _read_preset(name: Any, key: str) -> dict:
    """The mapping of the vehicle preset ``name`` (ConfigError / UnknownKeyError naming
    ``key`` for a missing preset or a section a preset may not have)."""
    preset = read_yaml(vehicle_preset_path(name, key))
    if not isinstance(preset, dict):
        raise ConfigError(key, name, 'a preset file holding a mapping of sections')
    unknown = sorted(set(preset) - set(PRESET_SECTIONS) - {'name'})
    if unknown:
        raise UnknownKeyError(f'{key} {name} ', unknown[0], list(PRESET_SECTIONS) + ['name'])
    return preset


def resolve_vehicle_preset(raw: dict) -> dict:
    """``raw`` with its vehicle preset's sections filled in where it is silent, and each agent's
    own vehicle (``agents[k].vehicle``) with its preset's values (AGENT_PRESET_KEYS) where it is
    silent (a copy; ``raw`` itself when it names no preset). Idempotent: a resolved mapping
    resolves to itself."""
    out = raw
    vehicle = raw.get('vehicle')
    if isinstance(vehicle, dict) and vehicle.get('preset') is not None:
        preset = _read_preset(vehicle['preset'], 'vehicle.preset')
        out = dict(raw)
        for section in PRESET_SECTIONS:
            if section in preset:
                out[section] = (_fill(preset[section], raw[section]) if section in raw
                                else copy.deepcopy(preset[section]))
    agents = raw.get('agents')
    if not isinstance(agents, list):
        return out
    resolved = list(agents)
    for k, agent in enumerate(agents):
        own = agent.get('vehicle') if isinstance(agent, dict) else None
        if not isinstance(own, dict) or own.get('preset') is None:
            continue
        preset = _read_preset(own['preset'], f'agents[{k}].vehicle.preset')
        filled = dict(own)
        for mine, section, key in AGENT_PRESET_KEYS:
            given = preset.get(section)
            if mine not in filled and isinstance(given, dict) and key in given:
                filled[mine] = copy.deepcopy(given[key])
        resolved[k] = dict(agent, vehicle=filled)
    if resolved != agents:
        out = dict(out, agents=resolved)
    return out


def scenario_from_dict(raw: dict) -> Scenario:
    """Build and validate a Scenario from a mapping (its vehicle preset resolved first)."""
    raw = resolve_vehicle_preset(raw)
    scenario = _build(Scenario, raw, '')
    _validate(scenario)
    return scenario


def load_scenario(path: str, overrides: Sequence[str] = ()) -> Scenario:
    """Read ``path``, apply ``overrides`` (``dotted.key=value``), build and validate."""
    raw = read_yaml(path)
    for assignment in overrides:
        apply_override(raw, assignment)
    return scenario_from_dict(raw)


def scenario_to_dict(scenario: Any) -> Any:
    """The plain-data (YAML-ready) form of a Scenario or any of its parts."""
    if is_dataclass(scenario):
        return {f.name: scenario_to_dict(getattr(scenario, f.name)) for f in fields(scenario)}
    if isinstance(scenario, tuple):
        return [scenario_to_dict(v) for v in scenario]
    return scenario
