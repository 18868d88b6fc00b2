"""Network model of the neighbour exchange: per directed edge and per sample, whether the
sample sent at control step k arrives, and at which step.

Agents share their formation errors every control step ``k`` over directed edges j -> i
(receiver i hears sender j). A Link describes one edge: a base delay ``d_ij`` [control steps],
an optional jitter, in-order or reordering delivery, a loss process (none, independent
Bernoulli, or Gilbert-Elliott bursts) and windows in which the link is down. LinkModel answers
``send(k)``: the arrival step of the sample sent at step ``k``, or -1 when it is lost.

For one sample, in this order::

    bad(k)    = GE transition of bad(k - 1)        (good -> bad with q, bad -> good with r)
    lost(k)   = u_loss(k) < p                      (p: loss_probability, or p_good / p_bad)
    raw(k)    = k + d + floor(u_jitter(k) (J + 1)) (J: jitter_steps)
    arrival   = raw(k)                             (reorder True)
              = max(raw(k), arrival of the last delivered sample)   (reorder False)
    lost      = lost(k) or k in a cut or arrival in a cut

A sample lost for any reason does not update the in-order chain: a later sample waits only
for the samples actually delivered before it.

Reproducibility: the decisions are a pure function of (seed, receiver, sender, link
parameters, k). Edge j -> i draws from its own generator,
``Generator(PCG64(SeedSequence(seed, spawn_key=(NETWORK_STREAM, i, j))))``: first one uniform
for the Gilbert-Elliott start state, then per step exactly three uniforms, in the order
(transition, loss, jitter), whatever the link's kind, probabilities, jitter and cuts. So a cut,
another loss probability or another loss kind never shifts the other draws, and the in-process
engine (one NetworkModel for all edges) and a distributed system (each receiver holding the
models of its own incoming edges) make the same decisions bit for bit. Decisions are computed
in chunks of ``chunk_steps`` steps, vectorised over time, carrying the Gilbert-Elliott state and
the in-order chain across chunks; they do not depend on the chunk size.

Pure numpy, no ROS.
"""

from dataclasses import dataclass
import math
import numbers

import numpy as np

# First spawn-key word of the network generators (sensors use 1, turbulence 2): another
# random stream of the simulator never coincides with these for the same seed.
NETWORK_STREAM = 3

LOSS_KINDS = ('none', 'independent', 'gilbert_elliott')

# Uniforms drawn per step, and their columns (the draw order, see the module docstring).
DRAWS_PER_STEP = 3
_TRANSITION, _LOSS, _JITTER = range(DRAWS_PER_STEP)

# The arrival step of a lost sample.
LOST = -1


def _check_int(name: str, value, minimum: int) -> int:
    """``value`` as an int ``>= minimum``, or ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f'{name} must be an integer, got {value!r}')
    if value < minimum:
        raise ValueError(f'{name} must be >= {minimum}, got {value!r}')
    return int(value)


def _check_probability(name: str, value) -> float:
    """``value`` as a float in [0, 1], or ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f'{name} must be a probability (a real number), got {value!r}')
    p = float(value)
    if not 0.0 <= p <= 1.0:      # also rejects nan
        raise ValueError(f'{name} must be in [0, 1], got {value!r}')
    return p


