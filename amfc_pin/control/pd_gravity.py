"""PD plus gravity compensation (Takegaki & Arimoto, ASME JDSMC 1981): u = K_p e + K_d ė + ĝ(q).

e = x - q and ė = ẋ - q̇ against the reference model's output; ĝ from the believed model
(``pinocchio.computeGeneralizedGravity`` in the step that runs; RNEA with structural-zero q̇ and q̈
in the counted one, :func:`amfc_pin.opcount.adaptive.gravity`).

Its K_p, K_d are torques per error, [N·m/rad] and [N·m·s/rad], not the model-based baselines'
accelerations per error (``--kp`` [1/s²], ``--kv`` [1/s]), hence flags of their own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio

from ..dynamics.chain import extract, pack, work_size
from ..validate import instance
from . import kernels, registry
from .kernels import pd_gravity, pd_gravity_step
from .reference import ReferenceModel, ReferenceTrajectory
from .sliding import (
    DAMPING,
    DEFAULT_K_D,
    DEFAULT_LAMBDA,
    INERTIA_SCALED,
    K_D_RANGE,
    Gain,
    LawTracker,
    check_gain,
    flag,
    per_joint,
)

# K_p = Λ K_D and K_d = K_D: the position and velocity feedback that -K_D s holds, so pd-gravity differs
# from passivity only by the model-based feed-forward M̂ q̈_r + Ĉ q̇_r.
DEFAULT_K_P = DEFAULT_LAMBDA * DEFAULT_K_D  # [N·m/rad] 4000
DEFAULT_K_V = DEFAULT_K_D  # [N·m·s/rad] 200
K_P_RANGE = (100.0, 1.0e5)  # [N·m/rad] tune's box: √(K_p/M) from ~4 to ~380 rad/s on the PUMA


@dataclass(frozen=True)
class PdGravityGains:
    """Gains of PD + gravity compensation.

    Attributes:
        k_p: K_p [N·m/rad], every joint or per joint.
        k_d: K_d [N·m·s/rad], every joint or per joint.
    """

    k_p: Gain = field(default=DEFAULT_K_P, metadata={
        **flag("--pd-kp", "PD+gravity K_p [N·m/rad]", "4000", K_P_RANGE), **INERTIA_SCALED})  # fmt: skip
    k_d: Gain = field(default=DEFAULT_K_V, metadata={
        **flag("--pd-kd", "PD+gravity K_d [N·m·s/rad]", "200", K_D_RANGE), **INERTIA_SCALED, **DAMPING})  # fmt: skip

    def __post_init__(self) -> None:
        check_gain(self.k_p, "K_p [N·m/rad]")
        check_gain(self.k_d, "K_d [N·m·s/rad]")

    def report_fields(self) -> dict[str, object]:
        """No tracking.csv columns of its own."""
        return {}


class PdGravityLaw:
    """PD + gravity step: ĝ = ``computeGeneralizedGravity`` of the believed model, then one kernel.

    Args:
        model: The believed model.
        reference: The reference model (only n is used).
        gains: K_p, K_d.
    """

    def __init__(self, model: pinocchio.Model, reference: ReferenceModel, gains: PdGravityGains) -> None:
        n = model.nv
        self.model, self.data = model, model.createData()
        self.gains = gains
        self.constants = np.ascontiguousarray(
            np.vstack([per_joint(gains.k_p, n, "K_p [N·m/rad]"), per_joint(gains.k_d, n, "K_d [N·m·s/rad]")])
        )
        """(2, n) constants of :func:`~amfc_pin.control.kernels.pd_gravity`: K_p, K_d."""
        self.u = np.zeros(n)
        self._law = kernels.pd_gravity_call

    def reset(self) -> None:
        """Nothing to reset (no state)."""

    def torque(self, q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """U [N·m] (the returned array is reused; ``r`` is not used)."""
        g = pinocchio.computeGeneralizedGravity(self.model, self.data, q)
        self._law(q, qd, x, self.constants, g, self.u)
        return self.u

    def state_logs(self) -> dict[str, np.ndarray]:
        """No state."""
        return {}

    def signal_logs(self) -> dict[str, np.ndarray]:
        """Nothing beyond x and r."""
        return {}


class PdGravityController(LawTracker):
    """PD + gravity compensation (``pd-gravity``) on the believed model.

    Args:
        trajectory: Reference model and command.
        model: The believed model (for ĝ).
        gains: K_p, K_d; default :class:`PdGravityGains`.
        record: Keep per-step logs (``x``, ``r``).
    """

    name = "pd-gravity"

    def __init__(
        self, trajectory: ReferenceTrajectory, model: pinocchio.Model, gains: PdGravityGains | None = None,
        record: bool = True,
    ) -> None:  # fmt: skip
        instance(trajectory, "trajectory", ReferenceTrajectory, "a ReferenceTrajectory")
        instance(model, "model", pinocchio.Model, "a pinocchio.Model (the believed model)")
        instance(gains, "gains", PdGravityGains, "a PdGravityGains", optional=True)
        instance(record, "record", bool, "True or False")
        self.gains = gains or PdGravityGains()
        super().__init__(trajectory, PdGravityLaw(model, trajectory.model, self.gains), record)


def _build(setup: registry.Setup, gains: PdGravityGains) -> PdGravityController:
    return PdGravityController(setup.trajectory, setup.believed, gains, record=setup.record)


def _compiled(ctrl: PdGravityController) -> registry.CompiledStep:
    """:func:`~amfc_pin.control.kernels.pd_gravity_step`: K_p, K_d and the believed model's packed chain."""
    n = ctrl.law.model.nv
    return registry.CompiledStep(pd_gravity_step, ctrl.law.constants, np.zeros((1, n)), pack(extract(ctrl.law.model)),
                                 work_size(n))  # fmt: skip


def _count(ctrl: PdGravityController, inputs: registry.StepInputs, dyn: registry.CountedDynamics) -> np.ndarray:
    """Counted ĝ(q) (RNEA with structural-zero q̇, q̈) + :func:`~amfc_pin.control.kernels.pd_gravity`."""
    w, n = dyn.wrap, inputs.q.shape[0]
    q = w(inputs.q)
    g = dyn.empty(n)
    g[:] = dyn.gravity(q)
    u = dyn.empty(n)
    pd_gravity.py_func(q, w(inputs.qd), w(inputs.x), w(ctrl.law.constants), g, u)
    return u


def _timed(ctrl: PdGravityController, inputs: registry.StepInputs, model: pinocchio.Model) -> registry.TimedStep:
    q, qd, x, r = inputs.q, inputs.qd, inputs.x, inputs.r
    law = PdGravityLaw(model, ctrl.trajectory.model, ctrl.gains)

    def pd_gravity_step() -> np.ndarray:
        return law.torque(q, qd, x, r)

    return registry.TimedStep(pd_gravity_step)


ENTRY = registry.register(
    registry.ControllerType(
        name="pd-gravity",
        summary="PD + gravity (Takegaki & Arimoto 1981): u = K_p (x - q) + K_d (ẋ - q̇) + ĝ(q) on the believed model",
        knows="the believed (unloaded) model's gravity torque ĝ(q) only (structure, masses, first moments)",
        needs=("yes (for ĝ)", "masses and first moments", "yes (ĝ)", "no"),
        design_type=PdGravityGains,
        build=_build,
        count=_count,
        timed=_timed,
        compiled=_compiled,
    )
)
