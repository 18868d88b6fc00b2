"""What a quadrotor can still do: its attainable wrenches, and whether a rotor fault is survivable.

With rotor limits ``0 <= f_j <= lambda_j f_max`` (``lambda_j`` the rotor's effectiveness, 0 for a
failed rotor) the wrenches the vehicle can produce are the zonotope ``{B f}``. Every question
here is a small linear program over ``f`` (``scipy.optimize.linprog``, HiGHS):

- ``max_level_thrust_n``: the largest T with ``Mx = My = 0`` (yaw free): below the weight the
  vehicle cannot hover level at all;
- ``max_hover_torque_nm``: at hover (``T = m g``), the largest torque about one body axis with
  the other two held at 0 (or yaw free);
- ``hover_authority_nm``: the smallest of the roll and pitch torques, both signs, attainable at
  hover: the roll/pitch authority margin the fault leaves;
- ``survivability``: ``'yaw_held'`` when hover with ``Mz = 0`` leaves at least ``margin_nm`` of
  roll/pitch authority, ``'yaw_given_up'`` when it does only with ``Mz`` free, else
  ``'unsurvivable'``.

Example (config/vehicles/quav_1p4kg.yaml: X, l = 0.225 m, c_tau = 0.016 m, f_max = 9 N, weight
13.72 N): healthy, ``max_hover_torque_nm(..., axis=2)`` is 0.22 N m; with the rotor
effectiveness (0.4, 0.6, 0.5, 0.3) ``max_level_thrust_n`` is 12.6 N: it cannot hover.
"""

import math

import numpy as np

from quav_core.agent_vehicles import agent_bodies, agent_rotors
from quav_core.rotor_geometry import allocation_matrix, N_ROTORS

YAW_HELD, YAW_GIVEN_UP, UNSURVIVABLE = 'yaw_held', 'yaw_given_up', 'unsurvivable'


def _bounds(max_thrust_n: float, effectiveness) -> list[tuple[float, float]]:
    """The box of the rotor thrusts: ``effectiveness`` is 4 factors in [0, 1] (or one), or
    4 (low, high) pairs [N] (a stuck rotor: low = high)."""
    arr = np.asarray(effectiveness, dtype=float)
    if arr.shape == (N_ROTORS, 2):
        if np.any(arr[:, 0] < 0.0) or np.any(arr[:, 1] < arr[:, 0]):
            raise ValueError(f'rotor bounds must be 0 <= low <= high, got {arr.tolist()}')
        return [(float(lo), float(hi)) for lo, hi in arr]
    lam = np.broadcast_to(arr, (N_ROTORS,))
    if np.any(lam < 0.0) or np.any(lam > 1.0):
        raise ValueError(f'effectiveness must be in [0, 1], got {lam.tolist()}')
    if not (math.isfinite(max_thrust_n) and max_thrust_n > 0.0):
        raise ValueError(f'max_thrust_n must be finite and > 0, got {max_thrust_n!r}')
    return [(0.0, float(v) * float(max_thrust_n)) for v in lam]


def _extreme(allocation, bounds, objective_row: int, sign: float, fixed: dict) -> float | None:
    """max of ``sign * (B f)[objective_row]`` subject to ``(B f)[r] = v`` for ``fixed``
    {row: v}, f in ``bounds``; None when infeasible."""
    from scipy.optimize import linprog     # here: scipy.optimize costs a process ~0.5 s
    b = np.asarray(allocation, dtype=float)
    rows = sorted(fixed)
    res = linprog(-sign * b[objective_row], A_eq=b[rows] if rows else None,
                  b_eq=[fixed[r] for r in rows] if rows else None, bounds=bounds,
                  method='highs')
    if res.status != 0:
        return None
    return float(sign * (b[objective_row] @ res.x))


def max_level_thrust_n(allocation, max_thrust_n: float, effectiveness=1.0) -> float:
    """Largest total thrust [N] with ``Mx = My = 0`` (yaw torque free)."""
    return _extreme(allocation, _bounds(max_thrust_n, effectiveness), 0, 1.0, {1: 0.0, 2: 0.0})


def max_hover_torque_nm(allocation, max_thrust_n: float, weight_n: float, axis: int,
                        effectiveness=1.0, sign: float = 1.0, yaw_free: bool = False
                        ) -> float | None:
    """Largest ``sign * M[axis]`` [N m] (axis 0 roll, 1 pitch, 2 yaw; body FLU) at ``T =
    weight_n`` with the other torques 0 (yaw free when ``yaw_free``); None: no hover."""
    if axis not in (0, 1, 2):
        raise ValueError(f'axis must be 0, 1 or 2, got {axis!r}')
    fixed = {0: float(weight_n)}
    for other in (0, 1, 2):
        if other != axis and not (yaw_free and other == 2):
            fixed[other + 1] = 0.0
    return _extreme(allocation, _bounds(max_thrust_n, effectiveness), axis + 1, sign, fixed)


