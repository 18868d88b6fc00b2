"""What produced a run, so that any output can be traced back and rerun: the resolved scenario
(every value after the vehicle preset and the overrides) and its hash, the file and the
overrides as given, the seed, the scoring windows, the code (version, git commit, whether the
tree had changes), the versions of Python and the numeric and ROS packages, the host and the
start time.

``provenance`` builds it once per run (the launcher and the API), the summary carries it as
``provenance``, the trace file inside its ``metadata_json``, the bag as a custom metadata key,
every campaign row as ``provenance.*`` columns; ``scenario_from_provenance`` gives the scenario
back (``run_formation.py --replay SUMMARY.json``).
"""

import datetime
import functools
import hashlib
import importlib.metadata
import json
import os
import platform
import socket
import subprocess

from quav_core.config import resolve_delay, Scenario, scenario_from_dict, scenario_to_dict
from quav_core.errors import ConfigError

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__))))))
# The distributions whose versions a run names (those present; rclpy only where installed).
PACKAGES = ('numpy', 'scipy', 'numba', 'rclpy', 'rosbags', 'quav_sim')


def scenario_sha256(resolved: dict) -> str:
    """SHA-256 of the canonical JSON of a resolved scenario mapping."""
    text = json.dumps(resolved, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()


@functools.lru_cache(maxsize=1)
def code_and_versions() -> dict:
    """The code's version and git state and the package versions (the same for every run of a
    process: computed once)."""
    code = {'version': _version('quav_sim'), 'commit': None, 'dirty': None}
    try:
        commit = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=ROOT, capture_output=True,
                                text=True, timeout=10)
        status = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                                cwd=ROOT, capture_output=True, text=True, timeout=10)
        if commit.returncode == 0 and status.returncode == 0:
            code['commit'] = commit.stdout.strip()
            code['dirty'] = bool(status.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass                                  # not a git checkout: the version says enough
    versions = {'python': platform.python_version()}
    for name in PACKAGES:
        version = _version(name)
        if version is not None:
            versions[name] = version
    return {'code': code, 'versions': versions, 'host': socket.gethostname()}


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def provenance(scenario: Scenario, config: str | None = None, overrides=(),
               windows=None, distributed: bool | None = None) -> dict:
    """The provenance of a run of ``scenario``, loaded from the file ``config`` with
    ``overrides`` (``key=value`` texts, in order) and scored over ``windows``; with
    ``distributed`` given, ``timing.neighbour_delay_steps: auto`` is resolved to the delay the
    run used (so that a replay in the other mode computes the same thing)."""
    if distributed is not None:
        scenario = resolve_delay(scenario, distributed)
    resolved = scenario_to_dict(scenario)
    where = None
    if config is not None:
        path = os.path.abspath(config)
        where = os.path.relpath(path, ROOT) if path.startswith(ROOT + os.sep) else path
    return {
        'scenario_name': scenario.name,
        'config': where,
        'overrides': list(overrides),
        'overridden': bool(overrides),
        'scenario_sha256': scenario_sha256(resolved),
        'seed': scenario.seed,
        'windows': None if windows is None else [list(w) for w in windows],
        **code_and_versions(),
        'started_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec='seconds'),
        'resolved_scenario': resolved,
    }


def scenario_label(prov: dict) -> str:
    """The scenario's name as outputs show it: ``paper``, or ``paper (modified: 2
    overrides)`` when the file's values were overridden."""
    n = len(prov['overrides'])
    if not n:
        return prov['scenario_name']
    return f"{prov['scenario_name']} (modified: {n} override{'s' if n > 1 else ''})"


def scenario_from_provenance(summary: dict, where: str = '--replay') -> tuple[Scenario, list]:
    """The scenario and the scoring windows of a run from its summary (ConfigError when the
    summary has no provenance or its scenario no longer validates)."""
    prov = summary.get('provenance') if isinstance(summary, dict) else None
    if not isinstance(prov, dict) or not isinstance(prov.get('resolved_scenario'), dict):
        raise ConfigError(where, 'a summary without provenance',
                          'the summary JSON of a run (its provenance.resolved_scenario)')
    resolved = prov['resolved_scenario']
    if prov.get('scenario_sha256') not in (None, scenario_sha256(resolved)):
        raise ConfigError(where, prov.get('scenario_sha256'),
                          'the hash of its resolved scenario (the summary was edited)')
    scenario = scenario_from_dict(json.loads(json.dumps(resolved)))
    return scenario, prov.get('windows')
