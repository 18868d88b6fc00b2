#!/usr/bin/env python3
"""Print every agent's fault alarm as it arrives, like ``ros2 topic echo /quav1/fault_alarm``.

    ROS_DOMAIN_ID=N echo_alarms.py [--agents quav1 quav2 ...] [--count K] [--timeout S]

Alarm topics are latched (reliable, transient local, depth 1): started before, during or
after an alarm, it prints the current state of each agent, then every change. Without
--agents it finds every ``/<agent>/fault_alarm`` topic on the domain as it appears. With the
fault diagnosis on (detector.diagnosis) it prints ``/<agent>/fault_diagnosis`` too: the isolated
rotor or virtual input and the estimated effectiveness of each. With
``--on-agent-loss continue`` it prints every agent the simulator loses (``/formation/lost``:
who, when, why). Uses the
environment's ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE (set them as the run did; the
launcher prints the domain in its summary JSON). Once it listens it says so on stderr (a script
that starts it before a run waits for that line: a latched state changed before it listened is
seen only as it is now). Listening, it still has to be matched with the run's publishers, which
DDS does in a tenth of a second to a few seconds: to see a run's states from its first step,
start the run with run_formation.py --paused and start it (start_run.py) once this prints.
"""

import argparse
import os
import sys
import time

EXIT_OK, EXIT_TIMEOUT = 0, 1
LISTENING = 'echo_alarms.py: listening'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='echo_alarms.py', description=__doc__.split('\n\n')[0])
    parser.add_argument('--agents', nargs='*', help='agents to follow (default: discover)')
    parser.add_argument('--count', type=int, default=0,
                        help='exit after this many alarm, diagnosis and lost-agent messages '
                             '(default: run until Ctrl-C)')
    parser.add_argument('--timeout', type=float, default=0.0,
                        help='exit with code 1 after this many seconds (default: never)')
    args = parser.parse_args(argv)

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import ExternalShutdownException

    from quav_msgs_py import names
    from quav_msgs_py.converters import lost_agents_of, status_values
    from quav_msgs_py.qos import LATCHED_MANY_QOS

    level_names = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
    rclpy.init()
    node = rclpy.create_node('echo_alarms')
    subs = {}
    received = [0]

    def on_alarm(topic: str, msg: DiagnosticStatus) -> None:
        values = status_values(msg)
        level = level_names.get(msg.level[0] if isinstance(msg.level, bytes) else msg.level, '?')
        extra = ''
        if values.get('alarm') == 'True':
            extra = (f" detected_s={float(values['detected_s']):.3f}"
                     f" residual={float(values['residual_norm']):.4g}"
                     f" threshold={float(values['threshold']):.4g}")
        print(f'{topic}: level={level} agent={values.get("agent", "?")} '
              f'message="{msg.message}"{extra}', flush=True)
        received[0] += 1

    def on_diagnosis(topic: str, msg: DiagnosticStatus) -> None:
        values = status_values(msg)
        level = level_names.get(msg.level[0] if isinstance(msg.level, bytes) else msg.level, '?')
        effectiveness = ' '.join(
            f'{key.split(".", 1)[1]}={float(value):.3f}+-'
            f'{float(values.get("effectiveness_std." + key.split(".", 1)[1], "nan")):.3f}'
            for key, value in values.items() if key.startswith('effectiveness.'))
        when = (f' isolated_s={float(values["isolated_s"]):.3f}'
                if values.get('isolated_s', 'nan') != 'nan' else '')
        print(f'{topic}: level={level} agent={values.get("agent", "?")} '
              f'message="{msg.message}"{when} {effectiveness}', flush=True)
        received[0] += 1

    def subscribe(topic: str) -> None:
        if topic not in subs:
            handler = on_diagnosis if topic.endswith('/' + names.FAULT_DIAGNOSIS) else on_alarm
            subs[topic] = node.create_subscription(
                DiagnosticStatus, topic, lambda msg, topic=topic: handler(topic, msg),
                LATCHED_MANY_QOS)  # a deep queue: no transition is overwritten

    lost_seen: set[str] = set()

    def on_lost(msg: DiagnosticArray) -> None:
        for entry in lost_agents_of(msg):
            if entry['agent'] not in lost_seen:
                lost_seen.add(entry['agent'])
                print(f'{names.FORMATION_LOST}: agent={entry["agent"]} lost at '
                      f't_s={entry["t_s"]:.3f}: {entry["why"]}', flush=True)
                received[0] += 1

    node.create_subscription(DiagnosticArray, names.FORMATION_LOST, on_lost, LATCHED_MANY_QOS)
    suffixes = ('/' + names.FAULT_ALARM, '/' + names.FAULT_DIAGNOSIS)
    for agent in args.agents or []:
        subscribe(names.agent_topic(agent, names.FAULT_ALARM))
        subscribe(names.agent_topic(agent, names.FAULT_DIAGNOSIS))
    sys.stderr.write(f'{LISTENING} on ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")} for '
                     + (' '.join(args.agents) if args.agents else 'every agent') + '\n')
    sys.stderr.flush()
    start = time.monotonic()
    last_scan = 0.0
    code = EXIT_OK
    try:
        while rclpy.ok():
            now = time.monotonic()
            if not args.agents and now - last_scan > 0.5:
                last_scan = now
                for topic, _types in node.get_topic_names_and_types():
                    if topic.endswith(suffixes) and topic.count('/') == 2:
                        subscribe(topic)
            rclpy.spin_once(node, timeout_sec=0.1)
            if args.count and received[0] >= args.count:
                break
            if args.timeout and now - start > args.timeout:
                code = EXIT_TIMEOUT
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
