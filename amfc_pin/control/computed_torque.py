"""Computed torque: u = M(q)(ẍ + K_v ė + K_p e) + b(q, q̇), M from CRBA, b from nonLinearEffects."""

from __future__ import annotations

import numpy as np
import pinocchio

from . import kernels, registry
from .kernels import computed_torque_step, mass_times_plus
from .model_based import ModelBasedTracker, TrackingGains, build, counted_acceleration


class ComputedTorqueController(ModelBasedTracker):
    """Computed-torque baseline on the believed model (see :class:`ModelBasedTracker`)."""

    name = "computed-torque"
    step_kernel = staticmethod(computed_torque_step)

    def torque(self, q: np.ndarray, qd: np.ndarray, a: np.ndarray) -> np.ndarray:
        """M(q) a + b(q, q̇) [N·m] (Pinocchio 4's CRBA fills the whole symmetric M)."""
        m = pinocchio.crba(self.model, self.data, q)
        b = pinocchio.nonLinearEffects(self.model, self.data, q, qd)
        u = np.empty_like(a)
        kernels.mass_times_plus_call(m, a, b, u)
        return u


def _count(ctrl: ComputedTorqueController, inputs: registry.StepInputs, dyn: registry.CountedDynamics) -> np.ndarray:
    """Desired acceleration + CRBA + nonLinearEffects + M·a + b, all counted."""
    q, qd, a = counted_acceleration(ctrl, inputs, dyn)
    u = dyn.empty(q.shape[0])
    m = np.empty((q.shape[0], q.shape[0]), dtype=object)
    m[:, :] = dyn.crba(q)
    b = dyn.empty(q.shape[0])
    b[:] = dyn.nonlinear_effects(q, qd)
    mass_times_plus.py_func(m, a, b, u)
    return u


def _timed(ctrl: ComputedTorqueController, inputs: registry.StepInputs, model: pinocchio.Model) -> registry.TimedStep:
    q, qd, x, r = inputs.q, inputs.qd, inputs.x, inputs.r
    data, c = model.createData(), ctrl.kernel_constants
    a, u = np.zeros(q.shape[0]), np.zeros(q.shape[0])
    acceleration, mass_times_plus_call = kernels.tracking_acceleration_call, kernels.mass_times_plus_call

    def computed_torque_step() -> np.ndarray:
        acceleration(q, qd, x, r, c, a)
        m = pinocchio.crba(model, data, q)
        b = pinocchio.nonLinearEffects(model, data, q, qd)
        mass_times_plus_call(m, a, b, u)
        return u

    return registry.TimedStep(computed_torque_step)


ENTRY = registry.register(
    registry.ControllerType(
        name="computed-torque",
        summary="computed torque: u = M(q)(ẍ + K_v ė + K_p e) + b(q, q̇) on the believed model (CRBA, nonLinearEffects)",
        knows="the believed (unloaded) model: structure and every inertial parameter; the reference acceleration",
        needs=("yes", "all, fixed", "yes (in b)", "reference ẍ"),
        design_type=TrackingGains,
        build=build(ComputedTorqueController),
        count=_count,
        timed=_timed,
        compiled=ComputedTorqueController.compiled_step,
    )
)
