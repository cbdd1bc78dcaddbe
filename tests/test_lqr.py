"""Tests for jaxrl_delay.baselines.lqr: the Riccati gain, the delay predictor and the quantised rollout."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from _reference import peak_reductions

from jaxrl_delay.baselines import lqr as L
from jaxrl_delay.envs import delay as delay_line
from jaxrl_delay.envs import structural as E
from jaxrl_delay.physics import structure as S
from jaxrl_delay.physics.ground_motion import GroundMotion, read_at2

RECORDS = Path(__file__).resolve().parents[2] / "shared" / "data" / "records"
LUCERNE = RECORDS / "RSN879_LANDERS_LCN260.AT2"


@pytest.fixture(scope="module")
def lucerne():
    if not LUCERNE.is_file():
        pytest.skip(f"real record not available: {LUCERNE} (needs the shared data folder)")
    return read_at2(LUCERNE)


def riccati_iteration(a, b, q, r, tol=1e-12, max_iter=200_000):
    """Iterate P <- Q + A'PA - A'PB (R + B'PB)^-1 B'PA from P = Q to convergence; return K."""
    p = q.copy()
    for _ in range(max_iter):
        bpb = r + b.T @ p @ b
        k = np.linalg.solve(bpb, b.T @ p @ a)
        p_new = q + a.T @ p @ a - a.T @ p @ b @ k
        if np.abs(p_new - p).max() <= tol * np.abs(p_new).max():
            p = p_new
            break
        p = p_new
    else:
        raise AssertionError("Riccati iteration did not converge")
    return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)[0]


# --------------------------------------------------------------------------------------
# The gain
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", S.PRESETS)
@pytest.mark.parametrize("r_weight", [0.1, 1.0, 10.0])
def test_gain_matches_riccati_iteration_and_scipy(name, r_weight):
    structure = S.preset(name)
    gain = L.lqr_gain(structure, 0.01, r_weight=r_weight)
    model = S.discretise(structure, 0.01)
    q, r = L.lqr_weights(structure, r_weight=r_weight)
    b = model.gamma_f[:, None]
    r_mat = np.array([[r]])
    expected = riccati_iteration(model.phi, b, q, r_mat)
    np.testing.assert_allclose(gain, expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())
    p = scipy.linalg.solve_discrete_are(model.phi, b, q, r_mat)
    k_scipy = (np.linalg.inv(r_mat + b.T @ p @ b) @ b.T @ p @ model.phi)[0]
    np.testing.assert_allclose(gain, k_scipy, rtol=1e-9)


@pytest.mark.parametrize("name", S.PRESETS)
def test_closed_loop_is_stable(name):
    structure = S.preset(name)
    controller = L.make_lqr(structure, E.EnvConfig())
    assert controller.spectral_radius < 1.0
    open_loop = float(np.abs(np.linalg.eigvals(controller.phi)).max())
    assert controller.spectral_radius < open_loop  # the controller adds damping
    assert controller.force_max == 10e3


def test_weights_sdof_are_energy_like():
    structure = S.preset("paper_matched")
    q, r = L.lqr_weights(structure, q_weights=(2.0, 3.0), r_weight=0.5)
    k, m = structure.stiffness[0, 0], structure.mass[0, 0]
    np.testing.assert_allclose(q, np.diag([2.0 * k * k, 3.0 * k * m]), rtol=1e-12)
    assert r == 0.5
    # MDOF: only the monitored floor (roof) is weighted.
    q3, _ = L.lqr_weights(S.preset("three_story"))
    nonzero = np.argwhere(q3 != 0)
    np.testing.assert_array_equal(nonzero, [[2, 2], [5, 5]])
    with pytest.raises(ValueError, match="r_weight"):
        L.lqr_weights(structure, r_weight=0.0)
    with pytest.raises(ValueError, match="q_weights"):
        L.lqr_weights(structure, q_weights=(0.0, 0.0))


def test_default_r_gives_unsaturated_force_of_order_force_max(lucerne):
    # Continuous (unquantised, unsaturated) LQR at zero delay, float64 on the host.
    structure = S.preset("paper_matched")
    config = E.EnvConfig()
    sub, phi, gamma_f, gamma_g = E.control_model(structure, lucerne.dt, config.control_dt, "linear")
    windows = E.ground_windows(lucerne, config.control_dt, sub, config.episode_steps)
    gain = L.lqr_gain(structure, config.control_dt)
    x = np.zeros(2)
    peak = 0.0
    for w in windows:
        f = -gain @ x
        peak = max(peak, abs(f))
        x = phi @ x + gamma_f * f + gamma_g @ w
    # Measured: 8213 N for DEFAULT_R_WEIGHT = 1 (r = 0.3 gives 10.07 kN, r = 0.1 10.9 kN).
    assert 5e3 < peak < 15e3, peak


# --------------------------------------------------------------------------------------
# The predictor
# --------------------------------------------------------------------------------------


def test_predict_state_matches_rolling_forward():
    structure = S.preset("three_story")
    model = S.discretise(structure, 0.01)
    rng = np.random.default_rng(0)
    d_max = 12
    x = rng.normal(size=6)
    pending = rng.normal(size=d_max)
    for delay in (0, 1, 5, 12):
        expected = x.copy()
        for j in range(delay):
            expected = model.phi @ expected + model.gamma_f * pending[j]
        got = L.predict_state(
            jnp.asarray(x, jnp.float32), jnp.asarray(pending, jnp.float32),
            jnp.asarray(model.phi, jnp.float32), jnp.asarray(model.gamma_f, jnp.float32), delay, d_max,
        )
        np.testing.assert_allclose(np.asarray(got), expected, rtol=1e-4, atol=1e-5 * np.abs(expected).max())


def test_prediction_is_exact_without_ground_motion():
    # With no ground motion, the predicted state equals the state `delay` steps later.
    structure = S.preset("paper_matched")
    config = E.EnvConfig(episode_steps=200, d_max_steps=20)
    env = E.make_env(structure, config)
    motion = GroundMotion(0.01, np.sin(0.1 * np.arange(300)), "sine")
    delay = 7
    with jax.enable_x64(True):
        params = E.make_params(structure, motion, config, delay_s=delay * 0.01, dtype=jnp.float64)
        params = params.replace(ground_windows=jnp.zeros_like(params.ground_windows))
        actions = np.random.default_rng(1).integers(0, env.n_actions, size=60)
        _, state = env.reset(None, params)
        states, preds = [], []
        for a in actions:
            states.append(np.asarray(state.x))
            pend = delay_line.pending(state.line, params.delay)
            preds.append(np.asarray(L.predict_state(state.x, pend, params.phi, params.gamma_f, params.delay, 20)))
            _, state, *_ = env.step(None, state, int(a), params)
    states, preds = np.array(states), np.array(preds)
    np.testing.assert_allclose(preds[:-delay], states[delay:], rtol=1e-9, atol=1e-15)


# --------------------------------------------------------------------------------------
# Rollouts on paper_matched under Lucerne 260
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def matched(lucerne):
    structure = S.preset("paper_matched")
    config = E.EnvConfig()
    env = E.make_env(structure, config)
    controller = L.make_lqr(structure, config)
    return structure, config, env, controller


def _reductions(matched, lucerne, delay_s, predictor):
    structure, config, env, controller = matched
    params = E.make_params(structure, lucerne, config, delay_s=delay_s)
    hist = L.lqr_policy_rollout(env, params, controller, predictor=predictor)
    return peak_reductions(hist, params), hist, params


def test_rollout_zero_delay_reduces_peaks(matched, lucerne):
    red, hist, params = _reductions(matched, lucerne, 0.0, True)
    # Measured (EnvConfig defaults: 11 levels of +-10 kN, relative acceleration):
    # displacement 83.45 %, velocity 83.2 %, acceleration 65.6 % (absolute acceleration 69.9 %),
    # peak force 8 kN.
    assert red["displacement"] > 0.80
    assert red["velocity"] > 0.80
    assert red["acceleration"] > 0.60
    # Same discrete action set and limits as the learners.
    levels = np.asarray(params.force_levels)
    assert np.all(np.isin(hist["force_commanded"], levels))
    assert np.abs(hist["force_applied"]).max() <= 10e3
    # Same keys as env.step's info, one row per step.
    _, state = matched[2].reset(None, params)
    info = matched[2].step(None, state, 0, params)[-1]
    assert set(hist) == set(info)
    for k, v in hist.items():
        assert v.shape == (matched[1].episode_steps,) + np.shape(info[k])
    # With no delay the predictor is the identity.
    red_np, _, _ = _reductions(matched, lucerne, 0.0, False)
    assert red_np == red


def test_rollout_short_delay_predictor_helps(matched, lucerne):
    red_p, hist, _ = _reductions(matched, lucerne, 0.2, True)
    red_n, _, _ = _reductions(matched, lucerne, 0.2, False)
    # Measured at 0.2 s (20 steps): predictor 60.0 % / 51.8 % / 36.7 % (u / v / a);
    # without the predictor the delayed feedback destabilises the structure, which then rings at
    # the saturated force: -284 % / -268 % / -255 % (peaks 3.8x, 3.7x, 3.5x uncontrolled).
    assert red_p["displacement"] > 0.55
    assert red_p["velocity"] > 0.45
    assert red_p["acceleration"] > 0.30
    for k in ("displacement", "velocity", "acceleration"):
        assert red_p[k] >= red_n[k]
    assert red_n["displacement"] < 0.0
    # The command issued at step t is applied at step t + 20.
    np.testing.assert_array_equal(hist["force_applied"][20:], hist["force_commanded"][:-20])
    assert np.all(hist["force_applied"][:20] == 0.0)


def test_rollout_long_delay(matched, lucerne):
    red_p, _, _ = _reductions(matched, lucerne, 5.0, True)
    red_n, _, _ = _reductions(matched, lucerne, 5.0, False)
    # Measured at 5 s (500 steps): predictor +0.4 % / -1.2 % / -10.7 % (u / v / a): a 5-s prediction
    # that ignores the earthquake has nothing left to act on, so the controller neither helps
    # nor harms much. Without it, -1366 % / -1383 % / -1283 %: resonant pumping at +-10 kN.
    assert abs(red_p["displacement"]) < 0.05
    assert red_p["acceleration"] > -0.2
    assert red_n["displacement"] < -5.0


def test_rollout_vmaps_over_delays(matched, lucerne):
    structure, config, env, controller = matched
    delays = [0, 5, 20]
    runs = [E.make_params(structure, lucerne, config, delay_s=d * config.control_dt) for d in delays]
    batched = L.lqr_policy_rollout(env, E.stack_params(runs), controller, predictor=True)
    assert batched["displacement"].shape == (3, config.episode_steps, 1)
    for i, params in enumerate(runs):
        single = L.lqr_policy_rollout(env, params, controller, predictor=True)
        np.testing.assert_allclose(batched["displacement"][i], single["displacement"], rtol=1e-5, atol=1e-7)
        np.testing.assert_array_equal(batched["force_commanded"][i], single["force_commanded"])
    # Different delays give different runs.
    assert not np.allclose(batched["displacement"][0], batched["displacement"][2])
