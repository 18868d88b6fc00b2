#!/usr/bin/env python3
"""Start a run that waits paused (run_formation.py --paused), like
``ros2 service call /simulator/start std_srvs/srv/Trigger``.

    ROS_DOMAIN_ID=N start_run.py [--timeout S]

Calls the simulator's /simulator/start and prints its answer: ``starting``, or, asked before
every node of the run is ready, ``starts once every node is ready; waiting for: ...``. Uses the
environment's ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE (set them as the run did: the
launcher prints its domain when it starts).

Exit codes: 0 the run starts, 1 it was refused (the run was not paused, or has started or
ended: the answer says which) or no simulator answered within --timeout, 2 bad input.
"""

import argparse
import os
import sys
import time

EXIT_OK, EXIT_REFUSED, EXIT_BAD_INPUT = 0, 1, 2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='start_run.py', description=__doc__.split('\n\n')[0])
    parser.add_argument('--timeout', type=float, default=30.0,
                        help='give up after this many seconds without an answer (default: 30)')
    args = parser.parse_args(argv)
    if not args.timeout > 0:
        parser.error(f'--timeout: got {args.timeout:g}, expected a positive number of seconds')

    import rclpy
    from std_srvs.srv import Trigger

    from quav_msgs_py import names

    domain = os.environ.get('ROS_DOMAIN_ID', '0')
    rclpy.init()
    node = rclpy.create_node('start_run')
    try:
        client = node.create_client(Trigger, names.START)
        deadline = time.monotonic() + args.timeout
        if not client.wait_for_service(timeout_sec=args.timeout):
            sys.stderr.write(f'start_run.py: no {names.START} on ROS_DOMAIN_ID={domain} within '
                             f'{args.timeout:g} s (is the run started, on this domain?)\n')
            return EXIT_REFUSED
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, future,
                                         timeout_sec=max(0.1, deadline - time.monotonic()))
        response = future.result()
        if response is None:
            sys.stderr.write(f'start_run.py: {names.START} on ROS_DOMAIN_ID={domain} did not '
                             f'answer within {args.timeout:g} s\n')
            return EXIT_REFUSED
        stream = sys.stdout if response.success else sys.stderr
        stream.write(f'start_run.py: {response.message}\n')
        return EXIT_OK if response.success else EXIT_REFUSED
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
