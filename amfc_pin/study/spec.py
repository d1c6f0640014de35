"""One run: its description (:class:`RunSpec`), the controller it builds, the run, and its metrics.

A run is a pure function of its :class:`RunSpec`: :func:`run` builds the plant and the controller
from it, simulates, and returns the time series; nothing else goes in.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio

from ..control import registry
from ..control.base import Controller
from ..control.motion import Command
from ..control.reference import ReferenceModel, ReferenceTrajectory, SampledReference
from ..errors import AmfcPinError
from ..paper import COMMANDS, OMEGA, TYPICAL_POSE_DEG, ZETA
from ..plant.arms import Robot, cached_robot, check_frame, with_payload
from ..plant.conditions import MAX_MODEL_ERROR, Sensor, perturbed_model
from ..plant.conditions import sensor as make_sensor
from ..plant.drive import DRIVES, Drive
from ..plant.drive import drive as make_drive
from ..plant.puma600 import load_puma600
from ..plant.simulator import DEFAULT_TS, MAX_RK4_STEPS, MAX_SAMPLES, MAX_SUBSTEPS, SimulationResult, simulate
from ..validate import choice, finite_number, integer, short, whole_periods
from .trajectory import Trajectory

DEFAULT_DURATION = 4.0  # [s] run length per command (our choice; the paper leaves it open)
BELIEFS = ("unloaded", "true")
DEFAULT_ROBOT = "puma600"  # the paper's arm, RunSpec's default
FRICTION_STEP_BOUND = 0.5  # h·slope/inertia: RK4's real stability bound is 2.785; 0.5 keeps it accurate too


@dataclass(frozen=True)
class RunSpec:
    """What to run: everything a closed-loop run depends on, checked once here.

    Attributes:
        controller: A registered controller (:func:`amfc_pin.control.registry.names`).
        command: The motion: ``step`` or ``ramp``, the paper's command between its poses.
        payload: True payload at the wrist centre [kg]; only the plant knows it.
        ts: Sampling period [s].
        duration: Run length [s], a whole number of sampling periods; None for 4 s, or with a
            ``reference`` for its length (N·Ts), the only one accepted then.
        belief: The model the controller is given: ``unloaded`` (default) or ``true`` (payload included).
        omega: Reference-model ω [rad/s]; None for the paper's (3 step, 5 ramp).
        zeta: Reference-model ζ [-].
        design: The controller's design (an instance of its registry entry's ``design_type``);
            None for the shipped default.
        substeps: RK4 steps per sampling period; None to choose (1 without friction; with friction,
            enough that h·(friction slope)/(joint inertia) ≤ :data:`FRICTION_STEP_BOUND`).
        robot: The arm: ``puma600`` (default), an example-robot-data arm, ``chain-N``, or a URDF's
            path (:func:`amfc_pin.plant.arms.load_robot`). On any arm but the PUMA, the gains of the
            design that carry an inertia unit are read for the PUMA and scaled per joint
            (:func:`inertia_ratios`).
        urdf: Another PUMA 600 URDF for the plant and the believed models; None for the shipped one.
        start: Start pose [rad], one per joint, inside the joint limits; None for the paper's
            (Section III) on the PUMA; on another arm the first point-to-point motion of seed
            :data:`~amfc_pin.plant.arms.DEFAULT_MOTION_SEED` (never a held-out one).
        goal: Goal pose [rad]; None as ``start``.
        payload_frame: The frame the payload hangs at; None for the arm's tool frame (the PUMA's
            wrist centre).
        torque_limit: Symmetric saturation of the applied torque per joint [N·m]; None for none
            (the paper's conditions). Unknown to the controller.
        drive: The drive train: ``ideal`` (the paper's bare arm) or ``puma560`` (rotor inertia and
            friction, :mod:`amfc_pin.plant.drive`). Unknown to the controller.
        seed: The run's seed [-], ≥ 0: the sensor noise and the model error are drawn from it
            (:mod:`amfc_pin.plant.conditions`); nothing else is random.
        noise_q: Gaussian noise σ_q on the measured positions [rad], ≥ 0.
        noise_qd: Gaussian noise σ_q̇ on the measured velocities [rad/s], ≥ 0.
        encoder_counts: Encoder counts per joint revolution [-] (positions rounded to 2π/counts);
            0 for none.
        delay: Measurement delay [samples], ≥ 0: the law at sample k gets the sample k - delay.
        model_error: Relative error ε [-] of the believed model's inertial parameters (each link's
            mass, first moments and inertia), 0 ≤ ε ≤ 0.9; 0 for none.
        reference: A user's trajectory (:class:`~amfc_pin.study.trajectory.Trajectory`) in place of the
            command: sampled at this run's ``ts`` from t = 0, one column per joint of ``robot``, inside
            its joint limits. The run lasts as long, starts the plant on the reference at (x_0, ẋ_0), and
            every controller tracks x_k: it is given the state (x_k, ẋ_k) and the command
            r_k = x_k + (ẍ_k + 2ζω ẋ_k)/ω² (:meth:`~amfc_pin.control.reference.ReferenceModel.command_for`),
            under which eq. (3) holds at every sample. ẋ and ẍ not given are derived by second-order
            differences (:meth:`~amfc_pin.study.trajectory.Trajectory.derivatives`). ``command`` stays
            ``step`` and ``start``, ``goal`` None; ``omega`` and ``zeta`` set the reference model the
            controllers are designed with (the step's ω = 3 rad/s by default). None for the command.
    """

    controller: str
    command: str = "step"
    payload: float = 0.0
    ts: float = DEFAULT_TS
    duration: float | None = None
    belief: str = "unloaded"
    omega: float | None = None
    zeta: float = ZETA
    design: Any = None
    substeps: int | None = None
    robot: str = DEFAULT_ROBOT
    urdf: str | None = None
    start: tuple[float, ...] | None = None
    goal: tuple[float, ...] | None = None
    torque_limit: tuple[float, ...] | None = None
    drive: str = "ideal"
    seed: int = 0
    noise_q: float = 0.0
    noise_qd: float = 0.0
    encoder_counts: int = 0
    delay: int = 0
    model_error: float = 0.0
    payload_frame: str | None = None
    reference: Trajectory | None = None

    def __post_init__(self) -> None:
        entry = registry.get(self.controller)
        choice(self.command, "command", COMMANDS)
        choice(self.belief, "belief (believed model)", BELIEFS)
        arm = self.arm
        self._check_reference(arm)
        if self.urdf is not None and not arm.replaceable_urdf:
            raise AmfcPinError("urdf is another PUMA 600 URDF; give another arm's URDF as the robot instead")
        if self.drive in DRIVES and self.drive not in arm.drives:
            raise AmfcPinError(f"drive {self.drive!r} is the PUMA's; robot {self.robot!r} takes drive"
                               f" {', '.join(map(repr, arm.drives))}")  # fmt: skip
        if self.payload_frame is not None:
            if not isinstance(self.payload_frame, str):
                raise AmfcPinError(f"payload_frame must be a frame's name (str) or None, got {self.payload_frame!r}")
            if not arm.movable_payload and self.payload_frame != arm.tool_frame:
                raise AmfcPinError(f"--payload-frame: the PUMA's payload sits at {arm.tool_frame!r}; a payload frame"
                                   " is for other arms")  # fmt: skip
            _check_payload_frame(arm, self.payload_frame)
        finite_number(self.payload, "payload [kg]", minimum=0.0)
        finite_number(self.ts, "Ts [s]", minimum=0.0, strict=True, exact=True)
        finite_number(self.duration, "duration [s]", minimum=0.0, strict=True, exact=True)
        finite_number(self.zeta, "zeta ζ (damping ratio)", minimum=0.0, strict=True)
        if self.omega is not None:
            finite_number(self.omega, "omega ω [rad/s]", minimum=0.0, strict=True)
        if self.design is not None and not isinstance(self.design, entry.design_type):
            raise AmfcPinError(
                f"the design of {self.controller} must be a {entry.design_type.__name__},"
                f" got {type(self.design).__name__}"
            )
        if self.substeps is not None:
            integer(self.substeps, "substeps (or None)", minimum=1, maximum=MAX_SUBSTEPS)
        choice(self.drive, "drive", DRIVES)
        for name in ("start", "goal", "torque_limit"):
            value = getattr(self, name)
            if value is None:
                continue
            if not isinstance(value, tuple) or len(value) != arm.n:
                raise AmfcPinError(f"{name} takes one value per joint ({arm.n} for {self.robot}), got {value!r}")
            for v in value:
                finite_number(v, f"{name} entry", minimum=0.0 if name == "torque_limit" else None,
                              strict=name == "torque_limit")  # fmt: skip
            if name != "torque_limit":
                _check_inside_limits(np.array(value, dtype=float), arm, name)
        if self.urdf is not None and not isinstance(self.urdf, str):
            raise AmfcPinError(f"urdf must be a path (str) or None, got {self.urdf!r}")
        for name in ("seed", "encoder_counts", "delay"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise AmfcPinError(f"{name} must be a whole number ≥ 0, got {value!r}")
        if 0 < self.encoder_counts < 4:
            raise AmfcPinError(f"encoder_counts must be 0 (none) or ≥ 4 counts/rev, got {self.encoder_counts}")
        finite_number(self.noise_q, "noise_q σ [rad]", minimum=0.0)
        finite_number(self.noise_qd, "noise_qd σ [rad/s]", minimum=0.0)
        error = finite_number(self.model_error, "model_error [-]", minimum=0.0)
        if error > MAX_MODEL_ERROR:
            raise AmfcPinError(f"model_error must be ≤ {MAX_MODEL_ERROR:g} (relative), got {error:g}")
        steps = whole_periods(self.duration, self.ts, MAX_SAMPLES)
        if self.delay >= steps:
            raise AmfcPinError(f"delay must be below the run's {steps:,} samples (duration / Ts), got {self.delay}")
        if self.substeps is not None and steps * self.substeps > MAX_RK4_STEPS:
            raise AmfcPinError(f"substeps {self.substeps} × {steps:,} samples is more than {MAX_RK4_STEPS:,} RK4 steps")

    def _check_reference(self, arm: Robot) -> None:
        """Check ``reference`` against the run (Ts, joints, limits) and resolve ``duration`` from it."""
        reference = self.reference
        if reference is None:
            if self.duration is None:
                object.__setattr__(self, "duration", DEFAULT_DURATION)
            return
        if not isinstance(reference, Trajectory):
            raise AmfcPinError(f"reference must be an amfc_pin.Trajectory(t, x, xd=None, xdd=None) or None, got"
                               f" {type(reference).__name__}")  # fmt: skip
        if self.command != "step":
            raise AmfcPinError(f"command {self.command!r}: a reference replaces the command; leave command 'step'")
        for name in ("start", "goal"):
            if getattr(self, name) is not None:
                raise AmfcPinError(f"{name}: a reference starts and ends where its samples do; leave {name} None")
        if reference.n != arm.n:
            raise AmfcPinError(f"reference: {reference.n} joints; robot {self.robot!r} has {arm.n}: one column per"
                               " joint is accepted")  # fmt: skip
        finite_number(self.ts, "Ts [s]", minimum=0.0, strict=True, exact=True)
        reference.check_sampling(float(self.ts))
        reference.check_limits(*arm.limits, arm.name)
        length = (reference.samples - 1) * float(self.ts)
        if self.duration is None:
            object.__setattr__(self, "duration", length)
        elif abs(finite_number(self.duration, "duration [s]") - length) > 1e-9 * length:
            raise AmfcPinError(f"duration {short(self.duration)}: the run lasts as long as its reference,"
                               f" {length:g} s ({reference.samples - 1:,} periods); leave duration None")  # fmt: skip

    @property
    def arm(self) -> Robot:
        """The robot (loaded once per process and name)."""
        return cached_robot(self.robot)

    @property
    def motion_label(self) -> str:
        """What the run tracks, as tables name it: ``step``, ``ramp`` or ``trajectory:NAME``."""
        return self.command if self.reference is None else self.reference.label

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The plant's state at t = 0 [rad, rad/s]: at rest at the motion's start, or on the reference (x_0, ẋ_0)."""
        if self.reference is None:
            return self.motion().start, np.zeros(self.arm.n)
        xd, _ = self.reference.derivatives(float(self.ts))
        return self.reference.x[0].copy(), xd[0].copy()

    @property
    def resolved_design(self) -> Any:
        """The design that runs: :attr:`design`, or the registry's default."""
        return registry.get(self.controller).default_design() if self.design is None else self.design

    @property
    def resolved_omega(self) -> float:
        """The reference model's ω [rad/s]: :attr:`omega`, or the paper's for the command."""
        return OMEGA[self.command] if self.omega is None else float(self.omega)

    def motion(self) -> Command:
        """The command r(t) of this run: ``command`` from ``start`` to ``goal`` (the arm's default motion's poses).

        Raises:
            AmfcPinError: for a run with a ``reference``, which has no such command.
        """
        if self.reference is not None:
            raise AmfcPinError("a run with a reference has no step or ramp command; see initial_state()")
        default_start, default_goal = self.arm.default_motion()
        start = default_start if self.start is None else np.array(self.start, dtype=float)
        goal = default_goal if self.goal is None else np.array(self.goal, dtype=float)
        return Command(self.command, start, goal)

    def reference_trajectory(self) -> ReferenceTrajectory:
        """The run's desired motion: its reference model (built once per process and settings) and command.

        With a ``reference``, a :class:`~amfc_pin.control.reference.SampledReference`: the state
        (x_k, ẋ_k) as given or derived, the command r_k under which eq. (3) gives ẍ_k.
        """
        model = _reference_model(float(self.zeta), self.resolved_omega, float(self.ts), self.arm.n)
        if self.reference is None:
            return ReferenceTrajectory(model, self.motion())
        x = self.reference.x
        xd, xdd = self.reference.derivatives(float(self.ts))
        return SampledReference(model, np.hstack([x, xd]), model.command_for(x, xd, xdd))

    def plant(self) -> tuple[pinocchio.Model, Drive]:
        """The true plant: the arm with its payload and the drive's rotor inertia, and the drive."""
        drive = make_drive(self.drive, self.arm.n)
        return drive.apply(self._loaded(float(self.payload))), drive

    def believed(self) -> pinocchio.Model:
        """The model the controller is given: the unloaded arm (``belief = "true"``: the payload too), perturbed."""
        payload = float(self.payload) if self.belief == "true" else 0.0
        return perturbed_model(self._loaded(payload), float(self.model_error), int(self.seed))

    def _loaded(self, payload: float) -> pinocchio.Model:
        """The arm (or the other URDF of it, :attr:`urdf`) carrying ``payload`` [kg] at the payload frame."""
        if self.urdf is not None:
            return puma600(payload, self.urdf)
        return with_payload(self.arm, payload, self.payload_frame)

    def resolved_substeps(self, plant: pinocchio.Model, drive: Drive) -> int:
        """:attr:`substeps`, or the number that keeps RK4 well inside its stability region with friction."""
        if self.substeps is not None:
            return self.substeps
        if not drive.has_friction:
            return 1
        # The friction's largest slope ∂τ_f/∂q̇ over the smallest joint inertia at the start pose.
        slope = np.asarray(drive.viscous) + np.maximum(drive.coulomb_positive, drive.coulomb_negative) / (
            drive.velocity_scale
        )
        inertia = np.diag(pinocchio.crba(plant, plant.createData(), self.initial_state()[0]))
        rate = float(np.max(slope / inertia))
        return max(1, math.ceil(self.ts * rate / FRICTION_STEP_BOUND))

    @property
    def steps(self) -> int:
        """N, the number of sampling periods of the run."""
        return round(self.duration / self.ts)

    def sensor(self, n: int = 3) -> Sensor | None:
        """What the controller measures (noise, quantization, delay); None for the true state."""
        return make_sensor(n, self.steps, float(self.noise_q), float(self.noise_qd), int(self.encoder_counts),
                      int(self.delay), int(self.seed))  # fmt: skip

    def replace(self, **changes: Any) -> RunSpec:
        """A copy with ``changes``, checked again (a new ``reference`` brings its own duration)."""
        if "reference" in changes and "duration" not in changes:
            changes["duration"] = None
        return dataclasses.replace(self, **changes)


def _check_payload_frame(arm: Robot, frame: str) -> None:
    """Refuse a payload frame ``arm`` does not have on a joint, listing every frame it accepts."""
    model = arm.model
    accepted = [f.name for f in model.frames if f.parentJoint > 0]
    if frame in accepted or frame == arm.tool_frame:
        check_frame(arm, frame)
        return
    raise AmfcPinError(f"--payload-frame: robot {arm.name!r} has no frame {frame!r} on its joints; accepted:"
                       f" {', '.join(dict.fromkeys(accepted))} (the default is {arm.tool_frame})")  # fmt: skip


def _check_inside_limits(pose: np.ndarray, arm: Robot, name: str) -> None:
    low, high = arm.limits
    for i, (v, lo, hi) in enumerate(zip(pose, low, high, strict=True)):
        if not lo <= v <= hi:
            raise AmfcPinError(f"{name} joint {i + 1} = {math.degrees(v):.4g}° is outside {arm.name}'s limits"
                               f" [{math.degrees(lo):.4g}, {math.degrees(hi):.4g}]°")  # fmt: skip


def _require_spec(spec: object) -> None:
    if not isinstance(spec, RunSpec):
        raise AmfcPinError(f"a run is described by a RunSpec, got {type(spec).__name__}")


@functools.lru_cache(maxsize=64)
def _loaded_puma600(payload: float, urdf: str | None) -> pinocchio.Model:
    return load_puma600(payload, urdf)


def puma600(payload: float, urdf: str | None) -> pinocchio.Model:
    """A fresh copy of ``load_puma600(payload, urdf)``; the URDF is parsed once per process and (payload, URDF).

    A URDF file edited while the process runs is not read again.
    """
    return pinocchio.Model(_loaded_puma600(float(payload), urdf))


@functools.lru_cache(maxsize=64)
def _reference_model(zeta: float, omega: float, ts: float, n: int) -> ReferenceModel:
    """The discretized reference model, built once per process and settings (its matrix exponential costs ms)."""
    return ReferenceModel(zeta, omega, ts, n)


def told_torque_limit(spec: RunSpec) -> tuple[float, ...] | None:
    """The torque limit [N·m] ``spec``'s controller is told: the run's for a design with anti-windup, else None."""
    return spec.torque_limit if getattr(spec.resolved_design, "anti_windup", "off") != "off" else None


def build_controller(spec: RunSpec) -> Controller:
    """The controller of ``spec``, knowing only what a real controller would.

    It is given the reference trajectory, the believed model (unloaded unless ``belief = "true"``),
    the typical pose and its design; never the plant or its payload. The run's torque limit is told
    only to a design with ``anti_windup = "conditional"`` (which needs it); every other design is
    told nothing of it.
    """
    _require_spec(spec)
    trajectory = spec.reference_trajectory()
    believed = spec.believed()
    design = spec.resolved_design
    told = told_torque_limit(spec)
    limit = None if told is None else np.array(told, dtype=float)
    pose = spec.arm.typical_pose.copy()
    if not spec.arm.design_reference:
        design = registry.scaled_design(design, inertia_ratios(believed, pose))
    return registry.get(spec.controller).build(registry.Setup(trajectory, believed, pose, torque_limit=limit), design)


@functools.lru_cache(maxsize=1)
def puma_reference_inertia() -> float:
    """m_ref [kg·m²]: the geometric mean of the unloaded PUMA's m_i at its typical pose (the gains' calibration)."""
    model = load_puma600(0.0)
    return float(np.exp(np.mean(np.log(effective_inertia(model, np.radians(TYPICAL_POSE_DEG))))))


def effective_inertia(model: pinocchio.Model, pose: np.ndarray) -> np.ndarray:
    """1/(M⁻¹)_ii [kg·m²] at ``pose``: the inertia joint i feels with every other joint free (≤ D_ii)."""
    m = pinocchio.crba(model, model.createData(), np.asarray(pose, dtype=float))
    m = np.triu(m) + np.triu(m, 1).T
    return 1.0 / np.diag(np.linalg.inv(m))


def inertia_ratios(believed: pinocchio.Model, pose: np.ndarray) -> np.ndarray:
    """m_i / m_ref per joint [-]: how a gain in an inertia unit, set for the PUMA, scales to an arm.

    A gain in N·m/rad (or N·m·s/rad, or the AMFC's F, F', M, M') acts on joint i through the inertia
    m_i = 1/(M⁻¹)_ii it moves (:func:`effective_inertia`); multiplied by m_i/m_ref it gives joint i
    the rates (1/s) that a PUMA joint of the reference inertia m_ref had. M is the believed model's,
    at the typical pose: what the controller knows.
    """
    return effective_inertia(believed, pose) / puma_reference_inertia()


def gain_ratios(spec: RunSpec) -> np.ndarray:
    """The factors [-] the gain rule multiplies a gain in an inertia unit by on ``spec``'s arm, per joint.

    Ones on the PUMA (its gains are read as given); :func:`inertia_ratios` of the believed model at the
    typical pose on another arm, as :func:`build_controller` applies them.
    """
    if spec.arm.design_reference:
        return np.ones(spec.arm.n)
    return inertia_ratios(spec.believed(), spec.arm.typical_pose)


def run(spec: RunSpec) -> SimulationResult:
    """Simulate ``spec`` on its arm carrying ``spec.payload``, from :meth:`RunSpec.initial_state`."""
    _require_spec(spec)
    controller = build_controller(spec)
    plant, drive = spec.plant()
    limit = None if spec.torque_limit is None else np.array(spec.torque_limit)
    q0, qd0 = spec.initial_state()
    return simulate(plant, controller, spec.duration, q0, qd0, ts=spec.ts,
                    substeps=spec.resolved_substeps(plant, drive), torque_limit=limit, drive=drive,
                    sensor=spec.sensor(plant.nv))  # fmt: skip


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
