"""Plant conditions a sweep varies and no controller is told: the sensor (noise, quantization, delay), model error.

Both closed loops measure through :func:`measure` on the same noise arrays. The sensor model and the
believed-model error (this project's choices): docs/architecture.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio

from ..errors import AmfcPinError
from ..jit import njit

NOISE_STREAM = 1  # SeedSequence spawn key of the sensor noise
MODEL_STREAM = 2  # SeedSequence spawn key of the believed-model error
MAX_MODEL_ERROR = 0.9  # [-] ε above this could make a mass or an inertia nearly zero


def stream(seed: int, key: int) -> np.random.Generator:
    """The generator of stream ``key`` of a run's ``seed`` (independent streams of one seed)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,)))


@dataclass(frozen=True, eq=False)
class Sensor:
    """What the controller is given instead of the true (q, q̇).

    Attributes:
        noise: (2, N+1, n): noise added to the position [rad] and the velocity [rad/s] at each sample.
        quantum: Encoder step 2π/counts [rad]; 0 for none.
        delay: Samples between a measurement and its use [-], ≥ 0.
    """

    noise: np.ndarray
    quantum: float = 0.0
    delay: int = 0


def sensor(n: int, steps: int, sigma_q: float = 0.0, sigma_qd: float = 0.0, counts: int = 0, delay: int = 0,
           seed: int = 0) -> Sensor | None:  # fmt: skip
    """The sensor of one run of ``steps`` sampling periods on ``n`` joints; None for a perfect one.

    Args:
        n: Joints.
        steps: N, sampling periods of the run (N+1 samples).
        sigma_q: Position noise σ_q [rad], ≥ 0.
        sigma_qd: Velocity noise σ_q̇ [rad/s], ≥ 0.
        counts: Encoder counts per revolution; 0 for no quantization.
        delay: Measurement delay [samples], ≥ 0.
        seed: The run's seed.
    """
    if sigma_q == 0.0 and sigma_qd == 0.0 and counts == 0 and delay == 0:
        return None
    noise = np.zeros((2, steps + 1, n))
    if sigma_q > 0.0 or sigma_qd > 0.0:
        rng = stream(seed, NOISE_STREAM)
        for row, sigma in ((0, sigma_q), (1, sigma_qd)):  # drawn in place: the same draws as a new array's
            rng.standard_normal(out=noise[row])
            noise[row] *= sigma
    return Sensor(noise, 2.0 * math.pi / counts if counts else 0.0, int(delay))


@njit
def measure(q: np.ndarray, qd: np.ndarray, noise_q: np.ndarray, noise_qd: np.ndarray, quantum: float,
            y_q: np.ndarray, y_qd: np.ndarray) -> None:  # fmt: skip
    """Y_q = quantize(q + n_q) [rad], y_q̇ = q̇ + n_q̇ [rad/s]; no quantization when ``quantum`` is 0."""
    for i in range(q.shape[0]):
        p = q[i] + noise_q[i]
        if quantum > 0.0:
            p = quantum * math.floor(p / quantum + 0.5)
        y_q[i] = p
        y_qd[i] = qd[i] + noise_qd[i]


def perturbed_model(model: pinocchio.Model, relative: float, seed: int) -> pinocchio.Model:
    """A copy of ``model`` whose links' inertial parameters are off by up to ``relative`` (see the module).

    Args:
        model: The believed model to perturb (not changed).
        relative: ε [-], 0 ≤ ε ≤ :data:`MAX_MODEL_ERROR`; 0 returns ``model`` itself.
        seed: The run's seed.

    Raises:
        AmfcPinError: for ε out of range.
    """
    if not 0.0 <= relative <= MAX_MODEL_ERROR:
        raise AmfcPinError(f"model error must be between 0 and {MAX_MODEL_ERROR:g} (relative), got {relative:g}")
    if relative == 0.0:
        return model
    out = pinocchio.Model(model)
    rng = stream(seed, MODEL_STREAM)
    for k in range(1, out.njoints):
        inertia = out.inertias[k]
        u = rng.uniform(-1.0, 1.0, 5)
        mass = inertia.mass * (1.0 + relative * u[0])
        first_moment = inertia.mass * np.asarray(inertia.lever) * (1.0 + relative * u[1:4])
        rotational = np.asarray(inertia.inertia) * (1.0 + relative * u[4])
        out.inertias[k] = pinocchio.Inertia(mass, first_moment / mass, rotational)
    return out
