"""The nodes answer their parameter services while the run steps, in every layout, and the
run's numbers do not change: an rclpy client in another process, as `ros2 param` does. The
simulator's /simulator/start refuses a run not started --paused."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import run_cli
from ros.conftest import assert_traces_agree, free_domain, launcher, wait_for_running

pytestmark = pytest.mark.ros

# A separate process on the run's domain: list, get, describe and set on each node, timed.
CLIENT = r'''
import json, sys, time
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters

rclpy.init()
node = rclpy.create_node('param_probe')
out = {}
for target in sys.argv[1:]:
    res = {}
    for kind, srv in (('list', ListParameters), ('get', GetParameters),
                      ('describe', DescribeParameters), ('set', SetParameters)):
        client = node.create_client(srv, f'{target}/{kind}_parameters')
        if not client.wait_for_service(timeout_sec=10.0):
            res[kind] = {'error': 'no service'}
            continue
        req = srv.Request()
        if kind == 'get':
            req.names = ['scenario_file', 'use_sim_time']
        elif kind == 'describe':
            req.names = ['scenario_file']
        elif kind == 'set':
            req.parameters = [Parameter(name='trace_dir', value=ParameterValue(
                type=ParameterType.PARAMETER_STRING, string_value='/tmp/elsewhere'))]
        start = time.monotonic()
        future = client.call_async(req)
        rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
        took = time.monotonic() - start
        r = future.result()
        if r is None:
            res[kind] = {'error': 'no answer in 10 s', 's': took}
        elif kind == 'list':
            res[kind] = {'names': list(r.result.names), 's': took}
        elif kind == 'get':
            res[kind] = {'values': [v.string_value if v.type == 4 else v.bool_value
                                    for v in r.values], 's': took}
        elif kind == 'describe':
            res[kind] = {'descriptions': [d.description for d in r.descriptors], 's': took}
        else:
            res[kind] = {'results': [(x.successful, x.reason) for x in r.results], 's': took}
    out[target] = res
from std_srvs.srv import Trigger
client = node.create_client(Trigger, '/simulator/start')   # the start of a paused run
if client.wait_for_service(timeout_sec=10.0):
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
    r = future.result()
    out['start'] = ({'success': r.success, 'message': r.message} if r is not None
                    else {'error': 'no answer in 10 s'})
else:
    out['start'] = {'error': 'no service'}
print(json.dumps(out))
'''


def read_progress(run_dir) -> float:
    with open(os.path.join(run_dir, 'progress'), encoding='utf-8') as stream:
        return float(stream.read().split()[0])


# Simulated seconds per layout, so that the run outlasts the client (about 5 s of wall time
# here): the single process steps at about real time, the others at a third of it.
DURATION_S = {'per-node': 6, 'per-agent': 6, 'single': 20}


@pytest.mark.parametrize('layout', ['per-node', 'per-agent', 'single'])
def test_parameter_services_answer_during_a_run(tmp_path, layout):
    domain = free_domain()
    duration = str(DURATION_S[layout])
    run_dir, trace = tmp_path / 'run', tmp_path / 'ds.npz'
    proc = launcher('--layout', layout, '--duration', duration, '--domain-id', str(domain),
                    '--run-dir', str(run_dir), '--trace', str(trace),
                    '--set', 'timing.neighbour_delay_steps=1')
    try:
        wait_for_running(str(run_dir))
        before = read_progress(run_dir)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        client = subprocess.run([sys.executable, '-c', CLIENT, '/simulator',
                                 '/quav1/controller', '/quav2/fault_detector'],
                                capture_output=True, text=True, timeout=120, env=env)
        assert client.returncode == 0, client.stderr
        during = read_progress(run_dir)
        # If so, the nodes may have gone while the client asked: then no answer is expected.
        ended = 'the run ended before the client was done' if proc.poll() is not None else ''
        out, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert during > before, 'the run must have been stepping while the services answered'
    answers = json.loads(client.stdout)
    # The run was not started --paused: its start service refuses, and says why.
    assert answers.pop('start') == {'success': False,
                                    'message': 'the run was not started paused'}, ended
    slowest = max(res[k]['s'] for res in answers.values() for k in res if 's' in res[k])
    print(f'{layout}: slowest parameter service answer {slowest * 1e3:.1f} ms; progress '
          f'{before} when the client started, {during} when it was done')
    for target, res in answers.items():
        for kind in ('list', 'get', 'describe', 'set'):
            assert 'error' not in res[kind], (target, kind, res[kind], ended)
            assert res[kind]['s'] < 1.0, (target, kind, res[kind]['s'])
        assert {'scenario_file', 'trace_dir', 'use_sim_time'} <= set(res['list']['names'])
        # use_sim_time stays false: the nodes take sim time from the stamped messages.
        assert res['get']['values'][0].endswith('.yaml') and res['get']['values'][1] is False
        assert 'scenario YAML' in res['describe']['descriptions'][0]
        (ok, reason), = res['set']['results']
        assert not ok and 'fixed for the run' in reason, (target, reason)
    # The numbers are those of the run in process.
    ref = tmp_path / 'ip.npz'
    ip = run_cli('--in-process', '--no-progress', '--duration', duration, '--trace', str(ref),
                 '--set', 'timing.neighbour_delay_steps=1')
    assert ip.returncode == 0, ip.stderr
    assert_traces_agree(np.load(ref), np.load(trace))
