"""Computed torque: u = M(q)(ẍ + K_v ė + K_p e) + b(q, q̇), M from CRBA, b from nonLinearEffects."""

from __future__ import annotations

import numpy as np
import pinocchio

from ..kernels import mass_times_plus_call
from .tracking import ModelBasedTracker


class ComputedTorqueController(ModelBasedTracker):
    """Computed-torque baseline on the believed model (see :class:`ModelBasedTracker`)."""

    name = "computed-torque"

    def torque(self, q: np.ndarray, qd: np.ndarray, a: np.ndarray) -> np.ndarray:
        """M(q) a + b(q, q̇) [N·m] (Pinocchio 4's CRBA fills the whole symmetric M)."""
        m = pinocchio.crba(self.model, self.data, q)
        b = pinocchio.nonLinearEffects(self.model, self.data, q, qd)
        u = np.empty_like(a)
        mass_times_plus_call(m, a, b, u)
        return u
