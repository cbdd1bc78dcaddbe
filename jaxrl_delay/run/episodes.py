"""The ground motions a structural-plant experiment (:mod:`jaxrl_delay.run.structural_experiment`)
trains and validates on, one earthquake episode per slot.

Training plays ``cfg.ground_motion``: a record, or a fresh synthetic Clough-Penzien draw every
episode (:func:`synthetic_episode_params`). An abstention margin is chosen on synthetic validation
draws (:func:`validation_windows`), never on a scored record.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..learn.trainer import TrainSpec
from ..physics.ground_motion import GroundMotion, SyntheticMotionSpec, load_motion, scale_to_pga, synthetic_motion
from ..physics.synthetic import WindowSampler
from .config import ConfigError


def read_record(key: str, source, **kw) -> GroundMotion:
    """``load_motion(source)``, with any failure to find or read it as one :class:`ConfigError`
    that names the config key and the path."""
    try:
        return load_motion(str(source), **kw)
    except (OSError, ValueError, TypeError) as err:  # RecordFormatError is a ValueError
        raise ConfigError(f"{key}: cannot read the ground-motion record {str(source)!r}: {err}") from None


def build_motion(conf) -> GroundMotion:
    """The training motion (for source=synthetic, the reference draw that fixes the normalisers)."""
    if conf.source == "synthetic":
        motion = synthetic_motion(seed=conf.seed)
    else:
        kw = {}
        if conf.source != "default" and not str(conf.source).lower().endswith(".at2"):
            kw = {"dt": conf.dt, "units": conf.units}
        motion = read_record("ground_motion.source", conf.source, **kw)
    if conf.scale_to_pga is not None:
        motion = scale_to_pga(motion, conf.scale_to_pga)
    return motion


def window_sampler(env_config) -> WindowSampler:
    """Clough-Penzien draws shaped as the env's ground windows (the synthetic training distribution)."""
    return WindowSampler(SyntheticMotionSpec(), env_config.control_dt, env_config.episode_steps)


def scaled_to_pga(windows, pga):
    """One draw's windows scaled to peak ground acceleration ``pga`` [m/s^2] (unchanged if None)."""
    if pga is None:
        return windows
    return windows * (pga / jnp.maximum(jnp.max(jnp.abs(windows)), 1e-12))


def synthetic_episode_params(conf, env_config):
    """For ``ground_motion.source=synthetic``: ``episode_params(key, params)`` that gives every
    episode a fresh Clough-Penzien draw (scaled to ``ground_motion.scale_to_pga`` if set), inside
    the training program (see :class:`jaxrl_delay.learn.trainer.TrainSpec`); otherwise None."""
    if conf.source != "synthetic":
        return None
    sampler = window_sampler(env_config)

    def episode_params(key, params):
        windows = scaled_to_pga(sampler(key), conf.scale_to_pga)
        return params.replace(ground_windows=windows.astype(params.ground_windows.dtype))

    return episode_params


# The validation motions' key: one fixed set for every run and seed, on a key no training draw uses
# (training draws fold the run's seed and the episode index into PRNGKey(seed)).
VALIDATION_KEY = 0x5A1E


def validation_windows(conf, env_config, n: int, intensities=(1.0,)) -> jnp.ndarray:
    """``(len(intensities) n, episode_steps, substeps + 1)`` ground windows [m/s^2]: ``n``
    Clough-Penzien draws from the synthetic training distribution (scaled to
    ``ground_motion.scale_to_pga`` if set), then each of them times every one of ``intensities``
    (intensity-major: all draws at the first, then at the second, ...), on which an abstaining
    policy's margin is chosen. They are never a record the policy is scored on."""
    sampler = window_sampler(env_config)
    keys = jax.random.split(jax.random.PRNGKey(VALIDATION_KEY), n)
    draws = jax.vmap(lambda k: scaled_to_pga(sampler(k), conf.scale_to_pga))(keys)
    return jnp.concatenate([float(i) * draws for i in intensities])  # x 1.0 is exact: the draws themselves


def validation_sampler(env_config) -> WindowSampler:
    """The validation draws' sampler, or a ConfigError naming ``abstain.margins`` where the env's
    control step cannot hold the draws' samples whole."""
    try:
        return window_sampler(env_config)
    except ValueError as err:
        raise ConfigError(f"abstain.margins: no synthetic validation motions for this env: {err}") from None


def check_validation_sampling(env_config, params) -> None:
    """Validation draws must share the training motion's samples per control step (the env's
    ground-motion operator is built for that count)."""
    sampler = validation_sampler(env_config)
    have = params.ground_windows.shape[-1] - 1
    if sampler.substeps != have:
        raise ConfigError(
            f"abstain.margins: the validation motions are sampled every {SyntheticMotionSpec().dt} s "
            f"({sampler.substeps} samples per control step) but the training motion has {have}; resample the "
            f"record to {SyntheticMotionSpec().dt} s or set abstain=none")


def episode_train_spec(cfg, env, agent, env_config, n_slots: int) -> TrainSpec:
    """The train spec of one episode per slot, on ``cfg.ground_motion`` (a fresh draw every episode
    when its source is synthetic); a spec the trainer refuses is a :class:`ConfigError`."""
    try:
        return TrainSpec(env=env, agent=agent, n_episodes=n_slots,
                         episode_params=synthetic_episode_params(cfg.ground_motion, env_config))
    except ValueError as err:
        raise ConfigError(str(err)) from None

