"""Gains that fit a vehicle: pole placement against what its rotors can give at hover.

Each loop of the backstepping laws (eqs 24, 27, 37, 40) has, at the Nussbaum controller's nominal
point Y = 1, the closed loop ``s^2 + (Ka + Kb) s + (Ka Kb + 1)`` per axis (the PID baseline
is given the same poles, quav_controller.pid_controller). Critically damped at the natural
frequency ``wn`` (> 1 rad/s) that is ``Ka = wn - 1``, ``Kb = wn + 1`` (the paper's attitude gains
10 and 15 are ``wn = 12.3``, damping 1.02).

The frequency of a loop is the largest at which an error of the design size ``e`` asks no more
than ``fraction`` of the vehicle's authority: ``wn^2 e <= fraction * a_max``, with

- attitude, per axis: ``a_max = M_max / J``, ``M_max`` the smallest torque of either sign the
  rotors give about that axis at hover with the other torques 0 (quav_core.attainable: the
  roll/pitch authority, and the yaw torque, the smallest by far);
- position: ``a_max`` the smallest of the vertical acceleration margin ``(T_max - m g) / m``
  (``T_max`` the largest level thrust) and, horizontally, ``g tan(tilt)`` at the tilt a design
  attitude error allows;

and two caps: the attitude loop no faster than ``1 / (2 tau_m)`` (the motor lag), the position
loop at least ``separation`` times slower than roll and pitch (time-scale
separation of the cascade). The auxiliary systems of ``nussbaum_sat`` decay at the loop's
frequency.

The Nussbaum adaptation makes a loop of its own: around hover, with ``u = g`` and the slope
``Y'`` of ``Y(xi) = xi^2 cos(xi)`` at the start ``xi0`` (-23 at -4.7566), ``xi`` and the
vertical velocity error oscillate at ``w_N = g sqrt(gamma |Y'(xi0)|)`` (47 rad/s for the paper's
gamma = 1: docs/choices.md). The adaptation gains are the largest (at most the paper's 1) that keep
``w_N`` within the motor's bandwidth ``1 / tau_m``: 1 for the 1.4 kg vehicle's 20 ms lag, 0.085
for the Crazyflie's 72 ms.

The poles are placed without the motor lag, so the design reports what the lag leaves of the
attitude loop: ``attitude_phase_margin`` of the loop ``C(s) P(s)``, with the law at Y = 1,
``C(s) = K22 s + (K21 K22 + 1 + K_ir) + K_ir K21 / s`` (K_ir the integral action on e4) and
``P(s) = 1 / (s^2 (tau s + 1))``. A margin far below 30 deg (the Crazyflie's preset: 23 deg, 7 deg
with K_ir = 20) is a loop that rings; allocation.motor_lag_compensation_s is what buys phase
back (docs/vehicles.md).
"""

from dataclasses import dataclass
import math

import numpy as np

from quav_core.attainable import hover_authority_nm, max_hover_torque_nm, max_level_thrust_n
from quav_core.rotor_geometry import allocation_matrix

# A loop's natural frequency must exceed this [rad/s] for Ka = wn - 1 > 0.
MIN_NATURAL_FREQ_RAD_S = 1.2


@dataclass(frozen=True)
class GainDesign:
    """The gains and what they came from (per axis x, y, z or roll, pitch, yaw)."""

    k11: tuple
    k12: tuple
    k21: tuple
    k22: tuple
    position_gain: tuple          # nussbaum_sat auxiliary decay rates [1/s]
    attitude_gain: tuple
    gamma: float                  # Nussbaum adaptation gains gamma_xi = gamma_zeta
    position_natural_freq_rad_s: float
    attitude_natural_freq_rad_s: tuple
    torque_authority_nm: tuple    # at hover, per axis
    accel_margin_m_s2: float
    attitude_phase_margin_deg: tuple   # with the motor lag, no integral (module docstring)

    def controller_section(self) -> dict:
        """The ``controller`` mapping of a scenario or a vehicle preset."""
        return {'gains': {'k11': list(self.k11), 'k12': list(self.k12), 'k21': list(self.k21),
                          'k22': list(self.k22)},
                'auxiliary': {'position_gain': list(self.position_gain),
                              'attitude_gain': list(self.attitude_gain)},
                'nussbaum': {'gamma_xi': self.gamma, 'gamma_zeta': self.gamma}}


def _pair(wn: float) -> tuple[float, float]:
    return round(wn - 1.0, 3), round(wn + 1.0, 3)