def hover_authority_nm(allocation, max_thrust_n: float, weight_n: float, effectiveness=1.0,
                       yaw_free: bool = False) -> float | None:
    """The smallest roll or pitch torque [N m], either sign, attainable at hover (the other of
    roll and pitch 0; yaw 0, or free); None when the vehicle cannot hover so."""
    values = []
    for axis in (0, 1):
        for sign in (1.0, -1.0):
            v = max_hover_torque_nm(allocation, max_thrust_n, weight_n, axis, effectiveness,
                                    sign, yaw_free)
            if v is None:
                return None
            values.append(v)
    return min(values)


def survivability(allocation, max_thrust_n: float, weight_n: float, effectiveness,
                  margin_nm: float) -> str:
    """``'yaw_held'``, ``'yaw_given_up'`` or ``'unsurvivable'`` (module docstring) for rotor
    effectiveness ``effectiveness`` (4 factors in [0, 1]) and a roll/pitch margin
    ``margin_nm`` [N m] >= 0 that hover must leave."""
    if not (math.isfinite(margin_nm) and margin_nm >= 0.0):
        raise ValueError(f'margin_nm must be finite and >= 0, got {margin_nm!r}')
    for yaw_free, verdict in ((False, YAW_HELD), (True, YAW_GIVEN_UP)):
        authority = hover_authority_nm(allocation, max_thrust_n, weight_n, effectiveness,
                                       yaw_free)
        if authority is not None and authority >= margin_nm - 1e-12:
            return verdict
    return UNSURVIVABLE


def faulty_rotor_bounds(max_thrust_n: float, events) -> np.ndarray:
    """The box ``(4, 2)`` [N] of one agent's rotors once its rotor faults have fully set in:
    ``events`` are (rotor index 0-3, kind, value) in time order; a loss scales a rotor's box
    by its factor, a stuck rotor is held at its thrust, a failed one at 0."""
    box = np.tile([0.0, float(max_thrust_n)], (N_ROTORS, 1))
    for rotor, kind, value in events:
        if kind == 'loss':
            box[rotor] *= float(value)
        elif kind == 'stuck':
            box[rotor] = float(value)
        else:
            box[rotor] = 0.0
    return box


def agent_survivability(scenario, margin_fraction: float = 0.1) -> dict:
    """``{agent: (verdict, box)}`` for every agent with scheduled rotor faults: the
    ``survivability`` of its rotors once the faults have fully set in (``box``, (4, 2) [N]),
    with ``margin_fraction`` of the healthy roll/pitch authority as the margin; empty without
    rotor faults or thrust limits."""
    if not scenario.rotor_faults:
        return {}
    # Each agent's own vehicle (quav_core.agent_vehicles): one row for all, or one per agent.
    rotors = agent_rotors(scenario)
    weights = agent_bodies(scenario).weight_n(scenario.n_agents)
    out = {}
    for i, name in enumerate(scenario.agent_names):
        r = min(i, rotors.rows - 1)
        limit = rotors.limit(r)
        events = [(f.rotor - 1, f.kind, f.factor if f.kind == 'loss' else f.thrust_n)
                  for f in sorted(scenario.rotor_faults, key=lambda f: f.time_s)
                  if f.agent == name]
        if not events or limit is None:
            continue
        b = allocation_matrix(rotors.layout[r], float(rotors.arm_length_m[r]),
                              float(rotors.drag_torque_m[r]))
        weight = float(weights[i])
        margin = margin_fraction * (hover_authority_nm(b, limit, weight) or 0.0)
        box = faulty_rotor_bounds(limit, events)
        out[name] = (survivability(b, limit, weight, box, margin), box)
    return out


def survivability_warnings(scenario, margin_fraction: float = 0.1) -> list[str]:
    """One line per agent whose scheduled rotor faults, fully set in, leave its vehicle unable
    to hover with ``margin_fraction`` of the healthy roll/pitch authority (yaw given up if
    need be); empty for a scenario without rotor faults or thrust limits."""
    out = []
    for name, (verdict, box) in agent_survivability(scenario, margin_fraction).items():
        if verdict == UNSURVIVABLE:
            out.append(f'rotor_faults: {name} cannot survive its scheduled rotor faults: '
                       f'rotor boxes {np.round(box, 3).tolist()} N leave no hover with '
                       f'{margin_fraction:g} of its roll/pitch authority (quav_core.attainable)')
    return out
