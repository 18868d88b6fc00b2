"""Sensor model: the measured state the controllers and fault detectors see.

The plant integrates the true state ``(n, 12)`` (quav_core.state_layout: position [m; world],
velocity [m/s; world], Euler angles ZYX [rad; roll, pitch, yaw], body rates [rad/s; body FLU]);
SensorNoise adds, per agent and per state column, in the column's own unit::

    measured(k) = true(k) + b(k) + white(k)
    b(0) = bias,   b(k + 1) = b(k) + sigma_b sqrt(h) w_b(k)
    white(k) = sigma_w w_w(k)

with ``w_w``, ``w_b`` independent standard normals, ``h`` the control period [s] and ``k`` the
control step (time ``k h``). The bias is a random walk of sigma_b [unit/sqrt(s)]: the variance
of ``b(k) - b(0)`` is ``sigma_b**2 k h``.

Reproducibility: agent ``i`` draws from its own generator,
``Generator(PCG64(SeedSequence(seed, spawn_key=(SENSOR_STREAM, i))))``, in a fixed order:
per step, 12 white normals (columns 0..11) then 12 walk normals (columns 0..11), step after
step. Every column draws, whatever its standard deviations (a zero one scales its draws to
exactly 0), so agent ``i``'s noise depends only on ``(seed, i, k)`` and on its own
parameters: not on the number of agents, the other agents' parameters or the chunk size.
"""

import math

import numpy as np

from quav_core.state_layout import STATE_SIZE

# First spawn-key word of the sensor generators: another random stream of the simulator takes
# another value, so the sensor draws never coincide with it for the same seed.
SENSOR_STREAM = 1

# First spawn-key word of the turn-on bias draws (turn_on_bias): a stream of its own, so that
# drawing them leaves every other draw of the same seed as it is.
TURN_ON_BIAS_STREAM = 4

# Per step and agent: the white normals, then the walk normals (the draw order, see module doc).
_WHITE, _WALK = 0, 1


def white_std_from_density(density: float | np.ndarray, period_s: float) -> float | np.ndarray:
    """Per-sample standard deviation of white noise of a given density sampled every period.

    ``sigma = N / sqrt(h)``: a noise density ``N`` [unit/sqrt(Hz)] (a datasheet's "noise
    density", e.g. a gyro at 3.39e-4 rad/s/sqrt(Hz)) sampled at ``1 / h`` Hz gives samples of
    standard deviation ``sigma`` [unit] (that gyro at 1 kHz: sigma ~ 0.0107 rad/s).

    Parameters
    ----------
    density : float or ndarray, any shape
        Noise density N [unit/sqrt(Hz)], finite and >= 0.
    period_s : float
        Sampling period h [s], > 0.

    Returns
    -------
    float or ndarray, the shape of ``density``
        sigma [unit].

    Raises
    ------
    ValueError
        For a negative or non-finite density or a period that is not finite and > 0.
    """
    _check_period(period_s)
    density_arr = np.asarray(density, dtype=float)
    if not np.all(np.isfinite(density_arr)) or np.any(density_arr < 0.0):
        raise ValueError(f'noise density must be finite and >= 0, got {density!r}')
    sigma = density_arr / math.sqrt(period_s)
    return float(sigma) if sigma.ndim == 0 else sigma


def stream_keys_of(seed: int, n_agents: int, stream_keys=None) -> list[tuple[int, int]]:
    """The (root seed, agent index) of each agent's random stream: ``stream_keys`` checked
    (one pair of integers >= 0 per agent), or ``(seed, i)``."""
    if stream_keys is None:
        return [(seed, i) for i in range(n_agents)]
    keys = [tuple(int(v) for v in key) for key in stream_keys]
    if len(keys) != n_agents or any(len(key) != 2 or min(key) < 0 for key in keys):
        raise ValueError(f'stream_keys must be {n_agents} pairs (seed, agent) of integers '
                         f'>= 0, got {stream_keys!r}')
    return keys


