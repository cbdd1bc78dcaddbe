"""Tests for jaxrl_delay.learn.targets (CPU, a few seconds)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _reference import compute_target, episode_targets_direct

from jaxrl_delay.learn.targets import (
    delay_shifted,
    episode_targets,
    filtered,
    make_spec,
    n_step,
    one_step,
    stack,
)

# --------------------------------------------------------------------------
# Brute-force reference: the rule, literally, in float64
# --------------------------------------------------------------------------


def _b_m(w, w_boot, m):
    total = sum(w)
    if total == 0.0:
        return w_boot
    return w_boot + (1.0 - w_boot) * sum(w[m:]) / total


def brute_force(rewards, w, k, w_boot, terminated):
    """Double loop over t and j with the episode-end branches written out."""
    T = len(rewards)
    w = [float(x) for x in w]
    partial = np.zeros(T)
    index = np.zeros(T, dtype=np.int64)
    weight = np.zeros(T)
    for t in range(T):
        m = T - t
        if m >= k:
            s = 0.0
            for j in range(k):
                s += w[j] * float(rewards[t + j])
            partial[t] = s
            index[t] = t + k
            if terminated and t + k == T:
                weight[t] = 0.0  # s_{t+k} = s_T is terminal
            else:
                weight[t] = w_boot
        else:
            s = 0.0
            for j in range(m):
                s += w[j] * float(rewards[t + j])
            partial[t] = s
            index[t] = T
            if terminated:
                weight[t] = 0.0
            else:
                weight[t] = _b_m(w, w_boot, m)
    return partial, index, weight


def _random_weights(rng, l_max):
    k = int(rng.integers(1, l_max + 1))
    kind = rng.integers(0, 4)
    w = np.zeros(k)
    d = int(rng.integers(0, k))  # leading zeros, like a delayed filter
    if kind == 0:
        w[d:] = rng.normal(size=k - d)
    elif kind == 1:
        w[d:] = rng.uniform(0.0, 1.0, size=k - d)
    elif kind == 2:
        g = rng.uniform(0.8, 1.0)
        w[d:] = g ** np.arange(k - d)
    else:  # damped oscillation, like a structural filter
        j = np.arange(k - d)
        w[d:] = np.exp(-0.05 * j) * np.cos(0.4 * j)
    # sometimes pass a shorter array, sometimes one padded past k with zeros
    length = int(rng.integers(k, l_max + 1))
    w_full = np.concatenate([w, np.zeros(length - k)])
    w_boot = float(rng.uniform(0.0, 1.0))
    return w_full, k, w_boot


SHAPES = [(1, 1), (1, 64), (5, 64), (300, 64), (300, 1), (17, 17), (16, 17)]
_rng = np.random.default_rng(20240607)
SHAPES += [(int(_rng.integers(1, 301)), int(_rng.integers(1, 65))) for _ in range(9)]


@pytest.mark.parametrize("T,l_max", SHAPES)
def test_against_brute_force(T, l_max):
    rng = np.random.default_rng(T * 1000 + l_max)
    n_specs = 4
    raw, specs = [], []
    for _ in range(n_specs):
        w, k, w_boot = _random_weights(rng, l_max)
        raw.append((w, k, w_boot))
        specs.append(make_spec(w, k, w_boot, l_max))
    # a zero-sum filter: b_m falls back to w_boot
    if l_max >= 2:
        w0 = np.array([1.0, -1.0])
        raw.append((w0, 2, 0.7))
        specs.append(make_spec(w0, 2, 0.7, l_max))
    batch = stack(specs)
    rewards = (2.5 + rng.normal(size=T)).astype(np.float32)

    fns = {
        "fft": jax.jit(jax.vmap(episode_targets, in_axes=(None, 0, None))),
        "direct": jax.jit(jax.vmap(episode_targets_direct, in_axes=(None, 0, None))),
    }
    for terminated in (False, True):
        out = {name: fn(rewards, batch, terminated) for name, fn in fns.items()}
        for i, (w, k, w_boot) in enumerate(raw):
            ref_p, ref_i, ref_w = brute_force(rewards.astype(np.float64), w, k, w_boot, terminated)
            scale = np.sum(np.abs(w)) * np.max(np.abs(rewards))
            for name, (p, idx, bw) in out.items():
                tol = 1e-5 if name == "fft" else 2e-6
                np.testing.assert_array_equal(np.asarray(idx[i]), ref_i, err_msg=name)
                np.testing.assert_allclose(np.asarray(bw[i]), ref_w, rtol=1e-6, atol=1e-6, err_msg=name)
                np.testing.assert_allclose(
                    np.asarray(p[i]), ref_p, rtol=tol, atol=scale * tol + 1e-12,
                    err_msg=f"{name} T={T} l_max={l_max} k={k} terminated={terminated}",
                )


def test_fft_at_full_size():
    """T = 6000, L_MAX = 2048, rewards with a large offset: the FFT path stays within tolerance."""
    rng = np.random.default_rng(7)
    T, l_max = 6000, 2048
    j = np.arange(1500)
    w = np.concatenate([np.zeros(40), np.exp(-0.003 * j) * np.cos(0.05 * j)])
    spec = make_spec(w, w.shape[0], 0.5, l_max)
    rewards = (2.5 + rng.normal(size=T)).astype(np.float32)
    p, _, _ = jax.jit(episode_targets)(rewards, spec, False)
    r64 = np.concatenate([rewards.astype(np.float64), np.zeros(l_max)])
    ref = np.array([np.dot(w, r64[t : t + w.shape[0]]) for t in range(T)])
    scale = np.sum(np.abs(w)) * np.max(np.abs(rewards))
    np.testing.assert_allclose(np.asarray(p), ref, rtol=1e-5, atol=scale * 1e-5)


def test_truncation_unbiased_at_fixed_point():
    """Constant reward, Q at its fixed point: every target of a truncated episode equals Q."""
    rng = np.random.default_rng(3)
    T, l_max, r = 40, 32, 1.7
    for _ in range(5):
        w, k, w_boot = _random_weights(rng, l_max)
        if np.sum(w) == 0:
            continue
        spec = make_spec(w, k, w_boot, l_max)
        q = r * np.sum(w) / (1.0 - w_boot)
        p, _, bw = episode_targets(jnp.full((T,), r), spec, False)
        y = compute_target(p, bw, q)
        np.testing.assert_allclose(np.asarray(y), q, rtol=2e-5, atol=1e-4 * abs(q))


# --------------------------------------------------------------------------
# Constructors
# --------------------------------------------------------------------------


def test_one_step():
    s = one_step(0.97, 8)
    np.testing.assert_array_equal(np.asarray(s.reward_weights), [1, 0, 0, 0, 0, 0, 0, 0])
    assert int(s.bootstrap_offset) == 1
    assert float(s.bootstrap_weight) == pytest.approx(0.97)
    assert s.truncation_weights.shape == (9,)
    np.testing.assert_allclose(np.asarray(s.truncation_weights), 0.97)
    assert s.reward_weights.dtype == jnp.float32 and s.bootstrap_offset.dtype == jnp.int32


@pytest.mark.parametrize("n,gamma", [(1, 0.99), (5, 0.9), (20, 0.99), (7, 0.5)])
def test_n_step_truncation_is_geometric(n, gamma):
    l_max = 32
    s = n_step(n, gamma, l_max)
    np.testing.assert_allclose(np.asarray(s.reward_weights)[:n], gamma ** np.arange(n), rtol=1e-6)
    assert np.all(np.asarray(s.reward_weights)[n:] == 0)
    assert int(s.bootstrap_offset) == n
    assert float(s.bootstrap_weight) == pytest.approx(gamma**n, rel=1e-6)
    b = np.asarray(s.truncation_weights, dtype=np.float64)
    np.testing.assert_allclose(b[1 : n + 1], gamma ** np.arange(1, n + 1), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(b[n:], gamma**n, rtol=1e-6)
    assert b[0] == pytest.approx(gamma**n, rel=1e-6)
    # and through the scale: b_m is invariant
    s2 = n_step(n, gamma, l_max, scale="sum")
    np.testing.assert_allclose(np.asarray(s2.truncation_weights), b, rtol=1e-6, atol=1e-7)


def test_delay_shifted():
    s = delay_shifted(3, 4, 0.9, 16)
    w = np.asarray(s.reward_weights)
    np.testing.assert_array_equal(w[:3], 0)
    np.testing.assert_allclose(w[3:7], 0.9 ** np.arange(4), rtol=1e-6)
    np.testing.assert_array_equal(w[7:], 0)
    assert int(s.bootstrap_offset) == 7
    assert float(s.bootstrap_weight) == pytest.approx(0.9**4, rel=1e-6)
    s0 = delay_shifted(0, 4, 0.9, 16)
    ref = n_step(4, 0.9, 16)
    for a, b in zip(jax.tree.leaves(s0), jax.tree.leaves(ref)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_filtered_both_bootstraps():
    fw = np.array([0.0, 0.0, 1.0, 0.8, 0.5, 0.2])  # n = 5
    a = filtered(fw, 10, bootstrap="after_cut", after_cut_value=0.1)
    assert int(a.bootstrap_offset) == 6
    assert float(a.bootstrap_weight) == pytest.approx(0.1)
    np.testing.assert_allclose(np.asarray(a.reward_weights)[:6], fw)
    g = filtered(fw, 10, bootstrap="geometric", gamma=0.95)
    assert int(g.bootstrap_offset) == 6
    assert float(g.bootstrap_weight) == pytest.approx(0.95**6, rel=1e-6)
    # b_m by its definition
    b = np.asarray(g.truncation_weights)
    wb = 0.95**6
    for m in range(1, 6):
        assert b[m] == pytest.approx(wb + (1 - wb) * fw[m:].sum() / fw.sum(), rel=1e-6)


def test_scale_sum():
    fw = np.array([0.0, 2.0, 3.0, 5.0])
    s = filtered(fw, 8, bootstrap="after_cut", after_cut_value=0.3, scale="sum")
    assert float(jnp.sum(s.reward_weights)) == pytest.approx(1.0, rel=1e-6)
    np.testing.assert_allclose(np.asarray(s.reward_weights)[:4], fw / 10.0, rtol=1e-6)
    assert float(s.bootstrap_weight) == pytest.approx(0.3)
    s = n_step(10, 0.9, 16, scale="sum")
    assert float(jnp.sum(s.reward_weights)) == pytest.approx(1.0, rel=1e-6)


# --------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs,field",
    [
        (dict(weights=[1.0], bootstrap_offset=0, bootstrap_weight=0.9, l_max=4), "bootstrap_offset"),
        (dict(weights=[1.0], bootstrap_offset=5, bootstrap_weight=0.9, l_max=4), "bootstrap_offset"),
        (dict(weights=[1.0, 0.5, 0.2], bootstrap_offset=2, bootstrap_weight=0.9, l_max=4), r"reward_weights\[2\]"),
        (dict(weights=[1.0, np.nan], bootstrap_offset=2, bootstrap_weight=0.9, l_max=4), "reward_weights"),
        (dict(weights=[1.0, np.inf], bootstrap_offset=2, bootstrap_weight=0.9, l_max=4), "reward_weights"),
        (dict(weights=[1.0] * 5, bootstrap_offset=4, bootstrap_weight=0.9, l_max=4), "reward_weights"),
        (dict(weights=[1.0], bootstrap_offset=1, bootstrap_weight=np.nan, l_max=4), "bootstrap_weight"),
        (dict(weights=[1.0], bootstrap_offset=1.5, bootstrap_weight=0.9, l_max=4), "bootstrap_offset"),
        (dict(weights=[1.0], bootstrap_offset=1, bootstrap_weight=0.9, l_max=4, scale="max"), "scale"),
        (dict(weights=[1.0, -1.0], bootstrap_offset=2, bootstrap_weight=0.9, l_max=4, scale="sum"), "scale"),
    ],
)
def test_make_spec_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        make_spec(**kwargs)


def test_make_spec_error_names_value():
    with pytest.raises(ValueError, match=r"reward_weights\[3\] = 0\.25"):
        make_spec([1.0, 0.5, 0.0, 0.25], 2, 0.9, 8)
    with pytest.raises(ValueError, match="got 0"):
        make_spec([1.0], 0, 0.9, 8)


def test_filtered_validation():
    with pytest.raises(ValueError, match="after_cut_value"):
        filtered([1.0, 0.5], 8, bootstrap="after_cut")
    with pytest.raises(ValueError, match="bootstrap"):
        filtered([1.0, 0.5], 8, bootstrap="nope", after_cut_value=0.1)
    with pytest.raises(ValueError, match="reward_weights"):
        filtered([1.0] * 9, 8, bootstrap="geometric")


def test_stack_needs_same_l_max():
    with pytest.raises(ValueError, match="L_MAX"):
        stack([one_step(0.9, 4), one_step(0.9, 8)])


# --------------------------------------------------------------------------
# vmap / jit
# --------------------------------------------------------------------------


def _three_specs(l_max):
    return [
        one_step(0.99, l_max),
        delay_shifted(2, 5, 0.95, l_max),
        filtered(np.exp(-0.1 * np.arange(12)), l_max, bootstrap="after_cut", after_cut_value=np.exp(-1.2)),
    ]


@pytest.mark.parametrize("fn", [episode_targets, episode_targets_direct])
def test_vmap_over_specs_and_episodes(fn):
    l_max, T, B = 16, 50, 3
    specs = _three_specs(l_max)
    rng = np.random.default_rng(0)
    rewards = jnp.asarray(2.5 + rng.normal(size=(B, T)), jnp.float32)
    term = jnp.array([False, True, False])
    over_eps = jax.vmap(fn, in_axes=(0, None, 0))
    both = jax.jit(jax.vmap(over_eps, in_axes=(None, 0, None)))
    out = both(rewards, stack(specs), term)
    assert out[0].shape == (3, B, T) and out[1].dtype == jnp.int32
    for s_i, spec in enumerate(specs):
        for e in range(B):
            single = fn(rewards[e], spec, term[e])
            for a, b in zip(out, single):
                np.testing.assert_allclose(np.asarray(a[s_i, e]), np.asarray(b), rtol=1e-6, atol=1e-5)


def test_jit_compiles_once_for_specs_of_one_l_max():
    traces = []

    def counted(rewards, spec, terminated):
        traces.append(1)
        return episode_targets(rewards, spec, terminated)

    jitted = jax.jit(counted)
    rewards = jnp.ones((40,), jnp.float32)
    for spec in _three_specs(16) + [n_step(7, 0.9, 16, scale="sum")]:
        for term in (False, True):
            jax.block_until_ready(jitted(rewards, spec, jnp.asarray(term)))
    assert len(traces) == 1
    if hasattr(jitted, "_cache_size"):
        assert jitted._cache_size() == 1


def test_compute_target():
    p = jnp.array([1.0, 2.0])
    w = jnp.array([0.5, 0.0])
    q = jnp.array([4.0, 100.0])
    np.testing.assert_allclose(np.asarray(compute_target(p, w, q)), [3.0, 2.0])


def test_bootstrap_index_and_terminal_weight_one_step():
    """One-step DQN: the last step of a terminated episode does not bootstrap; truncated does."""
    spec = one_step(0.9, 4)
    r = jnp.arange(5, dtype=jnp.float32)
    p, idx, w = episode_targets(r, spec, jnp.asarray(True))
    np.testing.assert_allclose(np.asarray(p), np.arange(5), atol=1e-5)
    np.testing.assert_array_equal(np.asarray(idx), np.arange(1, 6))
    np.testing.assert_allclose(np.asarray(w), [0.9, 0.9, 0.9, 0.9, 0.0])
    _, _, w = episode_targets(r, spec, jnp.asarray(False))
    np.testing.assert_allclose(np.asarray(w), 0.9)
