"""Continuous (Box) actions in the env layer: the contract, the structural env (against the
discrete env at grid forces and against scipy.signal), and gymnax Box envs under a delay."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

from jaxrl_delay.envs import contract
from jaxrl_delay.envs.structural import EnvConfig, make_env, make_params, stack_params
from jaxrl_delay.physics.ground_motion import GroundMotion
from jaxrl_delay.physics.plant import sdof
from jaxrl_delay.physics.presets import preset

DT = 0.01  # s, the control step
SMALL = EnvConfig(episode_steps=120, d_max_steps=8, n_actions=9, force_max=10e3)
CONTINUOUS = dataclasses.replace(SMALL, action="continuous")


def quiet_motion(n=121, dt=DT):
    """A smooth ground acceleration [m/s^2], so the response is not the force's alone."""
    return GroundMotion(dt=dt, acceleration=0.8 * np.sin(np.arange(n) * dt * 7.0))


def rollout(env, params, actions):
    _, state = env.reset(None, params)

    def body(state, action):
        obs, state, reward, term, trunc, info = env.step(None, state, action, params)
        return state, (obs, reward, term, trunc, info)

    return jax.lax.scan(body, state, actions)[1]


# --------------------------------------------------------------------------------------
# The contract
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Stub:
    """The smallest object with the contract's attributes; ``action_dim``/``n_actions`` set per test."""

    episode_steps: int = 4
    observation_size: int = 2

    def reset(self, key, params):
        return jnp.zeros(2), None

    def step(self, key, state, action, params):
        return jnp.zeros(2), None, 0.0, False, False, {}


@dataclasses.dataclass(frozen=True)
class ContinuousStub(Stub):
    action_dim: int = 2


@dataclasses.dataclass(frozen=True)
class DiscreteStub(Stub):
    n_actions: int = 3
    action_dim: int = 0


@dataclasses.dataclass(frozen=True)
class BothStub(Stub):
    n_actions: int = 0  # ignored: a positive action_dim makes the env continuous
    action_dim: int = 1


def test_contract_tells_continuous_from_discrete():
    for env, dim in [(ContinuousStub(), 2), (DiscreteStub(), 0), (BothStub(), 1)]:
        contract.check_environment(env)
        assert contract.action_dim_of(env) == dim and contract.is_continuous(env) == (dim > 0)
    assert isinstance(ContinuousStub(), contract.ContinuousEnvironment)
    assert not isinstance(ContinuousStub(), contract.DiscreteEnvironment)  # no n_actions needed
    assert isinstance(DiscreteStub(), contract.DiscreteEnvironment)
    assert contract.action_dim_of(Stub()) == 0  # no action_dim at all: discrete


def test_contract_refuses_an_env_without_a_usable_action_space():
    with pytest.raises(TypeError, match=r"does not follow the env contract; missing \['n_actions'\].*action_dim"):
        contract.check_environment(Stub())
    with pytest.raises(ValueError, match=r"env\.n_actions: must be a positive whole number, got 0.*action_dim"):
        contract.check_environment(DiscreteStub(n_actions=0))
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match=rf"env\.action_dim: must be a whole number >= 0.*got {bad!r}"):
            contract.check_environment(ContinuousStub(action_dim=bad))
    with pytest.raises(ValueError, match=r"env\.observation_size: must be a positive whole number, got 0"):
        contract.check_environment(ContinuousStub(observation_size=0))

    @dataclasses.dataclass(frozen=True)
    class NoSteps:
        action_dim: int = 1
        observation_size: int = 2

        def reset(self, key, params):
            pass

        def step(self, key, state, action, params):
            pass

    with pytest.raises(TypeError, match=r"does not follow the env contract; missing \['episode_steps'\]"):
        contract.check_environment(NoSteps())


# --------------------------------------------------------------------------------------
# The structural env
# --------------------------------------------------------------------------------------


def test_the_action_setting_is_checked():
    with pytest.raises(ValueError, match=r"env\.action: must be 'discrete' or 'continuous', got 'box'"):
        EnvConfig(action="box")
    with pytest.raises(ValueError, match=r"env\.force_max: must be non-negative, got -1\.0"):
        EnvConfig(action="continuous", force_max=-1.0, force_levels=(0.0, 1.0))  # force_levels do not excuse it
    config = dataclasses.replace(CONTINUOUS, force_levels=(-1.0, 0.0, 5.0), n_actions=3)
    np.testing.assert_array_equal(config.levels, [-10e3, 10e3])  # force_levels and n_actions ignored


