"""The launcher's domain check: it takes the probe's answer without waiting for the probe's
ROS teardown (which can hang on a loaded host), and a stop requested meanwhile ends it at
once (Ctrl-C while a run starts)."""

import os
import time

import pytest

from conftest import ROOT
from quav_sim.ros.domain_probe import probe_domain, StartInterrupted

ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.join(ROOT, 'test', 'plugins'),
                                                   os.environ.get('PYTHONPATH', '')]))


def test_the_answer_is_taken_without_waiting_for_the_teardown():
    start = time.monotonic()
    found = probe_domain(ENV, [], module='slow_probe')
    assert found == ['/quav1/controller']
    assert time.monotonic() - start < 5.0          # not the probe's 60 s


def test_a_stop_request_ends_a_silent_probe_at_once():
    start = time.monotonic()
    asked = []

    def should_stop():
        asked.append(time.monotonic())
        return 'SIGINT' if time.monotonic() - start > 0.5 else None
    with pytest.raises(StartInterrupted, match='stopped by SIGINT before the run started'):
        probe_domain(ENV, ['silent'], should_stop, module='slow_probe')
    assert time.monotonic() - start < 3.0
    assert len(asked) > 3                          # asked while it waited
