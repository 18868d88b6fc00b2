"""Dryden gusts for a fleet: MIL-F-8785C low-altitude turbulence, discretised exactly, seeded.

Each agent carries its own independent realisation of the three Dryden channels (u
longitudinal, v lateral, w vertical), driven by its own random stream, so agent ``i``'s gusts
depend only on (model parameters, ``seed``, ``i``, step ``k``): never on the fleet size nor on
how the steps are batched. The filters are discretised exactly (matrix exponential for the
transition, Van Loan's method for the process noise), not by Euler, and every channel starts
from its stationary distribution, so the gust process is stationary from step 0 and has
standard deviation exactly ``sigma_m_s`` at any control period.

Gusts are generated in chunks of steps (vectorised over time with first-order recursive
filters), so ``DrydenTurbulence.velocity`` costs a slice on the per-step path. Pure numpy and
scipy, SI units; the world frame is ENU, z up (REP 103).

References
----------
MathWorks, "Dryden Wind Turbulence Model (Continuous)", Aerospace Blockset documentation,
https://www.mathworks.com/help/aeroblks/drydenwindturbulencemodelcontinuous.html (after
MIL-F-8785C, "Flying Qualities of Piloted Airplanes", 1980, and MIL-HDBK-1797).
C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE Trans. Automatic
Control 23(3), 1978.
"""

import math
import operator

import numpy as np

from quav_sim.world.sensors import stream_keys_of

# SeedSequence spawn_key (TURBULENCE_STREAM, agent) names agent's turbulence stream.
TURBULENCE_STREAM = 2

FOOT_M = 0.3048
# MIL-F-8785C low-altitude model: valid below 1000 ft; below 10 ft the altitude is clamped.
LOW_ALTITUDE_MAX_FT = 1000.0
LOW_ALTITUDE_MIN_FT = 10.0
# Horizontal mean wind below this [m/s] has no direction: u is taken along world x.
CALM_WIND_M_S = 1e-6

U, V, W = range(3)
# Per agent state: [u, v1, v2, w1, w2] (u first order, v and w second order, see dryden_channel).
STATE_SIZE = 5
_STATE_U, _STATE_V, _STATE_W = 0, 1, 3