def test_continuous_env_facts():
    structure = preset("paper_matched")
    config = dataclasses.replace(CONTINUOUS, observe_pending=True)
    env = make_env(structure, config)
    params = make_params(structure, quiet_motion(), config, 3 * DT)
    assert env.continuous and env.action_dim == 1
    contract.check_environment(env)
    assert contract.is_continuous(env) and contract.action_dim_of(env) == 1
    # The replay cannot rebuild float commands as values[action]: whole observations are stored.
    assert contract.command_window_of(env) is None and not isinstance(env, contract.HasCommandWindow)
    assert float(params.force_caps[0]) == 10e3 and float(params.command_scale) == 10e3
    np.testing.assert_array_equal(np.asarray(params.force_levels), [-10e3, 10e3])
    discrete = make_env(structure, dataclasses.replace(SMALL, observe_pending=True))
    assert not discrete.continuous and discrete.action_dim == 0 and discrete.command_window == (6, SMALL.d_max_steps)
    assert not contract.is_continuous(discrete)
    levels = (-300.0, 0.0, 1200.0)
    lopsided = make_params(structure, quiet_motion(), dataclasses.replace(SMALL, force_levels=levels))
    assert float(lopsided.force_caps[0]) == 1200.0  # discrete: the largest |level| [N]


@pytest.mark.parametrize("penalise", ["applied", "commanded"])
def test_continuous_env_is_the_discrete_env_at_grid_forces(penalise):
    """9 levels in +-10 kN: level k is the continuous action (k - 4) / 4, exact in float32, so the
    two envs must agree bit for bit (obs with pending and predicted blocks, reward, info)."""
    structure = preset("three_story")
    extra = dict(observe_pending=True, observe_predicted=True, penalise=penalise)
    discrete_config, continuous_config = (dataclasses.replace(c, **extra) for c in (SMALL, CONTINUOUS))
    envs = [make_env(structure, c) for c in (discrete_config, continuous_config)]
    params = [make_params(structure, quiet_motion(), c, 3 * DT) for c in (discrete_config, continuous_config)]
    index = np.random.default_rng(0).integers(0, 9, SMALL.episode_steps)
    a = ((index - 4) / 4).astype(np.float32)[:, None]
    levels = discrete_config.levels.astype(np.float32)
    assert np.array_equal(a[:, 0] * np.float32(10e3), levels[index])  # the grid really is exact
    discrete = rollout(envs[0], params[0], jnp.asarray(index, jnp.int32))
    continuous = rollout(envs[1], params[1], jnp.asarray(a))
    for want, got in zip(jax.tree.leaves(discrete), jax.tree.leaves(continuous)):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    assert np.abs(np.asarray(continuous[4]["force_applied"])).max() > 0  # forces acted


def test_continuous_actions_are_clipped_and_scaled():
    structure = preset("paper_matched")
    config = dataclasses.replace(CONTINUOUS, observe_pending=True)
    env = make_env(structure, config)
    params = make_params(structure, quiet_motion(), config, 3 * DT)
    a = np.array([0.3, -2.0, 1.7, -0.55, 0.125], np.float32)
    obs, _, _, _, info = rollout(env, params, jnp.asarray(a[:, None]))
    commanded = np.clip(a, -1, 1) * 10e3
    np.testing.assert_allclose(np.asarray(info["force_commanded"]), commanded, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(info["force_applied"]), [0, 0, 0, commanded[0], commanded[1]], rtol=1e-6)
    # After 5 commands with delay 3, the next three applied forces are commands 2, 3, 4, over force_max.
    last = np.asarray(obs[-1])
    np.testing.assert_allclose(last[6:9], np.clip(a[2:], -1, 1), rtol=1e-6)
    np.testing.assert_array_equal(last[9:], 0.0)
    with pytest.raises(ValueError, match=r"action: a continuous env takes a float array of shape \(1,\)"):
        env.step(None, env.reset(None, params)[1], jnp.float32(0.5), params)


