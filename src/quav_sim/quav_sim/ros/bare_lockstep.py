"""The bare lockstep ceiling: what rclpy and Fast DDS allow here with no computation at all.

A simulator publishes a ``nav_msgs/Odometry`` to each of ``n`` agents and waits for every
agent's ``geometry_msgs/WrenchStamped`` reply before the next step, exactly the exchange of
the real lockstep minus the maths, the detectors, the neighbour errors and the telemetry.
Both ends reuse one wait set and take serialized samples straight from the subscription, as
``quav_runtime.lockstep_node.spin_until_finished`` does. ``layout`` is ``per-agent`` (a
process per agent) or ``single`` (every node in one process).

With ``--errors`` each agent also sends a ``sensor_msgs/JointState`` of neighbour errors per
step, after its command, to its two ring neighbours (who take it and do nothing with it): the
middleware's share of the neighbour-error exchange the real controllers add (with d >= 1,
off the critical path, as in the real lockstep).

    python -m quav_sim.ros.bare_lockstep --agents 4 --steps 3000 --layout per-agent [--errors]
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

READY_TIMEOUT_S = 30.0


def _wait_set_loop(context, subs, callback, done, timeout_ns: int = int(os.environ.get("BARE_TIMEOUT_NS", 50_000_000))) -> None:
    """Wait on ``subs`` (raw) and call ``callback(index, data)`` until ``done()``."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, context.handle)
    while context.ok() and not done():
        wait_set.clear_entities()
        for sub in subs:
            wait_set.add_subscription(sub.handle)
        wait_set.wait(timeout_ns)
        if timeout_ns == 0:
            os.sched_yield()
        ready = wait_set.get_ready_entities('subscription')
        for i, sub in enumerate(subs):
            if sub.handle.pointer in ready:
                while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                    callback(i, taken[0])


def _nodes(agents: list[str], role: str, errors: bool = False):
    """(simulator parts, agent parts) for the agents this process hosts; with ``errors`` each
    agent part also has an errors publisher and its ring neighbours' errors subscriptions."""
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from quav_msgs_py.qos import CONTROL_QOS
    import rclpy
    context = rclpy.get_default_context()
    sim = None
    if role in ('simulator', 'all'):
        node = rclpy.create_node('bare_simulator')
        pubs = [node.create_publisher(Odometry, f'/{a}/state', CONTROL_QOS) for a in agents]
        subs = [node.create_subscription(WrenchStamped, f'/{a}/command', lambda m: None,
                                         CONTROL_QOS, raw=True) for a in agents]
        sim = (node, pubs, subs)
    hosted = agents if role == 'all' else ([] if role == 'simulator' else [role])
    agent_parts, error_parts = [], []
    for a in hosted:
        node = rclpy.create_node('bare_agent', namespace=f'/{a}')
        pub = node.create_publisher(WrenchStamped, f'/{a}/command', CONTROL_QOS)
        sub = node.create_subscription(Odometry, f'/{a}/state', lambda m: None, CONTROL_QOS,
                                       raw=True)
        agent_parts.append((node, pub, sub))
        if errors:
            i, n = agents.index(a), len(agents)
            neighbours = sorted({agents[(i - 1) % n], agents[(i + 1) % n]} - {a})
            error_parts.append((node.create_publisher(JointState, f'/{a}/formation_error',
                                                      CONTROL_QOS),
                                [node.create_subscription(JointState, f'/{b}/formation_error',
                                                          lambda m: None, CONTROL_QOS,
                                                          raw=True) for b in neighbours]))
    return context, sim, agent_parts, error_parts


