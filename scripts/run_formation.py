#!/usr/bin/env python3
"""Fly a formation scenario and score it: the command line of quav-ftc.

    run_formation.py [--in-process | --layout per-node|per-agent|single] [--config PATH]
                     [--timing lockstep|realtime] [--paused]
                     [--controller NAME] [--duration S] [--set dotted.key=value ...]
                     [--summary PATH] [--trace PATH] [--windows 0-10,5-10]
                     [--domain-id N] [--discovery-range LOCALHOST|SUBNET|SYSTEM_DEFAULT]
                     [--run-dir DIR] [--nodes NAME,... --run-id ID [--peers HOST,...]]

Without --in-process it starts the distributed system: a simulator node, and a controller and
a fault detector node per agent, as plain processes on an isolated ROS 2 domain. With
timing.neighbour_delay_steps: auto (config/paper.yaml) neighbour errors arrive one step late
(d = 1) in distributed runs and at once (d = 0) in-process; a number is used in both.

With --nodes a host starts only some of the processes (names as in the layout: simulator,
recorder, quav1, or quav1_controller in per-node), so that one run spreads over several
machines; every host is given the same scenario, --run-id and domain, and finds the others by
--discovery-range SUBNET or --peers. The simulator's host owns the run (it waits for every
node, writes the summary, trace and bag); the others exit with the run's status.

With --paused the run waits before its first step, once every node is ready, until
/simulator/start is called (scripts/start_run.py, or ros2 service call /simulator/start
std_srvs/srv/Trigger): tools that must see the run from its start (ros2 topic echo, RViz, an
outside recorder) are started first and given the time DDS takes to discover the run.

Exit codes: 0 success, 1 the distributed run failed (a node died or hung: it is named),
2 bad input (one line on stderr, nothing started), 3 diverged run (summary and trace are still
written up to the step that diverged), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""

import argparse
import json
import os
import sys
import time

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 1, 2, 3
EXIT_SIGNAL = {'SIGINT': 130, 'SIGTERM': 143}
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_CONFIG = os.path.join(ROOT, 'config', 'paper.yaml')
# Fast DDS timing of runs spread over hosts (--nodes), unless FASTRTPS_DEFAULT_PROFILES_FILE
# or FASTDDS_DEFAULT_PROFILES_FILE names another profile.
NETWORK_DDS_PROFILE = os.path.join(ROOT, 'config', 'dds', 'lossy_network.xml')


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line and exits 2."""

    def error(self, message: str) -> None:
        sys.stderr.write(f'{self.prog}: error: {message} (see --help)\n')
        sys.exit(EXIT_BAD_INPUT)


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer >= 1, got {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'expected an integer >= 1, got {value}')
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog='run_formation.py', description=__doc__.split('\n\n')[0])
    parser.add_argument('--in-process', action='store_true',
                        help='run the whole loop in this process, without ROS')
    parser.add_argument('--config', default=DEFAULT_CONFIG,
                        help='scenario YAML (default: config/paper.yaml)')
    parser.add_argument('--controller', metavar='NAME',
                        help='nussbaum | pid | afo | package.module:Class of a plugin '
                        '(default: controller.type of the config; docs/plugins.md)')
    parser.add_argument('--duration', metavar='S', help='simulated time [s] (default: config)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='KEY=VALUE', help='override a config value (repeatable), e.g. '
                        'timing.neighbour_delay_steps=1 or agents.quav2.reference.yaw_rad=0')
    parser.add_argument('--summary', metavar='PATH', help='write the summary JSON here')
    parser.add_argument('--trace', metavar='PATH', help='write the trace NPZ here')
    parser.add_argument('--trace-every', metavar='N', type=positive_int, default=1,
                        help='with --trace: record every N-th control step (default 1)')
    parser.add_argument('--windows', metavar='LO-HI,...',
                        help='error windows [s] of the summary (default: '
                        '0-10,5-10,10-30,30-40,40-60,50-60)')
    parser.add_argument('--layout', default='per-node',
                        choices=['per-node', 'per-agent', 'single'],
                        help='distributed: one process per node (default), per agent, or one')
    parser.add_argument('--domain-id', type=int, metavar='N',
                        help='distributed: ROS_DOMAIN_ID (default: a free one, locked)')
    parser.add_argument('--discovery-range', default='LOCALHOST',
                        choices=['LOCALHOST', 'SUBNET', 'OFF', 'SYSTEM_DEFAULT'],
                        help='distributed: ROS_AUTOMATIC_DISCOVERY_RANGE (default LOCALHOST)')
    parser.add_argument('--run-dir', metavar='DIR',
                        help='distributed: keep params, logs and trace parts here (default: a '
                        'temporary directory, removed after a successful run)')
    parser.add_argument('--record', metavar='DIR',
                        help='distributed: record a rosbag2 bag (MCAP) into the new directory DIR')
    parser.add_argument('--record-all', action='store_true',
                        help='with --record: also record the full-rate control-loop topics')
    parser.add_argument('--record-compression', choices=['none', 'lz4', 'zstd'],
                        help="with --record: the MCAP chunks' compression (default zstd)")
    parser.add_argument('--nodes', metavar='NAME,...',
                        help='distributed: start only these processes of the layout on this '
                        'host (simulator, recorder, quav1, ...; per-node also quav1_controller), '
                        'the rest on other hosts')
    parser.add_argument('--run-id', metavar='ID',
                        help='distributed: name of the run, the same on every host (needed '
                        'with --nodes; default: a new one)')
    parser.add_argument('--peers', metavar='HOST,...',
                        help='distributed: the other hosts of the run (ROS_STATIC_PEERS), '
                        'for networks without multicast discovery')
    parser.add_argument('--replay', metavar='SUMMARY',
                        help="rerun the run of a summary JSON (or a trace NPZ) from its "
                        "provenance (its resolved "
                        'scenario and windows); without --config, --set, --controller, '
                        '--duration, --windows')
    parser.add_argument('--on-agent-loss', choices=['stop', 'continue'],
                        help='distributed: an agent whose nodes die or fall silent '
                        '(lockstep_timeout_s) ends the run with exit 1 (stop, the default) or '
                        'is taken out and the others fly on (continue); '
                        'distributed.on_agent_loss')
    parser.add_argument('--timing', choices=['lockstep', 'realtime'],
                        help='distributed: lockstep (the default: every step waits for every '
                        'command; equals the in-process run) or realtime (every node on the '
                        'wall clock, late commands act late, lost samples are lost; the '
                        "summary says what latency, deadline misses and loss the run had); "
                        'distributed.timing')
    parser.add_argument('--realtime-figure', metavar='PNG',
                        help='with --timing realtime: draw what the run measured (lateness, '
                        'command latency, deadline misses, neighbour data age) into PNG')
    parser.add_argument('--paused', action='store_true',
                        help='distributed: once every node is ready, wait before the first '
                        'step until /simulator/start (std_srvs/srv/Trigger) is called '
                        '(scripts/start_run.py)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # Distributed, this process only validates and launches: the node processes run the
    # kernels (QUAV_JIT as the user set it), this one never needs numba nor its memory.
    user_jit = os.environ.get('QUAV_JIT')
    if not args.in_process:
        os.environ['QUAV_JIT'] = '0' if user_jit == '0' else 'aot'
    args.user_jit = user_jit
    # Imported here so that --help and usage errors answer at once.
    from quav_core.config import load_scenario
    from quav_core.errors import ConfigError
    from quav_sim.run.metrics import DEFAULT_WINDOWS_S, parse_windows

    overrides = list(args.overrides)
    if args.controller is not None:
        overrides.append(f'controller.type={args.controller}')
    if args.duration is not None:
        overrides.append(f'timing.duration_s={args.duration}')
    if args.on_agent_loss is not None:
        if args.in_process:
            return fail('--on-agent-loss: distributed only (in one process no node can be '
                        'lost)')
        overrides.append(f'distributed.on_agent_loss={args.on_agent_loss}')
    if args.timing is not None:
        if args.in_process:
            return fail('--timing: distributed only (one process has no wall clock between '
                        'nodes); drop --in-process')
        overrides.append(f'distributed.timing={args.timing}')
    replayed = None
    if args.replay is not None:
        given = [flag for flag, value in (('--config', args.config != DEFAULT_CONFIG),
                                          ('--set', args.overrides),
                                          ('--controller', args.controller),
                                          ('--duration', args.duration),
                                          ('--on-agent-loss', args.on_agent_loss),
                                          ('--timing', args.timing),
                                          ('--windows', args.windows)) if value]
        if given:
            return fail(f'{given[0]}: nothing with --replay (the summary says what ran)')
        try:
            if args.replay.endswith('.npz'):     # a trace file: its description's provenance
                import numpy as np
                with np.load(args.replay) as trace:
                    meta = json.loads(str(trace['metadata_json']))
                replayed = {'provenance': meta.get('provenance')}
            else:
                with open(args.replay, encoding='utf-8') as stream:
                    replayed = json.load(stream)
        except (OSError, ValueError, KeyError) as exc:
            return fail(f'--replay: cannot read the summary or trace {args.replay!r} ({exc})')
    try:
        windows = parse_windows(args.windows) if args.windows else DEFAULT_WINDOWS_S
    except ValueError as exc:
        return fail(f'--windows: {exc}')
    if args.paused and args.in_process:
        return fail('--paused: distributed only (the in-process run has no one to wait for); '
                    'drop --in-process')
    if args.record and args.in_process:
        return fail('--record: the in-process engine has no topics to record; drop --in-process')
    if args.record_all and not args.record:
        return fail('--record-all: needs --record DIR')
    if args.record_compression and not args.record:
        return fail('--record-compression: needs --record DIR')
    if args.record and os.path.exists(args.record):
        return fail(f'--record: {args.record} exists already; a bag is never overwritten')
    nodes = peers = None
    if args.nodes is not None:
        nodes = [n.strip() for n in args.nodes.split(',')]
        if not all(nodes):
            return fail(f'--nodes: an empty name in {args.nodes!r}')
        if args.in_process:
            return fail('--nodes: spreads the distributed run over hosts; drop --in-process')
        if not args.run_id:
            return fail('--nodes: give every host of the run the same --run-id ID')
        if 'simulator' not in nodes:
            given = [flag for flag, value in (('--summary', args.summary), ('--trace', args.trace),
                                              ('--record', args.record)) if value]
            if args.paused:
                return fail('--paused: the host of the simulator pauses the run (it owns the '
                            'run); this host runs no simulator')
            if given:
                return fail(f'{given[0]}: written by the host of the simulator (it owns the '
                            'run); this host runs no simulator')
    if args.peers is not None:
        peers = [p.strip() for p in args.peers.split(',')]
        if not all(peers):
            return fail(f'--peers: an empty host in {args.peers!r}')
    args.node_list, args.peer_list = nodes, peers or []
    from quav_sim.run.output_paths import check_output_paths, OutputPathError
    try:
        check_output_paths(summary=args.summary, trace=args.trace, record=args.record,
                           run_dir=args.run_dir)
    except OutputPathError as exc:
        return fail(str(exc))
    from quav_sim import api
    from quav_sim.run.provenance import provenance, scenario_from_provenance
    try:
        if replayed is not None:
            scenario, replay_windows = scenario_from_provenance(replayed)
            if replay_windows:
                windows = tuple(tuple(w) for w in replay_windows)
            before = replayed['provenance']
            args.provenance = dict(provenance(scenario, before.get('config'),
                                              before.get('overrides', ()), windows,
                                              distributed=not args.in_process),
                                   replay_of=os.path.abspath(args.replay))
        else:
            scenario = load_scenario(args.config, overrides)
            args.provenance = provenance(scenario, args.config, overrides, windows,
                                         distributed=not args.in_process)
        api.check(scenario)
    except ConfigError as exc:
        return fail(str(exc))
    if args.realtime_figure and scenario.distributed.timing != 'realtime':
        return fail('--realtime-figure: needs --timing realtime (a lockstep run has no wall '
                    'clock to measure)')
    if args.in_process and scenario.distributed.timing != 'lockstep':
        return fail(f'distributed.timing: got {scenario.distributed.timing!r}: real time is '
                    'the distributed system\'s; drop --in-process (or --set '
                    'distributed.timing=lockstep)')
    from quav_core.attainable import survivability_warnings
    for line in survivability_warnings(scenario):
        sys.stderr.write(f'run_formation.py: warning: {line}\n')
    if not args.in_process:
        return run_distributed(scenario, args, windows)
    return run_in_process(scenario, args, windows)


def fail(message: str) -> int:
    sys.stderr.write(f'run_formation.py: error: {message}\n')
    return EXIT_BAD_INPUT


def progress_bar(scenario, enabled: bool):
    """Progress in sim seconds with the real-time factor (quav_sim.run.progress: a bar on a
    terminal, a line every 10 s otherwise), or None without it."""
    if not enabled:
        return None
    from quav_sim.run.progress import ProgressReport
    return ProgressReport('run_formation.py', scenario.timing.duration_s, True)


def finish(result, args, raw_trace_dir: str | None = None) -> int:
    """Write the files, print the table, and choose the exit code. A file that cannot be
    written does not keep the others from being written; the loss is named."""
    from quav_sim.run.report import format_summary
    from quav_sim.run.run_output import write_outputs

    from quav_sim.run.provenance import scenario_label
    summary = result.summary
    summary['provenance'] = dict(args.provenance, kernel_backend=summary.get('kernel_backend'))
    summary['scenario'] = scenario_label(args.provenance)
    lost = write_outputs(summary, summary_path=args.summary, trace_path=args.trace,
                         raw_trace_dir=raw_trace_dir, trace=result.trace)
    realtime = summary.get('realtime') or {}
    record = result.extra.get('realtime_record')
    if getattr(args, 'realtime_figure', None) and realtime and record is not None:
        from quav_sim.record.figures import realtime_figure
        try:
            realtime_figure(record, realtime, list(summary['agents']), args.realtime_figure)
        except OSError as exc:
            lost.append(f'--realtime-figure: cannot write {args.realtime_figure} ({exc})')
    print(format_summary(summary))
    for line in lost:
        sys.stderr.write(f'run_formation.py: error: {line}\n')
    interrupted = result.extra.get('interrupted')
    failure = result.extra.get('failure')
    if interrupted:
        sys.stderr.write(f'run_formation.py: stopped by {interrupted}; '
                         f'{summary["duration_s"]:.3f} s simulated\n')
        return EXIT_SIGNAL.get(interrupted, EXIT_FAILED)
    if failure:
        sys.stderr.write(f'run_formation.py: error: {failure}\n')
        return EXIT_FAILED
    if result.diverged is not None:
        sys.stderr.write(f'run_formation.py: diverged: {result.diverged}\n')
        return EXIT_DIVERGED
    return EXIT_FAILED if lost else EXIT_OK


def raw_trace_writer(scenario, args):
    """(directory, writer) streaming the trace rows to disk beside ``--trace``, or (None,
    None) without --trace."""
    if not args.trace:
        return None, None
    from quav_core import trace_layout
    from quav_core.trace_store import RawTraceWriter
    directory = args.trace + '.rows'
    return directory, RawTraceWriter(directory, trace_layout.row_shapes(
        scenario.n_agents, trace_layout.fields_for(scenario)))


def run_in_process(scenario, args, windows) -> int:
    from quav_sim import api
    bar = progress_bar(scenario, not args.no_progress)
    raw_dir, writer = raw_trace_writer(scenario, args)

    def progress(t_s: float) -> None:
        wall = time.monotonic() - bar.start
        bar.update(t_s, f'RTF {t_s / wall:.2f}' if wall > 0 else '')
    try:
        result = api.run(scenario, progress=progress if bar is not None else None,
                         keep_trace=False, trace_every=args.trace_every,
                         trace_sinks=[writer] if writer is not None else [], windows=windows)
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
    return finish(result, args, raw_dir)


def run_distributed(scenario, args, windows) -> int:
    import shutil
    import signal
    import tempfile
    from quav_core.errors import QuavError
    from quav_sim import api
    from quav_sim.ros.launcher import StartInterrupted

    requested: list[str] = []

    def on_signal(signum, frame) -> None:
        requested.append(signal.Signals(signum).name)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    run_dir = args.run_dir or tempfile.mkdtemp(prefix='quav_run_')
    launch_args = dict(layout=args.layout, run_dir=run_dir, domain_id=args.domain_id,
                       discovery_range=None if args.discovery_range == 'SYSTEM_DEFAULT'
                       else args.discovery_range, jit=args.user_jit, nodes=args.node_list,
                       peers=args.peer_list, run_id=args.run_id, dds_profile=NETWORK_DDS_PROFILE,
                       provenance=args.provenance)
    if args.node_list is not None and 'simulator' not in args.node_list:
        return run_member(scenario, launch_args, requested, run_dir, args)
    bar = [None]

    def on_started(launch) -> None:
        announce(launch, args)
        if args.paused:
            sys.stderr.write('run_formation.py: paused: the first step waits until '
                             f'/simulator/start is called (ROS_DOMAIN_ID={launch.lock.domain_id}'
                             ' scripts/start_run.py)\n')
        bar[0] = progress_bar(scenario, not args.no_progress)

    def on_progress(sim_s: float, wall_s: float) -> None:
        if bar[0] is not None:
            bar[0].update(sim_s, f'RTF {sim_s / wall_s:.2f}' if wall_s > 0 else '')
    raw_dir, writer = raw_trace_writer(scenario, args)
    try:
        result = api.run_distributed(
            scenario, record=args.record, record_all=args.record_all,
            record_compression=args.record_compression or 'zstd', keep_trace=False,
            trace_every=args.trace_every, trace_sink=writer, windows=windows,
            on_progress=on_progress, should_stop=lambda: requested[0] if requested else None,
            on_started=on_started, paused=args.paused, **launch_args)
    except StartInterrupted as exc:
        if not args.run_dir:
            shutil.rmtree(run_dir, ignore_errors=True)
        sys.stderr.write(f'run_formation.py: {exc}\n')
        return EXIT_SIGNAL.get(exc.request, EXIT_FAILED)
    except QuavError as exc:
        if not args.run_dir:
            shutil.rmtree(run_dir, ignore_errors=True)
        return fail(str(exc))
    finally:
        if bar[0] is not None:
            bar[0].close()
        if writer is not None:
            writer.close()
    code = finish(result, args, raw_dir)
    if result.extra.get('bag_line'):
        sys.stderr.write(f'run_formation.py: {result.extra["bag_line"]}\n')
    if code == EXIT_OK and not args.run_dir:
        shutil.rmtree(run_dir, ignore_errors=True)
    elif not args.run_dir:
        sys.stderr.write(f'run_formation.py: logs and trace parts kept in {run_dir}\n')
    realtime = result.summary.get('realtime') or {}
    if realtime.get('line'):
        # The last word on a real-time run: what it measured, and whether the host kept up.
        (sys.stdout if realtime.get('kept_up') else sys.stderr).write(
            f"run_formation.py: {realtime['line']}\n")
    return code


def announce(launch, args) -> None:
    """The line saying what was started, where."""
    where = ''
    if args.node_list is not None:
        where = (f' of run {launch.run_id} ('
                 + ', '.join(label for label, _ in launch.groups) + ' on this host)')
    sys.stderr.write(f'run_formation.py: {len(launch.children)} processes ({args.layout}){where} '
                     f'on ROS_DOMAIN_ID={launch.lock.domain_id}, ROS_AUTOMATIC_DISCOVERY_RANGE='
                     f'{launch.discovery_range or "(system default)"}'
                     + (f', ROS_STATIC_PEERS={";".join(launch.peers)}' if launch.peers else '')
                     + '\n')


def run_member(scenario, launch_args: dict, requested: list[str], run_dir: str, args) -> int:
    """A host without the simulator: its nodes until the run ends, their trace parts sent
    to the simulator's host, the run's status as exit code."""
    import shutil
    from quav_core.errors import QuavError
    from quav_sim.ros.launcher import Launch, StartInterrupted
    launch = Launch(scenario, **launch_args)
    try:
        launch.start(lambda: requested[0] if requested else None)
    except StartInterrupted as exc:
        if not args.run_dir:
            shutil.rmtree(run_dir, ignore_errors=True)
        sys.stderr.write(f'run_formation.py: {exc}\n')
        return EXIT_SIGNAL.get(exc.request, EXIT_FAILED)
    except QuavError as exc:
        if not args.run_dir:
            shutil.rmtree(run_dir, ignore_errors=True)
        return fail(str(exc))
    announce(launch, args)
    sys.stderr.write(f'run_formation.py: waiting for the simulator of run {launch.run_id} '
                     '(the host started with --nodes simulator) and for the run to end\n')
    bar = progress_bar(launch.scenario, not args.no_progress)

    def on_progress(sim_s: float, wall_s: float) -> None:
        # Sim time this host's nodes have written (in chunks of a second or so).
        bar.update(sim_s, f'RTF {sim_s / wall_s:.2f}' if wall_s > 0 else '')
    try:
        code, what = launch.wait_as_member(lambda: requested[0] if requested else None,
                                           on_progress if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    stream = sys.stdout if code == EXIT_OK else sys.stderr
    stream.write(f'run_formation.py: {what}\n')
    if code == EXIT_OK and not args.run_dir:
        shutil.rmtree(run_dir, ignore_errors=True)
    elif not args.run_dir:
        sys.stderr.write(f'run_formation.py: logs and trace parts kept in {run_dir}\n')
    return code


if __name__ == '__main__':
    import signal
    # Ctrl-C means the same however early it falls: a process started with SIGINT ignored (a
    # background job of a shell without job control, a CI runner's child) would otherwise drop
    # one that comes before the run's own handler is in place, and run on.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from quav_runtime.interrupts import caused_by_interrupt
    try:
        sys.exit(main())
    except (KeyboardInterrupt, Exception) as exc:
        # Ctrl-C before the run's own handler is in place (while importing or loading, where
        # an import may wrap it in an ImportError): nothing was started yet.
        if not caused_by_interrupt(exc):
            raise
        sys.stderr.write('run_formation.py: interrupted before the run started\n')
        sys.exit(EXIT_SIGNAL['SIGINT'])
