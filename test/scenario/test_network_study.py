"""The network study as a campaign (config/campaigns/network_study.yaml): cells of the
published study (docs/campaigns/network_study/network_study.csv) come out again to 1e-9, run
batched, and the campaign file is the published grid."""

import csv
import math
import os

import pytest
import yaml

from quav_sim import api
from quav_sim.study.campaign import load_campaign

from conftest import ROOT  # noqa: E402 - the repository root

pytestmark = pytest.mark.scenario
CAMPAIGN = os.path.join(ROOT, 'config', 'campaigns', 'network_study.yaml')
PUBLISHED = os.path.join(ROOT, 'docs', 'campaigns', 'network_study', 'network_study.csv')
COMPARED = ('shape_rms_m', 'shape_max_m', 'pos_max_m', 'pos_max_after_m', 'diverged_t_s',
            'simulated_s', 'missed_samples', 'stale_steps')


def cell(row: dict) -> tuple:
    return (int(row['agents']), round(float(row['coupling']), 9), int(row['delay_steps']),
            round(float(row['loss']), 9), row['policy'], row['cut'] == 'True')


def test_the_campaign_file_is_the_published_grid():
    c = load_campaign(CAMPAIGN)
    assert c.total_runs == 600
    with open(PUBLISHED, encoding='utf-8') as stream:
        published = {cell(r) for r in csv.DictReader(stream)}
    assert len(published) == 600


def test_cells_of_the_published_study_come_out_again(tmp_path):
    """Four cells, batched together: N = 4 and 16, hold, loss 0.5 with the cut, d = 20 at the
    coupling 0.1 (flies) and 1 (diverges)."""
    with open(CAMPAIGN, encoding='utf-8') as stream:
        raw = yaml.safe_load(stream)
    raw['grid'].update({
        'network.missing_data': ['hold'],
        'network.loss': [{'model': 'independent', 'probability': 0.5}],
        'network.cuts': raw['grid']['network.cuts'][1:],
        'coupling': {'controller.formation.omega2': [0.1, 1.0],
                     'controller.formation.omega4': [0.1, 1.0]},
        'timing.neighbour_delay_steps': [20]})
    raw['grid']['fleet']['base'] = [os.path.join(ROOT, 'config', p) for p in
                                    ('paper.yaml', 'paper_ring16.yaml')]
    raw['base'] = os.path.join(ROOT, 'config', 'paper.yaml')
    path = tmp_path / 'network_cells.yaml'
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    result = api.run_campaign(str(path), out=str(tmp_path / 'out'), workers=1)
    assert not result.failed
    assert len(set(result.table().column('run').to_pylist())) == 4
    with open(tmp_path / 'out' / 'network_study.csv', encoding='utf-8') as stream:
        rows = {cell(r): r for r in csv.DictReader(stream)}
    with open(PUBLISHED, encoding='utf-8') as stream:
        published = {cell(r): r for r in csv.DictReader(stream)}
    assert len(rows) == 4
    statuses = set()
    for key, row in rows.items():
        ref = published[key]
        assert row['status'] == ref['status'], key
        statuses.add(row['status'])
        for field in COMPARED:
            a, b = row[field], ref[field]
            assert (a == '') == (b == ''), (key, field)
            if a != '':
                assert math.isclose(float(a), float(b), rel_tol=0, abs_tol=1e-9), (key, field)
    assert statuses == {'completed', 'diverged'}
    report = (tmp_path / 'out' / 'report.md').read_text()
    assert 'delay margin [steps] at coupling w' in report
    assert (tmp_path / 'out' / 'network_study.png').stat().st_size > 10_000
