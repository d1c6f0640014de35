"""What the two model-based baselines share: the believed model, the gains, the desired acceleration."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio

from ..errors import AmfcPinError
from ..kernels import tracking_acceleration_call
from ..reference import ReferenceTrajectory
from .base import measured_state


@dataclass(frozen=True)
class TrackingGains:
    """PD gains on the tracking error; None means the reference model's own ω² and 2ζω.

    Attributes:
        k_p: Position gain K_p [1/s²] per joint.
        k_v: Velocity gain K_v [1/s] per joint.
    """

    k_p: tuple[float, ...] | None = None
    k_v: tuple[float, ...] | None = None


class ModelBasedTracker:
    """Base of computed torque and Newton-Euler: a believed model tracking the reference trajectory.

    Args:
        trajectory: Reference model and command; (x, ẋ, ẍ) is the desired motion.
        model: The model the controller believes in: by default the unloaded PUMA (a real
            controller is not told the payload); the true model is an option.
        gains: K_p, K_v; default ω², 2ζω of the reference model.
        record: Keep per-step logs of the reference state and command.
    """

    name = "model-based"

    def __init__(
        self,
        trajectory: ReferenceTrajectory,
        model: pinocchio.Model,
        gains: TrackingGains | None = None,
        record: bool = True,
    ) -> None:
        ref = trajectory.model
        n = ref.n
        if model.nv != n:
            raise AmfcPinError(f"the believed model has {model.nv} joints; the reference model has {n}")
        gains = gains or TrackingGains()
        self.k_p = np.asarray(ref.omega**2 if gains.k_p is None else gains.k_p, dtype=float) * np.ones(n)
        self.k_v = np.asarray(2 * ref.zeta * ref.omega if gains.k_v is None else gains.k_v, dtype=float) * np.ones(n)
        if np.any(self.k_p <= 0) or np.any(self.k_v <= 0) or not np.all(np.isfinite(self.k_p + self.k_v)):
            raise AmfcPinError("K_p and K_v must be finite and > 0")
        self.trajectory = trajectory
        self.model = model
        self.data = model.createData()
        self.record = record
        self.kernel_constants = np.vstack([ref.omega**2, 2 * ref.zeta * ref.omega, self.k_p, self.k_v])
        """The (4, n) constants of :func:`amfc_pin.kernels.tracking_acceleration`: ω², 2ζω, K_p, K_v."""
        self._a = np.zeros(n)
        self._log: dict[str, list[np.ndarray]] = {}

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Reference model to the plant's initial state."""
        self.trajectory.reset(q0, qd0)
        self._log = {"x": [], "r": []}

    def desired_acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """ẍ + K_v ė + K_p e at the current sample [rad/s²]."""
        return self._desired_acceleration(*measured_state(q, qd, self.trajectory.model.n))

    def _desired_acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        traj = self.trajectory
        tracking_acceleration_call(q, qd, traj.x, traj.r, self.kernel_constants, self._a)
        return self._a

    def torque(self, q: np.ndarray, qd: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The model-based torque for desired acceleration ``a`` [N·m]; each baseline defines it."""
        raise NotImplementedError

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Torque for the current sample [N·m], then the reference model one period on."""
        q, qd = measured_state(q, qd, self.trajectory.model.n)
        u = self.torque(q, qd, self._desired_acceleration(q, qd))
        if self.record:
            self._log["x"].append(self.trajectory.x.copy())
            self._log["r"].append(self.trajectory.r.copy())
        self.trajectory.advance()
        return u

    def logs(self) -> dict[str, np.ndarray]:
        """Per-step reference state x [rad, rad/s] and command r [rad]."""
        return {k: np.array(v) for k, v in self._log.items() if v}
