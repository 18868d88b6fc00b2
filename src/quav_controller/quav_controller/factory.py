"""Build a controller by name: the built-ins, or a plugin (quav_core.plugins).

``controller.type`` names a built-in (``nussbaum``, ``nussbaum_sat``, ``pid``, ``afo``), a
``package.module:Class`` path or a name registered in the entry-point group
``quav_ftc.controllers``. A plugin is checked once per process before its first use
(``check_controller_class``): a class without the protocol's members, or whose calls return
the wrong shapes on the scenario's initial state, is a ConfigError naming ``controller.type``,
raised before step 0 by the in-process engine, the batched engine and every node alike.
"""

import numpy as np

from quav_controller.afo_controller import AfoController
from quav_controller.interface import ERROR_ROWS, FormationController
from quav_controller.nussbaum_controller import NussbaumController
from quav_controller.nussbaum_sat_controller import NussbaumSatController
from quav_controller.pid_controller import PidController
from quav_core.config import Scenario
from quav_core.errors import ConfigError
from quav_core.plugins import BUILTIN_CONTROLLERS, CONTROLLER_GROUP, build, load_class, missing_members
from quav_core.state_layout import initial_states

CONTROLLERS = {'nussbaum': NussbaumController, 'nussbaum_sat': NussbaumSatController,
               'pid': PidController, 'afo': AfoController}
assert tuple(CONTROLLERS) == BUILTIN_CONTROLLERS
KEY = 'controller.type'
# What every controller class has (quav_controller.interface.FormationController).
MEMBERS = ('reference_at', 'local_errors', 'step', 'attitude_ref_rad', 'nussbaum_xi',
           'nussbaum_zeta')

_CHECKED: set[tuple[type, str, int]] = set()


def controller_class(scenario: Scenario, kind: str | None = None) -> type:
    """The class ``kind`` (default ``scenario.controller.type``) names, checked."""
    kind = kind or scenario.controller.type
    cls = load_class(KEY, kind, CONTROLLERS, CONTROLLER_GROUP)
    if cls not in CONTROLLERS.values():
        check_controller_class(cls, scenario, kind)
    return cls


def make_controller(scenario: Scenario, indices: tuple[int, ...],
                    kind: str | None = None) -> FormationController:
    """The controller ``kind`` (default ``scenario.controller.type``) for agents ``indices``."""
    kind = kind or scenario.controller.type
    cls = controller_class(scenario, kind)
    return build(cls, KEY, kind, scenario, indices)


def check_controller_class(cls: type, scenario: Scenario, kind: str) -> None:
    """Raise ConfigError (key controller.type) unless ``cls`` builds for the fleet of
    ``scenario`` and one step from the initial state returns arrays of the protocol's shapes
    (quav_controller.interface); once per class and scenario name in a process."""
    if (cls, scenario.name, scenario.n_agents) in _CHECKED:
        return
    missing = missing_members(cls, MEMBERS)
    if missing:
        raise ConfigError(KEY, kind, 'a class with the controller protocol (it lacks '
                          + ', '.join(missing) + '; docs/plugins.md)')
    problem = first_shape_problem(cls, scenario)
    if problem is not None:
        raise ConfigError(KEY, kind, f'a controller whose {problem}')
    _CHECKED.add((cls, scenario.name, scenario.n_agents))


def first_shape_problem(cls: type, scenario: Scenario) -> str | None:
    """What is wrong with one step of a fresh ``cls`` from the initial state, or None."""
    n = scenario.n_agents
    indices = tuple(range(n))
    try:
        ctrl = cls(scenario, indices)
    except ConfigError:
        raise
    except Exception as exc:
        return f'constructor (scenario, indices) raised {type(exc).__name__}: {exc}'
    x = initial_states(scenario.agents)
    calls = []

    def call(name, *args):
        try:
            return getattr(ctrl, name)(*args)
        except Exception as exc:
            calls.append(f'{name} raised {type(exc).__name__}: {exc}')
            return None

    if tuple(getattr(ctrl, 'agent_names', ())) != tuple(scenario.agent_names):
        return (f'agent_names is {getattr(ctrl, "agent_names", None)!r}, expected '
                f'{tuple(scenario.agent_names)!r}')
    ref = call('reference_at', 0.0)
    if ref is None:
        return calls[0]
    if len(ref) != 3 or any(np.shape(r) != (n, 3) for r in ref):
        return f'reference_at returned shapes {[np.shape(r) for r in ref]}, expected 3 x ({n}, 3)'
    own = call('local_errors', 0.0, x)
    if own is None:
        return calls[0]
    if np.shape(own) != (n, ERROR_ROWS, 3):
        return f'local_errors returned shape {np.shape(own)}, expected ({n}, {ERROR_ROWS}, 3)'
    cmd = call('step', 0.0, x, np.asarray(own, dtype=float), np.zeros((n, ERROR_ROWS, 3)))
    if cmd is None:
        return calls[0]
    thrust, torque = getattr(cmd, 'thrust_n', None), getattr(cmd, 'torque_b_nm', None)
    if thrust is None or torque is None:
        return (f'step returned {type(cmd).__name__}, expected a Command (thrust_n, '
                'torque_b_nm)')
    if np.shape(thrust) != (n,) or np.shape(torque) != (n, 3):
        return (f'step returned thrust_n {np.shape(thrust)} and torque_b_nm '
                f'{np.shape(torque)}, expected ({n},) and ({n}, 3)')
    for name in ('attitude_ref_rad', 'nussbaum_xi', 'nussbaum_zeta'):
        try:
            value = getattr(ctrl, name)
        except Exception as exc:
            return f'{name} raised {type(exc).__name__}: {exc}'
        if np.shape(value) != (n, 3):
            return f'{name} has shape {np.shape(value)}, expected ({n}, 3)'
    return None
