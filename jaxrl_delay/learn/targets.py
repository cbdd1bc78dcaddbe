"""TD targets as data: one-step, n-step, delay-shifted n-step and the filtered target.

A DQN learner here does not branch on the method. Every method is a :class:`TargetSpec`,
a set of arrays that describes one linear target::

    y_t = sum_{j<k} w_j r_{t+j}  +  w_boot * max_a Q_target(s_{t+k}, a)

``w`` (``reward_weights``) is zero-padded to a static length ``L_MAX``, ``k``
(``bootstrap_offset``) satisfies ``1 <= k <= L_MAX`` and every weight at ``j >= k`` is zero.
Because a spec is a pytree of arrays of fixed shape, specs for different methods with the same
``L_MAX`` run through one compiled program, and stacked specs (:func:`stack`) vmap.

Episode ends
------------
Episodes hold ``T`` steps, rewards ``r_0..r_{T-1}`` and observations ``s_0..s_T``. For step ``t``
let ``m = T - t`` be the number of steps left (``m >= 1``).

* ``m >= k``: the usual target. Reward sum over ``j < k``, bootstrap state ``s_{t+k}``, weight
  ``w_boot``. One exception: if the episode *terminated* and ``m == k``, the bootstrap state
  ``s_{t+k} = s_T`` is the terminal state, whose value is zero, so the weight is 0 (this is the
  ``(1 - done)`` of ordinary one-step DQN; without it a one-step target would bootstrap from the
  terminal state).
* ``m < k``: the reward sum is cut at the episode end (``j < m``) and the bootstrap state is
  ``s_T``:

  - terminated: weight 0 (no bootstrap);
  - truncated (time limit): weight ``b_m`` with::

        b_m = w_boot + (1 - w_boot) * (sum_{j>=m} w_j) / (sum_j w_j)      (b_m = w_boot if sum_j w_j == 0)

    For a constant reward ``r`` the fixed point of the full target is
    ``Q = r * sum_j w_j / (1 - w_boot)``; ``b_m`` is the unique weight for which the cut target
    ``r * sum_{j<m} w_j + b_m * Q`` equals that same ``Q``, so truncation adds no bias at the fixed
    point. For geometric n-step weights (``w_j = g^j``, ``w_boot = g^n``) it is exactly ``g^m``, the
    usual truncated n-step return. At ``m = k`` the tail sum is zero and ``b_k = w_boot``, so the two
    cases agree for truncated episodes.

In this project every episode ends at the time limit (``terminated=False``), but the code handles
true termination too.

The bootstrap index returned for step ``t`` is ``t + min(k, m)``, an index into ``s_0..s_T``.

``scale="sum"``
---------------
A filter derived from a lightly damped structure is hundreds of steps long and its weights can sum
to hundreds, so its raw targets are hundreds of times larger than one-step targets. Fed to a
squared loss that alone can break learning (huge gradients, a learning rate tuned for one method is
wrong for the other). ``scale="sum"`` divides the reward weights by their sum, so the reward part of
the target has the magnitude of one reward; the bootstrap weight is unchanged. Because the target is
linear in rewards and in Q, the fixed point is the unscaled one divided by ``sum_j w_j``, so the
greedy policy is unchanged (for a positive sum). The truncation weights ``b_m`` are invariant to
this scaling.
"""

from __future__ import annotations

import math
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

_SCALES = ("none", "sum")


@struct.dataclass
class TargetSpec:
    reward_weights: jnp.ndarray  # (L_MAX,) float32, zero at index >= k
    bootstrap_offset: jnp.ndarray  # int32 scalar k, 1 <= k <= L_MAX
    bootstrap_weight: jnp.ndarray  # float32 scalar w_boot
    truncation_weights: jnp.ndarray  # (L_MAX + 1,) float32 b_m, m = 0..L_MAX (b_0 = b_m (m >= k) = w_boot)

    @property
    def l_max(self) -> int:
        return int(self.reward_weights.shape[-1])


# --------------------------------------------------------------------------
# Host-side construction
# --------------------------------------------------------------------------


def _as_int(name: str, value) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    try:
        as_float = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an integer, got {value!r}") from None
    if not math.isfinite(as_float) or as_float != int(as_float):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(as_float)