def low_altitude_parameters(altitude_m: float,
                            wind_speed_6m_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """MIL-F-8785C low-altitude Dryden intensities and scale lengths.

    With h the altitude in feet, clamped to at least 10 ft (the model's lower limit: a lower or
    negative altitude gives the 10 ft values), and W20 the wind speed at 20 ft (6.096 m)::

        L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2                        [ft]
        sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

    (MathWorks, "Dryden Wind Turbulence Model (Continuous)", low-altitude model; W20 is 15, 30
    and 45 knots for light, moderate and severe turbulence). The intensities scale with W20 so
    they come out in its unit, here m/s; the lengths are converted from feet to metres.

    Parameters
    ----------
    altitude_m : float
        Height above ground [m]; at most 1000 ft (304.8 m), the limit of the low-altitude form.
    wind_speed_6m_m_s : float
        Mean wind speed at 20 ft (6.096 m) above ground, W20 [m/s], >= 0.

    Returns
    -------
    sigma_m_s : np.ndarray
        Turbulence intensities (u, v, w), shape (3,) [m/s].
    scale_length_m : np.ndarray
        Scale lengths (L_u, L_v, L_w), shape (3,) [m].

    Raises
    ------
    ValueError
        For a non-finite input, an altitude above 1000 ft or a negative wind speed.
    """
    if not (math.isfinite(altitude_m) and math.isfinite(wind_speed_6m_m_s)):
        raise ValueError('altitude and wind speed must be finite')
    h_ft = max(altitude_m / FOOT_M, LOW_ALTITUDE_MIN_FT)
    if h_ft > LOW_ALTITUDE_MAX_FT * (1.0 + 1e-12):
        raise ValueError(f'altitude {altitude_m} m is above the low-altitude model limit '
                         f'({LOW_ALTITUDE_MAX_FT * FOOT_M} m = 1000 ft)')
    if wind_speed_6m_m_s < 0.0:
        raise ValueError(f'wind speed at 6 m must be >= 0, got {wind_speed_6m_m_s}')
    factor = 0.177 + 0.000823 * h_ft
    length_uv_ft = h_ft / factor ** 1.2
    sigma_w_m_s = 0.1 * wind_speed_6m_m_s
    sigma_uv_m_s = sigma_w_m_s / factor ** 0.4
    sigma_m_s = np.array([sigma_uv_m_s, sigma_uv_m_s, sigma_w_m_s])
    scale_length_m = np.array([length_uv_ft, length_uv_ft, h_ft]) * FOOT_M
    return sigma_m_s, scale_length_m


def dryden_channel(scale_length_m: float, airspeed_m_s: float,
                   second_order: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous state-space (A, B, C) of one unit-intensity Dryden channel (sigma = 1).

    With T = L / V [s] the channel realises, from white noise of unit intensity
    (E[w(t) w(t')] = delta(t - t'))::

        first order  (u):    H(s) = sqrt(pi) sqrt(2 L / (pi V)) / (1 + T s)
        second order (v, w): H(s) = sqrt(pi) sqrt(L / (pi V)) (1 + sqrt(3) T s) / (1 + T s)^2

    i.e. the MathWorks / MIL-F-8785C transfer functions (with sigma = 1) times sqrt(pi). Those
    are written for the convention that |H(j omega)|^2 is the one-sided PSD over omega [rad/s]
    in [0, inf), sigma^2 = integral_0^inf |H(j omega)|^2 d omega, which is the same as driving H
    by white noise of two-sided intensity pi; folding sqrt(pi) into B gives unit intensity and
    a stationary output variance of exactly 1.

    The first-order channel is the Ornstein-Uhlenbeck process ``A = -1/T``, ``B = sqrt(2/T)``,
    ``C = 1``. The second-order channel uses the Jordan form of its double pole, scaled so both
    states have O(1) variance: ``A = [[-1, 1], [0, -1]] / T``, ``B = [0, sqrt(2/T)]^T``,
    ``C = [(1 - sqrt 3) / sqrt 2, sqrt(3/2)]``; its discrete transition is upper triangular,
    which DrydenTurbulence uses to run it as two first-order recursions.

    Parameters
    ----------
    scale_length_m : float
        Scale length L [m], > 0.
    airspeed_m_s : float
        Speed V [m/s] at which the frozen turbulence field passes the vehicle, > 0.
    second_order : bool
        False for the longitudinal (u) form, True for the lateral / vertical (v, w) form.

    Returns
    -------
    a : np.ndarray
        State matrix, shape (m, m) [1/s], m = 1 or 2.
    b : np.ndarray
        Noise input matrix, shape (m, 1) [1/sqrt(s)].
    c : np.ndarray
        Output matrix, shape (1, m) [-] (output in units of sigma).
    """
    t_s = scale_length_m / airspeed_m_s
    if not second_order:
        return (np.array([[-1.0 / t_s]]), np.array([[math.sqrt(2.0 / t_s)]]),
                np.array([[1.0]]))
    root3 = math.sqrt(3.0)
    a = np.array([[-1.0, 1.0], [0.0, -1.0]]) / t_s
    b = np.array([[0.0], [math.sqrt(2.0 / t_s)]])
    c = np.array([[(1.0 - root3) / math.sqrt(2.0), math.sqrt(1.5)]])
    return a, b, c


def discretise(a: np.ndarray, b: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order discretisation of ``x' = A x + B w`` with unit-intensity white noise w.

    ``Ad = expm(A h)`` and ``Qd = integral_0^h expm(A s) B B^T expm(A^T s) ds``, the latter by
    Van Loan's method: with ``M = [[-A, B B^T], [0, A^T]] h`` and ``F = expm(M)``,
    ``Qd = F22^T F12`` (F22^T = Ad). Then ``x(k+1) = Ad x(k) + chol(Qd) n(k)``, n(k) standard
    normal, has exactly the statistics of the continuous process sampled every h.

    F12 grows like exp(|A| h) while F22 decays like exp(-|A| h), so for ``|A| h > 1`` (a period
    longer than the correlation time) Van Loan's product cancels catastrophically; there it is
    applied to ``h / 2^s`` with ``|A| h / 2^s <= 1`` and doubled back exactly,
    ``Q(2 t) = Ad(t) Q(t) Ad(t)^T + Q(t)``.

    Parameters
    ----------
    a : np.ndarray
        State matrix, shape (m, m) [1/s].
    b : np.ndarray
        Noise input matrix, shape (m, p).
    period_s : float
        Sample period h [s], > 0.

    Returns
    -------
    ad : np.ndarray
        Discrete transition, shape (m, m).
    qd : np.ndarray
        Discrete process-noise covariance (symmetrised), shape (m, m).
    """
    import scipy.linalg        # here, not at the top: scipy costs every node process ~1 s
    m = a.shape[0]
    norm = float(np.linalg.norm(a, 1)) * period_s
    halvings = max(0, math.ceil(math.log2(norm))) if norm > 1.0 else 0
    step_s = period_s / 2 ** halvings
    block = np.zeros((2 * m, 2 * m))
    block[:m, :m] = -a
    block[:m, m:] = b @ b.T
    block[m:, m:] = a.T
    f = scipy.linalg.expm(block * step_s)
    qd = f[m:, m:].T @ f[:m, m:]
    for _ in range(halvings):
        ad_step = scipy.linalg.expm(a * step_s)
        qd = ad_step @ qd @ ad_step.T + qd
        step_s *= 2.0
    qd = 0.5 * (qd + qd.T)
    # expm(A h) itself rather than F22^T (equal but for rounding): it keeps the exact zeros of
    # a triangular A, which F22^T, from the full block, does not.
    return scipy.linalg.expm(a * period_s), qd


class _Channel:
    """One discretised Dryden channel (unit sigma): transition, noise factor, stationary
    covariance and its factor, output row and the normalisation making the variance 1."""

    def __init__(self, scale_length_m: float, airspeed_m_s: float, period_s: float,
                 second_order: bool):
        import scipy.linalg
        a, b, self.c = dryden_channel(scale_length_m, airspeed_m_s, second_order)
        self.ad, self.qd = discretise(a, b, period_s)
        self.noise_factor = scipy.linalg.cholesky(self.qd, lower=True)
        self.covariance = scipy.linalg.solve_discrete_lyapunov(self.ad, self.qd)
        self.covariance = 0.5 * (self.covariance + self.covariance.T)
        self.stationary_factor = scipy.linalg.cholesky(self.covariance, lower=True)
        # 1 up to rounding: dryden_channel already has unit output variance.
        self.normalisation = 1.0 / math.sqrt((self.c @ self.covariance @ self.c.T).item())
        if second_order and self.ad[1, 0] != 0.0:
            raise ArithmeticError('second-order Dryden transition is not upper triangular')


def _integer(value, name: str) -> int:
    """``value`` as a Python int (numpy integers accepted), ValueError for anything else."""
    try:
        return operator.index(value)
    except TypeError:
        raise ValueError(f'{name} must be an integer, got {value!r}') from None


def _positive_int(value, name: str) -> int:
    number = _integer(value, name)
    if number < 1:
        raise ValueError(f'{name} must be >= 1, got {number}')
    return number


def _vector3(value, name: str) -> np.ndarray:
    vector = np.array(value, dtype=float)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise ValueError(f'{name} must be 3 finite numbers (u, v, w), got {value!r}')
    return vector


def _ar1(noise: np.ndarray, pole: float, start: np.ndarray) -> np.ndarray:
    """``y[:, j] = noise[:, j] + pole * y[:, j - 1]`` with ``y[:, -1] = start``, along axis 1.

    lfilter's first-order direct form II transposed does exactly this arithmetic, and its
    carried state is ``pole * y``, so splitting the steps into chunks changes no bit.
    """
    import scipy.signal
    y, _ = scipy.signal.lfilter([1.0], [1.0, -pole], noise, axis=1,
                                zi=(pole * start)[:, None])
    return y


class DrydenTurbulence:
    """Dryden turbulence for a fleet, one independent stationary realisation per agent.

    Each channel (u longitudinal, v lateral, w vertical) is the Dryden filter of
    ``dryden_channel`` scaled by its intensity, discretised exactly at ``period_s``
    (``discretise``) and started from a draw of its stationary distribution; the output of
    every step is normalised so its stationary variance is exactly ``sigma_m_s ** 2`` (the
    normalisation, ``self.normalisation``, is 1 up to rounding: see ``dryden_channel`` for the
    PSD convention). Taylor's frozen-turbulence hypothesis: the field passes the vehicle at the
    constant ``airspeed_m_s``, so the time correlation scale of a channel is L / V.

    Agent i draws its standard normals from
    ``Generator(PCG64(SeedSequence(seed, spawn_key=(TURBULENCE_STREAM, i))))``: first the five
    for its initial state, then five per step, in step order. Its gusts therefore depend only
    on (sigma, L, V, period, seed, i, k), not on ``n_agents`` nor on ``chunk_steps``.

    Parameters
    ----------
    n_agents : int
        Number of agents n, >= 1.
    sigma_m_s : array_like
        Intensities (sigma_u, sigma_v, sigma_w), shape (3,) [m/s], each >= 0 (0 gives zeros).
    scale_length_m : array_like
        Scale lengths (L_u, L_v, L_w), shape (3,) [m], each > 0.
    airspeed_m_s : float
        Speed V of the vehicle relative to the mean air [m/s], > 0 (for hovering agents, the
        mean wind speed; the model degenerates as V -> 0).
    period_s : float
        Control period h [s] between steps k and k + 1, > 0.
    seed : int
        Run seed, >= 0.
    chunk_steps : int, optional
        Steps generated at once per agent (vectorised), >= 1. Affects speed and memory
        (n * chunk_steps * 8 doubles), never the values.
    stream_keys : sequence of (int, int), optional
        Per agent, the (root seed, agent index) of its stream (default ``(seed, i)``; see
        quav_sim.world.sensors.stream_keys_of).

    Attributes
    ----------
    channels : tuple
        The unit-sigma discrete channels (u, v, w): ``ad``, ``qd`` (transition and noise
        covariance), ``noise_factor`` (chol Qd), ``covariance`` (stationary, from
        solve_discrete_lyapunov), ``stationary_factor``, ``c`` and ``normalisation``.
    normalisation : np.ndarray
        Output scale per channel making the stationary variance sigma^2, shape (3,) [-]; 1 up
        to rounding (within ~1e-9 unless L / V exceeds ~1e8 periods).

    Raises
    ------
    ValueError
        For any input outside the ranges above.
    """

    def __init__(self, n_agents: int, sigma_m_s, scale_length_m, airspeed_m_s: float,
                 period_s: float, seed: int, chunk_steps: int = 1000, stream_keys=None):
        self.n_agents = _positive_int(n_agents, 'n_agents')
        self.chunk_steps = _positive_int(chunk_steps, 'chunk_steps')
        self.sigma_m_s = _vector3(sigma_m_s, 'sigma_m_s')
        self.scale_length_m = _vector3(scale_length_m, 'scale_length_m')
        if np.any(self.sigma_m_s < 0.0):
            raise ValueError(f'sigma_m_s must be >= 0, got {self.sigma_m_s}')
        if np.any(self.scale_length_m <= 0.0):
            raise ValueError(f'scale_length_m must be > 0, got {self.scale_length_m}')
        self.airspeed_m_s = float(airspeed_m_s)
        if not (math.isfinite(self.airspeed_m_s) and self.airspeed_m_s > 0.0):
            raise ValueError(f'airspeed_m_s must be finite and > 0, got {airspeed_m_s!r}')
        self.period_s = float(period_s)
        if not (math.isfinite(self.period_s) and self.period_s > 0.0):
            raise ValueError(f'period_s must be finite and > 0, got {period_s!r}')
        self.seed = _integer(seed, 'seed')
        if self.seed < 0:
            raise ValueError(f'seed must be >= 0, got {self.seed}')

        self.channels = tuple(
            _Channel(float(self.scale_length_m[c]), self.airspeed_m_s, self.period_s, c != U)
            for c in (U, V, W))
        self.normalisation = np.array([ch.normalisation for ch in self.channels])
        # Output gains per state: sigma * normalisation * C.
        self._gains = [self.sigma_m_s[c] * ch.normalisation * ch.c[0]
                       for c, ch in enumerate(self.channels)]
        self._rngs = [np.random.Generator(np.random.PCG64(np.random.SeedSequence(
            root, spawn_key=(TURBULENCE_STREAM, i))))
            for root, i in stream_keys_of(self.seed, self.n_agents, stream_keys)]

        # Stationary initial state, (n, 5).
        draw = np.empty((self.n_agents, STATE_SIZE))
        for i, rng in enumerate(self._rngs):
            rng.standard_normal(STATE_SIZE, out=draw[i])
        self._state = self._correlate(draw, 'stationary_factor')
        self._k = -1                # last step returned
        self._chunk_start = 0       # step of self._buffer[0]
        self._buffer = np.empty((0, self.n_agents, 3))
        self._current = self._buffer

    def _correlate(self, normals: np.ndarray, factor: str) -> np.ndarray:
        """Per channel, ``factor @ normals`` along the last axis (elementwise, so the
        arithmetic is the same for any batch shape)."""
        out = np.empty_like(normals)
        (lu,) = getattr(self.channels[U], factor)
        out[..., _STATE_U] = lu[0] * normals[..., _STATE_U]
        for c, s in ((V, _STATE_V), (W, _STATE_W)):
            lower = getattr(self.channels[c], factor)
            out[..., s] = lower[0, 0] * normals[..., s]
            out[..., s + 1] = lower[1, 0] * normals[..., s] + lower[1, 1] * normals[..., s + 1]
        return out

    def _generate_chunk(self) -> None:
        """Fill self._buffer with the next chunk_steps steps, (m, n, 3), and advance state."""
        m, n = self.chunk_steps, self.n_agents
        normals = np.empty((n, m, STATE_SIZE))
        for i, rng in enumerate(self._rngs):
            rng.standard_normal((m, STATE_SIZE), out=normals[i])
        noise = self._correlate(normals, 'noise_factor')     # chol(Qd) n(k), (n, m, 5)
        x0 = self._state
        buffer = np.zeros((m, n, 3))
        new_state = np.empty_like(x0)

        ad = self.channels[U].ad
        y = _ar1(noise[..., _STATE_U], ad[0, 0], x0[:, _STATE_U])   # y[:, j] = x(k0 + j + 1)
        new_state[:, _STATE_U] = y[:, -1]
        if self.sigma_m_s[U] > 0.0:
            states = np.concatenate((x0[:, _STATE_U, None], y[:, :-1]), axis=1)
            buffer[:, :, U] = (self._gains[U][0] * states).T

        for c, s in ((V, _STATE_V), (W, _STATE_W)):
            ad = self.channels[c].ad
            y2 = _ar1(noise[..., s + 1], ad[1, 1], x0[:, s + 1])
            states2 = np.concatenate((x0[:, s + 1, None], y2[:, :-1]), axis=1)
            y1 = _ar1(noise[..., s] + ad[0, 1] * states2, ad[0, 0], x0[:, s])
            states1 = np.concatenate((x0[:, s, None], y1[:, :-1]), axis=1)
            new_state[:, s], new_state[:, s + 1] = y1[:, -1], y2[:, -1]
            if self.sigma_m_s[c] > 0.0:
                gain = self._gains[c]
                buffer[:, :, c] = (gain[0] * states1 + gain[1] * states2).T

        buffer.flags.writeable = False
        self._chunk_start += self._buffer.shape[0]
        self._buffer = buffer
        self._state = new_state

    def velocity(self, k: int) -> np.ndarray:
        """Gust velocity of every agent at control step ``k`` (time ``k * period_s``).

        Parameters
        ----------
        k : int
            Step index: 0 on the first call, then each call the previous k or the previous
            k + 1.

        Returns
        -------
        np.ndarray
            Gusts (u, v, w) in the turbulence frame (see ``gust_to_world``), shape (n, 3)
            [m/s]; a read-only view, valid for as long as the caller keeps it.

        Raises
        ------
        ValueError
            If ``k`` is not an integer, goes back or skips a step.
        """
        if k.__class__ is not int:
            k = _integer(k, 'k')
        if k == self._k and k >= 0:
            return self._current
        if k != self._k + 1:
            raise ValueError(f'turbulence steps must come in order: step {self._k} was the '
                             f'last, got {k!r}')
        j = k - self._chunk_start
        if j >= self._buffer.shape[0]:
            self._generate_chunk()
            j = k - self._chunk_start
        self._k = k
        self._current = self._buffer[j]
        return self._current

    def autocovariance(self, lag_steps: int) -> np.ndarray:
        """Exact stationary autocovariance of the discrete model, ``E[y(k + lag) y(k)]``.

        Parameters
        ----------
        lag_steps : int
            Lag in steps, >= 0.

        Returns
        -------
        np.ndarray
            Autocovariance of (u, v, w), shape (3,) [m^2/s^2]; equals the continuous Dryden
            ``sigma^2 exp(-V tau / L)`` (u) and ``sigma^2 (1 - V tau / (2 L)) exp(-V tau / L)``
            (v, w) at tau = lag_steps * period_s, up to rounding.
        """
        lag = _integer(lag_steps, 'lag_steps')
        if lag < 0:
            raise ValueError(f'lag_steps must be >= 0, got {lag}')
        values = [(ch.c @ np.linalg.matrix_power(ch.ad, lag) @ ch.covariance @ ch.c.T).item()
                  * ch.normalisation ** 2 for ch in self.channels]
        return self.sigma_m_s ** 2 * np.array(values)


def gust_to_world(gust_uvw: np.ndarray, mean_wind_w_m_s: np.ndarray) -> np.ndarray:
    """Rotate turbulence-frame gusts into the world frame (ENU, z up, REP 103).

    The turbulence frame of the low-altitude model: u along the horizontal direction of the
    mean wind (world x when the mean wind's horizontal part is below 1e-6 m/s), v horizontal to
    the left of u (z cross u), w along world +z. Only the gust is returned; the total wind is
    ``mean_wind_w_m_s + gust_to_world(gust_uvw, mean_wind_w_m_s)``.

    Parameters
    ----------
    gust_uvw : np.ndarray
        Gusts (u, v, w), shape (n, 3) [m/s].
    mean_wind_w_m_s : np.ndarray
        Mean wind in the world frame (the air's velocity), shape (3,) for the whole fleet or
        (n, 3) per agent [m/s].

    Returns
    -------
    np.ndarray
        Gusts in the world frame, shape (n, 3) [m/s].
    """
    gust = np.asarray(gust_uvw, dtype=float)
    wind = np.asarray(mean_wind_w_m_s, dtype=float)
    if gust.ndim != 2 or gust.shape[1] != 3:
        raise ValueError(f'gust_uvw must have shape (n, 3), got {gust.shape}')
    if wind.shape == (3,):
        # One heading for the fleet: a single rotation matrix (the fast, common case).
        wind_x, wind_y = float(wind[0]), float(wind[1])
        horizontal = math.hypot(wind_x, wind_y)
        if horizontal < CALM_WIND_M_S:
            cos_heading, sin_heading = 1.0, 0.0
        else:
            cos_heading, sin_heading = wind_x / horizontal, wind_y / horizontal
        rotation_t = np.array([[cos_heading, sin_heading, 0.0],
                               [-sin_heading, cos_heading, 0.0],
                               [0.0, 0.0, 1.0]])
        return gust @ rotation_t
    if wind.shape != gust.shape:
        raise ValueError(f'mean_wind_w_m_s must have shape (3,) or {gust.shape}, '
                         f'got {wind.shape}')
    horizontal = np.hypot(wind[:, 0], wind[:, 1])
    calm = horizontal < CALM_WIND_M_S
    safe = np.where(calm, 1.0, horizontal)
    cos_heading = np.where(calm, 1.0, wind[:, 0] / safe)
    sin_heading = np.where(calm, 0.0, wind[:, 1] / safe)
    u, v, w = gust[:, 0], gust[:, 1], gust[:, 2]
    return np.stack((cos_heading * u - sin_heading * v, sin_heading * u + cos_heading * v, w),
                    axis=1)
