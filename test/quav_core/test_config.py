"""Scenario schema: the paper file loads; every kind of bad value names its field."""

import math

import numpy as np
import pytest

from quav_core.config import apply_override, load_scenario, scenario_from_dict
from quav_core.errors import ConfigError

from conftest import PAPER_YAML


def test_paper_scenario_has_section_4_values(paper):
    assert paper.n_agents == 4
    assert paper.vehicle.mass_kg == 1.4
    assert paper.vehicle.inertia_kg_m2 == (0.0211, 0.0219, 0.0366)
    assert paper.controller.gains.k21 == (10.0, 10.0, 10.0)
    assert paper.detector.q2 == (50.0, 50.0, 50.0)
    np.testing.assert_allclose(np.array(paper.detector.p), 0.01 * np.eye(6))
    assert [f.agent for f in paper.faults] == ['quav1', 'quav2', 'quav3']
    assert paper.faults[0].factors == (0.4, 0.6, 0.5, 0.3)
    assert paper.agents[2].initial.position_w_m == (-0.4, 0.0, 0.0)
    assert paper.steps == 60000


def _set(path, value):
    def edit(raw):
        node = raw
        keys = path.split('.')
        for key in keys[:-1]:
            node = node[int(key)] if key.isdigit() else node[key]
        last = keys[-1]
        node[int(last) if last.isdigit() else last] = value
    return edit


def _delete(path):
    def edit(raw):
        node = raw
        keys = path.split('.')
        for key in keys[:-1]:
            node = node[int(key)] if key.isdigit() else node[key]
        del node[keys[-1]]
    return edit


BAD_EDITS = [
    ('unknown top key', lambda r: r.update(colour='red'), 'colour'),
    ('unknown nested key', _set('timing.duration', 3.0), 'timing.duration'),
    ('missing value', _delete('vehicle.mass_kg'), 'vehicle.mass_kg'),
    ('string for number', _set('vehicle.mass_kg', 'heavy'), 'vehicle.mass_kg'),
    ('bool for number', _set('vehicle.mass_kg', True), 'vehicle.mass_kg'),
    ('nan', _set('vehicle.gravity_m_s2', math.nan), 'vehicle.gravity_m_s2'),
    ('infinity', _set('detector.floor', math.inf), 'detector.floor'),
    ('wrong vector length', _set('vehicle.inertia_kg_m2', [1.0, 2.0]), 'vehicle.inertia_kg_m2'),
    ('negative inertia', _set('vehicle.inertia_kg_m2', [0.02, -0.02, 0.03]),
     'vehicle.inertia_kg_m2'),
    ('zero gain', _set('controller.gains.k11', [0.8, 0.0, 0.8]), 'controller.gains.k11'),
    ('gain in the old place', _set('controller.nussbaum.k11', [0.8, 0.8, 0.8]),
     'controller.nussbaum.k11'),
    ('fault factor zero', _set('faults.0.factors', [0.0, 1.0, 1.0, 1.0]), 'faults[0].factors'),
    ('fault factor above one', _set('faults.1.factors', [1.2, 1.0, 1.0, 1.0]),
     'faults[1].factors'),
    ('fault on unknown agent', _set('faults.0.agent', 'quav9'), 'faults[0].agent'),
    ('duplicate agent', _set('agents.1.name', 'quav1'), 'agents[1].name'),
    ('asymmetric graph', _set('graph.adjacency.0', [0, 1, 1, 1]), 'graph.adjacency'),
    ('negative weight', _set('graph.adjacency', [[0, -1, 0, 1], [-1, 0, 1, 0], [0, 1, 0, 1],
                                                 [1, 0, 1, 0]]), 'graph.adjacency'),
    ('disconnected graph', _set('graph.adjacency', [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1],
                                                    [0, 0, 1, 0]]), 'graph.adjacency'),
    ('agent count mismatch', lambda r: r['agents'].pop(), 'graph.adjacency'),
    ('plant step longer than control period', _set('timing.plant_step_s', 0.002),
     'timing.plant_step_s'),
    ('zero duration', _set('timing.duration_s', 0.0), 'timing.duration_s'),
    ('negative delay', _set('timing.neighbour_delay_steps', -1),
     'timing.neighbour_delay_steps'),
    ('unknown controller', _set('controller.type', 'lqr'), 'controller.type'),
    ('unknown update scheme', _set('controller.nussbaum.update', 'rk4'),
     'controller.nussbaum.update'),
    ('asymmetric P', _set('detector.p', [[1 if i == j else (0.001 if j > i else 0)
                                          for j in range(6)] for i in range(6)]), 'detector.p'),
    ('indefinite P', _set('detector.p', [0.01, 0.01, 0.01, -0.01, 0.01, 0.01]), 'detector.p'),
    ('not a mapping', _set('timing', [1, 2]), 'timing'),
]


