"""Fresh synthetic ground motions inside the training program, one per episode.

The generalisation protocol trains on a new Clough-Penzien draw every episode, so the policy
cannot memorise one record. The draw happens on the device from the run's key, shaped as the
environment's ``ground_windows`` (record samples per control step).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from .ground_motion import SyntheticMotionSpec, synthetic_acceleration


@dataclasses.dataclass(frozen=True)
class WindowSampler:
    """``sampler(key) -> (episode_steps, substeps + 1)`` ground windows [m/s^2]."""

    spec: SyntheticMotionSpec
    control_dt: float
    episode_steps: int

    def __post_init__(self):
        ratio = self.control_dt / self.spec.dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(
                f"ground_motion: the synthetic sample interval {self.spec.dt} s must divide env.control_dt "
                f"{self.control_dt} s"
            )

    @property
    def substeps(self) -> int:
        return int(round(self.control_dt / self.spec.dt))

    def __call__(self, key):
        s, t = self.substeps, self.episode_steps
        need = t * s + 1
        a = synthetic_acceleration(key, self.spec)[:need]
        a = jnp.pad(a, (0, need - a.shape[0]))
        idx = jnp.arange(t)[:, None] * s + jnp.arange(s + 1)[None, :]
        return a[idx]
