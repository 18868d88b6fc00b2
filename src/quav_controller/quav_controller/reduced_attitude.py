r"""Flight on three rotors: the cascaded relaxed-hover controller of Mueller and D'Andrea
(ICRA 2014; IJRR 2016) for one agent whose rotor ``failed`` gives no thrust.

The vehicle gives up yaw and spins about its primary axis ``n`` (quav_core.relaxed_hover):

* **Position** (outer loop): ``a = -w^2 (x - x_ref) - 2 z w (v - v_ref) - k_i \int (x - x_ref)
  - d + g e_z`` (world), ``d`` the disturbance (the mean wind) estimated before the switch
  (quav_controller.disturbance_estimate; the integral starts at zero and takes the rest),
  its horizontal part limited to ``tan(max_tilt_rad)`` of its vertical one;
  ``x_ref`` the hold point (``action: hold``) or a point moving from it at
  ``transit_speed_m_s`` in a straight line to the goal (``land``: straight down to
  ``land_altitude_m``; ``leave``: to ``leave_to_w_m``), then held there; the primary
  axis is wanted along ``a`` and the collective thrust is ``m |a| / n_z``, ``n_z`` the rotor
  axis's share of the wanted axis (the ICRA 2014 paper's cascaded design). The loop's natural
  frequency ``w`` can be scheduled on the spin, from ``position_freq_at_rest_rad_s`` at no
  spin (by default the same) to ``position_freq_rad_s`` at the relaxed hover's rate
  ``r_hover``, linear in ``min(1, |r| / r_hover)``: the inner loop steers the primary axis through the gyroscopic
  coupling, which grows with ``r``, so the outer loop stays slower than it while the spin
  builds (the time-scale separation of a cascade) and is fast once it has: right after a
  failure the vehicle tips towards the failed rotor before it spins, and the drift this
  gives is taken back in the ~2 s that follow only by a fast loop with a large tilt.
* **Reduced attitude** (inner loop): the wanted axis in the body frame ``n = R^T a / |a|`` and the
  body rates ``(p, q)`` are held at the equilibrium ``(p, q, n_x, n_y)`` of the current spin
  rate by an LQR on the linearised reduced attitude (as in the ICRA 2014 paper), its gains scheduled
  on the measured yaw rate ``r``: right after a failure the vehicle does not spin yet, and the
  equilibrium's roll/pitch torque (the opposite rotor's ``rho f``) must grow with the
  gyroscopic torque that balances it. Along the schedule ``rho(r) = rho min(1, (r / r_hover)^2)``:
  both grow as ``r^2``, so the primary axis keeps about the relaxed hover's tilt. The torque
  of the rotor opposite the failed one is one-sided about ``rho(r) f`` (a rotor cannot pull):
  the LQR pays for it ``(rho / rho(r))^2`` times the two-sided one, so that at a low spin it
  steers with the two neighbours' difference, which the spin makes enough (ICRA 2014's two
  opposing rotors case).
* **Rotors**: the three working rotors make the collective thrust and the two torques exactly
  (a 3x3 solve of the rows T, Mx, My of B without the failed column), inside their limits
  (``allocate``); the yaw torque is what it is, and the body's rotational drag makes the spin
  settle.

Pure numpy; the controller role switches an agent to it (quav_controller.controller_role).
Units SI, world ENU, body FLU.
"""

from dataclasses import dataclass

import numpy as np

from quav_core.relaxed_hover import (lqr_gain, opposite_rotor, quasi_hover, RelaxedHover,
                                     reduced_attitude_model, relaxed_hover)
from quav_core.config import RotorLoss
from quav_core.rigid_body import rotation_matrix
from quav_core.state_layout import P, PX, PZ, R, ROLL, VX, VZ, YAW