def _truncation_weights(w: np.ndarray, k: int, w_boot: float, l_max: int) -> np.ndarray:
    """b_m for m = 0..l_max in float64 (see the module docstring)."""
    b = np.full(l_max + 1, w_boot, dtype=np.float64)
    total = float(np.sum(w))
    if total != 0.0:
        # tail[m] = sum_{j>=m} w_j, for m = 0..l_max
        tail = np.concatenate([np.cumsum(w[::-1])[::-1], [0.0]])
        for m in range(1, k):
            b[m] = w_boot + (1.0 - w_boot) * tail[m] / total
    return b


def make_spec(weights, bootstrap_offset, bootstrap_weight, l_max, scale="none") -> TargetSpec:
    """Validate a target on the host and build its :class:`TargetSpec`.

    ``weights`` (any finite reals, length <= ``l_max``) are zero-padded to ``l_max``; entries at
    index >= ``bootstrap_offset`` must be zero. Raises ``ValueError`` naming the offending field.
    """
    l_max = _as_int("l_max", l_max)
    if l_max < 1:
        raise ValueError(f"l_max must be >= 1, got {l_max}")
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1:
        raise ValueError(f"reward_weights must be 1-D, got shape {w.shape}")
    if w.shape[0] > l_max:
        raise ValueError(f"reward_weights has length {w.shape[0]} > l_max={l_max}")
    bad = np.flatnonzero(~np.isfinite(w))
    if bad.size:
        raise ValueError(f"reward_weights must be finite; reward_weights[{bad[0]}] = {w[bad[0]]}")
    k = _as_int("bootstrap_offset", bootstrap_offset)
    if not 1 <= k <= l_max:
        raise ValueError(f"bootstrap_offset must satisfy 1 <= k <= l_max={l_max}, got {k}")
    try:
        w_boot = float(bootstrap_weight)
    except (TypeError, ValueError):
        raise ValueError(f"bootstrap_weight must be a real number, got {bootstrap_weight!r}") from None
    if not math.isfinite(w_boot):
        raise ValueError(f"bootstrap_weight must be finite, got {w_boot}")
    w = np.concatenate([w, np.zeros(l_max - w.shape[0])])
    late = np.flatnonzero(w[k:] != 0.0)
    if late.size:
        j = k + int(late[0])
        raise ValueError(
            f"reward_weights must be zero at index >= bootstrap_offset={k}; reward_weights[{j}] = {w[j]}"
        )
    if scale not in _SCALES:
        raise ValueError(f"scale must be one of {_SCALES}, got {scale!r}")
    if scale == "sum":
        total = float(np.sum(w))
        if total == 0.0 or not math.isfinite(total):
            raise ValueError(f"scale='sum' needs reward_weights with a nonzero sum, got sum {total}")
        w = w / total
    b = _truncation_weights(w, k, w_boot, l_max)
    return TargetSpec(
        reward_weights=jnp.asarray(w, dtype=jnp.float32),
        bootstrap_offset=jnp.asarray(k, dtype=jnp.int32),
        bootstrap_weight=jnp.asarray(w_boot, dtype=jnp.float32),
        truncation_weights=jnp.asarray(b, dtype=jnp.float32),
    )


def one_step(gamma, l_max, scale="none") -> TargetSpec:
    """``y_t = r_t + gamma * max_a Q(s_{t+1}, a)``."""
    return make_spec([1.0], 1, gamma, l_max, scale)


def n_step(n, gamma, l_max, scale="none") -> TargetSpec:
    """``y_t = sum_{j<n} gamma^j r_{t+j} + gamma^n max_a Q(s_{t+n}, a)``."""
    n = _as_int("n", n)
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    gamma = float(gamma)
    return make_spec(gamma ** np.arange(n), n, gamma**n, l_max, scale)


def delay_shifted(delay_steps, n, gamma, l_max, scale="none") -> TargetSpec:
    """n-step target shifted by the action-effect delay ``d``.

    The action taken at ``t`` first shows in the reward ``r_{t+d}``, so the window skips the ``d``
    rewards before it: ``w = [0]*d + [gamma^0, ..., gamma^(n-1)]``, discounted from the step the
    action takes effect. ``k = d + n`` (the first state after the window) and ``w_boot = gamma^n``
    (the bootstrap is ``n`` steps of discount after the action takes effect; the ``d`` leading
    zeros carry no discount). ``delay_steps = 0`` is :func:`n_step`.

    Note: ``max_a Q(s_{t+d+n}, a)`` in turn counts rewards from ``t+2d+n`` on, so at the fixed point
    the rewards ``r_{t+d+n} .. r_{t+2d+n-1}`` (caused by later actions) are not in ``Q(s_t, a_t)``.
    That is inherent to bootstrapping past the delayed window.
    """
    d = _as_int("delay_steps", delay_steps)
    if d < 0:
        raise ValueError(f"delay_steps must be >= 0, got {d}")
    n = _as_int("n", n)
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    gamma = float(gamma)
    w = np.concatenate([np.zeros(d), gamma ** np.arange(n)])
    return make_spec(w, d + n, gamma**n, l_max, scale)