@pytest.mark.parametrize('label,edit,field', BAD_EDITS, ids=[b[0] for b in BAD_EDITS])
def test_bad_value_names_its_field(paper_raw, label, edit, field):
    edit(paper_raw)
    with pytest.raises(ConfigError) as info:
        scenario_from_dict(paper_raw)
    assert info.value.field == field
    assert str(info.value).startswith(field + ':')


def test_scientific_notation_strings_are_numbers(paper_raw):
    paper_raw['timing']['plant_step_s'] = '1e-3'   # PyYAML reads 1e-3 as a string
    assert scenario_from_dict(paper_raw).timing.plant_step_s == 0.001


def test_p_forms(paper_raw):
    paper_raw['detector']['p'] = [0.01] * 6
    np.testing.assert_allclose(np.array(scenario_from_dict(paper_raw).detector.p),
                               0.01 * np.eye(6))


def test_overrides(paper_raw):
    apply_override(paper_raw, 'timing.neighbour_delay_steps=1')
    apply_override(paper_raw, 'agents.quav2.reference.rate_y_rad_s=0.5')
    apply_override(paper_raw, 'agents.0.initial.position_w_m=[0.1, 0.2, 0.3]')
    s = scenario_from_dict(paper_raw)
    assert s.timing.neighbour_delay_steps == 1
    assert s.agents[1].reference.rate_y_rad_s == 0.5
    assert s.agents[0].initial.position_w_m == (0.1, 0.2, 0.3)


def test_override_of_a_schema_key_absent_from_the_file(paper_raw):
    del paper_raw['controller']['pid']
    apply_override(paper_raw, 'controller.pid.integral_pole_ratio=0.2')
    assert scenario_from_dict(paper_raw).controller.pid.integral_pole_ratio == 0.2


@pytest.mark.parametrize('assignment', ['timing.nope=1', 'agents.quav7.name=x', 'novalue',
                                        'agents.9.name=x', '=3'])
def test_bad_overrides(paper_raw, assignment):
    with pytest.raises(ConfigError):
        apply_override(paper_raw, assignment)


def test_unreadable_and_non_yaml_files(tmp_path):
    with pytest.raises(ConfigError, match='readable file'):
        load_scenario(str(tmp_path / 'missing.yaml'))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('timing: [1, 2\n')
    with pytest.raises(ConfigError, match='valid YAML'):
        load_scenario(str(bad))
    scalar = tmp_path / 'scalar.yaml'
    scalar.write_text('42\n')
    with pytest.raises(ConfigError, match='mapping'):
        load_scenario(str(scalar))


def test_load_with_overrides_from_file():
    s = load_scenario(PAPER_YAML, ['controller.type=pid'])
    assert s.controller.type == 'pid'


def test_errors_survive_pickling():
    """A worker process's error (a campaign's pool or Dask) reaches the caller whole."""
    import pickle
    from quav_core.errors import DivergenceError
    for error in (ConfigError('detector.floor', -1, 'a positive number'),
                  DivergenceError('quav2', 0.023, 'torque above 100.0 N m')):
        back = pickle.loads(pickle.dumps(error))
        assert type(back) is type(error) and str(back) == str(error)
        assert back.__dict__ == error.__dict__
