"""Vehicle presets (config/vehicles): loaded, filled in where a scenario is silent, and what
the gain design derives from them."""

import os

import numpy as np
import pytest

from quav_controller.gain_design import design_gains, nominal_poles
from quav_core.attainable import survivability, YAW_HELD
from quav_core.config import (load_scenario, scenario_from_dict, scenario_to_dict, read_yaml,
                              VEHICLES_DIR)
from quav_core.errors import ConfigError, UnknownKeyError
from quav_core.rotor_geometry import allocation_matrix

from conftest import PAPER_YAML, REALISTIC_YAML, ROOT

PRESETS = sorted(f[:-5] for f in os.listdir(VEHICLES_DIR) if f.endswith('.yaml'))


def _on(preset, *sets):
    return load_scenario(PAPER_YAML, [f'vehicle={{preset: {preset}}}', 'rotors.enabled=true',
                                      *sets])


def test_the_three_presets_ship():
    assert {'quav_1p4kg', 'crazyflie2', 'hummingbird'} <= set(PRESETS)


@pytest.mark.parametrize('preset', PRESETS)
def test_every_preset_hovers_with_authority_to_spare(preset):
    sc = _on(preset)
    r, v = sc.rotors, sc.vehicle
    assert sc.vehicle.preset == preset and r.max_thrust_n is not None
    b = allocation_matrix(r.layout, r.arm_length_m, r.drag_torque_m)
    assert survivability(b, r.max_thrust_n, v.mass_kg * v.gravity_m_s2, 1.0, 0.0) == YAW_HELD


def test_the_preset_fills_only_what_the_scenario_does_not_say():
    sc = load_scenario(PAPER_YAML, ['vehicle={preset: crazyflie2, mass_kg: 0.05}',
                                    'rotors={enabled: true, max_thrust_n: 0.2}'])
    assert sc.vehicle.mass_kg == 0.05                       # the scenario's
    assert sc.vehicle.inertia_kg_m2[2] == 2.9261652e-5      # the preset's
    assert sc.rotors.max_thrust_n == 0.2 and sc.rotors.arm_length_m == 0.046
    again = scenario_from_dict(scenario_to_dict(sc))        # resolving twice changes nothing
    assert again == sc


def test_realistic_is_the_unallocated_vehicle_on_its_preset():
    """The 1.4 kg preset carries the values realistic.yaml had before it named a preset."""
    new, old = load_scenario(REALISTIC_YAML), load_scenario(
        os.path.join(ROOT, 'config', 'realistic_unallocated.yaml'))
    assert new.vehicle.preset == 'quav_1p4kg'
    for section in ('sensors',):
        assert getattr(new, section) == getattr(old, section)
    assert new.wind.drag_n_s_m == old.wind.drag_n_s_m
    assert (new.vehicle.mass_kg, new.vehicle.inertia_kg_m2) == (old.vehicle.mass_kg,
                                                               old.vehicle.inertia_kg_m2)
    for key in ('layout', 'arm_length_m', 'drag_torque_m', 'max_thrust_n',
                'motor_time_constant_s'):
        assert getattr(new.rotors, key) == getattr(old.rotors, key)


def test_unknown_preset_and_unknown_preset_section(tmp_path):
    with pytest.raises(ConfigError, match='vehicle.preset'):
        _on('nope')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('vehicle: {mass_kg: 1.0, gravity_m_s2: 9.81, inertia_kg_m2: [1, 1, 1]}\n'
                   'motors: {count: 6}\n')
    with pytest.raises(UnknownKeyError, match='motors'):
        _on(str(bad))


@pytest.mark.parametrize('preset', PRESETS)
def test_designed_gains_are_critically_damped_within_the_authority(preset):
    sc = _on(preset)
    d = design_gains(sc)
    for ka, kb, wn in zip(d.k21, d.k22, d.attitude_natural_freq_rad_s):
        np.testing.assert_allclose(nominal_poles(ka, kb), [-wn, -wn], rtol=1e-3)
        assert wn <= 1.0 / (2.0 * sc.rotors.motor_time_constant_s) + 1e-9
    # The attitude loop asks at most half the torque there is for a 0.1 rad error.
    j = np.array(sc.vehicle.inertia_kg_m2)
    wn = np.array(d.attitude_natural_freq_rad_s)
    assert np.all(wn ** 2 * 0.1 * j <= 0.5 * np.array(d.torque_authority_nm) * (1 + 1e-9))
    assert d.position_natural_freq_rad_s <= min(wn[:2]) / 5.0 + 1e-9


def test_design_needs_a_thrust_limit():
    sc = load_scenario(PAPER_YAML, ['rotors.enabled=true'])
    with pytest.raises(ValueError, match='max_thrust_n'):
        design_gains(sc)
