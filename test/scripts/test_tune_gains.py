"""scripts/tune_gains.py: the table, --write into a preset, bad input."""

import shutil
import subprocess
import sys

from quav_controller.gain_design import design_gains
from quav_core.config import load_scenario, read_yaml, VEHICLES_DIR

from conftest import PAPER_YAML, ROOT

SCRIPT = f'{ROOT}/scripts/tune_gains.py'


def run_cli(*args):
    return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


def test_write_puts_the_designed_gains_into_the_preset(tmp_path):
    preset = tmp_path / 'hb.yaml'
    shutil.copy(f'{VEHICLES_DIR}/hummingbird.yaml', preset)
    text = preset.read_text()
    done = run_cli(SCRIPT, str(preset), '--write')
    assert done.returncode == 0, done.stderr
    assert 'wrote the gains of' in done.stdout
    written = read_yaml(str(preset))
    sc = load_scenario(PAPER_YAML, [f'vehicle={{preset: {preset}}}', 'rotors.enabled=true'])
    d = design_gains(sc)
    assert written['controller'] == d.controller_section()
    # The rest of the file, comments included, is kept; writing again changes nothing.
    assert preset.read_text().startswith(text.split('controller:')[0])
    again = run_cli(SCRIPT, str(preset), '--write')
    assert again.returncode == 0 and read_yaml(str(preset)) == written


def test_bad_input_is_one_line_and_exit_2():
    for args in (['nope'], ['--fraction', '2'], ['--fraction', '-1']):
        done = run_cli(SCRIPT, *args)
        assert done.returncode == 2, (args, done.stderr)
        assert done.stderr.count('\n') == 1 and 'tune_gains.py: error:' in done.stderr