@dataclass(frozen=True)
class Link:
    """One directed edge ``sender -> receiver`` of the exchange and its network behaviour.

    Parameters
    ----------
    receiver : int
        Agent index i that hears the edge, >= 0.
    sender : int
        Agent index j that sends on the edge, >= 0.
    delay_steps : int
        Base delay ``d_ij`` [control steps], >= 0.
    jitter_steps : int, optional
        Extra delay [control steps], >= 0: a uniform integer in ``[0, jitter_steps]`` per
        sample (default 0: none).
    reorder : bool, optional
        False (default): in-order delivery, a sample never arrives before an earlier delivered
        one (arrival = max(own, previous delivered arrival)). True: each sample arrives at its
        own ``k + d + jitter``, so with jitter a later sample may overtake an earlier one.
    loss : {'none', 'independent', 'gilbert_elliott'}, optional
        The loss process (default 'none').
    loss_probability : float, optional
        'independent': P(lost) per sample, in [0, 1].
    loss_good : float, optional
        'gilbert_elliott': P(lost | good state), in [0, 1].
    loss_bad : float, optional
        'gilbert_elliott': P(lost | bad state), in [0, 1].
    good_to_bad : float, optional
        'gilbert_elliott': q, P(good -> bad) per sample, in [0, 1].
    bad_to_good : float, optional
        'gilbert_elliott': r, P(bad -> good) per sample, in [0, 1].
    cuts : tuple of (int, int), optional
        Windows ``[start_step, end_step)`` [control steps] in which the link is down, with
        ``0 <= start < end``; they may overlap. A sample sent or arriving in one is lost.

    Raises
    ------
    ValueError
        Naming the field: an index or step not an integer, a negative index, delay, jitter or
        cut start, a probability outside [0, 1], an unknown loss kind, a cut not a pair or with
        ``end <= start``.

    Notes
    -----
    Integers of any integral type are stored as int and ``cuts`` as a tuple of int pairs, so
    equal links compare and hash equal. The parameters of the kinds not selected are validated
    but not used.
    """

    receiver: int
    sender: int
    delay_steps: int
    jitter_steps: int = 0
    reorder: bool = False
    loss: str = 'none'
    loss_probability: float = 0.0
    loss_good: float = 0.0
    loss_bad: float = 1.0
    good_to_bad: float = 0.0
    bad_to_good: float = 1.0
    cuts: tuple[tuple[int, int], ...] = ()

    def __post_init__(self):
        put = object.__setattr__
        for name, minimum in (('receiver', 0), ('sender', 0), ('delay_steps', 0),
                              ('jitter_steps', 0)):
            put(self, name, _check_int(name, getattr(self, name), minimum))
        if not isinstance(self.reorder, (bool, np.bool_)):
            raise ValueError(f'reorder must be a bool, got {self.reorder!r}')
        put(self, 'reorder', bool(self.reorder))
        if not isinstance(self.loss, str) or self.loss not in LOSS_KINDS:
            raise ValueError(f'loss must be one of {LOSS_KINDS}, got {self.loss!r}')
        for name in ('loss_probability', 'loss_good', 'loss_bad', 'good_to_bad',
                     'bad_to_good'):
            put(self, name, _check_probability(name, getattr(self, name)))
        try:
            windows = list(self.cuts)
        except TypeError:
            raise ValueError(f'cuts must be a sequence of (start_step, end_step) pairs, got '
                             f'{self.cuts!r}') from None
        cuts = []
        for n, window in enumerate(windows):
            try:
                start, end = window
            except (TypeError, ValueError):
                raise ValueError(f'cuts[{n}] must be a (start_step, end_step) pair, got '
                                 f'{window!r}') from None
            start = _check_int(f'cuts[{n}] start_step', start, 0)
            end = _check_int(f'cuts[{n}] end_step', end, 0)
            if end <= start:
                raise ValueError(f'cuts[{n}] must have end_step > start_step, got '
                                 f'{(start, end)!r}')
            cuts.append((start, end))
        put(self, 'cuts', tuple(cuts))


def stationary_loss(link: Link) -> float:
    """Long-run fraction of samples the loss process drops (cuts not counted).

    Parameters
    ----------
    link : Link

    Returns
    -------
    float
        'none': 0; 'independent': ``loss_probability``; 'gilbert_elliott':
        ``(p_G r + p_B q) / (q + r)``, or ``p_G`` when ``q + r == 0`` (the chain starts good
        and stays good). In [0, 1].
    """
    if link.loss == 'none':
        return 0.0
    if link.loss == 'independent':
        return link.loss_probability
    q, r = link.good_to_bad, link.bad_to_good
    if q + r == 0.0:
        return link.loss_good
    return (link.loss_good * r + link.loss_bad * q) / (q + r)