def filtered(filter_weights, l_max, bootstrap="after_cut", gamma=0.99, after_cut_value=None,
             scale="none") -> TargetSpec:
    """The paper's reflexive-gamma ("filtered") target.

    ``filter_weights`` are ``gamma_0 .. gamma_n`` (length ``n + 1``) and are used as the reward
    weights, with the bootstrap at ``k = n + 1``. The paper's bootstrap weight ``gamma_(n+1)`` can be
    read two ways:

    * ``"after_cut"``: the filter's own value one step past the cut, i.e. its (envelope) value at
      index ``n + 1``; pass it as ``after_cut_value`` (required). The bootstrap then continues the
      filter's own decay.
    * ``"geometric"``: ``gamma ** (n + 1)``, a geometric discount over the filter's horizon, as if the
      filter were an ``(n + 1)``-step window discounted by ``gamma``.
    """
    w = np.asarray(filter_weights, dtype=np.float64)
    if w.ndim != 1 or w.shape[0] < 1:
        raise ValueError(f"filter_weights must be a non-empty 1-D sequence, got shape {w.shape}")
    k = w.shape[0]
    if bootstrap == "after_cut":
        if after_cut_value is None:
            raise ValueError("after_cut_value is required for bootstrap='after_cut' (the filter's value after the cut)")
        w_boot = after_cut_value
    elif bootstrap == "geometric":
        if after_cut_value is not None:
            raise ValueError("after_cut_value is only used with bootstrap='after_cut', got bootstrap='geometric'")
        w_boot = float(gamma) ** k
    else:
        raise ValueError(f"bootstrap must be 'after_cut' or 'geometric', got {bootstrap!r}")
    return make_spec(w, k, w_boot, l_max, scale)


def stack(specs: Sequence[TargetSpec]) -> TargetSpec:
    """Stack specs (same ``L_MAX``) along a new leading axis, for ``jax.vmap``."""
    specs = list(specs)
    if not specs:
        raise ValueError("stack needs at least one spec")
    shapes = {s.reward_weights.shape for s in specs}
    if len(shapes) != 1:
        raise ValueError(f"specs must share L_MAX to stack, got reward_weights shapes {sorted(shapes)}")
    return jax.tree.map(lambda *xs: jnp.stack(xs), *specs)


# --------------------------------------------------------------------------
# Traced target computation
# --------------------------------------------------------------------------


def _bootstrap(spec: TargetSpec, T: int, terminated, length):
    """bootstrap_index, bootstrap_weight and steps left m (T,) for one episode of ``length`` steps
    (rows at t >= length are padding: m is clipped to 1 there)."""
    l_max = spec.reward_weights.shape[-1]
    k = spec.bootstrap_offset
    t = jnp.arange(T, dtype=jnp.int32)
    m = T - t if length is None else jnp.maximum(length - t, 1)  # steps left, 1..T
    index = t + jnp.minimum(k, m)
    b = spec.truncation_weights[jnp.minimum(m, l_max)]
    weight = jnp.where(m >= k, spec.bootstrap_weight, b)
    terminated = jnp.asarray(terminated, dtype=bool)
    weight = jnp.where(terminated & (m <= k), jnp.zeros_like(weight), weight)
    return index, weight.astype(jnp.float32), m


def _window_sums(spec: TargetSpec, m):
    """sum_{j < min(m, L_MAX)} w_j for each step (weights past k are zero, so this is the cut window)."""
    l_max = spec.reward_weights.shape[-1]
    csum = jnp.concatenate([jnp.zeros((1,), jnp.float32), jnp.cumsum(spec.reward_weights)])
    return csum[jnp.minimum(m, l_max)]


