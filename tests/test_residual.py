"""Residual policy learning on the structural env (``residual=lqr_tuned``): the env commands the
learner's correction plus a base LQR on the exact predictor's state, clipped to the cap.

The base law is checked against the host-side predictor and gain of :mod:`jaxrl_delay.baselines.lqg`
in float64 (not the env's own JAX predictor), the plant against scipy.signal, and the config's
refusals name their keys."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

from jaxrl_delay.baselines import lqg as lqr
from jaxrl_delay.envs.structural import EnvConfig, make_env, make_params
from jaxrl_delay.physics.ground_motion import GroundMotion
from jaxrl_delay.physics.presets import preset
from jaxrl_delay.run import config as run_config
from jaxrl_delay.run.config import ConfigError

DT = 0.01  # s
STEPS = 400
PLAIN = EnvConfig(action="continuous", episode_steps=STEPS, d_max_steps=12, force_max=10e3)
RESIDUAL = dataclasses.replace(PLAIN, residual=True)
STRUCTURE = preset("paper_matched")


def motion():
    t = np.arange(STEPS + 1) * DT
    return GroundMotion(dt=DT, acceleration=6.0 * np.sin(2 * np.pi * 3.0 * t) * np.exp(-t))


def gain(r_weight=1e-4):
    return lqr.make_lqr(STRUCTURE, PLAIN, force="continuous", r_weight=r_weight).gain


def rollout(env, params, actions):
    _, state = env.reset(None, params)

    def body(state, action):
        _, new, _, _, _, info = env.step(None, state, action, params)
        return new, (state.x, delay_pending(state, params), info["force_commanded"], info["force_applied"], new.x)

    return jax.tree.map(np.asarray, jax.lax.scan(body, state, actions)[1])


def delay_pending(state, params):
    from jaxrl_delay.envs import delay as delay_line

    return delay_line.pending(state.line, params.delay)


@pytest.mark.parametrize("delay_steps", [0, 1, 10])
def test_the_base_law_is_the_lqr_on_the_predicted_state_plus_the_correction_clipped(delay_steps):
    k = gain()
    env = make_env(STRUCTURE, RESIDUAL)
    params = make_params(STRUCTURE, motion(), RESIDUAL, delay_steps * DT, base_gain=k)
    rng = np.random.default_rng(delay_steps)
    actions = rng.uniform(-0.4, 0.4, (STEPS, 1)).astype(np.float32)
    x_before, pending, commanded, applied, _ = rollout(env, params, jnp.asarray(actions))
    phi = np.asarray(make_params(STRUCTURE, motion(), PLAIN).phi, np.float64)
    gamma_f = np.asarray(make_params(STRUCTURE, motion(), PLAIN).gamma_f, np.float64)
    for t in range(0, STEPS, 37):
        x_pred = lqr.predict_state(x_before[t], pending[t], phi, gamma_f, delay_steps, RESIDUAL.d_max_steps)
        expected = np.clip(actions[t, 0] * 10e3 - k @ x_pred, -10e3, 10e3)
        assert commanded[t] == pytest.approx(expected, rel=1e-4, abs=0.5)  # float32 env, forces ~1e4 N
    assert np.any(np.abs(commanded) >= 10e3 * (1 - 1e-6))  # the clip was exercised
    assert np.array_equal(applied[delay_steps:], commanded[:STEPS - delay_steps])  # the delay line is unchanged


def test_the_plant_under_the_residual_env_matches_scipy():
    """The forces the residual env applied, replayed through scipy's exact discretisation of the
    SDOF with the same ground motion, give the env's states."""
    env = make_env(STRUCTURE, RESIDUAL)
    m = motion()
    params = make_params(STRUCTURE, m, RESIDUAL, 5 * DT, base_gain=gain())
    _, _, _, applied, x_after = rollout(env, params, jnp.zeros((STEPS, 1), jnp.float32))
    mass, c, kk = STRUCTURE.mass[0, 0], STRUCTURE.damping[0, 0], STRUCTURE.stiffness[0, 0]
    system = scipy.signal.StateSpace([[0, 1], [-kk / mass, -c / mass]], [[0, 0], [1 / mass, -1]], np.eye(2),
                                     np.zeros((2, 2)))
    t = np.arange(STEPS + 1) * DT
    force = np.append(applied, applied[-1])
    # The env holds each step's force and interpolates the ground linearly: a zero-order hold on the
    # force and a first-order hold on the ground, run here as two exact lsim calls.
    _, _, x_force = scipy.signal.lsim((system.A, system.B[:, :1], system.C, system.D[:, :1]), force, t, interp=False)
    _, _, x_ground = scipy.signal.lsim((system.A, system.B[:, 1:], system.C, system.D[:, 1:]), m.acceleration, t,
                                       interp=True)
    expected = (x_force + x_ground)[1:]
    scale = np.abs(expected).max(axis=0)
    assert np.max(np.abs(x_after - expected) / scale) < 2e-3
    assert np.abs(applied).max() > 1e3  # the base law acted