def turn_on_bias(bias_std: np.ndarray, stream_keys: list[tuple[int, int]]) -> np.ndarray:
    """Each agent's turn-on bias ``(n, 12)`` [column unit]: ``bias_std * w`` with ``w`` twelve
    standard normals (columns 0..11) from
    ``Generator(PCG64(SeedSequence(root, spawn_key=(TURN_ON_BIAS_STREAM, i))))`` for agent
    ``(root, i)`` of ``stream_keys``. A real IMU's bias differs from unit to unit and from one
    power-up to the next (the turn-on bias or bias repeatability of a data sheet): here from
    seed to seed and agent to agent, the same for an agent in every layout and batch."""
    bias_std = np.asarray(bias_std, dtype=float)
    if bias_std.ndim != 2 or bias_std.shape != (len(stream_keys), STATE_SIZE):
        raise ValueError(f'bias_std must be ({len(stream_keys)}, {STATE_SIZE}), got '
                         f'{bias_std.shape}')
    if not np.all(np.isfinite(bias_std)) or np.any(bias_std < 0.0):
        raise ValueError('bias_std must be finite and >= 0')
    out = np.zeros_like(bias_std)
    for i, (root, index) in enumerate(stream_keys):
        rng = np.random.Generator(np.random.PCG64(
            np.random.SeedSequence(root, spawn_key=(TURN_ON_BIAS_STREAM, index))))
        out[i] = bias_std[i] * rng.standard_normal(STATE_SIZE)
    return out


def _check_period(period_s: float) -> None:
    """Raise ValueError unless ``period_s`` is a finite number > 0."""
    if not (isinstance(period_s, (int, float, np.floating, np.integer))
            and math.isfinite(period_s) and period_s > 0.0):
        raise ValueError(f'period_s must be a finite number > 0 [s], got {period_s!r}')