def design_gains(scenario, fraction: float = 0.5, attitude_error_rad: float = 0.1,
                 position_error_m: float = 0.5, separation: float = 5.0) -> GainDesign:
    """Gains for the vehicle and rotors of ``scenario`` (module docstring). ValueError when
    the rotors have no thrust limit (then nothing bounds the gains) or cannot hover."""
    rotors, veh = scenario.rotors, scenario.vehicle
    if rotors.max_thrust_n is None:
        raise ValueError('rotors.max_thrust_n: a thrust limit is needed to fit gains to it')
    if not (0.0 < fraction <= 1.0):
        raise ValueError(f'fraction must be in (0, 1], got {fraction!r}')
    b = allocation_matrix(rotors.layout, rotors.arm_length_m, rotors.drag_torque_m)
    weight = veh.mass_kg * veh.gravity_m_s2
    roll_pitch = hover_authority_nm(b, rotors.max_thrust_n, weight)
    yaw = min(max_hover_torque_nm(b, rotors.max_thrust_n, weight, 2, sign=s) or 0.0
              for s in (1.0, -1.0))
    if roll_pitch is None or yaw <= 0.0:
        raise ValueError('the rotors cannot hover this vehicle with torque to spare')
    authority = (roll_pitch, roll_pitch, yaw)
    lag_cap = (1.0 / (2.0 * rotors.motor_time_constant_s)
               if rotors.motor_time_constant_s > 0.0 else math.inf)
    att_wn = []
    for m_max, j in zip(authority, veh.inertia_kg_m2):
        wn = min(math.sqrt(fraction * m_max / j / attitude_error_rad), lag_cap)
        att_wn.append(max(wn, MIN_NATURAL_FREQ_RAD_S))
    level = max_level_thrust_n(b, rotors.max_thrust_n)
    vertical = (level - weight) / veh.mass_kg
    tilt = min(attitude_error_rad * 5.0, math.radians(30.0))
    accel = min(vertical, veh.gravity_m_s2 * math.tan(tilt))
    pos_wn = min(math.sqrt(fraction * accel / position_error_m), min(att_wn[:2]) / separation)
    pos_wn = max(pos_wn, MIN_NATURAL_FREQ_RAD_S)
    k11, k12 = _pair(pos_wn)
    xi0 = float(scenario.controller.nussbaum.xi0[2])
    slope = abs(2.0 * xi0 * math.cos(xi0) - xi0 * xi0 * math.sin(xi0))
    nussbaum_wn = veh.gravity_m_s2 * math.sqrt(slope)       # at gamma = 1
    gamma = (1.0 if rotors.motor_time_constant_s <= 0.0 else
             min(1.0, (1.0 / rotors.motor_time_constant_s / nussbaum_wn) ** 2))
    pairs = [_pair(wn) for wn in att_wn]
    return GainDesign(
        k11=(k11,) * 3, k12=(k12,) * 3,
        k21=tuple(p[0] for p in pairs), k22=tuple(p[1] for p in pairs),
        position_gain=(round(pos_wn, 3),) * 3,
        attitude_gain=tuple(round(wn, 3) for wn in att_wn), gamma=round(gamma, 3),
        position_natural_freq_rad_s=pos_wn, attitude_natural_freq_rad_s=tuple(att_wn),
        torque_authority_nm=tuple(authority), accel_margin_m_s2=accel,
        attitude_phase_margin_deg=tuple(
            attitude_phase_margin(p[0], p[1], 0.0, rotors.motor_time_constant_s)[0]
            for p in pairs))


def attitude_phase_margin(k21: float, k22: float, k_ir: float, tau_s: float
                          ) -> tuple[float, float]:
    """(phase margin [deg], crossover [rad/s]) of one attitude axis (module docstring): the
    loop ``C(s) / (s^2 (tau s + 1))`` at its last unit-gain crossing, found on a dense
    logarithmic grid and refined by bisection."""
    def loop(w):
        s = 1j * w
        c = k22 * s + (k21 * k22 + 1.0 + k_ir) + (k_ir * k21 / s if k_ir else 0.0)
        return c / (s * s * (tau_s * s + 1.0))
    grid = np.logspace(-3, 4, 7001)
    above = np.abs(loop(grid)) > 1.0
    last = np.nonzero(above[:-1] & ~above[1:])[0]
    if last.size == 0:
        raise ValueError('the loop has no unit-gain crossover')
    lo, hi = grid[last[-1]], grid[last[-1] + 1]
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if abs(loop(mid)) > 1.0 else (lo, mid)
    w = math.sqrt(lo * hi)
    return math.degrees(np.angle(-loop(w))), w


def nominal_poles(ka, kb) -> np.ndarray:
    """Roots of ``s^2 + (Ka + Kb) s + (Ka Kb + 1)`` for one axis."""
    return np.roots([1.0, ka + kb, ka * kb + 1.0])
