"""Reference time-history simulation on the host (NumPy, float64).

``simulate`` integrates a structure through a ground motion at the record's own sample
interval with the exact discretisation of :mod:`jaxrl_delay.physics.structure`. It is the reference
the environment and the reward normalisers are checked against, and the tool for computing
uncontrolled responses.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .ground_motion import GroundMotion
from .structure import Structure, discretise


@dataclasses.dataclass(frozen=True)
class Response:
    """Response histories at the record's samples, one column per floor.

    time [s] (n,); displacement [m], velocity [m/s], relative_acceleration [m/s^2],
    absolute_acceleration [m/s^2]: (n, n_dof); force [N] (n,), the actuator force held from
    each sample to the next; ground_acceleration [m/s^2] (n,).
    """

    time: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    relative_acceleration: np.ndarray
    absolute_acceleration: np.ndarray
    force: np.ndarray
    ground_acceleration: np.ndarray

    def peaks(self) -> dict[str, np.ndarray]:
        """Peak absolute value of each response per floor (and the peak force)."""
        return {
            "displacement": np.abs(self.displacement).max(axis=0),
            "velocity": np.abs(self.velocity).max(axis=0),
            "relative_acceleration": np.abs(self.relative_acceleration).max(axis=0),
            "absolute_acceleration": np.abs(self.absolute_acceleration).max(axis=0),
            "force": np.abs(self.force).max(),
        }


def propagate(phi, gamma_f, gamma_g0, gamma_g1, ground, forces) -> np.ndarray:
    """States x[0..n-1] from rest for the discrete model x' = phi x + gf f + g0 ag + g1 ag'."""
    ground_next = np.append(ground[1:], 0.0)
    # The inhomogeneous term of each step is known up front; only the recursion is a loop.
    drive = (
        np.outer(forces, gamma_f) + np.outer(ground, gamma_g0) + np.outer(ground_next, gamma_g1)
    )
    return recurse(phi, drive[:-1])


def recurse(phi, drive) -> np.ndarray:
    """x[0] = 0, x[k+1] = phi x[k] + drive[k]; returns x[0..len(drive)]."""
    x = np.zeros((drive.shape[0] + 1, phi.shape[0]))
    phi_t = phi.T
    for k in range(drive.shape[0]):
        x[k + 1] = x[k] @ phi_t + drive[k]
    return x


def simulate(
    structure: Structure,
    motion: GroundMotion,
    forces: np.ndarray | None = None,
    interpolation: str = "linear",
) -> Response:
    """Simulate ``structure`` from rest under ``motion``.

    The ground acceleration is linear between record samples (``interpolation="linear"``) or
    held (``"hold"``); ``forces`` [N], one per record sample, is held over each sample
    interval (zero when omitted). Returns the responses at the record's samples.
    """
    n = motion.n_samples
    if forces is None:
        forces = np.zeros(n)
    forces = np.asarray(forces, dtype=np.float64)
    if forces.shape != (n,):
        raise ValueError(f"forces: need one value per record sample, shape ({n},), got {forces.shape}")
    if not np.all(np.isfinite(forces)):
        raise ValueError("forces: must be finite")
    model = discretise(structure, motion.dt, interpolation)
    ground = np.asarray(motion.acceleration, dtype=np.float64)
    x = propagate(model.phi, model.gamma_f, model.gamma_g0, model.gamma_g1, ground, forces)
    outputs = structure.output_matrices()

    def output(name):
        c_x, d_f, d_g = outputs[name]
        return x @ c_x.T + np.outer(forces, d_f) + np.outer(ground, d_g)

    return Response(
        time=motion.time,
        displacement=output("displacement"),
        velocity=output("velocity"),
        relative_acceleration=output("relative_acceleration"),
        absolute_acceleration=output("absolute_acceleration"),
        force=forces,
        ground_acceleration=ground,
    )