def test_a_plain_env_and_the_baselines_see_no_base_law():
    k = gain()
    m = motion()
    plain_env, residual_env = make_env(STRUCTURE, PLAIN), make_env(STRUCTURE, RESIDUAL)
    zero = make_params(STRUCTURE, m, RESIDUAL, 0.05)
    plain = make_params(STRUCTURE, m, PLAIN, 0.05)
    actions = jnp.asarray(np.random.default_rng(0).uniform(-1, 1, (STEPS, 1)), jnp.float32)
    # A residual env with a zero gain commands what the plain env does.
    assert np.array_equal(rollout(plain_env, plain, actions)[2], rollout(residual_env, zero, actions)[2])
    # The LQR rows and the bounds step a force "as given": the base law is off there.
    controller = lqr.make_lqr(STRUCTURE, PLAIN, force="continuous", r_weight=1e-4)
    on_residual = lqr.lqr_policy_rollout(residual_env, make_params(STRUCTURE, m, RESIDUAL, 0.05, base_gain=k),
                                         controller)
    on_plain = lqr.lqr_policy_rollout(plain_env, plain, controller)
    np.testing.assert_array_equal(on_residual["force_applied"], on_plain["force_applied"])


def test_base_gains_are_checked():
    with pytest.raises(ValueError, match="base_gain: only a residual env"):
        make_params(STRUCTURE, motion(), PLAIN, 0.0, base_gain=gain())
    with pytest.raises(ValueError, match="base_gain: needs 2 finite gains"):
        make_params(STRUCTURE, motion(), RESIDUAL, 0.0, base_gain=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="base_gain: needs 2 finite gains"):
        make_params(STRUCTURE, motion(), RESIDUAL, 0.0, base_gain=[1.0, np.nan])
    with pytest.raises(ValueError, match="env.action: a residual action corrects a continuous force"):
        EnvConfig(residual=True)


def test_sac_residual_composes_to_the_predicted_sac_on_the_tuned_lqr(hydra_compose):
    cfg = hydra_compose(["agent=sac", "methods=one_step", "observe=predicted", "residual=lqr_tuned", "env.action=continuous", "grid.delays=[0.0,0.1]"])
    assert run_config.residual_base(cfg) == "lqr_tuned" and cfg.observe == "predicted"
    env_config, *_ = run_config.validate(cfg)
    assert env_config.residual and env_config.observe_predicted
    plain, *_ = run_config.validate(hydra_compose(["agent=sac", "methods=one_step", "observe=predicted", "env.action=continuous"]))
    assert not plain.residual


@pytest.mark.parametrize("overrides, key, why", [
    (["agent=dqn", "methods=one_step", "residual=lqr_tuned"], "residual", "continuous learner"),
])
def test_impossible_residual_configs_are_refused_naming_the_key(hydra_compose, overrides, key, why):
    with pytest.raises(ConfigError, match=rf"{key}.*{why}"):
        run_config.validate(hydra_compose(overrides))


def test_hydra_refuses_an_unknown_residual_base(hydra_compose):
    with pytest.raises(Exception, match="pid"):
        hydra_compose(["agent=sac", "env.action=continuous", "residual=pid"])


def test_the_gymnax_and_building_envs_refuse_a_residual(hydra_compose):
    from jaxrl_delay.run import gymnax_experiment, structural_experiment

    with pytest.raises(ConfigError, match="residual"):
        gymnax_experiment.validate(hydra_compose(["env=gymnax", "env.id=Pendulum-v1", "agent=sac", "methods=one_step",
                                                  "residual=lqr_tuned", "grid.delays=[0]"]))
    with pytest.raises(ConfigError, match="residual"):
        structural_experiment.validate_building(hydra_compose(["experiment=benchmark_3story", "residual=lqr_tuned"]))


