"""The paper's finite reward response filter (the "reflexive gamma function").

Before training, the agent probes the environment: it commands ONE unit action to the structure
at rest, with no ground motion, through the same actuator delay it will later train with, and
records the monitored floor's displacement. The filter is built from that response:

1. take ``|response|``;
2. replace it by the envelope of its peaks (definition below);
3. normalise to peak 1;
4. cut it after the peak, at the first step where the envelope falls below ``threshold``
   (the paper's p = 15 %).

The weights ``gamma_0 .. gamma_n`` are the envelope before the cut. The envelope's value at the
cut itself, ``gamma_(n+1)``, is kept as ``after_cut_value``: it is the bootstrap weight of the
paper's target under the "after_cut" reading (see :func:`jaxrl_delay.learn.targets.filtered`).

Envelope
--------
Let ``a = |response|`` and call index ``i`` a local maximum when ``a[i] > a[i-1]`` and
``a[i] >= a[i+1]``. ``a[-1]`` counts as 0 (the structure was at rest). The last sample is never
a local maximum, because what follows it is unknown.

* Before the first local maximum the envelope is ``a`` itself: the rise, including the zeros
  while the command is still in the delay line.
* From the first local maximum to the last one, the envelope interpolates between successive
  local maxima, and never drops below ``a`` itself: ``max(interpolation, a)``. By default
  (``interpolation="geometric"``) it interpolates ``log a`` linearly, i.e.
  ``p_k (p_{k+1}/p_k)^s``; ``interpolation="linear"`` interpolates ``a`` linearly.
  The peak envelope of a viscously damped mode is exactly exponential, so the geometric form is
  exact for it. For light damping the two agree closely (adjacent peaks differ by a factor
  ``exp(-pi zeta)``; the largest gap, at mid-segment, is below 1e-3 of the peak for zeta = 1 %).
  They differ a great deal for heavy damping with a remaining oscillation. The ``paper`` preset
  (zeta = 0.994) gives a second peak some 1e-13 below the first, half a damped period (0.46 s,
  46 steps) later. A straight line between those two peaks stays above 15 % for 40 steps
  after the peak. The response itself drops below 15 % within 6 steps, and the geometric form
  (which there falls faster than the response, so the ``max`` with ``a`` gives ``a``) follows it.
* After the last local maximum the envelope follows ``a`` while ``a`` keeps falling to the end
  of the probe. This is the over- or critically damped single hump, and the tail after the last
  resolved peak of a well-decayed oscillation. If ``a`` rises again before the probe ends (an
  oscillation whose next peak the probe did not reach), the envelope is left undefined past the
  last local maximum. A cut is never placed there.

The envelope is normalised by its global maximum, which is ``max a``. The cut is the first index
after the peak where the envelope is below ``threshold``. If there is none within the defined
envelope, the probe was too short and a ``ValueError`` says so.

Index conventions (the env's): entry ``j`` of the probe is the displacement at the end of
control step ``j``. The unit command is issued at step 0 and, with a delay of ``d`` steps, acts
during step ``d``. So entries ``0 .. d-1`` are exactly zero and ``start_index == d``.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .structural import Env, EnvParams

__all__ = [
    "FilterWeights",
    "impulse_response",
    "peak_envelope",
    "reflexive_gamma",
    "default_probe_steps",
    "build_filter",
    "MAX_PROBE_STEPS",
]

# The longest probe build_filter chooses by itself (100 s at 100 Hz). A structure that decays
# more slowly than this (e.g. undamped) needs an explicit max_steps, and will usually need a
# threshold larger than its decay allows anyway.
MAX_PROBE_STEPS = 10_000


@dataclasses.dataclass(frozen=True)
class FilterWeights:
    """A reflexive gamma function.

    Attributes:
        weights: ``gamma_0 .. gamma_n``, shape (n+1,), float64, max 1. Index ``j`` weighs the
            reward ``j`` steps after the action.
        after_cut_value: the envelope one step past the last weight, ``gamma_(n+1)``
            (``< threshold``).
        peak_index: index of the peak (weight 1).
        start_index: first index with a non-zero response (the delay in steps).
        threshold: the cut level, a fraction of the peak.
    """

    weights: np.ndarray
    after_cut_value: float
    peak_index: int
    start_index: int
    threshold: float

    def __post_init__(self):
        w = np.array(self.weights, dtype=np.float64, copy=True)
        if w.ndim != 1 or w.size == 0:
            raise ValueError(f"FilterWeights.weights: need a non-empty 1-D array, got shape {w.shape}")
        w.setflags(write=False)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "after_cut_value", float(self.after_cut_value))
        object.__setattr__(self, "peak_index", int(self.peak_index))
        object.__setattr__(self, "start_index", int(self.start_index))
        object.__setattr__(self, "threshold", float(self.threshold))

    @property
    def length(self) -> int:
        """Number of weights, n + 1."""
        return int(self.weights.shape[0])

    @property
    def total(self) -> float:
        """Sum of the weights (the divisor of the ``scale="sum"`` targets)."""
        return float(self.weights.sum())


# --------------------------------------------------------------------------------------
# The probe
# --------------------------------------------------------------------------------------


def probe_params(params: EnvParams) -> EnvParams:
    """``params`` with no ground motion and the two actions [0 N, 1 N]."""
    dtype = params.force_levels.dtype
    return params.replace(
        ground_windows=jnp.zeros_like(params.ground_windows),
        force_levels=jnp.asarray([0.0, 1.0], dtype),
    )


def _probe(env: Env, params: EnvParams, n_steps: int):
    params = probe_params(params)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    actions = jnp.zeros((n_steps,), jnp.int32).at[0].set(1)

    def body(state, action):  # the force of level `action`, whatever the env's action form
        _, state, _, _, _, info = env.step_command(None, state, params.force_levels[action], params)
        return state, info["displacement"][params.monitored]

    _, u = jax.lax.scan(body, state, actions)
    return u


_probe_jit = jax.jit(_probe, static_argnums=(0, 2))


def impulse_response(env: Env, params: EnvParams, n_steps: int) -> np.ndarray:
    """Monitored-floor displacement [m] after one unit (1 N) command, as float64 (n_steps,).

    The structure starts at rest with zero ground motion. Action 1 (1 N) is commanded at step 0
    and action 0 (0 N) afterwards, through the delay in ``params.delay``. Entry ``j`` is the
    displacement at the end of step ``j``. The computation runs in ``params``' dtype.
    """
    n_steps = int(n_steps)
    if n_steps < 1:
        raise ValueError(f"impulse_response: n_steps must be >= 1, got {n_steps}")
    if np.ndim(params.delay) != 0:
        raise ValueError("impulse_response: needs the params of one environment (a scalar delay)")
    return np.asarray(_probe_jit(env, params, n_steps), dtype=np.float64)


# --------------------------------------------------------------------------------------
# Envelope and filter
# --------------------------------------------------------------------------------------


def _local_maxima(a: np.ndarray) -> np.ndarray:
    """Indices i with a[i] > a[i-1] and a[i] >= a[i+1]; a[-1] counts as 0 (rest before the probe)."""
    if a.size < 2:
        return np.zeros(0, dtype=np.int64)
    before = np.concatenate([[0.0], a[:-2]])
    inner = (a[:-1] > before) & (a[:-1] >= a[1:])
    return np.nonzero(inner)[0]


def peak_envelope(response, interpolation: str = "geometric") -> np.ndarray:
    """Envelope of ``|response|`` (not normalised), NaN where undefined (see the module doc).

    Args:
        response: 1-D array.
        interpolation: ``"geometric"`` (log-linear between peaks, the default) or ``"linear"``.
    """
    if interpolation not in ("geometric", "linear"):
        raise ValueError(f"interpolation: must be 'geometric' or 'linear', got {interpolation!r}")
    a = np.abs(np.asarray(response, dtype=np.float64))
    if a.ndim != 1:
        raise ValueError(f"response: need a 1-D array, got shape {a.shape}")
    env = np.full(a.shape, np.nan)
    peaks = _local_maxima(a)
    if peaks.size == 0:
        # No maximum yet: the response is still rising at the end of the probe.
        env[:] = a
        return env
    first, last = int(peaks[0]), int(peaks[-1])
    env[: first + 1] = a[: first + 1]
    idx = np.arange(first, last + 1)
    if interpolation == "linear":
        env[first : last + 1] = np.interp(idx, peaks, a[peaks])
    else:
        env[first : last + 1] = np.exp(np.interp(idx, peaks, np.log(a[peaks])))
    # Never below the response itself (the upper envelope), and exact at the peaks.
    env[first : last + 1] = np.maximum(env[first : last + 1], a[first : last + 1])
    env[peaks] = a[peaks]
    tail = a[last:]
    if np.all(np.diff(tail) <= 0):
        env[last:] = tail
    return env


def reflexive_gamma(response, threshold: float = 0.15, interpolation: str = "geometric") -> FilterWeights:
    """Build the filter from a probe response (see the module docstring for the definitions).

    Raises:
        ValueError: a bad threshold, an all-zero response, or a response whose envelope does not
            fall below ``threshold`` within the probe ("raise the probe length").
    """
    threshold = float(threshold)
    if not (math.isfinite(threshold) and 0.0 < threshold < 1.0):
        raise ValueError(f"threshold: must be in (0, 1), got {threshold!r}")
    a = np.abs(np.asarray(response, dtype=np.float64))
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"response: need a non-empty 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("response: must be finite")
    peak_value = float(a.max())
    if peak_value <= 0.0:
        raise ValueError(
            "response: all zeros; the action had no effect within the probe "
            "(is the delay longer than the probe? raise the probe length)"
        )
    start = int(np.argmax(a > 0.0))
    env = peak_envelope(a, interpolation) / peak_value
    peak = int(np.argmax(a))
    after = np.nonzero(env[peak + 1 :] < threshold)[0]  # NaN compares False: never cut there
    if after.size == 0:
        defined = np.nonzero(np.isfinite(env))[0]
        lowest = float(np.nanmin(env[peak:])) if defined.size else float("nan")
        raise ValueError(
            f"reflexive_gamma: the response envelope does not fall below threshold={threshold:g} of "
            f"its peak within the probe of {a.size} steps (peak at step {peak}, lowest envelope "
            f"value after the peak {lowest:.3g}, defined up to step {int(defined[-1]) if defined.size else -1}); "
            "raise the probe length (n_steps / max_steps)"
        )
    cut = peak + 1 + int(after[0])
    return FilterWeights(
        weights=env[:cut],
        after_cut_value=float(env[cut]),
        peak_index=peak,
        start_index=start,
        threshold=threshold,
    )


# --------------------------------------------------------------------------------------
# Probe length and the one-call builder
# --------------------------------------------------------------------------------------


def default_probe_steps(params: EnvParams, threshold: float = 0.15) -> int:
    """A probe long enough for the envelope to decay below ``threshold``, from the discrete model.

    With ``rho = max |eig(phi)|`` (the slowest mode), ``sigma = -ln rho`` per step (``zeta omega dt``
    for a damped mode), and ``P`` that mode's period in steps (0 when its eigenvalues are real, or
    when ``3 P`` exceeds the cap: a critically damped mode's repeated eigenvalue comes out of
    rounding as a complex pair with a tiny angle)::

        steps = delay + ceil(2 (ln(1/threshold) + 1) / sigma) + 3 P + 16

    ``ln(1/threshold)/sigma`` is the decay time of the peak envelope. The factor 2 and the ``+1``
    cover the rise to the peak: for a critically damped oscillator the shape ``t e^{-t}`` falls
    to 15 % of its peak at ``t = 4.4/sigma``, and the formula gives 5.8/sigma. The last terms
    leave a few periods to resolve the peaks near the cut. The result is capped at
    ``delay + MAX_PROBE_STEPS``.
    """
    phi = np.asarray(params.phi, dtype=np.float64)
    delay = int(np.asarray(params.delay))
    eig = np.linalg.eigvals(phi)
    slowest = eig[np.argmax(np.abs(eig))]
    rho = float(np.abs(slowest))
    sigma = -math.log(rho) if 0.0 < rho < 1.0 else 0.0
    angle = abs(float(np.angle(slowest)))
    period = 2.0 * math.pi / angle if angle > 1e-12 else 0.0
    if sigma <= 0.0:
        return delay + MAX_PROBE_STEPS
    if 3.0 * period >= MAX_PROBE_STEPS:
        # Critically damped, or overdamped up to rounding (a repeated real eigenvalue computed
        # as a complex pair with a tiny angle): no oscillation to resolve within any probe.
        period = 0.0
    steps = math.ceil(2.0 * (math.log(1.0 / threshold) + 1.0) / sigma) + math.ceil(3.0 * period) + 16
    return delay + min(steps, MAX_PROBE_STEPS)


def build_filter(
    env: Env,
    params: EnvParams,
    threshold: float = 0.15,
    max_steps: int | None = None,
    interpolation: str = "geometric",
) -> FilterWeights:
    """Probe ``env`` under ``params`` and build its reflexive gamma function.

    ``max_steps`` is the probe length (default :func:`default_probe_steps`). Raises ValueError
    when the envelope did not reach the cut within the probe.
    """
    n = default_probe_steps(params, threshold) if max_steps is None else int(max_steps)
    return reflexive_gamma(impulse_response(env, params, n), threshold, interpolation)
