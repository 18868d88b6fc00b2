"""Runs of the paper scenario on the in-process engine, shared by the scenario tests."""

import pytest

from quav_core.config import load_scenario
from quav_sim.run.engine import InProcessEngine
from quav_sim.run.run_output import summary_dict

from conftest import PAPER_YAML

_CACHE: dict = {}


def paper_run(controller: str = 'nussbaum', delay: int = 0, duration_s: float = 60.0):
    """(result, summary) of the paper scenario, computed once per session."""
    key = (controller, delay, duration_s)
    if key not in _CACHE:
        scenario = load_scenario(PAPER_YAML, [f'timing.neighbour_delay_steps={delay}',
                                              f'timing.duration_s={duration_s}'])
        result = InProcessEngine(scenario, controller).run()
        _CACHE[key] = (result, summary_dict(result))
    return _CACHE[key]


@pytest.fixture(scope='session', params=[0, 1], ids=['d0', 'd1'])
def nussbaum_run(request):
    return paper_run('nussbaum', request.param)
