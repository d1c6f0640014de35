"""Passivity-based control: u = M̂ q̈_r + Ĉ q̇_r + ĝ - K_D s on the believed model (Slotine-Li without adaptation).

The timed step is two ``pinocchio.rnea`` calls; the counted and compiled steps are the one-pass form,
equal to rounding (tested). docs/architecture.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio

from ..dynamics.adaptive import A_WIDTH, passivity_torque
from ..dynamics.chain import extract, pack
from ..jit import njit
from ..validate import instance
from . import kernels, registry
from .kernels import damped, sliding_reference
from .reference import ReferenceModel, ReferenceTrajectory
from .regressor import without_gravity
from .sliding import (
    C_K_D,
    DEFAULT_K_D,
    DEFAULT_LAMBDA,
    K_D_FLAG,
    LAMBDA_FLAG,
    SIGNALS,
    Gain,
    LawTracker,
    check_gain,
    per_joint,
    sliding_constants,
    step_constants,
    step_signals,
    step_work_size,
)


@dataclass(frozen=True)
class PassivityGains:
    """Gains of the passivity-based controller (Slotine-Li's, without adaptation).

    Attributes:
        lambda_: Λ [1/s], every joint or per joint.
        k_d: K_D [N·m·s/rad], every joint or per joint.
    """

    lambda_: Gain = field(default=DEFAULT_LAMBDA, metadata=LAMBDA_FLAG)
    k_d: Gain = field(default=DEFAULT_K_D, metadata=K_D_FLAG)

    def __post_init__(self) -> None:
        check_gain(self.lambda_, "Λ [1/s]")
        check_gain(self.k_d, "K_D [N·m·s/rad]")

    def report_fields(self) -> dict[str, object]:
        """No tracking.csv columns of its own."""
        return {}


class PassivityLaw:
    """Passivity step: u = RNEA(q, v₊, q̈_r) - RNEA₀(q, v₋, 0) - K_D s.

    Args:
        model: The believed model.
        reference: The reference model (ω, ζ, Ts).
        gains: Λ, K_D.
    """

    def __init__(self, model: pinocchio.Model, reference: ReferenceModel, gains: PassivityGains) -> None:
        n = model.nv
        self.model, self.data = model, model.createData()
        self.model0 = without_gravity(model)
        self.data0 = self.model0.createData()
        self.gains = gains
        self.constants = sliding_constants(reference, gains.lambda_)
        self.k_d = per_joint(gains.k_d, n, "K_D [N·m·s/rad]")
        self.signals = np.zeros((4, n))
        """Rows q̈_r [rad/s²], s [rad/s], v₊, v₋ [rad/s] of the last step."""
        self._zero = np.zeros(n)
        self.u = np.zeros(n)
        self._signals = kernels.sliding_reference_halves_call
        self._damped = kernels.damped_difference_call

    def reset(self) -> None:
        """Nothing to reset (no state)."""

    def torque(self, q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """U [N·m] (the returned array is reused)."""
        sig = self.signals
        self._signals(q, qd, x, r, self.constants, sig)
        tau_a = pinocchio.rnea(self.model, self.data, q, sig[2], sig[0])
        tau_b = pinocchio.rnea(self.model0, self.data0, q, sig[3], self._zero)
        self._damped(tau_a, tau_b, sig[1], self.k_d, self.u)
        return self.u

    def state_logs(self) -> dict[str, np.ndarray]:
        """No state."""
        return {}

    def signal_logs(self) -> dict[str, np.ndarray]:
        """S [rad/s] of the step."""
        return {"s": self.signals[1]}


class PassivityController(LawTracker):
    """Passivity-based control (``passivity``) of the believed model's arm.

    Args:
        trajectory: Reference model and command.
        model: The believed model.
        gains: Λ, K_D; default :class:`PassivityGains`.
        record: Keep per-step logs (``x``, ``r``, ``s``).
    """

    name = "passivity"

    def __init__(
        self, trajectory: ReferenceTrajectory, model: pinocchio.Model, gains: PassivityGains | None = None,
        record: bool = True,
    ) -> None:  # fmt: skip
        instance(trajectory, "trajectory", ReferenceTrajectory, "a ReferenceTrajectory")
        instance(model, "model", pinocchio.Model, "a pinocchio.Model (the believed model)")
        instance(gains, "gains", PassivityGains, "a PassivityGains", optional=True)
        instance(record, "record", bool, "True or False")
        self.gains = gains or PassivityGains()
        super().__init__(trajectory, PassivityLaw(model, trajectory.model, self.gains), record)


def _build(setup: registry.Setup, gains: PassivityGains) -> PassivityController:
    return PassivityController(setup.trajectory, setup.believed, gains, record=setup.record)


def _count(ctrl: PassivityController, inputs: registry.StepInputs, dyn: registry.CountedDynamics) -> np.ndarray:
    """Sliding signals + the one-pass M q̈_r + C q̇_r + g + damping, counted."""
    w, law, n = dyn.wrap, ctrl.law, inputs.q.shape[0]
    q, qd = w(inputs.q), w(inputs.qd)
    ref = np.empty((3, n), dtype=object)
    sliding_reference.py_func(q, qd, w(inputs.x), w(inputs.r), w(law.constants), ref)
    tau = dyn.empty(n)
    tau[:] = dyn.passivity_torque(q, qd, ref[0], ref[1])
    u = dyn.empty(n)
    damped.py_func(tau, ref[2], w(law.k_d), u)
    return u


def _timed(ctrl: PassivityController, inputs: registry.StepInputs, model: pinocchio.Model) -> registry.TimedStep:
    q, qd, x, r = inputs.q, inputs.qd, inputs.x, inputs.r
    law = PassivityLaw(model, ctrl.trajectory.model, ctrl.gains)

    def passivity_step() -> np.ndarray:
        return law.torque(q, qd, x, r)

    return registry.TimedStep(passivity_step)


@njit
def passivity_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, constants: np.ndarray,
                   state: np.ndarray, chain: np.ndarray, work: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """The compiled step (:class:`~amfc_pin.control.registry.CompiledStep`'s signature): u = M̂ q̈_r + Ĉ q̇_r + ĝ - K_D s.

    Args:
        q: Measured positions [rad], (n,).
        qd: Measured velocities [rad/s], (n,).
        x: Reference-model state [rad, rad/s], (2n,).
        r: Command [rad], (n,).
        constants: (n, C_OWN) of :func:`~amfc_pin.control.sliding.step_constants`.
        state: Unused (no state).
        chain: The packed believed chain.
        work: :func:`~amfc_pin.control.sliding.step_work_size` values of scratch.
        u: Output torque [N·m], (n,).
    """
    n = q.shape[0]
    w = work[: n * A_WIDTH].reshape((n, A_WIDTH))
    v = work[n * A_WIDTH : n * (A_WIDTH + SIGNALS)].reshape((SIGNALS, n))
    step_signals(q, qd, x, r, constants, v)
    passivity_torque(chain, w, q, qd, v[0], v[1], v[3])
    for i in range(n):
        u[i] = v[3, i] - constants[i, C_K_D] * v[2, i]


def compiled_step(ctrl: PassivityController) -> registry.CompiledStep:
    """Its :class:`~amfc_pin.control.registry.CompiledStep`: :func:`passivity_step` on the believed chain."""
    law = ctrl.law
    return registry.CompiledStep(
        kernel=passivity_step,
        constants=step_constants(law.constants, law.k_d),
        state=np.zeros((0, 0)),
        chain=pack(extract(law.model)),
        work_size=step_work_size(law.model.nv),
    )


ENTRY = registry.register(
    registry.ControllerType(
        name="passivity",
        summary="passivity-based: u = M̂ q̈_r + Ĉ q̇_r + ĝ - K_D s on the believed model (Slotine-Li with Γ = 0)",
        knows="the believed (unloaded) model: structure and every inertial parameter; no joint acceleration",
        needs=("yes", "all, fixed", "yes (ĝ)", "reference ẍ (in q̈_r)"),
        design_type=PassivityGains,
        build=_build,
        count=_count,
        timed=_timed,
        compiled=compiled_step,
    )
)
