"""The trace parts carried between hosts: messages and their reassembly (no ROS)."""

import filecmp
import os

from quav_sim.part_transfer import CHUNK_BYTES, messages, part_files, Receiver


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
