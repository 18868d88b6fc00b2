"""One run spread over several hosts (run_formation.py --nodes): on loopback, and on a real
network of three network namespaces joined by veth pairs and a bridge, clean and faulty
(random loss, a bandwidth cap, the cable out for a while and for too long)."""

import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import RUN_FORMATION, ROOT, run_cli
from ros.conftest import assert_traces_agree, free_domain
from ros.netns import Network, why_not_available
from quav_core.trace_store import RawTrace

DURATION_S = '2'
PAPER_5MS = os.path.join(ROOT, 'config', 'paper_5ms.yaml')
HOSTS = {'a': 'simulator,recorder', 'b': 'quav1,quav2', 'c': 'quav3,quav4'}


@pytest.fixture(scope='module')
def solo_trace(tmp_path_factory):
    """The run in process with the distributed delay (d = 1): what every spread run equals."""
    path = tmp_path_factory.mktemp('solo') / 'solo.npz'
    proc = run_cli('--in-process', '--no-progress', '--duration', DURATION_S,
                   '--set', 'timing.neighbour_delay_steps=1', '--trace', str(path))
    assert proc.returncode == 0, proc.stderr
    return np.load(path)


def host_command(nodes: str, run_id: str, domain: int, run_dir, *extra: str) -> list[str]:
    return [sys.executable, RUN_FORMATION, '--no-progress', '--layout', 'per-agent',
            '--duration', DURATION_S, '--nodes', nodes, '--run-id', run_id,
            '--domain-id', str(domain), '--run-dir', str(run_dir), *extra]


