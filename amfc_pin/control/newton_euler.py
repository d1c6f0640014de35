"""Newton-Euler: u = RNEA(q, q̇, ẍ + K_v ė + K_p e) on the believed model."""

from __future__ import annotations

import numpy as np
import pinocchio

from . import kernels, registry
from .kernels import newton_euler_step
from .model_based import ModelBasedTracker, TrackingGains, build, counted_acceleration


class NewtonEulerController(ModelBasedTracker):
    """Newton-Euler (inverse dynamics by RNEA) baseline on the believed model."""

    name = "newton-euler"
    step_kernel = staticmethod(newton_euler_step)

    def torque(self, q: np.ndarray, qd: np.ndarray, a: np.ndarray) -> np.ndarray:
        """RNEA(q, q̇, a) [N·m]."""
        return pinocchio.rnea(self.model, self.data, q, qd, a)


def _count(ctrl: NewtonEulerController, inputs: registry.StepInputs, dyn: registry.CountedDynamics) -> np.ndarray:
    """Desired acceleration + RNEA, counted."""
    q, qd, a = counted_acceleration(ctrl, inputs, dyn)
    u = dyn.empty(q.shape[0])
    u[:] = dyn.rnea(q, qd, a)
    return u


def _timed(ctrl: NewtonEulerController, inputs: registry.StepInputs, model: pinocchio.Model) -> registry.TimedStep:
    q, qd, x, r = inputs.q, inputs.qd, inputs.x, inputs.r
    data, c = model.createData(), ctrl.kernel_constants
    a = np.zeros(q.shape[0])
    acceleration = kernels.tracking_acceleration_call

    def newton_euler_step() -> np.ndarray:
        acceleration(q, qd, x, r, c, a)
        return pinocchio.rnea(model, data, q, qd, a)

    return registry.TimedStep(newton_euler_step)


ENTRY = registry.register(
    registry.ControllerType(
        name="newton-euler",
        summary="Newton-Euler: u = RNEA(q, q̇, ẍ + K_v ė + K_p e) on the believed model",
        knows="the believed (unloaded) model: structure and every inertial parameter; the reference acceleration",
        needs=("yes", "all, fixed", "yes (in RNEA)", "reference ẍ"),
        design_type=TrackingGains,
        build=build(NewtonEulerController),
        count=_count,
        timed=_timed,
        compiled=NewtonEulerController.compiled_step,
    )
)