def run_process(agents: list[str], role: str, steps: int, result_file: str,
                errors: bool = False) -> None:
    """One process of the bare lockstep: the simulator, one agent, or ``all``."""
    import rclpy
    from quav_msgs_py.converters import CommandWire, ErrorsWire, odometry_fields, StateWire
    rclpy.init()
    context, sim, agent_parts, error_parts = _nodes(agents, role, errors)
    error_wire = ErrorsWire()
    no_errors = np.zeros((5, 3))
    state_wires = [StateWire(a) for a in agents]
    command_wires = {a: CommandWire(a) for a in agents}
    state = np.zeros((len(agents), 12))
    quats, vels = odometry_fields(state)       # once: the bare loop does no maths per step
    progress = {'step': 0, 'replies': 0, 'answered': 0}
    stats = {}

    def publish_states(k: int) -> None:
        for i, (pub, wire) in enumerate(zip(sim[1], state_wires)):
            pub.publish(wire.encode(k * 1_000_000, state[i], quats[i], vels[i]))

    subs, handlers = [], []
    if sim is not None:
        subs += sim[2]
        handlers += [('command', i) for i in range(len(agents))]
    for j, (node, pub, sub) in enumerate(agent_parts):
        subs.append(sub)
        handlers.append(('state', j))
    for _, error_subs in error_parts:
        subs += error_subs
        handlers += [('errors', None)] * len(error_subs)

    def on_message(index: int, data: bytes) -> None:
        kind, j = handlers[index]
        if kind == 'state':
            node, pub, _ = agent_parts[j]
            agent = node.get_namespace().strip('/')
            stamp_ns = int.from_bytes(data[8:12], 'little') + 10**9 * int.from_bytes(
                data[4:8], 'little')
            pub.publish(command_wires[agent].encode(stamp_ns, 13.72, np.zeros(3)))
            if error_parts:
                error_parts[j][0].publish(error_wire.encode(stamp_ns, no_errors))
            progress['answered'] += 1
        elif kind == 'errors':
            pass
        else:
            progress['replies'] += 1
            if progress['replies'] == len(agents):
                progress['replies'] = 0
                progress['step'] += 1
                if progress['step'] < steps:
                    publish_states(progress['step'])

    if sim is not None:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while any(p.get_subscription_count() < 1 for p in sim[1]) or any(
                s.get_publisher_count() < 1 for s in sim[2]):
            if time.monotonic() > deadline:
                raise SystemExit('bare lockstep: agents not discovered')
            time.sleep(0.05)
        time.sleep(0.5)
        start = time.perf_counter()
        cpu0 = time.process_time()
        publish_states(0)
        _wait_set_loop(context, subs, on_message, lambda: progress['step'] >= steps)
        wall = time.perf_counter() - start
        stats = {'steps': steps, 'wall_s': wall, 'step_ms': wall / steps * 1e3,
                 'cpu_s': time.process_time() - cpu0}
    else:
        _wait_set_loop(context, subs, on_message,
                       lambda: progress['answered'] >= steps * len(agent_parts))
    usage = resource.getrusage(resource.RUSAGE_SELF)
    stats.update(role=role, cpu_total_s=usage.ru_utime + usage.ru_stime,
                 max_rss_mb=usage.ru_maxrss / 1024.0)
    with open(result_file, 'w', encoding='utf-8') as stream:
        json.dump(stats, stream)
    # The figures are out; a Fast DDS teardown that hangs (seen here, rarely) must not hold
    # the measurement up.
    os._exit(0)


def measure(n_agents: int, steps: int, layout: str, work_dir: str,
            period_s: float = 0.001, errors: bool = False) -> dict:
    """Run the bare lockstep once (with ``errors``: and the neighbour errors); returns its
    real-time factor at ``period_s`` and costs."""
    agents = [f'quav{i + 1}' for i in range(n_agents)]
    roles = ['all'] if layout == 'single' else ['simulator'] + agents
    os.makedirs(work_dir, exist_ok=True)
    from quav_sim.ros.processes import set_dds_profile
    env = dict(os.environ, QUAV_JIT='0')
    set_dds_profile(env, None)              # as a run on one host has it
    procs = []
    for role in roles:
        out = os.path.join(work_dir, f'bare-{role}.json')
        if os.path.exists(out):
            os.remove(out)
        procs.append((role, out, subprocess.Popen(
            [sys.executable, '-m', 'quav_sim.ros.bare_lockstep', '--role', role, '--agents',
             str(n_agents), '--steps', str(steps), '--result', out]
            + (['--errors'] if errors else []),
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            env=env)))
    results = []
    deadline = time.monotonic() + 600.0
    try:
        for role, out, proc in procs:
            _, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
            if proc.returncode != 0:
                raise RuntimeError(f'bare lockstep {role} failed: {err.decode()[-500:]}')
            with open(out, encoding='utf-8') as stream:
                results.append(json.load(stream))
    finally:
        for _, _, proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    sim = next(r for r in results if 'wall_s' in r)
    return {'agents': n_agents, 'layout': layout, 'steps': steps, 'errors': errors,
            'step_ms': sim['step_ms'], 'rtf': period_s * 1e3 / sim['step_ms'],
            'cpu_s': sum(r['cpu_total_s'] for r in results),
            'rss_mb': sum(r['max_rss_mb'] for r in results)}


def main() -> None:
    """Command line: run one process (``--role``) or a whole measurement."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--agents', type=int, default=4)
    parser.add_argument('--steps', type=int, default=3000)
    parser.add_argument('--layout', choices=('per-agent', 'single'), default='per-agent')
    parser.add_argument('--errors', action='store_true',
                        help='also the neighbour errors (ring neighbours, one per step)')
    parser.add_argument('--role', help='internal: the process to run')
    parser.add_argument('--result', help='internal: where the process writes its figures')
    parser.add_argument('--work-dir', default='/tmp/quav_bare_lockstep')
    args = parser.parse_args()
    agents = [f'quav{i + 1}' for i in range(args.agents)]
    if args.role:
        run_process(agents, args.role, args.steps, args.result, args.errors)
        return
    print(json.dumps(measure(args.agents, args.steps, args.layout, args.work_dir,
                             errors=args.errors)))


if __name__ == '__main__':
    main()
