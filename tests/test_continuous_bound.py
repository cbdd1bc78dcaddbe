"""Tests for the continuous, clipped LQR (``force="continuous"``) of jaxrl_delay.baselines.lqg/bounds.

The independent reference is a plain numpy recursion of the SDOF, written here from the
continuous model ``m u'' + c u' + k u = f - m a_g`` and ``scipy.linalg.expm`` of an augmented
state ``[u, v, f, a_g, a_g']`` (force held over the control step, ground linear between the
record's samples). It uses neither :func:`jaxrl_delay.physics.structure.discretise` nor
:func:`jaxrl_delay.physics.simulation.simulate` nor the env.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

from jaxrl_delay.baselines import bounds as B
from jaxrl_delay.baselines import lqg as L
from jaxrl_delay.envs import structural as E
from jaxrl_delay.physics.ground_motion import default_motion
from jaxrl_delay.physics.presets import preset

CONTROL_DT = 0.01
STEPS = 600


def closed_loop_reference(structure, motion, gain, steps, control_dt=CONTROL_DT, force_max=np.inf):
    """(u (steps,), f (steps,)): the SDOF under ``f_t = clip(-gain @ x_t)`` held over each control step.

    ``u[t]`` is the displacement [m] at the end of control step t; ``f[t]`` [N] the force held over it.
    """
    m = float(structure.mass[0, 0])
    k = float(structure.stiffness[0, 0])
    c = float(structure.damping[0, 0])
    b = float(structure.actuator[0])
    h = motion.dt
    sub = round(control_dt / h)
    assert abs(sub * h - control_dt) < 1e-12
    # z = [u, v, f, a_g, a_g'];  u' = v,  v' = (-k u - c v + b f) / m - a_g,  f' = 0,  a_g'' = 0.
    a = np.zeros((5, 5))
    a[0, 1] = 1.0
    a[1] = [-k / m, -c / m, b / m, -1.0, 0.0]
    a[3, 4] = 1.0
    step = scipy.linalg.expm(a * h)
    ag = np.zeros(steps * sub + 1)
    n = min(ag.size, motion.n_samples)
    ag[:n] = motion.acceleration[:n]
    x = np.zeros(2)
    us, fs = np.empty(steps), np.empty(steps)
    for t in range(steps):
        f = float(np.clip(-gain @ x, -force_max, force_max))
        for s in range(sub):
            i = t * sub + s
            z = step @ np.array([x[0], x[1], f, ag[i], (ag[i + 1] - ag[i]) / h])
            x = z[:2]
        us[t], fs[t] = x[0], f
    return us, fs


@pytest.fixture(scope="module")
def sdof():
    return preset("paper_matched")


def test_unclipped_continuous_rollout_matches_an_independent_closed_loop(sdof):
    motion = default_motion()
    # A force limit so large that nothing clips: the continuous law is the plain linear feedback.
    config = E.EnvConfig(episode_steps=STEPS, force_max=1e9)
    controller = L.make_lqr(sdof, config, force="continuous", r_weight=1e-2)
    assert controller.force == "continuous"
    u_ref, f_ref = closed_loop_reference(sdof, motion, controller.gain, STEPS)
    assert np.abs(f_ref).max() < 1e-3 * controller.force_max  # nothing clips
    assert np.abs(f_ref).max() > 5e3  # and the force is real

    env = E.make_env(sdof, config)
    with jax.enable_x64(True):
        params = E.make_params(sdof, motion, config, dtype=jnp.float64)
        hist = L.lqr_policy_rollout(env, params, controller, predictor=True)
    # Measured: both agree to 6e-16 (relative to the peaks) in float64.
    np.testing.assert_allclose(hist["force_commanded"], f_ref, rtol=0, atol=1e-10 * np.abs(f_ref).max())
    np.testing.assert_array_equal(hist["force_applied"], hist["force_commanded"])  # delay 0
    np.testing.assert_allclose(hist["displacement"][:, 0], u_ref, rtol=0, atol=1e-10 * np.abs(u_ref).max())
    # Not quantised: the commands are not (mostly) force levels.
    assert np.mean(np.isin(hist["force_commanded"], np.asarray(params.force_levels))) < 0.01

    # The same through the bound's float32 env and float64 re-simulation.
    score = B.score_lqr(sdof, motion, delay_s=0.0, r_weight=1e-2, force="continuous",
                        episode_steps=STEPS, force_max=1e9)
    assert score.force == "continuous" and score.r_weight == 1e-2
    np.testing.assert_allclose(score.gain, controller.gain, rtol=1e-12)
    np.testing.assert_allclose(score.peak_displacement, np.abs(u_ref).max(), rtol=1e-4)
    np.testing.assert_allclose(score.peak_force, np.abs(f_ref).max(), rtol=1e-4)


@pytest.mark.parametrize("delay_steps", [0, 10])
def test_clipped_continuous_force_stays_within_force_max(sdof, delay_steps):
    motion = default_motion()
    force_max = 3e3  # well below the r = 1 LQR force (~7 kN on this record): clipping is active
    config = E.EnvConfig(episode_steps=STEPS, force_max=force_max, d_max_steps=20)
    controller = L.make_lqr(sdof, config, force="continuous", r_weight=1.0)
    env = E.make_env(sdof, config)
    params = E.make_params(sdof, motion, config, delay_s=delay_steps * CONTROL_DT)
    hist = L.lqr_policy_rollout(env, params, controller, predictor=True)
    commanded, applied = hist["force_commanded"], hist["force_applied"]
    assert np.abs(commanded).max() <= force_max
    assert np.abs(applied).max() <= force_max
    saturated = np.abs(commanded) == force_max
    assert 0 < saturated.mean() < 0.9  # it clips, but not everywhere
    levels = np.asarray(params.force_levels)
    assert np.mean(np.isin(commanded[~saturated], levels)) < 0.05  # the rest are not quantised
    for key in ("displacement", "velocity", "relative_acceleration", "absolute_acceleration"):
        assert np.all(np.isfinite(hist[key]))
    if delay_steps:
        np.testing.assert_array_equal(applied[delay_steps:], commanded[:-delay_steps])
        assert np.all(applied[:delay_steps] == 0.0)
    else:
        np.testing.assert_array_equal(applied, commanded)
        # With no delay the clipped law is the reference's clipped law, step by step (the env runs
        # in float32 here; measured: 1e-6 of force_max, 3e-7 of the peak displacement).
        u_ref, f_ref = closed_loop_reference(sdof, motion, controller.gain, STEPS, force_max=force_max)
        np.testing.assert_allclose(commanded, f_ref, rtol=0, atol=1e-4 * force_max)
        np.testing.assert_allclose(hist["displacement"][:, 0], u_ref, rtol=0, atol=1e-4 * np.abs(u_ref).max())
    # The bound's score of the same controller.
    score = B.score_lqr(sdof, motion, delay_s=delay_steps * CONTROL_DT, r_weight=1.0, force="continuous",
                        episode_steps=STEPS, force_max=force_max)
    assert score.force == "continuous"
    assert 0 < score.peak_force <= force_max
    assert np.isfinite(score.peak_displacement) and score.peak_displacement < score.uncontrolled_peak


def test_levels_mode_is_the_default_and_unchanged(sdof):
    motion = default_motion()
    config = E.EnvConfig(episode_steps=200)
    default = L.make_lqr(sdof, config)
    assert default.force == "levels"
    np.testing.assert_array_equal(L.make_lqr(sdof, config, force="levels").gain, default.gain)
    env = E.make_env(sdof, config)
    params = E.make_params(sdof, motion, config)
    hist = L.lqr_policy_rollout(env, params, default)
    assert np.all(np.isin(hist["force_commanded"], np.asarray(params.force_levels)))
    # The rollout's mode argument overrides the controller's.
    cont = L.lqr_policy_rollout(env, params, default, force="continuous")
    assert not np.all(np.isin(cont["force_commanded"], np.asarray(params.force_levels)))
    cont2 = L.lqr_policy_rollout(env, params, dataclasses.replace(default, force="continuous"))
    np.testing.assert_array_equal(cont["force_commanded"], cont2["force_commanded"])
    score = B.score_lqr(sdof, motion, delay_s=0.0, r_weight=1.0, episode_steps=200)
    assert score.force == "levels"
    assert B.score_lqr(sdof, motion, delay_s=0.0, r_weight=None, episode_steps=200, force="continuous").force == "continuous"
    for bad in ("quantised", None, "Continuous"):
        with pytest.raises(ValueError, match="force must be one of"):
            L.make_lqr(sdof, config, force=bad)
    with pytest.raises(ValueError, match="force must be one of"):
        B.tuned_lqr(sdof, motion, delay_s=0.0, episode_steps=200, force="nearest")
    with pytest.raises(ValueError, match="force must be one of"):
        L.make_rollout(env, default, force="clip")


def test_continuous_tuned_lqr_against_the_levels_one_at_zero_delay(sdof):
    # The embedded default motion, 600 steps (6 s, its strong phase). The weights are the default
    # grid's first 7 (1e-4 .. 1e-1): on the whole default grid both modes pick a weight in there and
    # score exactly these numbers (measured), and this halves the test's time.
    motion = default_motion()
    grid = B.DEFAULT_R_GRID[:7]
    levels = B.tuned_lqr(sdof, motion, delay_s=0.0, episode_steps=STEPS, r_grid=grid, extend=False)
    cont = B.tuned_lqr(sdof, motion, delay_s=0.0, episode_steps=STEPS, r_grid=grid, extend=False,
                       force="continuous")
    assert levels.force == "levels" and all(s.force == "levels" for s in levels.table)
    assert cont.force == "continuous" and all(s.force == "continuous" for s in cont.table)
    assert cont.r_weight is not None and cont.peak_force <= 10e3
    np.testing.assert_allclose(cont.uncontrolled_peak, levels.uncontrolled_peak, rtol=0)
    # Measured (600 steps): levels 95.630 % (r = 1e-3), continuous 95.627 % (r = 1e-4, the grid's
    # smallest). Removing the quantisation does not make the tuned LQR strictly better: the two
    # agree to 0.003 percentage points, the levels a hair ahead. The continuous score is smooth in r
    # and flattens below 1e-4 (95.635 % at r <= 1e-6, the cheap-control limit), while the quantised
    # one jitters with r (95.59 % at 1e-4, 95.72 % at 1e-5), so in-sample tuning of the levels can
    # land slightly higher. On the whole 6000-step episode: levels 92.216 %, continuous 91.824 %.
    assert cont.improvement_pct > 95.0 and levels.improvement_pct > 95.0
    assert cont.improvement_pct >= levels.improvement_pct - 0.05
    assert abs(cont.improvement_pct - levels.improvement_pct) < 0.05
