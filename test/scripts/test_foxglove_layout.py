"""docs/foxglove_layout.json against the panel configuration types of the Foxglove Studio
code base (its open-source continuation Lichtblick: ``panels/Plot/config.ts``,
``panels/StateTransitions/types.ts``, ``panels/ThreeDeeRender``) and against the topics and
fields a recorded bag of this system holds. The layout was not opened in the app here."""

import json
import os
import re

from quav_msgs_py.converters import RESIDUAL_FIELDS
from quav_msgs_py.topics import recorded_topics

from conftest import ROOT

LAYOUT = os.path.join(ROOT, 'docs', 'foxglove_layout.json')
TIMESTAMP_METHODS = {'receiveTime', 'headerStamp'}
PATH = re.compile(r'^(/[A-Za-z0-9_/]+)\.([a-z_]+)(?:\[(\d+)\])?$')


def load():
    with open(LAYOUT, encoding='utf-8') as stream:
        return json.load(stream)


def panels_in(tree) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    assert tree['direction'] in ('row', 'column') and 0 < tree['splitPercentage'] < 100
    return panels_in(tree['first']) + panels_in(tree['second'])


def test_the_layout_tree_shows_every_configured_panel_once():
    layout = load()
    assert set(layout) >= {'configById', 'layout'}
    shown = panels_in(layout['layout'])
    assert sorted(shown) == sorted(layout['configById'])
    assert {p.split('!')[0] for p in shown} == {'3D', 'Plot', 'StateTransitions'}


def message_paths(layout) -> list[tuple[str, dict]]:
    return [(panel, path) for panel, config in layout['configById'].items()
            for path in config.get('paths', [])]


def test_plot_and_state_paths_have_the_fields_their_panels_need():
    layout = load()
    for panel, path in message_paths(layout):
        assert isinstance(path['value'], str) and path['timestampMethod'] in TIMESTAMP_METHODS
        if panel.startswith('Plot'):
            assert isinstance(path['enabled'], bool)
    for panel, config in layout['configById'].items():
        if panel.startswith(('Plot', 'StateTransitions')):
            assert isinstance(config['isSynced'], bool)
        if panel.startswith('Plot'):
            assert config['xAxisVal'] in ('timestamp', 'index', 'custom', 'currentCustom')


def test_every_path_names_a_recorded_topic_and_a_field_it_carries():
    agents = ('quav1', 'quav2', 'quav3', 'quav4')
    recorded = {spec.name: spec for spec in recorded_topics(agents)}
    layout = load()
    for panel, path in message_paths(layout):
        match = PATH.match(path['value'])
        assert match, path['value']
        topic, field, index = match.groups()
        assert topic in recorded, topic
        if topic.endswith('/residual'):
            assert field == 'position' and int(index) in (RESIDUAL_FIELDS.index('norm'),
                                                          RESIDUAL_FIELDS.index('threshold'))
        elif topic.endswith('/fault_alarm'):
            assert field == 'level' and index is None
        else:
            raise AssertionError(f'{panel}: unexpected path {path["value"]}')
    three_d = layout['configById']['3D!formation']
    assert set(three_d['topics']) == {'/formation/markers'} and three_d['followTf'] == 'world'
    assert '/formation/markers' in recorded
