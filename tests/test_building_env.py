"""The multi-device building env (:mod:`jaxrl_delay.envs.building`) against independent solutions:
SciPy's exact discretisation and simulation (``cont2discrete`` + ``dlsim``) of the building's
(A, B, E), the analytic first-order lag response, the equation of motion solved for the
absolute accelerations, and the delay line's definition."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

from jaxrl_delay.envs import contract
from jaxrl_delay.envs.building import BuildingEnvConfig, make_building_env, make_building_params
from jaxrl_delay.envs.structural import stack_params
from jaxrl_delay.learn import targets
from jaxrl_delay.learn.td3 import TD3Config
from jaxrl_delay.learn.trainer import RunParams, TrainSpec, make_batched
from jaxrl_delay.physics.buildings import benchmark_building
from jaxrl_delay.physics.ground_motion import GroundMotion

CONTROL_DT = 0.01  # s
RECORD_DT = 0.005  # s: two record samples per control step, so the in-step ground samples are exercised
STEPS = 300


def ground_motion(seconds: float = 4.0, seed: int = 0) -> GroundMotion:
    """A band-limited test accelerogram [m/s^2]: random-phase sines at 0.5-8 Hz under a ramp."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(seconds / RECORD_DT)) + 1) * RECORD_DT
    frequencies = np.linspace(0.5, 8.0, 12)
    phases = rng.uniform(0, 2 * np.pi, frequencies.size)
    signal = np.sin(2 * np.pi * frequencies[None, :] * t[:, None] + phases).sum(axis=1)
    return GroundMotion(RECORD_DT, 3.0 * np.minimum(t / 0.5, 1.0) * signal / frequencies.size, "test sines")


@pytest.fixture(scope="module")
def three_story():
    return benchmark_building("ohtori_3story")


@pytest.fixture(scope="module")
def motion():
    return ground_motion()


def rollout(env, params, actions, key=jax.random.PRNGKey(0)):
    """``(reset obs, per-step dict)`` of one episode under ``actions`` (K, n_devices)."""

    def run(params, actions):
        k_reset, k_steps = jax.random.split(key)
        obs0, state = env.reset(k_reset, params)

        def body(state, xs):
            action, k = xs
            obs, state, reward, terminated, truncated, info = env.step(k, state, action, params)
            return state, dict(obs=obs, reward=reward, terminated=terminated, truncated=truncated,
                               metrics=env.step_metrics(info, params), **info)

        return obs0, jax.lax.scan(body, state, (actions, jax.random.split(k_steps, actions.shape[0])))[1]

    return jax.tree.map(np.asarray, jax.jit(run)(params, jnp.asarray(actions, jnp.float32)))


def random_actions(n_devices: int, steps: int = STEPS, seed: int = 1):
    # Beyond [-1, 1] on purpose: the env clips.
    return np.random.default_rng(seed).uniform(-1.3, 1.3, (steps, n_devices)).astype(np.float32)


def delayed_forces(actions, caps, delay: int):
    """The force held over each step [N]: the clipped command of ``delay`` steps before, zero first."""
    commanded = np.clip(actions.astype(np.float64), -1, 1) * caps
    return np.concatenate([np.zeros((delay, caps.size)), commanded[: len(actions) - delay]])


def scipy_states(building, motion, held, steps, lag_s=None):
    """x at t_1 .. t_steps by superposition of SciPy's two exact discretisations: the forces held
    over each control step (zero-order hold, at the control step) and the ground linear between
    its record samples (first-order hold, at the record step)."""
    a, b, e = building.state_space()
    n2, n_dev = b.shape
    if lag_s is not None:  # the actuator f' = (f_cmd - f) / tau, written out again here
        a = np.block([[a, b], [np.zeros((n_dev, n2)), -np.eye(n_dev) / lag_s]])
        b = np.vstack([np.zeros((n2, n_dev)), np.eye(n_dev) / lag_s])
        e = np.concatenate([e, np.zeros(n_dev)])
    n_x = a.shape[0]
    forced = scipy.signal.cont2discrete((a, b, np.eye(n_x), np.zeros((n_x, n_dev))), CONTROL_DT, method="zoh")
    _, x_forced, _ = scipy.signal.dlsim(forced, np.vstack([held, np.zeros((1, n_dev))]))
    ratio = int(round(CONTROL_DT / RECORD_DT))
    ground = np.zeros(steps * ratio + 1)
    k = min(ground.size, motion.acceleration.size)
    ground[:k] = motion.acceleration[:k]
    shaken = scipy.signal.cont2discrete((a, e[:, None], np.eye(n_x), np.zeros((n_x, 1))), RECORD_DT, method="foh")
    _, x_shaken, _ = scipy.signal.dlsim(shaken, ground[:, None])
    return (x_forced + x_shaken[::ratio])[1: steps + 1]


