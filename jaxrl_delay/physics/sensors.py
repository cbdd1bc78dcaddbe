"""What a controller measures: sensors on a :class:`~jaxrl_delay.physics.plant.Plant`.

Units are SI: displacement [m], velocity [m/s], acceleration [m/s^2], force [N]. A measurement is
``y = C_y x + D_y f + F_y ag + noise`` for the state x = [u, u'], the device forces f and the
ground acceleration ag (:func:`measurement_matrices`); the noise is white and Gaussian.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .plant import Plant, check_number

__all__ = ["Sensors", "measurement_matrices", "measurement_noise_rms", "n_sensors"]


def _indices(label: str, value) -> tuple[int, ...]:
    values = tuple(value)
    for item in values:
        if isinstance(item, bool) or not isinstance(item, (int, np.integer)) or item < 0:
            raise ValueError(f"{label}: need non-negative 0-based integer indices, got {values!r}")
    if len(set(values)) != len(values):
        raise ValueError(f"{label}: indices must not repeat, got {values!r}")
    return tuple(int(item) for item in values)


@dataclasses.dataclass(frozen=True)
class Sensors:
    """Which responses the controller measures, in this order.

    Attributes:
        acceleration_floors: 0-based floors (0 = first floor above the ground) with an absolute
            accelerometer [m/s^2].
        drift_stories: 0-based stories (story 0 joins the ground to floor 0) with a drift sensor
            u_i - u_{i-1} [m].
        ground: whether the ground acceleration [m/s^2] is measured (last).
        state: whether the full state x = [u, u'] is measured exactly (first): displacements [m]
            then velocities [m/s]; see :meth:`full_state`.
        acceleration_noise_rms: RMS of the white measurement noise on each accelerometer [m/s^2].
        drift_noise_rms: RMS of the noise on each drift sensor [m].
        ground_noise_rms: RMS of the noise on the ground accelerometer [m/s^2].

    The noise is Gaussian, independent between sensors and steps, drawn from its own generator
    (``noise_seed`` of :func:`jaxrl_delay.physics.response.run_closed_loop`). The state measurement is noise-free.
    """

    acceleration_floors: tuple[int, ...] = ()
    drift_stories: tuple[int, ...] = ()
    ground: bool = False
    state: bool = False
    acceleration_noise_rms: float = 0.0
    drift_noise_rms: float = 0.0
    ground_noise_rms: float = 0.0

    def __post_init__(self):
        object.__setattr__(
            self, "acceleration_floors", _indices("sensors.acceleration_floors", self.acceleration_floors)
        )
        object.__setattr__(self, "drift_stories", _indices("sensors.drift_stories", self.drift_stories))
        for field in ("ground", "state"):
            value = getattr(self, field)
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"sensors.{field}: must be True or False, got {value!r}")
            object.__setattr__(self, field, bool(value))
        for field in ("acceleration_noise_rms", "drift_noise_rms", "ground_noise_rms"):
            object.__setattr__(self, field, check_number(f"sensors.{field}", getattr(self, field), allow_zero=True))
        if not (self.state or self.acceleration_floors or self.drift_stories or self.ground):
            raise ValueError(f"sensors: measure at least one quantity, got {self!r}")

    @classmethod
    def full_state(cls) -> Sensors:
        """The full state x = [u, u'] measured exactly (the state-feedback case)."""
        return cls(state=True)

    @property
    def is_full_state(self) -> bool:
        """Only the exact state, nothing else."""
        return self.state and not (self.acceleration_floors or self.drift_stories or self.ground)


def _check_against(plant: Plant, sensors: Sensors) -> None:
    n = plant.n_floors
    for field in ("acceleration_floors", "drift_stories"):
        indices = getattr(sensors, field)
        outside = [i for i in indices if i >= n]
        if outside:
            raise ValueError(
                f"sensors.{field}: index {outside[0]} is outside the plant's {n} "
                f"(0-based 0..{n - 1}), got {indices!r}"
            )


def measurement_matrices(plant: Plant, sensors: Sensors) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C_y, D_y, F_y) with ``y = C_y x + D_y f + F_y ag`` for x = [u, u'] (2n,), device forces f
    [N] and ground acceleration ag [m/s^2]; shapes (n_y, 2n), (n_y, n_devices), (n_y,).

    Rows, in order: the state (if measured), the absolute accelerations of
    ``acceleration_floors``, the drifts of ``drift_stories``, the ground acceleration. The
    absolute acceleration u'' + r ag = M^-1 (-K u - C u' + D f) does not depend on ag.
    """
    _check_against(plant, sensors)
    n, n_dev = plant.n_floors, plant.n_devices
    a, b, _ = plant.state_space()
    drift = np.hstack([plant.interstory_drift_matrix(), np.zeros((n, n))])
    c_rows, d_rows, f_rows = [], [], []
    if sensors.state:
        c_rows.append(np.eye(2 * n))
        d_rows.append(np.zeros((2 * n, n_dev)))
        f_rows.append(np.zeros(2 * n))
    floors = list(sensors.acceleration_floors)
    c_rows.append(a[n:][floors])
    d_rows.append(b[n:][floors])
    f_rows.append(np.zeros(len(floors)))
    stories = list(sensors.drift_stories)
    c_rows.append(drift[stories])
    d_rows.append(np.zeros((len(stories), n_dev)))
    f_rows.append(np.zeros(len(stories)))
    if sensors.ground:
        c_rows.append(np.zeros((1, 2 * n)))
        d_rows.append(np.zeros((1, n_dev)))
        f_rows.append(np.ones(1))
    return np.vstack(c_rows), np.vstack(d_rows), np.concatenate(f_rows)


def measurement_noise_rms(plant: Plant, sensors: Sensors) -> np.ndarray:
    """The noise RMS of each measurement row (units of the row), in :func:`measurement_matrices` order."""
    _check_against(plant, sensors)
    parts = []
    if sensors.state:
        parts.append(np.zeros(2 * plant.n_floors))
    parts.append(np.full(len(sensors.acceleration_floors), sensors.acceleration_noise_rms))
    parts.append(np.full(len(sensors.drift_stories), sensors.drift_noise_rms))
    if sensors.ground:
        parts.append(np.full(1, sensors.ground_noise_rms))
    return np.concatenate(parts)


def n_sensors(plant: Plant, sensors: Sensors) -> int:
    """Number of sensors for J16: one per measurement row (the full state counts 2n)."""
    return int(measurement_matrices(plant, sensors)[0].shape[0])
