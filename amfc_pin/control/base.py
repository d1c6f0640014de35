"""The interface every controller implements: one module per controller behind it."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import AmfcPinError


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


def measured_state(q: np.ndarray, qd: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``q``, ``qd`` as C-contiguous float64 arrays of shape (n,), as the compiled kernels need them.

    Arrays that already are pass through uncopied (about 0.1 µs each); others are converted.

    Raises:
        AmfcPinError: if either does not hold ``n`` values (a controller built for another arm).
    """
    q = np.ascontiguousarray(q, dtype=np.float64)
    qd = np.ascontiguousarray(qd, dtype=np.float64)
    if q.shape != (n,) or qd.shape != (n,):
        raise AmfcPinError(
            f"this controller is built for {n} joints; it was given q of shape {q.shape} and q̇ of shape {qd.shape}"
        )
    return q, qd