# The collective thrust's weight against the roll/pitch torques [N m per N] in the least
# squares of ``allocate`` when the working rotors cannot make all three.
THRUST_WEIGHT = 0.3
# The smallest share (rho(r) / rho) the LQR's cost of the one-sided torque is scaled with:
# at no spin it costs 1 / MIN_SHARE^2 times the two-sided one.
MIN_SHARE = 0.01
# The collective thrust is m |a| / max(n_z, MIN_AXIS_SHARE): no more than 1 / 0.8 of it for
# a tilted primary axis, so that a tumble does not saturate the rotors the attitude needs.
MIN_AXIS_SHARE = 0.8


@dataclass(frozen=True)
class SpinSchedule:
    """The equilibria and LQR gains of the reduced attitude on a grid of yaw rates: ``rates``
    (k,) their magnitudes |r|, from 0 to beyond the relaxed hover's, ``rate_xy`` (k, 2) the
    equilibrium (p, q), ``n_xy`` (k, 2) its primary axis, ``n_z`` (k,), ``torque_xy`` (k, 2)
    its roll/pitch torque, ``gains`` (k, 2, 4) and the relaxed hover ``hover``."""

    rates: np.ndarray
    rate_xy: np.ndarray
    n_xy: np.ndarray
    n_z: np.ndarray
    torque_xy: np.ndarray
    gains: np.ndarray
    hover: RelaxedHover

    def at(self, r_rad_s: float):
        """The equilibrium and gains at yaw rate ``r_rad_s`` (linear in |r| between grid points,
        held beyond them)."""
        x = self.rates
        a = float(np.clip(abs(r_rad_s), x[0], x[-1]))
        k = int(np.clip(np.searchsorted(x, a) - 1, 0, len(x) - 2))
        w = (a - x[k]) / (x[k + 1] - x[k])

        def lerp(v):
            return v[k] + w * (v[k + 1] - v[k])
        return lerp(self.rate_xy), lerp(self.n_xy), lerp(self.n_z), lerp(self.torque_xy), \
            lerp(self.gains)


def spin_schedule(allocation, failed: int, mass_kg: float, gravity_m_s2: float, inertia_kg_m2,
                  damping_nm_s_rad, rho: float, weights, points: int = 31) -> SpinSchedule:
    """Build the SpinSchedule (module docstring); ``weights`` = (rate, axis, torque): the LQR's
    Q = diag(rate, rate, axis, axis) and R = torque diag(1, 1 / share^2) on the two-sided and
    the one-sided torque directions."""
    args = (allocation, failed, mass_kg, gravity_m_s2, inertia_kg_m2, damping_nm_s_rad)
    hover = relaxed_hover(*args, rho)
    r_hover = hover.omega_b_rad_s[2]
    rates = r_hover * np.linspace(0.0, 1.5, points)      # the hover's rate on the grid
    q = np.diag([weights[0], weights[0], weights[1], weights[1]])
    # The torque directions: e_b that of the rotor opposite the failed one (one-sided about
    # the equilibrium's rho f: it cannot go below 0), e_a normal to it (the two neighbours'
    # difference, two-sided). An input along e_b costs more the less thrust that rotor has in
    # the equilibrium: at no spin only e_a acts, and the spin makes the reduced attitude
    # controllable from it alone (ICRA 2014's two-opposing-rotors case).
    opp = opposite_rotor(np.asarray(allocation, dtype=float), failed)
    e_b = np.asarray(allocation, dtype=float)[1:3, opp]
    e_b = e_b / np.linalg.norm(e_b)
    basis = np.column_stack(([-e_b[1], e_b[0]], e_b))
    rate_xy, n_xy, n_z, torque_xy, gains = [], [], [], [], []
    h = None
    for rate in rates:
        rho_r = rho * min(1.0, (rate / r_hover) ** 2)
        h = quasi_hover(*args, rho_r, rate, guess=h)
        a, b = reduced_attitude_model(h, inertia_kg_m2, damping_nm_s_rad)
        share = max(rho_r / rho, MIN_SHARE) if rho > 0.0 else MIN_SHARE
        r = weights[2] * np.diag([1.0, 1.0 / share ** 2])
        gains.append(basis @ lqr_gain(a, b @ basis, q, r))
        rate_xy.append(h.omega_b_rad_s[:2])
        n_xy.append(h.n_b[:2])
        n_z.append(h.n_b[2])
        torque_xy.append(h.torque_b_nm[:2])
    return SpinSchedule(np.abs(rates), np.array(rate_xy), np.array(n_xy), np.array(n_z),
                        np.array(torque_xy), np.array(gains), hover)