def mean_burst_steps(link: Link) -> float:
    """Mean sojourn in the Gilbert-Elliott bad state [samples, i.e. control steps].

    Parameters
    ----------
    link : Link
        A link with ``loss == 'gilbert_elliott'``.

    Returns
    -------
    float
        ``1 / r`` (``inf`` for ``r == 0``). With ``loss_bad == 1`` and ``loss_good == 0`` it is
        the mean length of a run of consecutive losses.

    Raises
    ------
    ValueError
        For a link of another loss kind (it has no bad state).
    """
    if link.loss != 'gilbert_elliott':
        raise ValueError(f'mean_burst_steps: link.loss must be gilbert_elliott, got '
                         f'{link.loss!r}')
    r = link.bad_to_good
    return math.inf if r == 0.0 else 1.0 / r


class LinkModel:
    """The decisions of one Link: the arrival step of every sample, drawn chunk by chunk.

    Parameters
    ----------
    link : Link
        The edge and its behaviour.
    seed : int
        Root seed, >= 0 (numpy SeedSequence entropy), shared by all the links of a run.
    chunk_steps : int, optional
        Steps decided at once (default 1000), >= 1. Only the speed and the memory depend on
        it; the decisions do not.
    stream : (int, int), optional
        The (receiver, sender) indices of the spawn key (default: the link's own). A batch of
        runs stepped as one fleet passes each run's own agent indices, so that a link of a
        run draws what it draws alone.

    Raises
    ------
    ValueError
        For a link not a Link, a seed not an integer >= 0 or chunk_steps not an integer >= 1.

    Notes
    -----
    send takes ``step = 0, 1, 2, ...`` in order; a call may repeat the last step (and gets the
    same answer) but may not go back or skip one.
    """

    def __init__(self, link: Link, seed: int, chunk_steps: int = 1000,
                 stream: tuple[int, int] | None = None):
        if not isinstance(link, Link):
            raise ValueError(f'link must be a Link, got {link!r}')
        self.link = link
        self.seed = _check_int('seed', seed, 0)
        self.chunk_steps = _check_int('chunk_steps', chunk_steps, 1)
        receiver, sender = (link.receiver, link.sender) if stream is None else stream
        self.stream = (_check_int('stream receiver', receiver, 0),
                       _check_int('stream sender', sender, 0))
        self._rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
            self.seed, spawn_key=(NETWORK_STREAM,) + self.stream)))
        # Gilbert-Elliott start: bad with the stationary probability q / (q + r). The uniform
        # is drawn for every kind, so the per-step draws are the same for all kinds.
        u_start = float(self._rng.random())
        q, r = link.good_to_bad, link.bad_to_good
        self._bad = q + r > 0.0 and u_start < q / (q + r)   # state of the step before the chunk
        self._last_arrival = LOST       # arrival of the last delivered sample (in-order chain)
        if link.cuts:
            merged = []
            for start, end in sorted(link.cuts):
                if merged and start <= merged[-1][1]:
                    merged[-1][1] = max(merged[-1][1], end)
                else:
                    merged.append([start, end])
            self._cut_start = np.array([w[0] for w in merged], dtype=np.int64)
            self._cut_end = np.array([w[1] for w in merged], dtype=np.int64)
        else:
            self._cut_start = self._cut_end = None
        self._next = 0                  # the next new step send accepts
        self._answer = LOST             # the answer for step self._next - 1
        self._chunk_start = 0           # step of self._arrivals[0]
        self._arrivals: list[int] = []  # the current chunk's answers (python ints: fast lookup)

    def send(self, step: int) -> int:
        """Arrival step of the sample sent at ``step``, or -1 when it is lost.

        Parameters
        ----------
        step : int
            Control step of the send: the last step again, or the next one (0 first).

        Returns
        -------
        int
            The arrival step [control steps], ``>= step + delay_steps`` (at most
            ``step + delay_steps + jitter_steps`` with reorder, or later when in-order delivery
            holds it behind an earlier sample), or -1 when the sample is lost (by the loss
            process, or the link down at the send step or at the arrival step).

        Raises
        ------
        ValueError
            For a step not an integer, or one that goes back or skips one.
        """
        if step.__class__ is not int:
            step = _check_int('step', step, 0)
        if step != self._next:
            if step == self._next - 1:
                return self._answer
            raise ValueError(f'network steps go 0, 1, 2, ... in order (a step may repeat): got '
                             f'step={step!r} after step={self._next - 1} on link '
                             f'{self.link.sender} -> {self.link.receiver}')
        self._next = step + 1
        index = step - self._chunk_start
        if index >= len(self._arrivals):
            self._arrivals = self._decide_chunk(step).tolist()
            self._chunk_start, index = step, 0
        answer = self._arrivals[index]
        self._answer = answer
        return answer

    def decide(self, step: int) -> np.ndarray:
        """The answers of the next ``chunk_steps`` steps from ``step`` at once, int64
        ``(chunk_steps,)``: what ``send`` answers for each of them (for a caller that steps
        many links together, quav_controller.network_inbox). ``step`` must be the next step;
        afterwards ``resume`` hands the chunk back to ``send``."""
        if step != self._next or self._chunk_start + len(self._arrivals) != step:
            raise ValueError(f'decide: step {step} is not the start of the next chunk on link '
                             f'{self.link.sender} -> {self.link.receiver}')
        answers = self._decide_chunk(step)
        self._next = step + self.chunk_steps
        self._chunk_start, self._arrivals = step, answers.tolist()
        self._answer = self._arrivals[-1]
        return answers

    def resume(self, next_step: int) -> None:
        """Go on with ``send`` from ``next_step`` inside the chunk ``decide`` gave last."""
        index = next_step - self._chunk_start
        if not 0 <= index <= len(self._arrivals):
            raise ValueError(f'resume: step {next_step} is outside the last chunk')
        self._next = next_step
        self._answer = self._arrivals[index - 1] if index else LOST

    def _in_cut(self, steps: np.ndarray) -> np.ndarray:
        """Whether each step ``(s,)`` int64 falls in a cut window: bool ``(s,)``."""
        if self._cut_start is None:
            return np.zeros(steps.shape, dtype=bool)
        window = np.searchsorted(self._cut_start, steps, side='right') - 1
        return (window >= 0) & (steps < self._cut_end[np.maximum(window, 0)])

    def _bad_states(self, u_transition: np.ndarray) -> np.ndarray:
        """Gilbert-Elliott states of the chunk's steps, bool ``(s,)``, from its uniforms.

        Per step, ``bad(k) = u < q`` from good and ``u >= r`` from bad. Where both give the
        same value the step sets the state whatever came before; where neither holds it keeps
        the state; where both flip it (``u < min(q, r)``) it flips it. So a state is the value
        of the last setting step (or of the carried state) XOR the parity of the flips since:
        integer prefix operations, exact for any chunking.
        """
        link, s = self.link, u_transition.shape[0]
        to_bad = u_transition < link.good_to_bad          # the next state from good
        stay_bad = u_transition >= link.bad_to_good       # the next state from bad
        sets = np.empty(s + 1, dtype=bool)
        sets[0] = True                                    # the carried state
        np.equal(to_bad, stay_bad, out=sets[1:])
        value = np.empty(s + 1, dtype=bool)
        value[0] = self._bad
        value[1:] = to_bad
        flips = np.zeros(s + 1, dtype=np.int64)
        flips[1:] = to_bad & ~stay_bad
        np.cumsum(flips, out=flips)
        position = np.arange(s + 1)
        last_set = np.maximum.accumulate(np.where(sets, position, 0))
        bad = value[last_set] ^ ((flips - flips[last_set]) & 1).astype(bool)
        self._bad = bool(bad[-1])
        return bad[1:]

    def _decide_chunk(self, k0: int) -> np.ndarray:
        """Answers of the steps ``k0 .. k0 + chunk_steps - 1``: int64 ``(chunk_steps,)``."""
        link, s = self.link, self.chunk_steps
        u = self._rng.random((s, DRAWS_PER_STEP))
        steps = np.arange(k0, k0 + s, dtype=np.int64)
        # The loss process.
        if link.loss == 'none':
            lost = np.zeros(s, dtype=bool)
        elif link.loss == 'independent':
            lost = u[:, _LOSS] < link.loss_probability
        else:
            bad = self._bad_states(u[:, _TRANSITION])
            lost = u[:, _LOSS] < np.where(bad, link.loss_bad, link.loss_good)
        # Own arrival k + d + jitter (min: u (J + 1) may round up to J + 1 for u near 1).
        raw = steps + link.delay_steps
        if link.jitter_steps:
            raw += np.minimum((u[:, _JITTER] * (link.jitter_steps + 1)).astype(np.int64),
                              link.jitter_steps)
        sent = ~lost & ~self._in_cut(steps)       # left the sender and not dropped on the way
        raw_cut = self._in_cut(raw)
        if link.reorder:
            delivered = sent & ~raw_cut
            arrival = raw
        else:
            # The chain: arrival = max(raw, last delivered arrival), and a lost sample leaves
            # it alone. A delivered arrival is never in a cut, so max(raw, last) is in a cut
            # only when it is raw: a sample with raw in a cut is dropped (raw > last) or
            # delivered at last (raw <= last), and changes the chain in neither case. So the
            # chain is the running max of raw over the sent samples whose raw is not in a cut.
            feeds = sent & ~raw_cut
            chain = np.empty(s + 1, dtype=np.int64)
            chain[0] = self._last_arrival
            chain[1:] = np.where(feeds, raw, LOST)
            np.maximum.accumulate(chain, out=chain)
            self._last_arrival = int(chain[-1])
            last = chain[:-1]                     # last delivered arrival before each sample
            arrival = np.maximum(raw, last)
            delivered = sent & (~raw_cut | (last >= raw))
        return np.where(delivered, arrival, LOST)


