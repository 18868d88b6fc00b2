#!/usr/bin/env python3
"""Replay a recorded run on its topics, without the ros2 CLI.

    play_bag.py BAG [--rate R] [--loop] [--no-progress]

BAG is a bag directory recorded by run_formation.py --record (or any rosbag2 bag of standard
message types). Every topic is republished with the QoS it was recorded with (latched alarms
stay latched), paced by the log times (sim time) at R times real time, with /clock, so RViz,
Foxglove, echo_alarms.py or `ros2 topic echo` watch the past run live. The domain is
ROS_DOMAIN_ID (as for any ROS 2 program). Exit codes: 0 played, 2 bad input, 130 Ctrl-C,
143 SIGTERM.
"""

import argparse
import os
import signal
import sys

EXIT_OK, EXIT_BAD_INPUT = 0, 2
EXIT_SIGNAL = {'SIGINT': 130, 'SIGTERM': 143}
PROG = 'play_bag.py'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', help='bag directory (metadata.yaml and bag.mcap)')
    parser.add_argument('--rate', type=float, default=1.0, help='playback speed (default 1)')
    parser.add_argument('--loop', action='store_true', help='play again from the start, '
                        'until Ctrl-C')
    parser.add_argument('--no-progress', action='store_true', help='no line per pass')
    args = parser.parse_args(argv)
    if not (args.rate > 0.0 and args.rate < float('inf')):
        sys.stderr.write(f'{PROG}: error: --rate: got {args.rate}, expected a number > 0\n')
        return EXIT_BAD_INPUT
    if not os.path.isfile(os.path.join(args.bag, 'metadata.yaml')):
        sys.stderr.write(f'{PROG}: error: BAG: got {args.bag!r}, expected a bag directory '
                         '(no metadata.yaml there; scripts/reindex_bag.py rebuilds one)\n')
        return EXIT_BAD_INPUT
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from quav_sim.record.bag_player import BagPlayer
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append('SIGINT'))
    signal.signal(signal.SIGTERM, lambda *_: stop.append('SIGTERM'))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('bag_player')
    try:
        try:
            player = BagPlayer(node, args.bag, args.rate)
        except Exception as exc:  # noqa: BLE001 - an unreadable bag: say so in one line
            sys.stderr.write(f'{PROG}: error: BAG: cannot read {args.bag!r} '
                             f'({type(exc).__name__}: {exc})\n')
            return EXIT_BAD_INPUT
        if not args.no_progress:
            sys.stderr.write(f'{PROG}: {len(player.topics)} topics from {args.bag} at '
                             f'{args.rate:g}x on ROS_DOMAIN_ID='
                             f'{os.environ.get("ROS_DOMAIN_ID", "0")}\n')
        passes = 0
        while not stop:
            sent = player.play_once(stop=lambda: bool(stop))
            passes += 1
            if not args.no_progress:
                # A pass cut short by a signal says so: what was played is never left out.
                cut = f' (stopped by {stop[0]})' if stop else ''
                sys.stderr.write(f'{PROG}: pass {passes}: {sent} messages{cut}\n')
            if not args.loop:
                break
        # The last samples reach every reader before the publishers go away.
        from rclpy.duration import Duration
        for pub in node.publishers:
            try:
                pub.wait_for_all_acked(Duration(seconds=1.0))
            except Exception:  # noqa: BLE001 - best effort at the end
                pass
        player.close()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return EXIT_SIGNAL[stop[0]] if stop else EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
