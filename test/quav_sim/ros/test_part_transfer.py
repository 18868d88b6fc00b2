"""The trace parts carried between hosts: messages and their reassembly (no ROS), and the
receiver and sender processes' watchdog and life tied to their launcher."""

import filecmp
import os

import pytest

from quav_sim.ros.part_transfer import CHUNK_BYTES, messages, part_files, Receiver


def make_parts(root):
    for part, sizes in (('quav1__controller', (0, 5, CHUNK_BYTES, 3 * CHUNK_BYTES + 7)),
                        ('quav1__fault_detector', (CHUNK_BYTES - 1,))):
        os.makedirs(root / part)
        for k, size in enumerate(sizes):
            (root / part / f'f{k}.bin').write_bytes(os.urandom(size))
    (root / 'quav1__controller' / 'meta.json.partial').write_text('{}')   # not yet written


def test_a_part_split_into_messages_is_reassembled_whole_in_any_order(tmp_path):
    src, dst = tmp_path / 'src', tmp_path / 'dst'
    make_parts(src)
    parts = ['quav1__controller', 'quav1__fault_detector', 'quav2__controller']  # 3rd absent
    sent = list(messages('run1', 'hostb', str(src), parts))
    assert all(len(data) <= CHUNK_BYTES for _, data in sent)
    assert 'done' in sent[-1][0]
    receiver = Receiver('run1', str(dst))
    assert receiver.complete_senders() == []
    for header, data in reversed(sent[:-1]):           # chunks out of order
        assert receiver.take(header, data)
    assert receiver.complete_senders() == []           # no manifest yet
    assert receiver.take(*sent[-1])
    assert receiver.complete_senders() == ['hostb']
    assert receiver.parts_of(['hostb']) == {'quav1__controller', 'quav1__fault_detector'}
    for rel in part_files(str(src), parts):
        assert filecmp.cmp(src / rel, dst / rel, shallow=False), rel
    assert not (dst / 'quav1__controller' / 'meta.json.partial').exists()


def test_a_missing_chunk_keeps_the_sender_incomplete(tmp_path):
    src = tmp_path / 'src'
    make_parts(src)
    sent = list(messages('run1', 'hostb', str(src), ['quav1__controller']))
    receiver = Receiver('run1', str(tmp_path / 'dst'))
    for header, data in sent[:2] + sent[3:]:
        receiver.take(header, data)
    assert receiver.complete_senders() == []


def test_messages_of_another_run_or_outside_the_directory_are_refused(tmp_path):
    receiver = Receiver('run1', str(tmp_path / 'dst'))
    assert not receiver.take({'run': 'run2', 'sender': 's', 'file': 'a/b', 'offset': 0,
                              'size': 1}, b'x')
    assert not receiver.take({'run': 'run1', 'sender': 's', 'file': '../evil', 'offset': 0,
                              'size': 1}, b'x')
    assert not receiver.take({'run': 'run1', 'sender': 's', 'file': '/etc/evil', 'offset': 0,
                              'size': 1}, b'x')
    assert not os.path.exists(tmp_path / 'evil')


STUCK = r'''
import ctypes, sys
from quav_sim.ros import part_transfer
part_transfer.STUCK_S = 0.2
part_transfer.watch(0.1)
ctypes.CDLL(None).sleep(20)          # a C call that does not come back (signals aside)
print('came back')
'''


def test_a_transfer_stuck_inside_a_c_call_prints_its_stacks_and_exits():
    import subprocess
    import sys
    import time
    start = time.monotonic()
    done = subprocess.run([sys.executable, '-c', STUCK], capture_output=True, text=True,
                          timeout=15)
    assert time.monotonic() - start < 10.0
    assert done.returncode == 1 and 'came back' not in done.stdout
    assert 'Timeout' in done.stderr and 'line 6' in done.stderr, done.stderr


# A launcher that waits for a trace part from another host (there is none), as the
# simulator's host of a run over several hosts does after its nodes ended.
WAITING_LAUNCHER = r'''
import sys
from quav_sim.ros.launcher import Launch
launch = Launch.__new__(Launch)
launch.run_id, launch.trace_dir, launch.log_dir = 'orphan-test', sys.argv[1], sys.argv[1]
launch.failure = launch.interrupted = None
launch.env = None
launch.remote_parts = lambda: ['quav9__controller']
launch.receive_remote_parts()
'''


def receivers_of(run_id: str) -> list[int]:
    pids = []
    for entry in filter(str.isdigit, os.listdir('/proc')):
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as stream:
                cmd = stream.read().split(b'\0')
        except OSError:
            continue
        if b'quav_sim.ros.part_transfer' in cmd and run_id.encode() in cmd:
            pids.append(int(entry))
    return pids


@pytest.mark.ros          # the receiver is a real rclpy process
def test_a_part_receiver_dies_with_its_launcher(tmp_path):
    """Killed, the launcher leaves no receiver behind (it was orphaned before)."""
    import signal
    import subprocess
    import sys
    import time
    from quav_sim.ros.processes import DomainLock
    lock = DomainLock()
    env = dict(os.environ, ROS_DOMAIN_ID=str(lock.domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    parent = subprocess.Popen([sys.executable, '-c', WAITING_LAUNCHER, str(tmp_path)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20.0
        while not receivers_of('orphan-test') and time.monotonic() < deadline:
            time.sleep(0.1)
        assert receivers_of('orphan-test'), 'the receiver did not start'
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 5.0
        while receivers_of('orphan-test') and time.monotonic() < deadline:
            time.sleep(0.1)
        left = receivers_of('orphan-test')
        for pid in left:
            os.kill(pid, signal.SIGKILL)
        assert left == []
    finally:
        lock.release()
        if parent.poll() is None:
            parent.kill()
