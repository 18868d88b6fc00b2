"""The detector floor campaign (config/campaigns/detector_floor.yaml): its 20 fault-free runs,
batched, give config/realistic_unallocated.yaml's floor (realistic.yaml's too) again, and the published statistics
(docs/campaigns/detector_floor/floor.json) to 1e-12."""

import json
import os

import pytest
import yaml

from quav_core.config import load_scenario
from quav_sim import api

from conftest import ROOT  # noqa: E402 - the repository root

pytestmark = pytest.mark.scenario
CAMPAIGN = os.path.join(ROOT, 'config', 'campaigns', 'detector_floor.yaml')
PUBLISHED = os.path.join(ROOT, 'docs', 'campaigns', 'detector_floor', 'floor.json')


def test_the_fault_free_runs_give_the_published_floor(tmp_path):
    with open(CAMPAIGN, encoding='utf-8') as stream:
        raw = yaml.safe_load(stream)
    raw['base'] = os.path.join(ROOT, 'config', 'realistic_unallocated.yaml')
    raw['grid'] = {'rotor_faults': [[]]}                # the calibration runs only
    path = tmp_path / 'floor.yaml'
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    result = api.run_campaign(str(path), out=str(tmp_path / 'out'), workers=1)
    assert not result.failed
    with open(tmp_path / 'out' / 'floor.json', encoding='utf-8') as stream:
        stats = json.load(stream)
    with open(PUBLISHED, encoding='utf-8') as stream:
        published = json.load(stream)
    assert stats['seeds'] == list(range(1000, 1020)) == published['seeds']
    assert stats['floor'] == published['floor'] == 0.06958
    assert stats['floor'] == load_scenario(raw['base']).detector.floor
    assert stats['quantile_rank'] == 19
    assert abs(stats['quantile'] - published['quantile']) <= 1e-12
    for new, old in zip(stats['per_run'], published['per_run']):
        assert new['seed'] == old['seed'] and new['agent'] == old['agent']
        assert abs(new['m_r'] - old['m_r']) <= 1e-12
    assert stats['false_alarm_runs'] == 0
