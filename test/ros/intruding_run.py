"""run_formation.py with the launcher's domain check turned off: a second run that starts on
a busy domain at the same moment as the first, which no check before the start can see (the
test of a run that meets another run under its own names)."""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, 'scripts'))

import quav_sim.ros.launcher as launcher  # noqa: E402

launcher.Launch._check_domain_free = lambda self, env, should_stop=None: None
import run_formation  # noqa: E402

if __name__ == '__main__':
    sys.exit(run_formation.main())
