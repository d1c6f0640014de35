"""The interface every controller implements: one module per controller behind it."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """A sampled-data joint-torque controller.

    The simulator calls :meth:`reset` once, then :meth:`step` once per sampling period with the
    measured state; the torque it returns is held until the next call (zero-order hold).
    """

    name: str
    """Controller name as written in reports (``amfc``, ``computed-torque``, ``newton-euler``)."""

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Start a new run from joint positions ``q0`` [rad] and velocities ``qd0`` [rad/s]."""
        ...

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Torque [N·m] for measured positions ``q`` [rad] and velocities ``qd`` [rad/s] at time ``t`` [s]."""
        ...

    def logs(self) -> dict[str, np.ndarray]:
        """What the controller recorded at each step since :meth:`reset`, one row per step."""
        ...