def episode_targets(rewards, spec: TargetSpec, terminated, length=None):
    """Partial returns, bootstrap indices and bootstrap weights for one episode (FFT path).

    ``rewards`` is ``(T,)`` (static T), ``terminated`` a traced bool scalar, ``length`` (traced
    int, default T) the steps the episode lasted: it ended after step ``length - 1``, and the
    rows past it are padding (their rewards are ignored, their targets are never used). Returns
    ``(partial_return (T,) f32, bootstrap_index (T,) i32 into s_0..s_T, bootstrap_weight (T,) f32)``
    per the rule in the module docstring, with ``length`` in place of T. Jits and vmaps over
    episodes and over stacked specs.
    """
    rewards = jnp.asarray(rewards, dtype=jnp.float32)
    T = rewards.shape[0]
    if length is not None:
        rewards = jnp.where(jnp.arange(T) < length, rewards, 0.0)
    w = spec.reward_weights.astype(jnp.float32)
    l_max = w.shape[-1]
    # partial[t] = sum_j w_j r_{t+j} with r zero-padded past T-1: because w_j = 0 for j >= k, the zero
    # padding is exactly the cut at the episode end. That is a cross-correlation. A dense window sum
    # costs O(T * L_MAX) (T = 6000 and L_MAX in the thousands is ~1e7 multiply-adds and a (T, L_MAX)
    # gather per episode, per spec); through the FFT it is O(N log N). With N >= T + L_MAX - 1 the
    # circular correlation never wraps for t < T (t + j <= T + L_MAX - 2), and a power of two keeps
    # the FFT fast.
    n_fft = 1 << max(0, int(math.ceil(math.log2(T + l_max))))
    # float32 FFT error scales with the size of the signal, so remove the common offset first (a
    # reward of 2.5 + noise would otherwise carry an error proportional to 2.5) and add
    # mean * (weight sum of the cut window) back exactly.
    mean = jnp.mean(rewards) if length is None else jnp.sum(rewards) / length.astype(jnp.float32)
    centred = rewards - mean if length is None else jnp.where(jnp.arange(T) < length, rewards - mean, 0.0)
    spectrum = jnp.fft.rfft(centred, n=n_fft) * jnp.conj(jnp.fft.rfft(w, n=n_fft))
    corr = jnp.fft.irfft(spectrum, n=n_fft)[:T].astype(jnp.float32)
    index, weight, m = _bootstrap(spec, T, terminated, length)
    partial = corr + mean * _window_sums(spec, m)
    return partial, index, weight


def segment_targets(rewards, spec: TargetSpec, terminated, ended):
    """Partial returns, bootstrap rows and bootstrap weights for one *segment* of T env steps, in
    which episodes end and restart (see :mod:`jaxrl_delay.learn.replay`).

    ``terminated`` and ``ended`` (T,) bool: step t ended its episode by a termination, or by
    either a termination or a truncation. Each step's window is cut at the end of its episode,
    exactly as :func:`episode_targets` cuts it at an episode's end, and at the end of the segment,
    which counts as a truncation: the episode goes on in the next segment, so the target
    bootstraps there with the truncation weight ``b_m`` (for one-step targets nothing is cut; for
    an n-step window that crosses the segment's end this is the usual truncated n-step return).
    The bootstrap row is ``T + s``, the next observation of the window's last step s, as the env
    returned it before any reset. A dense (T, L_MAX) sum: the windows cannot cross an episode's
    end, so the FFT of :func:`episode_targets` does not apply; segments serve short filters.
    """
    rewards = jnp.asarray(rewards, dtype=jnp.float32)
    T = rewards.shape[0]
    w = spec.reward_weights.astype(jnp.float32)
    l_max = w.shape[-1]
    t = jnp.arange(T, dtype=jnp.int32)
    ended = jnp.asarray(ended, bool).at[T - 1].set(True)  # the segment's end cuts every window
    last = jax.lax.associative_scan(jnp.minimum, jnp.where(ended, t, T - 1), reverse=True)
    m = last - t + 1  # steps left in this episode, within the segment: 1..T - t
    k = spec.bootstrap_offset
    weight = jnp.where(m >= k, spec.bootstrap_weight, spec.truncation_weights[jnp.minimum(m, l_max)])
    weight = jnp.where(jnp.asarray(terminated, bool)[last] & (m <= k), 0.0, weight)
    j = jnp.arange(l_max)
    padded = jnp.concatenate([rewards, jnp.zeros((l_max,), jnp.float32)])
    windows = jnp.where(j[None, :] < m[:, None], padded[t[:, None] + j[None, :]], 0.0)
    partial = jnp.dot(windows, w, precision=jax.lax.Precision.HIGHEST)
    return partial, T + t + jnp.minimum(k, m) - 1, weight.astype(jnp.float32)