def assert_close_to_peak(got, want, tol, what):
    scale = np.abs(want).max()
    assert scale > 0, what
    err = np.abs(got - want).max() / scale
    assert err < tol, f"{what}: max error {err:.2e} of the peak {scale:.3e}"


@pytest.mark.parametrize("delay_steps, lag_s", [(0, None), (3, None), (2, 0.03)])
def test_trajectory_matches_scipy(three_story, motion, delay_steps, lag_s):
    config = BuildingEnvConfig(episode_steps=STEPS, d_max_steps=5, actuator_lag_s=lag_s)
    env = make_building_env(three_story, config)
    params = make_building_params(three_story, motion, config, delay_s=delay_steps * CONTROL_DT)
    actions = random_actions(env.action_dim)
    _, out = rollout(env, params, actions)
    caps = np.asarray(three_story.force_caps)
    held = delayed_forces(actions, caps, delay_steps)
    x = scipy_states(three_story, motion, held, STEPS, lag_s)
    n = three_story.n_floors
    # float32 arithmetic over 300 steps (a one-step slip of the delay errs by 2e-2).
    assert_close_to_peak(out["displacement"], x[:, :n], 2e-5, "displacement")
    assert_close_to_peak(out["velocity"], x[:, n:2 * n], 2e-5, "velocity")
    np.testing.assert_allclose(out["force_commanded"], np.clip(actions, -1, 1) * caps, rtol=1e-6)
    if lag_s is None:
        np.testing.assert_allclose(out["force_applied"], held, rtol=1e-6)
    else:
        assert_close_to_peak(out["force_applied"], x[:, 2 * n:], 1e-5, "lagged force")
    assert not out["terminated"].any()
    assert out["truncated"][-1] and not out["truncated"][:-1].any()


@pytest.mark.parametrize("delay_steps", [0, 2])
def test_lag_gives_the_first_order_step_response(three_story, motion, delay_steps):
    tau = 0.04  # s
    config = BuildingEnvConfig(episode_steps=60, d_max_steps=3, actuator_lag_s=tau)
    env = make_building_env(three_story, config)
    params = make_building_params(three_story, motion, config, delay_s=delay_steps * CONTROL_DT)
    command = np.array([1.0, -0.5, 0.25], np.float32)
    _, out = rollout(env, params, np.tile(command, (60, 1)))
    # The end of step k is t = (k + 1) dt; the command has acted for (k + 1 - delay) dt of it.
    acting = np.maximum(np.arange(1, 61) - delay_steps, 0) * CONTROL_DT
    expected = np.asarray(three_story.force_caps) * command * (1.0 - np.exp(-acting / tau))[:, None]
    np.testing.assert_allclose(out["force_applied"], expected, rtol=1e-5, atol=1e-6 * 1e6)


@pytest.mark.parametrize("lag_s", [None, 0.02])
def test_absolute_acceleration_from_the_equation_of_motion(three_story, motion, lag_s):
    config = BuildingEnvConfig(episode_steps=120, d_max_steps=2, actuator_lag_s=lag_s, observe_ground=False)
    env = make_building_env(three_story, config)
    params = make_building_params(three_story, motion, config, delay_s=0.01)
    _, out = rollout(env, params, random_actions(env.action_dim, 120))
    m, k, c, d = (np.asarray(getattr(three_story, f)) for f in ("mass", "stiffness", "damping", "devices"))
    u, v, f = (out[key].astype(np.float64) for key in ("displacement", "velocity", "force_applied"))
    expected = np.linalg.solve(m, (-u @ k.T - v @ c.T + f @ d.T).T).T
    assert_close_to_peak(out["absolute_acceleration"], expected, 1e-5, "absolute acceleration")
    # Every floor has an accelerometer by default: the observation is those readings, normalised.
    readings = out["obs"] * np.asarray(params.sensor_scale)
    assert_close_to_peak(readings, expected, 1e-5, "accelerometer readings")