@pytest.mark.slow
def test_the_experiment_gives_each_delay_the_tuned_lqrs_gain(hydra_compose):
    """The base law of each delay is the tuned LQR's (continuous force), tuned on the training record."""
    from jaxrl_delay.baselines.bounds import tuned_lqr
    from jaxrl_delay.run import structural_experiment as experiment

    cfg = hydra_compose(["agent=sac", "methods=one_step", "observe=predicted", "residual=lqr_tuned", "env.action=continuous", "grid.delays=[0.0,0.05]",
                         "grid.seeds=[0]", "env.episode_steps=1500", "train.slots=1"])
    exp = experiment.build(cfg)
    for d, params in exp.env_params.items():
        tuned = tuned_lqr(exp.plant, exp.motion, delay_s=d, force="continuous",
                          env_config=dataclasses.replace(exp.env_config, action="discrete", residual=False))
        want = np.zeros(2) if tuned.gain is None else tuned.gain
        np.testing.assert_allclose(np.asarray(params.base_gain), want, rtol=1e-6)
    assert exp.env.residual and np.any(np.asarray(exp.run_params.env.base_gain) != 0)


RESIDUAL_SAFE = ["experiment=generalisation", "eval.records=[]", "agent=sac", "methods=one_step", "observe=predicted", "residual=lqr_tuned", "abstain=validated", "env.action=continuous",
                 "env.episode_steps=120", "grid.seeds=[0]", "grid.delays=[0.0,0.05]", "train.slots=3",
                 "agent.hidden=[16,16]", "agent.batch_size=16", "agent.buffer_transitions=360",
                 "eval.every_slots=3", "eval.chance_level=false", "eval.lqr=false", "eval.bounds=false",
                 "figures=false", "abstain.validation_motions=2"]


@pytest.mark.slow
def test_never_correcting_a_residual_is_scored_as_the_tuned_lqr_it_leaves_acting(hydra_compose, tmp_path):
    """In a residual env, abstaining everywhere leaves the base LQR acting: its validation score is
    that LQR's improvement (computed here with the LQR's own rollout), not the zero of doing nothing."""
    from test_runner_stages import train_config_in_process

    from jaxrl_delay.run import evaluate, runner
    from jaxrl_delay.run.episodes import validation_windows

    prep, training = train_config_in_process(hydra_compose(RESIDUAL_SAFE), tmp_path)
    records = runner.record_params(prep)
    evaluations = runner.final_evaluation(prep, training, records)
    runner.calibrate_abstention(prep, training, records, evaluations)
    cal = next(iter(evaluations.values()))["calibration"]
    scores = np.asarray(cal["validation_improvement"])
    exp = prep.exp
    plain_env = make_env(exp.plant, dataclasses.replace(exp.env_config, residual=False))
    windows = validation_windows(prep.cfg.ground_motion, exp.env_config, prep.cfg.abstain.validation_motions)
    for i, run in enumerate(exp.runs):
        params = exp.env_params[run.delay_s]
        controller = lqr.make_lqr(exp.plant, exp.env_config, force="continuous", r_weight=1.0)
        controller = dataclasses.replace(controller, gain=np.asarray(params.base_gain, np.float64))
        want = 0.0
        for w in windows:
            p = params.replace(ground_windows=w.astype(params.ground_windows.dtype))
            u = lqr.lqr_policy_rollout(plain_env, p.replace(base_gain=jnp.zeros_like(p.base_gain)), controller)
            unc = evaluate.uncontrolled_metrics(plain_env, p)["peak_displacement"]
            want += 100 * (1 - np.abs(u["displacement"][:, 0]).max() / unc) / len(windows)
        assert scores[i, 0] == pytest.approx(want, abs=1e-3)
    assert np.all(scores[:, 0] > 1.0)  # the LQR helps on the validation draws: "never correct" is not zero
    chosen = np.asarray(cal["chosen"])
    assert np.array_equal(scores[np.arange(len(chosen)), chosen], scores.max(axis=1))
