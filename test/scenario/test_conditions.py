"""The conditions table as a campaign (config/campaigns/conditions.yaml): each controller
under realistic.yaml and rotor_failure.yaml gives the published table
(docs/campaigns/conditions/conditions.json) again, to 1e-9."""

import json
import math
import os

import pytest

from quav_sim import api

from conftest import ROOT  # noqa: E402 - the repository root

pytestmark = pytest.mark.scenario
CAMPAIGN = os.path.join(ROOT, 'config', 'campaigns', 'conditions.yaml')
PUBLISHED = os.path.join(ROOT, 'docs', 'campaigns', 'conditions', 'conditions.json')


def _close(a, b, where):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _close(a[k], b[k], f'{where}.{k}')
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=0, abs_tol=1e-9), (where, a, b)
    else:
        assert a == b, (where, a, b)


def test_the_conditions_campaign_gives_the_published_table(tmp_path):
    result = api.run_campaign(CAMPAIGN, out=str(tmp_path), workers=1)
    assert not result.failed
    with open(tmp_path / 'conditions.json', encoding='utf-8') as stream:
        lines = json.load(stream)
    with open(PUBLISHED, encoding='utf-8') as stream:
        published = json.load(stream)
    assert [(r['scenario'], r['controller']) for r in lines] == [
        (s, c) for s in ('realistic', 'rotor_failure') for c in ('nussbaum', 'pid', 'afo')]
    for new, old in zip(lines, published):
        _close(new, old, f'{old["scenario"]}/{old["controller"]}')
    # The finding the table carries: on realistic actuators every controller loses quav1.
    assert all(r['diverged'] is not None and r['diverged']['agent'] == 'quav1' for r in lines)
    report = (tmp_path / 'report.md').read_text()
    assert '| realistic | nussbaum | diverges at 0.034 s' in report