def test_twenty_story_sizes():
    building = benchmark_building("ohtori_20story")
    assert building.n_devices == 25
    floors = (3, 7, 11, 15, 19)  # floors 4, 8, 12, 16, 20 counted from 1
    env = make_building_env(building, BuildingEnvConfig(accelerometer_floors=floors, observe_ground=False))
    assert (env.n_floors, env.n_devices, env.action_dim, env.observation_size) == (20, 25, 25, 5)
    pending = BuildingEnvConfig(accelerometer_floors=floors, drift_stories=(0,), d_max_steps=10, observe_pending=True)
    env = make_building_env(building, pending)
    assert env.observation_size == 5 + 1 + 1 + 10 * 25 and env.delay_free_size == 7
    assert make_building_env(building, BuildingEnvConfig(full_state=True, observe_ground=False)).observation_size == 40
    lagged = BuildingEnvConfig(full_state=True, actuator_lag_s=0.02, episode_steps=50, d_max_steps=4)
    env = make_building_env(building, lagged)
    assert env.observation_size == 40 + 25 + 1
    params = make_building_params(building, ground_motion(1.0), lagged)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    obs, *_ = jax.jit(env.step)(jax.random.PRNGKey(1), state, jnp.ones((25,)), params)
    assert obs.shape == (env.observation_size,) and np.all(np.isfinite(obs))
    # The full state's actuator forces are observed over their caps: one lag step from rest.
    np.testing.assert_allclose(obs[40:65], 1.0 - math.exp(-CONTROL_DT / 0.02), rtol=1e-5)


def test_vmap_over_delays_equals_separate_runs(three_story, motion):
    config = BuildingEnvConfig(episode_steps=100, d_max_steps=6, observe_pending=True, drift_stories=(0, 2))
    env = make_building_env(three_story, config)
    delays = (0, 2, 6)
    params = [make_building_params(three_story, motion, config, delay_s=d * CONTROL_DT) for d in delays]
    actions = random_actions(env.action_dim, 100)
    separate = [rollout(env, p, actions)[1] for p in params]
    batched = jax.vmap(lambda p: rollout_traced(env, p, jnp.asarray(actions)))(stack_params(params))
    for i, delay in enumerate(delays):
        for key in ("obs", "reward", "displacement", "force_applied"):
            np.testing.assert_allclose(np.asarray(batched[key])[i], separate[i][key], rtol=1e-6, atol=1e-9,
                                       err_msg=f"{key} at delay {delay}")
        # The commands in flight after step k, soonest first: those of steps k - delay + 1 + j, j < delay.
        pending = separate[i]["obs"][:, env.delay_free_size:].reshape(100, 6, 3)
        commanded = np.clip(actions, -1, 1)
        for k in (0, 1, 50, 99):
            for j in range(6):
                source = k - delay + 1 + j
                want = commanded[source] if j < delay and source >= 0 else np.zeros(3)
                np.testing.assert_allclose(pending[k, j], want, rtol=1e-6, err_msg=f"delay {delay}, k {k}, j {j}")


def rollout_traced(env, params, actions, key=jax.random.PRNGKey(0)):
    k_reset, k_steps = jax.random.split(key)
    _, state = env.reset(k_reset, params)

    def body(state, xs):
        obs, state, reward, _, _, info = env.step(xs[1], state, xs[0], params)
        return state, dict(obs=obs, reward=reward, displacement=info["displacement"],
                           force_applied=info["force_applied"])

    return jax.lax.scan(body, state, (actions, jax.random.split(k_steps, actions.shape[0])))[1]