def goal_point(loss: RotorLoss, hold_w_m) -> np.ndarray:
    """Where an agent on three rotors that switched at ``hold_w_m`` [m; world] ends up:
    there (``hold``), straight below at ``land_altitude_m`` (``land``) or ``leave_to_w_m``."""
    hold = np.asarray(hold_w_m, dtype=float)
    if loss.action == 'land':
        return np.array([hold[0], hold[1], loss.land_altitude_m])
    if loss.action == 'leave':
        return np.array(loss.leave_to_w_m, dtype=float)
    return hold.copy()


class ReducedAttitudeController:
    """One agent's three-rotor controller (module docstring).

    Parameters
    ----------
    allocation : (4, 4) array
        The agent's B (quav_core.rotor_geometry).
    failed : int
        Rotor index 0..3 that gives no thrust.
    mass_kg, gravity_m_s2, inertia_kg_m2, damping_nm_s_rad
        The vehicle as the controller believes it (damping: vehicle.rotational_drag_nm_s_rad).
    max_thrust_n : float or None
        Per-rotor limit (None: none).
    gains : quav_core.config.RotorLoss
        rho, lqr_weights, the position loop's gains and max_tilt_rad (the scenario's
        rotor_loss section).
    hold_w_m : (3,) array
        Where it was at the switch [m; world]: held (``gains.action`` hold) or the start of
        the way to ``goal_w_m`` (land, leave).
    disturbance_w_m_s2 : (3,) array or None
        The force disturbance per unit mass [m/s^2; world] it flew against before the switch
        (quav_controller.disturbance_estimate): taken off the wanted acceleration throughout,
        the integral correcting what it misses (None: none, the integral starts it all).
    """

    def __init__(self, allocation, failed: int, mass_kg, gravity_m_s2, inertia_kg_m2,
                 damping_nm_s_rad, max_thrust_n, gains: RotorLoss, hold_w_m,
                 disturbance_w_m_s2=None):
        self.allocation = np.asarray(allocation, dtype=float)
        self.failed = int(failed)
        self.mass_kg, self.gravity_m_s2 = float(mass_kg), float(gravity_m_s2)
        self.max_thrust_n = np.inf if max_thrust_n is None else float(max_thrust_n)
        self.schedule = spin_schedule(self.allocation, self.failed, mass_kg, gravity_m_s2,
                                      inertia_kg_m2, damping_nm_s_rad, gains.rho,
                                      tuple(gains.lqr_weights))
        self._working = [j for j in range(4) if j != self.failed]
        self._columns = self.allocation[:3][:, self._working]
        self._solve = np.linalg.inv(self._columns)
        at_rest = gains.position_freq_at_rest_rad_s
        self._freq_rad_s = (float(gains.position_freq_rad_s if at_rest is None else at_rest),
                            float(gains.position_freq_rad_s))
        self._damping = float(gains.position_damping)
        self._ki = float(gains.position_integral_s3)
        self._r_hover = abs(float(self.schedule.hover.omega_b_rad_s[2]))
        self._tan_tilt = float(np.tan(gains.max_tilt_rad))
        self.hold_w_m = np.array(hold_w_m, dtype=float)
        self.goal_w_m = goal_point(gains, self.hold_w_m)
        way = self.goal_w_m - self.hold_w_m
        self._way_m = float(np.linalg.norm(way))
        self._velocity = (way / self._way_m * gains.transit_speed_m_s if self._way_m > 0.0
                          else np.zeros(3))
        self._travel_s = self._way_m / gains.transit_speed_m_s
        self._elapsed_s = 0.0
        self._integral = np.zeros(3)
        self.disturbance_w_m_s2 = (np.zeros(3) if disturbance_w_m_s2 is None
                                   else np.array(disturbance_w_m_s2, dtype=float))

    def reference_w_m(self) -> tuple[np.ndarray, np.ndarray]:
        """The position [m] and velocity [m/s] (world) it flies to now: on the way from the
        hold point to the goal at the transit speed, then the goal."""
        if self._elapsed_s >= self._travel_s:
            return self.goal_w_m, np.zeros(3)
        return self.hold_w_m + self._velocity * self._elapsed_s, self._velocity

    def position_freq_rad_s(self, yaw_rate_rad_s: float) -> float:
        """The position loop's natural frequency [rad/s] at the spin ``yaw_rate_rad_s``."""
        at_rest, spinning = self._freq_rad_s
        share = min(1.0, abs(float(yaw_rate_rad_s)) / self._r_hover)
        return at_rest + (spinning - at_rest) * share

    def rotor_thrust_n(self, state: np.ndarray, dt_s: float) -> np.ndarray:
        """The rotor thrusts (4,) [N] for the measured state (12,) (quav_core.state_layout);
        advances the position integral and the reference by ``dt_s``."""
        ref, vel_ref = self.reference_w_m()
        self._elapsed_s += dt_s
        err = state[PX:PZ + 1] - ref
        self._integral += err * dt_s
        w = self.position_freq_rad_s(state[R])
        accel = (-w * w * err - 2.0 * self._damping * w * (state[VX:VZ + 1] - vel_ref)
                 - self._ki * self._integral - self.disturbance_w_m_s2)
        accel[2] += self.gravity_m_s2
        horizontal = float(np.hypot(accel[0], accel[1]))
        limit = self._tan_tilt * max(accel[2], 0.0)
        if horizontal > limit:
            accel[:2] *= limit / horizontal
        norm = float(np.linalg.norm(accel))
        n_b = rotation_matrix(state[ROLL:YAW + 1]).T @ (accel / norm)
        rate_xy, n_xy, _, torque_xy, gain = self.schedule.at(state[R])
        dev = np.array([state[P] - rate_xy[0], state[P + 1] - rate_xy[1],
                        n_b[0] - n_xy[0], n_b[1] - n_xy[1]])
        torque = torque_xy - gain @ dev
        return self.allocate(self.mass_kg * norm / max(n_b[2], MIN_AXIS_SHARE), torque)

    def allocate(self, thrust_n: float, torque_xy_nm) -> np.ndarray:
        """The rotor thrusts (4,) that make ``thrust_n`` and the torques (M_x, M_y) with the
        working rotors inside [0, max]: the exact 3x3 solution when it fits, else, one rotor
        after the other clamped at the bound it crosses most, the least squares of the others
        on (T, M_x, M_y) weighted (THRUST_WEIGHT, 1, 1)."""
        demand = np.array([thrust_n, torque_xy_nm[0], torque_xy_nm[1]])
        f3 = self._solve @ demand
        weights = np.array([THRUST_WEIGHT, 1.0, 1.0])
        free = [0, 1, 2]
        while free:
            excess = {i: max(-f3[i], f3[i] - self.max_thrust_n) for i in free}
            worst = max(excess, key=excess.get)
            if excess[worst] <= 0.0:
                break
            f3[worst] = 0.0 if f3[worst] < 0.0 else self.max_thrust_n
            free.remove(worst)
            if free:
                held = [i for i in range(3) if i not in free]
                rest = demand - self._columns[:, held] @ f3[held]
                f3[free] = np.linalg.lstsq(weights[:, None] * self._columns[:, free],
                                           weights * rest, rcond=None)[0]
        f = np.zeros(4)
        f[self._working] = np.clip(f3, 0.0, self.max_thrust_n)
        return f
