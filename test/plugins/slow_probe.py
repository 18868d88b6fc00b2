"""A stand-in for quav_sim.ros.domain_probe whose teardown hangs: it answers, then sleeps
(``answer``), or sleeps before answering (``silent``). test/quav_sim/ros/test_domain_probe.py."""

import json
import sys
import time

if __name__ == '__main__':
    if sys.argv[1:] == ['silent']:
        time.sleep(60)
    print(json.dumps(['/quav1/controller']), flush=True)
    time.sleep(60)