def test_continuous_commands_arrive_after_each_delay_vmapped():
    structure = preset("paper_matched")
    env = make_env(structure, CONTINUOUS)
    delays = [0, 1, 5, 8]
    params = stack_params([make_params(structure, quiet_motion(), CONTINUOUS, d * DT) for d in delays])
    a = jax.random.uniform(jax.random.PRNGKey(3), (CONTINUOUS.episode_steps, 1), minval=-1, maxval=1)
    info = jax.jit(jax.vmap(lambda p: rollout(env, p, a)))(params)[4]
    applied, commanded = np.asarray(info["force_applied"]), np.asarray(a[:, 0]) * 10e3
    for i, d in enumerate(delays):
        np.testing.assert_allclose(applied[i, d:], commanded[: len(commanded) - d], rtol=1e-6)
        np.testing.assert_array_equal(applied[i, :d], 0.0)


def sdof_reference(m, c, k, force, steps):
    """(u [m], v [m/s], a_rel [m/s^2]) at the end of each control step of an SDOF oscillator from
    rest, ground still, the force [N] held over each step: scipy's zero-order-hold discretisation."""
    a_c = np.array([[0.0, 1.0], [-k / m, -c / m]])
    b_c = np.array([[0.0], [1.0 / m]])
    a_d, b_d, *_ = scipy.signal.cont2discrete((a_c, b_c, np.eye(2), np.zeros((2, 1))), DT, method="zoh")
    _, _, x = scipy.signal.dlsim((a_d, b_d, np.eye(2), np.zeros((2, 1)), DT), np.append(force, 0.0)[:, None])
    x = x[1: steps + 1]  # the state after step t
    acc = (-k * x[:, 0] - c * x[:, 1] + force) / m  # the left limit: this step's force
    return x[:, 0], x[:, 1], acc


@pytest.mark.parametrize("action, delay", [(0.3, 0), (-0.8, 4), (1.6, 7)])
def test_a_constant_continuous_force_matches_scipy(action, delay):
    m, k = 5e3, 2e6  # kg, N/m: 20 rad/s
    c = 2 * 0.05 * np.sqrt(k * m)  # N s/m: 5 % damping
    structure = sdof(m, k, c)
    config = dataclasses.replace(CONTINUOUS, force_max=4e3, episode_steps=200)
    env = make_env(structure, config)
    still = GroundMotion(dt=DT, acceleration=np.zeros(201))
    params = make_params(structure, still, config, delay * DT, response_max=[1e-3, 2e-2, 0.4])
    steps = config.episode_steps
    info = rollout(env, params, jnp.full((steps, 1), action, jnp.float32))[4]
    force = np.where(np.arange(steps) >= delay, np.clip(action, -1, 1) * 4e3, 0.0)
    want = sdof_reference(m, c, k, force, steps)
    for key, ref in zip(("displacement", "velocity", "relative_acceleration"), want):
        got = np.asarray(info[key])[:, 0]
        np.testing.assert_allclose(got, ref, rtol=0, atol=2e-5 * np.abs(ref).max(), err_msg=key)
    assert np.abs(want[0]).max() > 1e-3  # the force moved the structure (~ 2 mm static)


def test_continuous_structural_control_in_gymnax_and_gymnasium():
    pytest.importorskip("gymnax")
    import jaxrl_delay as jd

    env, params = jd.make("StructuralControl-v0", episode_steps=30, d_max_steps=5, delay_s=0.02, action="continuous")
    space = env.action_space(params)
    assert (type(space).__name__, space.low, space.high, space.shape, space.dtype) == \
        ("Box", -1.0, 1.0, (1,), jnp.float32)
    assert env.num_actions == 1
    _, state = env.reset(jax.random.PRNGKey(0), params)
    obs, state, reward, *_, info = env.step(jax.random.PRNGKey(1), state, jnp.array([0.5], jnp.float32), params)
    assert float(info["force_commanded"]) == 5e3 and np.isfinite(float(reward))
    discrete, _ = jd.make("StructuralControl-v0", episode_steps=30, d_max_steps=5)
    assert discrete.action_space(None).n == 11 and discrete.num_actions == 11

    gym = pytest.importorskip("gymnasium")
    from jaxrl_delay.envs.gym_adapter import make_gym_env

    genv = make_gym_env(env.env, params)
    assert genv.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    genv.reset(seed=0)
    applied = [genv.step(np.array([a], np.float32))[4] for a in (0.5, -1.5, 0.25, 0.0)]
    np.testing.assert_allclose([i["force_commanded"] for i in applied], [5e3, -10e3, 2.5e3, 0.0])
    np.testing.assert_allclose([i["force_applied"] for i in applied], [0.0, 0.0, 5e3, -10e3])


