"""Build a controller by name: the one place that knows every implementation."""

from quav_controller.afo_controller import AfoController
from quav_controller.interface import FormationController
from quav_controller.nussbaum_controller import NussbaumController
from quav_controller.pid_controller import PidController
from quav_core.config import Scenario
from quav_core.errors import ConfigError

CONTROLLERS = {'nussbaum': NussbaumController, 'pid': PidController, 'afo': AfoController}


def make_controller(scenario: Scenario, indices: tuple[int, ...],
                    kind: str | None = None) -> FormationController:
    """The controller ``kind`` (default ``scenario.controller.type``) for agents ``indices``."""
    kind = kind or scenario.controller.type
    if kind not in CONTROLLERS:
        raise ConfigError('controller.type', kind, 'one of ' + ', '.join(CONTROLLERS))
    return CONTROLLERS[kind](scenario, tuple(indices))