def sim_progress_s(run_dir) -> float:
    """Sim time the simulator has reached (its progress file), 0 before it steps."""
    try:
        with open(os.path.join(run_dir, 'progress'), encoding='utf-8') as stream:
            return float(stream.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 0.0


def finish(procs: dict, timeout_s: float = 240.0) -> dict:
    """(exit code, stdout, stderr) of every host's launcher; on a timeout, kill what is left
    and fail with what every host had said."""
    out = {}
    deadline = time.monotonic() + timeout_s
    try:
        for host, proc in procs.items():
            o, e = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
            out[host] = (proc.returncode, o, e)
    except subprocess.TimeoutExpired:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
        said = {host: proc.communicate() for host, proc in procs.items() if host not in out}
        pytest.fail(f'not every host ended within {timeout_s:.0f} s:\n' + '\n'.join(
            f'host {host} ({"ended " + str(out[host][0]) if host in out else "killed"}):\n'
            + (out[host][2] if host in out else said[host][1] or '') for host in procs))
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return out


def test_a_run_on_two_launchers_of_one_host_equals_the_run_in_process(tmp_path, solo_trace):
    """The simulator and two agents under one launcher, two agents under another (loopback):
    the owner's trace and summary are those of the run in process, the other launcher exits 0
    with the run's status. The domain check lets the other host's nodes be, but refuses a
    third launcher for nodes already there."""
    domain, run_id = free_domain(), 'loopback-1'
    owner_dir, member_dir = tmp_path / 'owner', tmp_path / 'member'
    trace, summary = tmp_path / 'run.npz', tmp_path / 'run.json'
    procs = {'member': subprocess.Popen(host_command('quav3,quav4', run_id, domain, member_dir),
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True, cwd=ROOT)}
    # Once the member's nodes exist (their trace parts are opened as they are built), they
    # are on the domain.
    deadline = time.monotonic() + 60
    while not all(os.path.exists(member_dir / 'trace_parts' / f'quav4__{kind}' / 'layout.json')
                  for kind in ('controller', 'fault_detector')):
        assert time.monotonic() < deadline and procs['member'].poll() is None
        time.sleep(0.1)
    twice = subprocess.run(host_command('quav4', run_id, domain, tmp_path / 'twice'),
                           capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert twice.returncode == 2, twice.stderr
    assert f'ROS_DOMAIN_ID={domain} already has nodes of another run (/quav4/' in twice.stderr
    procs['owner'] = subprocess.Popen(
        host_command('simulator,quav1,quav2', run_id, domain, owner_dir, '--trace', str(trace),
                     '--summary', str(summary)),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    results = finish(procs)
    assert results['owner'][0] == 0, results['owner'][2]
    assert results['member'][0] == 0, results['member'][2]
    assert f'run {run_id} complete (2000 of 2000 steps)' in results['member'][1]
    assert_traces_agree(solo_trace, np.load(trace))
    s = json.loads(summary.read_text())
    assert s['missing_trace_parts'] == [] and s['run_id'] == run_id
    assert s['nodes_here'] == ['/simulator', '/quav1/controller', '/quav1/fault_detector',
                               '/quav2/controller', '/quav2/fault_detector']


def test_a_real_time_run_that_diverges_ends_on_every_launcher(tmp_path):
    """In real time the simulator integrates steps past the one the controllers diverged at
    (their last commands held until the non-finite ones come): the controllers that diverged
    end with the run, so that a launcher without the simulator ends too, sends its trace parts
    and says the run diverged (test/plugins/diverging_controller.py: every controller fails
    at its 200th step, 20 ms late). Once a member host waited for ever here."""
    domain, run_id = free_domain(), 'rtdiverge'
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.join(ROOT, 'test', 'plugins')]
        + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    summary = tmp_path / 'run.json'
    extra = ('--config', PAPER_5MS, '--timing', 'realtime', '--duration', '3',
             '--set', 'controller.type=diverging_controller:DivergingNussbaum')
    procs = {'member': subprocess.Popen(
        host_command('quav3,quav4', run_id, domain, tmp_path / 'member', *extra),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)}
    procs['owner'] = subprocess.Popen(
        host_command('simulator,quav1,quav2', run_id, domain, tmp_path / 'owner',
                     '--summary', str(summary), *extra),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
    results = finish(procs, timeout_s=120.0)
    assert results['owner'][0] == 3, results['owner'][2]
    assert results['member'][0] == 3, results['member'][2]
    s = json.loads(summary.read_text())
    assert s['diverged']['what'] == 'made to diverge by the test', s['diverged']
    assert s['missing_trace_parts'] == []
    # The simulator went on past the controllers' step 199 (the non-finite commands late).
    steps_done = s['realtime']['steps']
    assert steps_done > 200, steps_done
    assert f'run {run_id} diverged ({steps_done} of 600 steps)' in results['member'][2]


def test_a_run_id_that_reads_as_a_number_stays_a_string(tmp_path):
    """rcl parses a bare 641190999e35 as a double: the params file quotes every string (an
    automatic run id of hex digits hit it once)."""
    proc = run_cli('--no-progress', '--layout', 'single', '--duration', '0.2',
                   '--run-id', '641190999e35', '--summary', str(tmp_path / 's.json'),
                   timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / 's.json').read_text())['run_id'] == '641190999e35'


@pytest.mark.parametrize('args, message', [
    (['--nodes', 'quav1'], '--nodes: give every host of the run the same --run-id ID'),
    (['--nodes', 'quav9', '--run-id', 'x'], "--nodes: no process 'quav9' in the per-agent "
     'layout; expected some of simulator, quav1, quav2, quav3, quav4'),
    (['--nodes', 'recorder,quav1', '--run-id', 'x', '--record', 'bag'],
     '--record: written by the host of the simulator'),
    (['--nodes', 'quav1', '--run-id', 'x', '--layout', 'single'],
     '--nodes: the single layout runs every node in one process'),
    (['--nodes', 'simulator', '--run-id', 'a b'], "--run-id: got 'a b', expected 1-64"),
    (['--nodes', 'quav1,,quav2', '--run-id', 'x'], "--nodes: an empty name in 'quav1,,quav2'"),
    (['--peers', 'h1,', '--run-id', 'x'], "--peers: an empty host in 'h1,'"),
])
def test_bad_host_options_are_refused_in_one_line(tmp_path, args, message):
    layout = [] if '--layout' in args else ['--layout', 'per-agent']
    proc = run_cli('--no-progress', '--duration', '1', *layout, *args, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr


# -- three hosts on a real network --------------------------------------------------------------

@pytest.fixture(scope='module')
def network():
    reason = why_not_available()
    if reason:
        pytest.skip(f'three-host tests need network namespaces: {reason}')
    with Network(list(HOSTS)) as net:
        yield net
    assert net.leftovers() == []


def spread_run(net: Network, tmp_path, name: str, *extra: str, during=None,
               start_at_s: float = 0.5, record: bool = True):
    """The simulator and (with ``record``) the recorder on host a, quav1-2 on b, quav3-4 on
    c, each host finding the others by --peers; ``during(net, owner_run_dir)`` is called once
    the simulator has stepped ``start_at_s`` of sim time. Returns (results per host, owner's
    paths, wall s)."""
    domain = free_domain()
    paths = {'trace': tmp_path / f'{name}.npz', 'summary': tmp_path / f'{name}.json',
             'bag': tmp_path / f'{name}_bag', 'run_dir': tmp_path / f'{name}_a'}
    procs = {}
    started = time.monotonic()
    for host in ('b', 'c', 'a'):
        peers = ','.join(net.address[h] for h in HOSTS if h != host)
        own = (['--trace', str(paths['trace']), '--summary', str(paths['summary'])]
               + (['--record', str(paths['bag'])] if record else []) if host == 'a' else [])
        run_dir = paths['run_dir'] if host == 'a' else tmp_path / f'{name}_{host}'
        nodes = HOSTS[host] if record or host != 'a' else 'simulator'
        procs[host] = net.run(host, host_command(nodes, name, domain, run_dir,
                                                 '--peers', peers, *own, *extra),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              cwd=ROOT)
    try:
        if during is not None:
            deadline = time.monotonic() + 120
            while sim_progress_s(paths['run_dir']) < start_at_s:
                assert time.monotonic() < deadline, 'the spread run did not start stepping'
                assert procs['a'].poll() is None, procs['a'].communicate()[1]
                time.sleep(0.05)
            during(net, paths['run_dir'])
    finally:
        results = finish(procs)
    return results, paths, time.monotonic() - started


def assert_completed(results, paths, solo_trace) -> None:
    for host, (code, out, err) in results.items():
        assert code == 0, f'host {host}: {err}'
    assert_traces_agree(solo_trace, np.load(paths['trace']))
    summary = json.loads(paths['summary'].read_text())
    assert summary['missing_trace_parts'] == []
    assert os.path.exists(paths['bag'] / 'metadata.yaml')


def longest_step_wall_s(run_dir) -> float:
    sim = RawTrace(os.path.join(run_dir, 'trace_parts', 'simulator'))
    return float(sim.read('step_wall_s', 0, sim.rows).max())


WALL_S: dict[str, float] = {}      # wall time of each three-host case, for the slow-downs


def stepping_s(paths) -> float:
    """Wall time of the stepping alone (the simulator's, in the summary) [s]."""
    return json.loads(paths['summary'].read_text())['wall_s']


def test_three_hosts_equal_the_run_in_process(network, tmp_path, solo_trace):
    results, paths, wall = spread_run(network, tmp_path, 'clean')
    assert_completed(results, paths, solo_trace)
    WALL_S['clean'] = wall
    WALL_S['clean_stepping'] = stepping_s(paths)
    for host in 'bc':
        assert 'run clean complete (2000 of 2000 steps)' in results[host][1]


def test_three_hosts_with_five_percent_loss_complete_unchanged(network, tmp_path, solo_trace):
    """nftables drops 5 % of host b's packets both ways: reliable QoS resends."""
    if shutil.which('nft') is None:
        pytest.skip("nftables' nft is not installed (scripts/setup.sh installs it as root)")
    network.drop_percent('b', 5)
    try:
        results, paths, wall = spread_run(network, tmp_path, 'loss')
        dropped = network.dropped_packets('b')
    finally:
        subprocess.run(network.command('b', ['nft', 'delete', 'table', 'inet', 'quavloss']))
    assert_completed(results, paths, solo_trace)
    assert dropped > 100          # the loss was real
    print(f'5 % loss on one host ({dropped} packets dropped): {wall:.1f} s against '
          f'{WALL_S.get("clean", float("nan")):.1f} s clean; stepping {stepping_s(paths):.1f} s '
          f'against {WALL_S.get("clean_stepping", float("nan")):.1f} s')


def test_three_hosts_in_real_time_lose_what_the_network_loses(network, tmp_path):
    """distributed.timing realtime across the three hosts (config/paper_5ms.yaml, 10 s), with
    nftables dropping 5 % of the packets between host b (quav1, quav2) and host c (quav3,
    quav4), both ways: the neighbour errors on the four edges between them travel there, read
    best effort, and nothing else of the run does (states and commands go to and from host a).
    The run completes on every host; the loss each of those edges measured is about 5 % (a
    binomial count of ~2000 samples: 3 % to 7.5 %), the edges within a host lose (almost)
    nothing, and every state was integrated on the wall clock."""
    if shutil.which('nft') is None:
        pytest.skip("nftables' nft is not installed (scripts/setup.sh installs it as root)")
    network.drop_percent('b', 5, peer='c')
    try:
        results, paths, _ = spread_run(network, tmp_path, 'rtloss', '--config', PAPER_5MS,
                                       '--timing', 'realtime', '--duration', '10',
                                       record=False)
        dropped = network.dropped_packets('b')
    finally:
        subprocess.run(network.command('b', ['nft', 'delete', 'table', 'inet', 'quavloss']))
    for host, (code, out, err) in results.items():
        assert code == 0, f'host {host}: {err}'
    summary = json.loads(paths['summary'].read_text())
    assert summary['missing_trace_parts'] == [] and summary['completed']
    block = summary['realtime']
    assert block['steps'] == 2000
    assert dropped > 200                     # the loss was real
    across = {'quav2->quav3', 'quav3->quav2', 'quav4->quav1', 'quav1->quav4'}
    assert across < set(block['edges'])
    for name, edge in block['edges'].items():
        fraction = edge['lost'] / edge['due']
        if name in across:
            assert 0.03 <= fraction <= 0.075, (name, edge['lost'], edge['due'])
        else:
            assert fraction < 0.01, (name, edge['lost'], edge['due'])
    print('real time across three hosts, 5 % loss between b and c: ' + block['line'])


def test_three_hosts_through_a_bandwidth_cap_complete_unchanged(network, tmp_path, solo_trace):
    """tc tbf caps host b's cable at 5 Mbit/s both ways."""
    network.rate_limit('b', '5mbit')
    try:
        results, paths, wall = spread_run(network, tmp_path, 'cap')
    finally:
        for ns, dev in ((network.ns('b'), network.dev('b')),
                        (network.bridge_ns, network.bridge_dev('b'))):
            subprocess.run(['ip', 'netns', 'exec', ns, 'tc', 'qdisc', 'del', 'dev', dev, 'root'])
    assert_completed(results, paths, solo_trace)
    print(f'5 Mbit/s cap on one host: {wall:.1f} s against '
          f'{WALL_S.get("clean", float("nan")):.1f} s clean; stepping {stepping_s(paths):.1f} s '
          f'against {WALL_S.get("clean_stepping", float("nan")):.1f} s')


def test_three_hosts_with_a_delay_complete_unchanged(network, tmp_path, solo_trace):
    reason = network.add_delay('b', '2ms')
    if reason:
        pytest.skip(f'no 2 ms delay case: {reason}')
    try:
        results, paths, wall = spread_run(network, tmp_path, 'delay')
    finally:
        subprocess.run(['ip', 'netns', 'exec', network.ns('b'), 'tc', 'qdisc', 'del', 'dev',
                        network.dev('b'), 'root'])
    assert_completed(results, paths, solo_trace)


def test_a_cable_out_for_three_seconds_stalls_the_lockstep_and_loses_nothing(
        network, tmp_path, solo_trace):
    def pull_cable(net, run_dir):
        net.link_down('c')
        time.sleep(3.0)
        net.link_up('c')
    results, paths, wall = spread_run(network, tmp_path, 'outage', during=pull_cable)
    assert_completed(results, paths, solo_trace)
    # The lockstep really waited for host c: one step took about as long as the outage.
    assert longest_step_wall_s(paths['run_dir']) > 2.5


def test_a_cable_out_for_longer_than_the_lockstep_timeout_ends_the_run_named(
        network, tmp_path):
    """Host c's cable out for 6 s with a 2 s lockstep timeout: the owner ends with exit 1
    naming host c's nodes, and keeps the summary, trace and bag of the steps reached; the
    other hosts exit 1 (the run failed, or the simulator was lost)."""
    def pull_cable(net, run_dir):
        net.link_down('c')
        time.sleep(6.0)
        net.link_up('c')
    results, paths, wall = spread_run(network, tmp_path, 'cut', '--set',
                                      'distributed.lockstep_timeout_s=2', during=pull_cable)
    code, out, err = results['a']
    assert code == 1, err
    # It names what the step waited for: host c's nodes, and only those.
    named = err.split('waited more than 2 s for: ')[1].splitlines()[0]
    assert named and all(name.split('/')[1] in ('quav3', 'quav4')
                         for name in named.split(', ')), err
    summary = json.loads(paths['summary'].read_text())
    assert 0 < summary['duration_s'] < 2.0 and 'waited more than 2 s' in summary['failure']
    # Host c's trace parts arrive if its cable is back before the owner stops waiting for
    # them; the others' always do.
    assert {name.split('/')[1] for name in summary['missing_trace_parts']} <= {'quav3', 'quav4'}
    trace = np.load(paths['trace'])
    assert len(trace['t_s']) == round(summary['duration_s'] / 1e-3)
    assert os.path.exists(paths['bag'] / 'metadata.yaml')
    assert results['b'][0] == 1 and 'run cut failed' in results['b'][2], results['b'][2]
    assert results['c'][0] == 1, results['c'][2]
    assert 'lost the simulator' in results['c'][2] or 'run cut failed' in results['c'][2]
