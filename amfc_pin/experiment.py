"""One closed-loop run of the paper's study: controller × command × payload, and its metrics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .commands import COMMANDS, DEFAULT_DURATION, paper_command
from .controllers import CONTROLLER_NAMES
from .controllers.amfc import AmfcController, AmfcDesign, nominal_inertia
from .controllers.base import Controller
from .controllers.computed_torque import ComputedTorqueController
from .controllers.newton_euler import NewtonEulerController
from .errors import AmfcPinError
from .reference import DEFAULT_OMEGA, DEFAULT_ZETA, ReferenceModel, ReferenceTrajectory
from .robot import load_puma600
from .simulator import DEFAULT_TS, MAX_SAMPLES, SimulationResult, simulate
from .validate import choice, finite_number

# K_y, K_r are computed at this "typical position" (Section II; the paper does not say which):
# the midpoint of the paper's motion, (-90°, -157.5°, 112.5°).
TYPICAL_POSE_DEG = (-90.0, -157.5, 112.5)
BELIEFS = ("unloaded", "true")


@dataclass(frozen=True)
class RunSpec:
    """What to run.

    Attributes:
        controller: ``amfc``, ``computed-torque`` or ``newton-euler``.
        command: ``step`` or ``ramp``.
        payload: True payload at the wrist centre [kg]; only the plant knows it.
        ts: Sampling period [s].
        duration: Run length [s].
        belief: Model the baselines are given: ``unloaded`` (default) or ``true``.
        omega: Reference-model ω [rad/s]; None for the paper's (3 step, 5 ramp).
        zeta: Reference-model ζ.
        design: AMFC design matrices; None for the defaults.
        form: AMFC form, ``decoupled`` or ``full``.
        substeps: RK4 steps per sampling period.
        urdf: Another PUMA 600 URDF for the plant and the believed models; None for the shipped one.
        q_weights: (position, velocity) weights of Q = diag(…) in eq. (13); None for (10, 1).
    """

    controller: str
    command: str
    payload: float = 0.0
    ts: float = DEFAULT_TS
    duration: float = DEFAULT_DURATION
    belief: str = "unloaded"
    omega: float | None = None
    zeta: float = DEFAULT_ZETA
    design: AmfcDesign | None = None
    form: str = "decoupled"
    substeps: int = 1
    urdf: str | None = None
    q_weights: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        choice(self.controller, "controller", CONTROLLER_NAMES)
        choice(self.command, "command", COMMANDS)
        choice(self.belief, "believed model", BELIEFS)
        finite_number(self.payload, "payload [kg]", minimum=0.0)
        finite_number(self.ts, "Ts [s]", minimum=0.0, strict=True)
        finite_number(self.duration, "duration [s]", minimum=0.0, strict=True)
        finite_number(self.zeta, "ζ (damping ratio)", minimum=0.0, strict=True)
        if self.omega is not None:
            finite_number(self.omega, "ω [rad/s]", minimum=0.0, strict=True)
        if self.duration < self.ts or self.duration / self.ts > MAX_SAMPLES:
            raise AmfcPinError(
                f"duration {self.duration:g} s at Ts = {self.ts:g} s is {self.duration / self.ts:.3g} samples;"
                f" between 1 and {MAX_SAMPLES:,} are accepted"
            )
        periods = self.duration / self.ts
        if abs(periods - round(periods)) > 1e-9 * max(1.0, periods):
            raise AmfcPinError(
                f"duration {self.duration:g} s is {periods:.6g} sampling periods of {self.ts:g} s;"
                " a whole number of periods is accepted"
            )


def build_controller(spec: RunSpec) -> Controller:
    """The controller of ``spec``, knowing only what a real controller would."""
    n = 3
    omega = DEFAULT_OMEGA[spec.command] if spec.omega is None else spec.omega
    trajectory = ReferenceTrajectory(ReferenceModel(spec.zeta, omega, spec.ts, n), paper_command(spec.command))
    if spec.controller == "amfc":
        d = nominal_inertia(load_puma600(0.0, spec.urdf), np.radians(TYPICAL_POSE_DEG))
        q_weight = None
        if spec.q_weights is not None:
            q_weight = np.diag(np.r_[np.full(n, spec.q_weights[0]), np.full(n, spec.q_weights[1])])
        return AmfcController(trajectory, d, spec.design, q_weight=q_weight, form=spec.form)
    believed = load_puma600(spec.payload if spec.belief == "true" else 0.0, spec.urdf)
    cls = ComputedTorqueController if spec.controller == "computed-torque" else NewtonEulerController
    return cls(trajectory, believed)


def run(spec: RunSpec) -> SimulationResult:
    """Simulate ``spec`` on the PUMA 600 carrying ``spec.payload``, from the paper's start pose at rest."""
    controller = build_controller(spec)
    plant = load_puma600(spec.payload, spec.urdf)
    q0 = paper_command(spec.command).start
    return simulate(plant, controller, spec.duration, q0, ts=spec.ts, substeps=spec.substeps)


@dataclass(frozen=True)
class JointMetrics:
    """Tracking metrics of one joint over a run.

    Attributes:
        max_error_deg: max_k |x_i - q_i| at the samples [deg].
        rms_error_deg: Root mean square of x_i - q_i over the samples [deg].
        max_abs_torque_nm: max_k |u_i| [N·m].
    """

    max_error_deg: float
    rms_error_deg: float
    max_abs_torque_nm: float


def joint_metrics(result: SimulationResult) -> list[JointMetrics]:
    """Per-joint metrics, the error measured against the reference-model output x."""
    n = result.q.shape[1]
    error = np.degrees(result.logs["x"][:, :n] - result.q)
    return [
        JointMetrics(
            float(np.max(np.abs(error[:, i]))),
            float(np.sqrt(np.mean(error[:, i] ** 2))),
            float(np.max(np.abs(result.u[:, i]))),
        )
        for i in range(n)
    ]
