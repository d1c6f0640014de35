"""Newton-Euler: u = RNEA(q, q̇, ẍ + K_v ė + K_p e) on the believed model."""

from __future__ import annotations

import numpy as np
import pinocchio

from .tracking import ModelBasedTracker


class NewtonEulerController(ModelBasedTracker):
    """Newton-Euler (inverse dynamics by RNEA) baseline on the believed model."""

    name = "newton-euler"

    def torque(self, q: np.ndarray, qd: np.ndarray, a: np.ndarray) -> np.ndarray:
        """RNEA(q, q̇, a) [N·m]."""
        return pinocchio.rnea(self.model, self.data, q, qd, a)