# --------------------------------------------------------------------------------------
# gymnax Box envs under a delay
# --------------------------------------------------------------------------------------

BOX_ENVS = [("Pendulum-v1", 2.0), ("MountainCarContinuous-v0", 1.0)]  # id, the box's high
D_MAX, STEPS = 3, 40


def delayed_task(env_id, delay, augment=False):
    gymnax = pytest.importorskip("gymnax")
    from jaxrl_delay.envs.gymnax_delay import DelayedAction
    from jaxrl_delay.envs.gymnax_envs import GymnaxTask

    env, env_params = gymnax.make(env_id)
    wrapper = DelayedAction(env, D_MAX, noop_action=jnp.zeros((1,)), augment=augment)
    return env, env_params, GymnaxTask(wrapper, wrapper.params(delay, env_params))


@pytest.mark.parametrize("env_id, high", BOX_ENVS)
def test_a_delayed_box_task_applies_the_action_chosen_delay_steps_ago(env_id, high):
    """Both delays in one vmapped program, against the unwrapped env stepped by hand with the same
    keys and the physical action clip(a, -1, 1) * high of step t - delay (zero before)."""
    env, env_params, task = delayed_task(env_id, 0)
    delays = [0, 3]
    actions = jax.random.uniform(jax.random.PRNGKey(1), (STEPS, 1), minval=-1.5, maxval=1.5)  # some clipped
    keys = jax.random.split(jax.random.PRNGKey(2), STEPS + 1)

    def play(params):
        obs, state = task.reset(keys[0], params)

        def body(state, x):
            obs, state, reward, terminated, truncated, info = task.step(x[1], state, x[0], params)
            return state, (obs, reward, terminated, info["applied_action"])

        return obs, jax.lax.scan(body, state, (actions, keys[1:]))[1]

    batched = stack_params([task.params.replace(delay=jnp.int32(d)) for d in delays])
    obs0, (obs, reward, terminated, applied) = jax.jit(jax.vmap(play))(batched)

    physical = np.clip(np.asarray(actions), -1, 1).astype(np.float32) * np.float32(high)
    step, reset = jax.jit(env.step_env), jax.jit(env.reset_env)
    for i, d in enumerate(delays):
        want_obs, state = reset(keys[0], env_params)
        np.testing.assert_array_equal(np.asarray(obs0[i]), np.asarray(want_obs))
        for t in range(STEPS):
            u = physical[t - d] if t >= d else np.zeros(1, np.float32)
            want_obs, state, want_reward, want_done, _ = step(keys[t + 1], state, jnp.asarray(u), env_params)
            np.testing.assert_array_equal(np.asarray(applied[i, t]), u)
            np.testing.assert_allclose(np.asarray(obs[i, t]), np.asarray(want_obs), rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(float(reward[i, t]), float(want_reward), rtol=1e-6, atol=1e-6)
            assert bool(terminated[i, t]) == bool(want_done)
    assert np.abs(physical).max() == high  # clipping happened: |a| > 1 reached the bound, not beyond
    assert not np.allclose(np.asarray(obs[0]), np.asarray(obs[1]))  # the delay changed something


@pytest.mark.parametrize("env_id, high", BOX_ENVS)
def test_a_box_task_follows_the_contract(env_id, high):
    _, _, task = delayed_task(env_id, 3)
    contract.check_environment(task)
    assert task.action_dim == 1 and contract.action_dim_of(task) == 1 and contract.is_continuous(task)
    assert not hasattr(task, "n_actions")  # a Box has no discrete actions
    with pytest.raises(AttributeError, match="Box action space"):
        task.n_actions  # noqa: B018


def test_a_discrete_task_is_still_discrete():
    gymnax = pytest.importorskip("gymnax")
    from jaxrl_delay.envs.gymnax_envs import GymnaxTask

    env, params = gymnax.make("CartPole-v1")
    task = GymnaxTask(env, params)
    contract.check_environment(task)
    assert task.n_actions == 2 and task.action_dim == 0 and not contract.is_continuous(task)


def test_augmented_box_observation_holds_the_actions_in_flight_over_high():
    """Pendulum's torque box is [-2, 2] N m: the block is the pending torques / 2, soonest first."""
    env, env_params, task = delayed_task("Pendulum-v1", 3, augment=True)
    wrapper = task.env
    space = wrapper.observation_space(task.params)
    assert space.shape == (3 + D_MAX,) and task.observation_size == 3 + D_MAX
    np.testing.assert_array_equal(np.asarray(space.low), [-1, -1, -8, -1, -1, -1])
    np.testing.assert_array_equal(np.asarray(space.high), [1, 1, 8, 1, 1, 1])
    obs, state = wrapper.reset(jax.random.PRNGKey(0), task.params)
    np.testing.assert_array_equal(np.asarray(obs[3:]), 0.0)  # the noop (zero torque) is in flight
    for u, k in zip([2.0, -1.0, 0.5], jax.random.split(jax.random.PRNGKey(1), 3)):
        obs, state, *_ = wrapper.step(k, state, jnp.array([u]), task.params)
    np.testing.assert_array_equal(np.asarray(obs[3:]), [1.0, -0.5, 0.25])
    assert bool(space.contains(obs))
    # Through the task, the chosen action in [-1, 1] comes back on its own scale (a symmetric box).
    obs, state = task.reset(jax.random.PRNGKey(0), task.params)
    obs, *_ = task.step(jax.random.PRNGKey(1), state, jnp.array([0.75]), task.params)
    np.testing.assert_array_equal(np.asarray(obs[3:]), [0.0, 0.0, 0.75])
    # Beyond the delay the block is zero: delay 1 of d_max 3.
    shorter = task.params.replace(delay=jnp.int32(1))
    obs, state = task.reset(jax.random.PRNGKey(0), shorter)
    for a in (0.5, -0.25):
        obs, state, *_ = task.step(jax.random.PRNGKey(2), state, jnp.array([a]), shorter)
    np.testing.assert_array_equal(np.asarray(obs[3:]), [-0.25, 0.0, 0.0])


class _FakeEnv:
    """Just enough of a gymnax env for GymnaxTask's and DelayedAction's checks of the action space."""

    def __init__(self, space):
        self.space = space

    name = "FakeEnv-v0"
    default_params = None

    def action_space(self, params=None):
        return self.space


def test_unusable_action_spaces_are_refused():
    gymnax = pytest.importorskip("gymnax")
    from gymnax.environments import spaces

    from jaxrl_delay.envs.gymnax_delay import DelayedAction
    from jaxrl_delay.envs.gymnax_envs import GymnaxTask

    tuple_space = spaces.Tuple([spaces.Discrete(2), spaces.Discrete(3)])
    with pytest.raises(ValueError, match=r"Discrete or Box action space, FakeEnv-v0 has .*Tuple"):
        GymnaxTask(_FakeEnv(tuple_space), None)
    with pytest.raises(ValueError, match=r"finite bounds.*FakeEnv-v0 has Box"):
        GymnaxTask(_FakeEnv(spaces.Box(-jnp.inf, jnp.inf, (2,))), None)
    with pytest.raises(ValueError, match=r"augment: .*FakeEnv-v0 has .*Tuple"):
        DelayedAction(_FakeEnv(tuple_space), 2, noop_action=(0, 0), augment=True)
    with pytest.raises(ValueError, match=r"augment: .*high.*finite and non-zero; FakeEnv-v0"):
        DelayedAction(_FakeEnv(spaces.Box(-1.0, 0.0, (1,))), 2, noop_action=jnp.zeros(1), augment=True)
    env, _ = gymnax.make("Pendulum-v1")
    with pytest.raises(ValueError, match=r"noop_action: Pendulum-v1's Box .* shape \(1,\), got shape \(\)"):
        DelayedAction(env, 2, noop_action=jnp.float32(0))


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is:UserWarning")
def test_the_continuous_gymnasium_adapter_passes_the_env_checker():
    pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    from jaxrl_delay.envs.gym_adapter import make_gym_env

    structure = preset("paper_matched")
    config = dataclasses.replace(CONTINUOUS, episode_steps=30)
    check_env(make_gym_env(make_env(structure, config), make_params(structure, quiet_motion(), config, 2 * DT)),
              skip_render_check=True)