def _check_count(name: str, value: int) -> None:
    """Raise ValueError unless ``value`` is an integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f'{name} must be an integer >= 1, got {value!r}')


class SensorNoise:
    """White noise plus a random-walk bias on every state column of every agent.

    Parameters
    ----------
    n_agents : int
        Number of agents n, >= 1.
    period_s : float
        Control period h [s], > 0: step k is sampled at time k h.
    seed : int
        Root seed, >= 0 (numpy SeedSequence entropy).
    white_std : ndarray, (n, 12)
        Per-sample standard deviation sigma_w of the white noise [column unit], >= 0
        (white_std_from_density converts a datasheet density).
    bias : ndarray, (n, 12)
        Initial (for a zero walk: constant) bias b(0) [column unit], finite, any sign.
    bias_walk_std : ndarray, (n, 12)
        sigma_b of the bias random walk [column unit / sqrt(s)], >= 0.
    chunk_steps : int, optional
        Steps drawn at once per agent (default 1000), >= 1. Only the speed and the memory
        (about ``4 * chunk_steps * n * 12 * 8`` bytes at a refill) depend on it; the noise does
        not.
    stream_keys : sequence of (int, int), optional
        Per agent, the (root seed, agent index) of its stream (default ``(seed, i)``): a batch
        of runs stepped as one fleet (quav_sim.study.batch) gives each agent its own run's stream.

    Raises
    ------
    ValueError
        For an array not of shape (n, 12) or not finite, a negative standard deviation, a
        period not finite and > 0, a count not an integer >= 1 or a negative seed.

    Notes
    -----
    measure and noise take ``k = 0, 1, 2, ...`` in order; a call may repeat the last ``k``
    (and gets the same noise) but may not go back or skip one. The arrays are copied: changing
    the caller's arrays afterwards has no effect.

    When every array is zero the model is noiseless: measure returns ``true_state`` itself and
    draws nothing.
    """

    def __init__(self, n_agents: int, period_s: float, seed: int, white_std: np.ndarray,
                 bias: np.ndarray, bias_walk_std: np.ndarray, chunk_steps: int = 1000,
                 stream_keys=None):
        _check_count('n_agents', n_agents)
        _check_count('chunk_steps', chunk_steps)
        _check_period(period_s)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f'seed must be an integer >= 0, got {seed!r}')
        self.n_agents = int(n_agents)
        self.period_s = float(period_s)
        self.seed = int(seed)
        self.chunk_steps = int(chunk_steps)
        shape = (self.n_agents, STATE_SIZE)
        arrays = {}
        for name, value in (('white_std', white_std), ('bias', bias),
                            ('bias_walk_std', bias_walk_std)):
            arr = np.array(value, dtype=np.float64)     # a copy, float64
            if arr.shape != shape:
                raise ValueError(f'{name} must have shape {shape} (n_agents, state columns), '
                                 f'got {arr.shape}')
            if not np.all(np.isfinite(arr)):
                raise ValueError(f'{name} must be finite')
            if name != 'bias' and np.any(arr < 0.0):
                raise ValueError(f'{name} must be >= 0')
            arr.flags.writeable = False
            arrays[name] = arr
        self.white_std = arrays['white_std']
        self.bias = arrays['bias']
        self.bias_walk_std = arrays['bias_walk_std']
        self._shape = shape
        # Walk increment scale sigma_b sqrt(h) [unit], (n, 12).
        self._walk_scale = self.bias_walk_std * math.sqrt(self.period_s)
        self.is_noiseless = not (np.any(self.white_std) or np.any(self.bias)
                                 or np.any(self.bias_walk_std))
        keys = stream_keys_of(self.seed, self.n_agents, stream_keys)
        self._generators = [
            np.random.Generator(np.random.PCG64(
                np.random.SeedSequence(root, spawn_key=(SENSOR_STREAM, i))))
            for root, i in keys] if not self.is_noiseless else []
        self._k_last = -1                     # last step served; -1 before the first call
        self._chunk_start = 0                 # step of self._chunk[0]
        self._chunk = np.zeros((0,) + shape)  # (steps, n, 12) additive error, read-only
        self._bias_next = self.bias.copy()    # b(self._chunk_start + len(self._chunk))
        self._zero = np.zeros(shape)
        self._zero.flags.writeable = False

    def _advance(self, k: int) -> None:
        """Accept step ``k`` (the last one again or the next) and draw a chunk when needed."""
        if k != self._k_last:
            if k != self._k_last + 1:
                raise ValueError(f'sensor steps go 0, 1, 2, ... in order (a step may repeat): '
                                 f'got k={k!r} after k={self._k_last}')
            self._k_last = k
            if not self.is_noiseless and k - self._chunk_start >= self._chunk.shape[0]:
                self._draw_chunk(k)

    def _draw_chunk(self, k0: int) -> None:
        """Draw the additive error of steps ``k0 .. k0 + chunk_steps - 1`` of all agents."""
        steps, n = self.chunk_steps, self.n_agents
        # Per agent, one contiguous block in the documented order: step, (white, walk), column.
        normals = np.empty((n, steps, 2, STATE_SIZE))
        for i, generator in enumerate(self._generators):
            generator.standard_normal(out=normals[i])
        white = normals[:, :, _WHITE, :].transpose(1, 0, 2) * self.white_std    # (steps, n, 12)
        # bias[j] = b(k0 + j): a running sum from b(k0), added one step at a time (cumsum is
        # sequential), so it is the same float for float whatever the chunk boundaries.
        bias = np.empty((steps + 1, n, STATE_SIZE))
        bias[0] = self._bias_next
        np.multiply(normals[:, :, _WALK, :].transpose(1, 0, 2), self._walk_scale, out=bias[1:])
        np.cumsum(bias, axis=0, out=bias)
        self._bias_next = bias[steps].copy()
        chunk = bias[:steps]
        chunk += white
        chunk.flags.writeable = False
        self._chunk, self._chunk_start = chunk, k0

    def noise(self, k: int) -> np.ndarray:
        """Additive error ``b(k) + white(k)`` of step ``k``.

        Parameters
        ----------
        k : int
            Control step: the last step served again, or the next one (see measure).

        Returns
        -------
        ndarray, (n, 12)
            The error [column unit], read-only (a view, valid for good).

        Raises
        ------
        ValueError
            For a step that goes back or skips one.
        """
        self._advance(k)
        if self.is_noiseless:
            return self._zero
        return self._chunk[k - self._chunk_start]

    def measure(self, k: int, true_state: np.ndarray) -> np.ndarray:
        """Measured state of control step ``k``: ``true_state + noise(k)``.

        Parameters
        ----------
        k : int
            Control step: 0 on the first call, then each call the previous step again (the
            same noise) or the next one.
        true_state : ndarray, (n, 12)
            True state (quav_core.state_layout units); never modified.

        Returns
        -------
        ndarray, (n, 12)
            A new array; for a noiseless model ``true_state`` itself (the same object).

        Raises
        ------
        ValueError
            For a step that goes back or skips one, or a state not of shape (n, 12).
        """
        if true_state.shape != self._shape:
            raise ValueError(f'true_state must have shape {self._shape}, '
                             f'got {true_state.shape}')
        self._advance(k)
        if self.is_noiseless:
            return true_state
        return true_state + self._chunk[k - self._chunk_start]