def test_reward_and_normalisers(three_story, motion):
    config = BuildingEnvConfig(episode_steps=STEPS, d_max_steps=1, reward_weights=(0.7, 0.3), force_penalty=0.05)
    env = make_building_env(three_story, config)
    params = make_building_params(three_story, motion, config)
    # Uncontrolled, the episode's worst drift ratio and acceleration are the normalisers.
    _, calm = rollout(env, params, np.zeros((STEPS, 3), np.float32))
    x = scipy_states(three_story, motion, np.zeros((STEPS, 3)), STEPS)
    heights = np.asarray(three_story.story_heights)
    drift_ratio = np.abs(np.diff(np.concatenate([np.zeros((STEPS, 1)), x[:, :3]], axis=1), axis=1)) / heights
    np.testing.assert_allclose(float(params.peak_drift_ratio), drift_ratio.max(), rtol=1e-6)
    np.testing.assert_allclose(calm["metrics"]["drift_ratio"].max(), drift_ratio.max(), rtol=1e-4)
    np.testing.assert_allclose(calm["metrics"]["absolute_acceleration"].max(), float(params.peak_acceleration),
                               rtol=1e-4)
    _, out = rollout(env, params, random_actions(3))
    caps = np.asarray(three_story.force_caps)
    drift_term = 1 - np.abs(out["drift"] / heights).max(axis=1) / drift_ratio.max()
    acc_term = 1 - np.abs(out["absolute_acceleration"]).max(axis=1) / float(params.peak_acceleration)
    usage = (np.abs(out["force_applied"]) / caps).sum(axis=1)
    np.testing.assert_allclose(out["reward"], 0.7 * drift_term + 0.3 * acc_term - 0.05 * usage, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(out["metrics"]["force"], np.abs(out["force_applied"]).max(axis=1), rtol=1e-6)


def test_noise_is_relative_and_comes_from_the_key(three_story, motion):
    clean_config = BuildingEnvConfig(episode_steps=200, d_max_steps=1)
    noisy_config = BuildingEnvConfig(episode_steps=200, d_max_steps=1, noise_rms=0.1)
    actions = random_actions(3, 200)
    clean = rollout(make_building_env(three_story, clean_config),
                    make_building_params(three_story, motion, clean_config), actions)[1]["obs"]
    env = make_building_env(three_story, noisy_config)
    params = make_building_params(three_story, motion, noisy_config)
    noisy = rollout(env, params, actions)[1]
    again = rollout(env, params, actions)[1]["obs"]
    other = rollout(env, params, actions, key=jax.random.PRNGKey(7))[1]
    np.testing.assert_array_equal(noisy["obs"], again)
    assert not np.allclose(noisy["obs"], other["obs"])
    np.testing.assert_array_equal(noisy["displacement"], other["displacement"])  # noise never reaches the plant
    error = noisy["obs"] - clean
    assert abs(error.std() - 0.1) < 0.01 and abs(error.mean()) < 0.01


BAD_CONFIGS = [
    ("control_dt", 0.0), ("control_dt", float("nan")), ("episode_steps", 0), ("episode_steps", 2.5),
    ("d_max_steps", -1), ("actuator_lag_s", 0.0), ("actuator_lag_s", -0.02),
    ("accelerometer_floors", (-1,)), ("accelerometer_floors", (1, 1)), ("drift_stories", (0.5,)),
    ("observe_ground", "yes"), ("full_state", 1), ("observe_pending", None), ("noise_rms", -0.1),
    ("reward_weights", (1.0,)), ("reward_weights", (1.0, float("inf"))), ("force_penalty", -1.0),
]


@pytest.mark.parametrize("field, value", BAD_CONFIGS)
def test_bad_config_names_the_field_and_value(field, value):
    with pytest.raises(ValueError, match=rf"env\.{field}") as err:
        BuildingEnvConfig(**{field: value})
    assert repr(value) in str(err.value)


def test_bad_combinations_and_delays(three_story, motion):
    with pytest.raises(ValueError, match=r"env\.full_state"):
        BuildingEnvConfig(full_state=True, accelerometer_floors=(0,))
    with pytest.raises(ValueError, match=r"env\.accelerometer_floors.*no sensor"):
        BuildingEnvConfig(accelerometer_floors=(), observe_ground=False)
    with pytest.raises(ValueError, match=r"env\.accelerometer_floors: index 3 .*\(3,\)"):
        make_building_env(three_story, BuildingEnvConfig(accelerometer_floors=(3,)))
    with pytest.raises(ValueError, match=r"env\.drift_stories: index 5"):
        make_building_params(three_story, motion, BuildingEnvConfig(drift_stories=(0, 5)))
    config = BuildingEnvConfig(episode_steps=10, d_max_steps=20)
    for delay_s, what in ((0.015, "0.015 s is not a whole number"), (0.1, "0.1 s .10 steps. is not shorter"),
                          (-0.01, "-0.01")):
        with pytest.raises(ValueError, match=what):
            make_building_params(three_story, motion, config, delay_s=delay_s)
    with pytest.raises(ValueError, match=r"0.05 s \(5 steps\) exceeds env.d_max_steps = 4"):
        make_building_params(three_story, motion, BuildingEnvConfig(d_max_steps=4), delay_s=0.05)
    still = GroundMotion(RECORD_DT, np.zeros(100), "still")
    with pytest.raises(ValueError, match="motion: 'still'"):
        make_building_params(three_story, still, config)
    env = make_building_env(three_story, config)
    params = make_building_params(three_story, motion, config)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        env.step(jax.random.PRNGKey(0), state, jnp.zeros((2,)), params)


def test_follows_the_env_contract(three_story, motion):
    config = BuildingEnvConfig(episode_steps=20, d_max_steps=2, observe_pending=True)
    env = make_building_env(three_story, config)
    contract.check_environment(env)
    assert isinstance(env, contract.ContinuousEnvironment) and contract.is_continuous(env)
    assert isinstance(env, contract.HasStepMetrics) and isinstance(env, contract.HasDelayFreeState)
    assert contract.action_dim_of(env) == 3 and contract.command_window_of(env) is None
    assert env.delay_free_size == 3 + 1 and env.observation_size == 4 + 2 * 3
    hash(env)
    params = make_building_params(three_story, motion, config, delay_s=0.02)
    assert int(env.delay_of(params)) == 2
    obs, _ = env.reset(jax.random.PRNGKey(0), params)
    assert obs.shape == (env.observation_size,) and obs.dtype == jnp.float32
    out = rollout(env, params, random_actions(3, 20))[1]
    assert out["obs"].dtype == np.float32 and out["reward"].shape == (20,)
    assert set(out["metrics"]) == {"drift_ratio", "absolute_acceleration", "force"}


@pytest.mark.slow
def test_td3_trains_on_it_without_nan(three_story, motion):
    config = BuildingEnvConfig(episode_steps=200, d_max_steps=3, observe_pending=True, force_penalty=0.01)
    env = make_building_env(three_story, config)
    delays = (0, 3)
    runs = RunParams(env=stack_params([make_building_params(three_story, motion, config, d * CONTROL_DT)
                                       for d in delays]),
                     target=targets.stack([targets.one_step(0.99, 1)] * len(delays)),
                     seed=jnp.arange(len(delays), dtype=jnp.uint32))
    agent = TD3Config(hidden=(16, 16), batch_size=32, train_every=4, buffer_transitions=1000,
                      learning_rate=1e-3)
    spec = TrainSpec(env=env, agent=agent, n_episodes=3)
    init, chunk = make_batched(spec)
    states, metrics = chunk(init(runs), runs, 0, spec.n_episodes)
    metrics = jax.tree.map(np.asarray, metrics)
    assert np.all(np.isfinite(metrics["loss"][:, agent.learning_starts_episodes:]))
    assert np.all(np.isfinite(metrics["return"])) and np.all(metrics["length"] == 200)
    for name in ("peak_drift_ratio", "peak_absolute_acceleration", "peak_force"):
        assert np.all(np.isfinite(metrics[name])) and np.all(metrics[name] > 0), name
    assert all(np.all(np.isfinite(np.asarray(leaf))) for leaf in jax.tree.leaves(states.learner.params))
    assert metrics["peak_force"].max() <= 1e6 * (1 + 1e-6)  # the caps hold
