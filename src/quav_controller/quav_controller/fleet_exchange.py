"""Every link of a network inbox stepped at once: the in-process exchange of the network model.

The in-process engine calls ``put_all(k)`` then ``sums(k)`` for k = 0, 1, 2, ... on one
quav_controller.network_inbox.NetworkInbox for the whole fleet (a batch of runs: hundreds of
agents, thousands of links). Link by link, that is a Python loop over the links at every step;
here each link's decisions come chunk by chunk from its LinkModel (``decide``), the samples on
their way sit in a ring indexed by arrival step (of each arrival step the newest sample: the one
the per-link heap leaves current), the lost samples in a ring indexed by the step they are
counted at (``k' + d_ij``, as the per-link path counts them), and two compiled kernels step
every link. The decisions, the sums and the counts are those of the link-by-link path, bit for
bit (test/quav_controller/test_network_inbox.py); any other order of calls hands the state over
to it (``hand_over``).

Pure numpy and kernels, no ROS.
"""

import heapq

import numpy as np

from quav_core.jit import kernel

# A ring slot no sample arrives at.
LOST_TAG = -1


@kernel
def _fleet_send(step, arrival, tag, sent_at, lost, lost_tag, delay):
    """Every link's sample of ``step``: ``arrival`` (links,) its arrival step or -1 (lost);
    into the arrival ring ``tag``/``sent_at`` (depth, links) and the loss ring
    ``lost``/``lost_tag`` (depth', links) at its counting step ``step + delay``."""
    arrival_depth = tag.shape[0]
    lost_depth = lost.shape[0]
    for e in range(arrival.shape[0]):
        due = step + delay[e]
        c = due % lost_depth
        lost_tag[c, e] = due
        a = arrival[e]
        if a >= 0:
            w = a % arrival_depth
            tag[w, e] = a
            sent_at[w, e] = step
            lost[c, e] = False
        else:
            lost[c, e] = True


@kernel
def _fleet_arrive(step, tag, sent_at, lost, lost_tag, slot_flat, missed_flat, sender, errors,
                  current_step, current):
    """The losses counted at ``step`` (``missed_flat[slot_flat[e]] += 1``) and the samples
    arriving at ``step``: their step into ``current_step`` and their errors (5, 3), from the
    ring ``errors`` (depth, n, 5, 3), into ``current`` (links, 5, 3)."""
    lost_slot = step % lost.shape[0]
    arrival_slot = step % tag.shape[0]
    depth = errors.shape[0]
    for e in range(tag.shape[1]):
        if lost_tag[lost_slot, e] == step and lost[lost_slot, e]:
            missed_flat[slot_flat[e]] += 1
        if tag[arrival_slot, e] == step:
            k = sent_at[arrival_slot, e]
            current_step[e] = k
            source = errors[k % depth, sender[e]]
            for i in range(source.shape[0]):
                for j in range(source.shape[1]):
                    current[e, i, j] = source[i, j]


class FleetExchange:
    """The vectorised exchange of ``inbox`` (a NetworkInbox), from its first ``put_all(0)``."""

    def __init__(self, inbox):
        self.inbox = inbox
        links = inbox.links
        count = len(links)
        self.sender = np.array([lk.sender for lk in links], dtype=np.int64)
        self.delay = np.ascontiguousarray(inbox._delay, dtype=np.int64)
        self.arrival_depth = inbox._reach + 1           # arrival - send <= delay + jitter
        self.lost_depth = inbox.max_delay + 1            # a loss is counted d_ij steps later
        self.tag = np.full((self.arrival_depth, count), LOST_TAG, dtype=np.int64)
        self.sent_at = np.zeros((self.arrival_depth, count), dtype=np.int64)
        self.lost = np.zeros((self.lost_depth, count), dtype=np.bool_)
        self.lost_tag = np.full((self.lost_depth, count), LOST_TAG, dtype=np.int64)
        slots = [inbox._slot_of[e] for e in range(count)]
        width = inbox.missed.shape[1]
        self.slot_flat = np.array([r * width + c for r, c in slots], dtype=np.int64)
        self.missed_flat = inbox.missed.reshape(-1)      # a view of the inbox's counts
        self.answers = np.zeros((0, count), dtype=np.int64)    # (chunk, links)
        self.chunk_start = 0
        self.last_step = -1            # the last step sent
        self.arrived = -1              # the last step whose arrivals and losses are taken

    def sends(self, step: int) -> bool:
        """Whether ``put_all(step)`` is the next call of the regular order."""
        return step == self.last_step + 1 and self.arrived == self.last_step

    def arrives(self, step: int) -> bool:
        """Whether ``sums(step)`` is the next call of the regular order."""
        return step == self.last_step and self.arrived == step - 1

    def send(self, step: int) -> None:
        """Every link's sample of ``step`` (``sends(step)`` holds)."""
        j = step - self.chunk_start
        if j >= self.answers.shape[0]:
            models = self.inbox.models
            self.answers = (np.stack([m.decide(step) for m in models], axis=1) if models
                            else np.zeros((1, 0), dtype=np.int64))
            self.chunk_start, j = step, 0
        _fleet_send(step, self.answers[j], self.tag, self.sent_at, self.lost, self.lost_tag,
                    self.delay)
        self.last_step = step

    def arrive(self, step: int) -> None:
        """The losses counted and the samples arriving at ``step`` (``arrives(step)``)."""
        inbox = self.inbox
        _fleet_arrive(step, self.tag, self.sent_at, self.lost, self.lost_tag, self.slot_flat,
                      self.missed_flat, self.sender, inbox.errors, inbox._current_step,
                      inbox._current)
        self.arrived = step

    def hand_over(self) -> None:
        """Put this state into the inbox's per-link structures (heaps of the samples on their
        way, queues of the losses not yet counted, each model back to ``send``)."""
        inbox = self.inbox
        last = self.last_step
        for e, model in enumerate(inbox.models):
            if last >= 0:
                model.resume(last + 1)
            on_way = sorted((int(self.tag[w, e]), int(self.sent_at[w, e]))
                            for w in range(self.arrival_depth) if self.tag[w, e] > self.arrived)
            for arrival, k in on_way:
                heapq.heappush(inbox._pending[e], (arrival, k, inbox._seq))
                inbox._seq += 1
            due = sorted(int(self.lost_tag[w, e]) for w in range(self.lost_depth)
                         if self.lost_tag[w, e] > self.arrived and self.lost[w, e])
            inbox._lost[e].extend(d - int(self.delay[e]) for d in due)
        for j in inbox.last_put:
            inbox.last_put[j] = last