class NetworkModel:
    """The decisions of many links (an in-process engine's whole exchange).

    Parameters
    ----------
    links : list of Link
        The edges, each directed edge ``sender -> receiver`` at most once; ``edge`` indices
        into this list.
    seed : int
        Root seed, >= 0, shared by all the links.
    chunk_steps : int, optional
        Steps decided at once per link (default 1000), >= 1; the decisions do not depend on it.

    Attributes
    ----------
    links : tuple of Link
        The edges, in the given order.
    models : tuple of LinkModel
        One per link: edge ``e``'s decisions are those of ``LinkModel(links[e], seed)``, the
        same whatever the other links.

    Raises
    ------
    ValueError
        For an entry not a Link, a directed edge given twice (it would draw the same stream
        twice), or a bad seed or chunk size.
    """

    def __init__(self, links: list[Link], seed: int, chunk_steps: int = 1000):
        links = tuple(links)
        seen = set()
        for e, link in enumerate(links):
            if not isinstance(link, Link):
                raise ValueError(f'links[{e}] must be a Link, got {link!r}')
            key = (link.receiver, link.sender)
            if key in seen:
                raise ValueError(f'links[{e}]: edge {link.sender} -> {link.receiver} is given '
                                 f'twice')
            seen.add(key)
        self.links = links
        self.seed = _check_int('seed', seed, 0)
        self.models = tuple(LinkModel(link, self.seed, chunk_steps) for link in links)
        self._send = tuple(model.send for model in self.models)

    def send(self, edge: int, step: int) -> int:
        """Arrival step of the sample sent at ``step`` on ``links[edge]``, or -1 when lost.

        Parameters
        ----------
        edge : int
            Index into ``links``.
        step : int
            Control step, per edge 0, 1, 2, ... in order (the last one may repeat).

        Returns
        -------
        int
            As LinkModel.send.

        Raises
        ------
        ValueError
            For an edge out of range, or a step as LinkModel.send rejects.
        """
        try:
            send = self._send[edge]
        except (IndexError, TypeError):
            raise ValueError(f'edge must be an index in [0, {len(self.links)}), got '
                             f'{edge!r}') from None
        if edge < 0:
            raise ValueError(f'edge must be an index in [0, {len(self.links)}), got {edge!r}')
        return send(step)
