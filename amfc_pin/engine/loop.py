"""The compiled closed loop: the plant, any controller's compiled step and the sensor in one numba function.

The loop calls the controller's :class:`~amfc_pin.control.registry.CompiledStep` kernel through a numba
function pointer, knowing nothing else of it; the plant is the chain of :mod:`amfc_pin.dynamics.chain`,
checked against ``pinocchio.aba`` first (:mod:`amfc_pin.engine.check`). Friction, saturation, the RK4
stages and the delayed measurement are :mod:`amfc_pin.plant.kernels`', as in
:func:`~amfc_pin.plant.simulator.simulate`; docs/sweeps.md describes the loop and its checks.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
import pinocchio
from numba.core.dispatcher import Dispatcher

from ..control.kernels import reference_update
from ..control.reference import ReferenceTrajectory, SampledReference
from ..control.registry import STEP_TYPES, CompiledStep
from ..dynamics.chain import P_WIDTH, V_ROWS, V_TAU, W_WIDTH, _forward_dynamics
from ..errors import AmfcPinError
from ..jit import MAT, VEC, entry_point, njit
from ..plant.conditions import Sensor
from ..plant.drive import Drive
from ..plant.kernels import TENSOR, friction, rk4_finish, rk4_stage, saturate, sense
from ..plant.simulator import DEFAULT_Q_BOUND
from .check import PlantCheck, checked_chain

STATUS_OK, STATUS_DIVERGED, STATUS_TORQUE = 0, 1, 2
KERNEL = numba.types.FunctionType(numba.types.void(*STEP_TYPES))
"""numba's type of a compiled step's kernel as the loop receives it: a function pointer of one signature."""


def pack_drive(drive: Drive | None, n: int, torque_limit: np.ndarray | None) -> np.ndarray:
    """The loop's (5, n) drive array: the friction rows of :func:`~amfc_pin.plant.kernels.friction`, then τ_max.

    Without a drive (or a frictionless one) the friction rows are zero and the loop skips friction; without a
    limit τ_max is inf.
    """
    out = np.zeros((5, n))
    out[3] = 1.0
    if drive is not None and drive.has_friction:
        out[:4] = drive.friction_parameters()
    out[4] = np.inf if torque_limit is None else np.asarray(torque_limit, dtype=float)
    return out


@njit
def _fd(p: np.ndarray, d: np.ndarray, rubs: bool, w: np.ndarray, mm: np.ndarray, v: np.ndarray, q: np.ndarray,
        qd: np.ndarray, u: np.ndarray, qdd: np.ndarray) -> None:  # fmt: skip
    """Q̈ = M(q)⁻¹ (u + τ_f(q̇) - b(q, q̇)) [rad/s²], u already saturated; τ_f only if ``rubs`` (a drive with friction).

    Without friction τ_f is ±0 for a finite q̇, so skipping it (a tanh per joint and stage) leaves u + τ_f = u, up
    to the sign of a zero u (the Pinocchio path skips it too).
    Called, not inlined, at the four RK4 stages: one copy of RNEA + CRBA + Cholesky in the loop's machine
    code compiles in a fifth of the time (7 against 37 s of CPU) and runs as fast (within 2 %, measured).
    """
    if rubs:
        friction(qd, d, u, v[V_TAU])
    else:
        for i in range(u.shape[0]):
            v[V_TAU, i] = u[i]
    _forward_dynamics(p, w, mm, v, q, qd, qdd)


@njit(runtime=True)  # it allocates its work arrays
def _closed_loop(
    kernel: Any, plant: np.ndarray, drive: np.ndarray, constants: np.ndarray, state: np.ndarray, chain: np.ndarray,
    work: np.ndarray, ref_coef: np.ndarray, r_all: np.ndarray, states: np.ndarray, q0: np.ndarray, qd0: np.ndarray,
    ts: float,
    substeps: int, q_bound: float, noise: np.ndarray, quantum: float, delay: int, record: bool, q_out: np.ndarray,
    qd_out: np.ndarray, u_out: np.ndarray, x_out: np.ndarray, metrics: np.ndarray, states_out: np.ndarray,
) -> tuple:  # fmt: skip
    """The whole run; returns (status, step, joint, saturated samples), status :data:`STATUS_OK` … ``STATUS_TORQUE``.

    Per sample k = 0 … N, as ``simulate``: record (q, q̇); measure (noise, quantization, delay);
    u = kernel(measurement, x_k, r_k); stop if u is not finite; x_{k+1} = reference update (or
    ``states[k+1]``, when ``states`` holds the N+1 reference states of a sampled reference; (0, 2n) for
    the model's own); hold sat(u) over ``substeps`` RK4 steps. metrics (3, n): max |x_p - q| [rad],
    rms (x_p - q) [rad], max |u| [N·m] over the samples (true q). ``states_out[k + 1]``, unless it has no
    rows, is the step's state after sample k's call.
    """
    n = q0.shape[0]
    steps = r_all.shape[0] - 1
    w, mm, v = np.zeros((n, W_WIDTH)), np.zeros((n, n)), np.zeros((V_ROWS, n))
    q = q0.copy()
    qd = qd0.copy()
    x = np.empty(2 * n)
    x_next = np.empty(2 * n)
    sampled = states.shape[0] > 0
    for i in range(n):
        x[i] = states[0, i] if sampled else q0[i]
        x[n + i] = states[0, n + i] if sampled else qd0[i]
    u = np.empty(n)
    applied = np.empty(n)
    ring = np.empty((delay + 1, 2, n))
    qs, vel, acc = np.empty((4, n)), np.empty((4, n)), np.empty((4, n))
    limit = drive[4]
    rubs = False  # any friction: rows B, Tc⁺, |Tc⁻| not all zero
    for i in range(3):
        for j in range(n):
            if drive[i, j] != 0.0:
                rubs = True
    metrics[:, :] = 0.0
    saturated = 0
    h = ts / substeps
    for k in range(steps + 1):
        r = r_all[k]
        used = sense(k, q, qd, noise, quantum, delay, ring)
        kernel(ring[used, 0], ring[used, 1], x, r, constants, state, chain, work, u)
        if states_out.shape[0] > 0:
            for i in range(state.shape[0]):
                for j in range(state.shape[1]):
                    states_out[k + 1, i, j] = state[i, j]
        for i in range(n):
            e = abs(x[i] - q[i])
            if e > metrics[0, i]:
                metrics[0, i] = e
            metrics[1, i] += e * e
            if abs(u[i]) > metrics[2, i]:
                metrics[2, i] = abs(u[i])
        if record:
            for i in range(n):
                q_out[k, i] = q[i]
                qd_out[k, i] = qd[i]
                u_out[k, i] = u[i]
                x_out[k, i] = x[i]
                x_out[k, n + i] = x[n + i]
        for i in range(n):
            if not np.isfinite(u[i]):
                return STATUS_TORQUE, k, i, saturated
        if saturate(u, limit, applied):
            saturated += 1
        if k == steps:
            break
        if sampled:
            for i in range(2 * n):
                x_next[i] = states[k + 1, i]
        else:
            reference_update(x, r, r_all[k + 1], ref_coef, x_next)
        x, x_next = x_next, x
        for _ in range(substeps):
            # the simulator's stages: (q, q̇), then the half, half and full steps of the stage before
            _fd(plant, drive, rubs, w, mm, v, q, qd, applied, acc[0])
            rk4_stage(q, qd, qd, acc[0], 0.5 * h, qs[1], vel[1])
            _fd(plant, drive, rubs, w, mm, v, qs[1], vel[1], applied, acc[1])
            rk4_stage(q, qd, vel[1], acc[1], 0.5 * h, qs[2], vel[2])
            _fd(plant, drive, rubs, w, mm, v, qs[2], vel[2], applied, acc[2])
            rk4_stage(q, qd, vel[2], acc[2], h, qs[3], vel[3])
            _fd(plant, drive, rubs, w, mm, v, qs[3], vel[3], applied, acc[3])
            bad = rk4_finish(q, qd, vel[1], vel[2], vel[3], acc[0], acc[1], acc[2], acc[3], h, q_bound)
            if bad >= 0:
                return STATUS_DIVERGED, k + 1, bad, saturated
    for i in range(n):
        metrics[1, i] = math.sqrt(metrics[1, i] / (steps + 1))
    return STATUS_OK, steps, -1, saturated


@functools.cache
def _loop() -> Callable[..., tuple]:
    """The loop's entry point for its one signature, compiled (or loaded from numba's cache) on first use."""
    f64, i64 = numba.float64, numba.int64
    return entry_point(_closed_loop, KERNEL, MAT, MAT, MAT, MAT, MAT, VEC, MAT, MAT, MAT, VEC, VEC, f64, i64, f64,
                       TENSOR, f64, i64, numba.boolean, MAT, MAT, MAT, MAT, MAT, TENSOR)  # fmt: skip


# --------------------------------------------------------------------------------------------------
# One run
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LoopProblem:
    """Everything one compiled closed-loop run needs, as arrays, and the controller's compiled step.

    Attributes:
        plant: :func:`~amfc_pin.dynamics.chain.pack` of the true chain (checked).
        drive: :func:`pack_drive`: friction and the torque limit.
        step: The controller's compiled step (its chain checked against the believed model).
        ref_coefficients: (8, n) of :meth:`ReferenceModel.per_joint_coefficients`.
        commands: r_k = r(k·Ts), k = 0 … N, shape (N+1, n) [rad].
        q0: Initial positions [rad]; the reference model starts at [q0; q̇0] (unless ``states`` is given).
        qd0: Initial velocities [rad/s].
        ts: Sampling period [s].
        substeps: RK4 steps per sampling period.
        noise: (2, N+1, n): noise added to the measured q [rad] and q̇ [rad/s] at each sample.
        quantum: Encoder step [rad]; 0 for none.
        delay: Measurement delay [samples].
        checks: The checks of the plant and believed chains against ``pinocchio.aba``.
        q_bound: |q| above this [rad] is a divergence.
        states: A sampled reference's states x_k [rad, rad/s], shape (N+1, 2n), read instead of the
            model's update (:class:`~amfc_pin.control.reference.SampledReference`); (0, 2n) for none.
    """

    plant: np.ndarray
    drive: np.ndarray
    step: CompiledStep
    ref_coefficients: np.ndarray
    commands: np.ndarray
    q0: np.ndarray
    qd0: np.ndarray
    ts: float
    substeps: int
    noise: np.ndarray
    quantum: float = 0.0
    delay: int = 0
    checks: tuple[PlantCheck, ...] = field(default=())
    q_bound: float = DEFAULT_Q_BOUND
    states: np.ndarray | None = None

    @property
    def steps(self) -> int:
        """N, the number of sampling periods."""
        return self.commands.shape[0] - 1


@dataclass(frozen=True)
class CompiledResult:
    """One compiled run.

    Attributes:
        status: :data:`STATUS_OK`, :data:`STATUS_DIVERGED` (state non-finite or past the bound) or
            :data:`STATUS_TORQUE` (the controller's torque not finite).
        step: Sample index at which it stopped (N when finished).
        joint: 0-based joint that diverged, -1 when finished.
        max_error: Per joint max_k |x_k - q_k| [rad].
        rms_error: Per joint rms of x_k - q_k [rad] (meaningful only when finished).
        max_torque: Per joint max_k |u_k| [N·m], commanded (before saturation).
        saturated_fraction: Share of the samples whose command exceeded a limit [-].
        checks: The plant checks the run relied on.
        t: Sample times (N+1,) [s] when recorded, else None.
        q: (N+1, n) [rad] when recorded (rows past a divergence are zero).
        qd: (N+1, n) [rad/s].
        u: (N+1, n) commanded torque [N·m].
        x: (N+1, 2n) reference-model state [rad, rad/s].
        states: (N+2, *state.shape) when recorded for a step with logs: its initial state, then its state after
            each sample's call (in the step's own units: gains, θ̂).
        state: The step's state when the run stopped.
    """

    status: int
    step: int
    joint: int
    max_error: np.ndarray
    rms_error: np.ndarray
    max_torque: np.ndarray
    saturated_fraction: float
    checks: tuple[PlantCheck, ...] = ()
    t: np.ndarray | None = None
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    u: np.ndarray | None = None
    x: np.ndarray | None = None
    states: np.ndarray | None = None
    state: np.ndarray | None = None


def run_compiled(problem: LoopProblem, record: bool = True) -> CompiledResult:
    """Run ``problem``'s closed loop in one compiled call.

    Args:
        problem: The arrays of the run.
        record: Return the trajectories too (else only the per-joint metrics, for sweeps).
    """
    p, s = problem, problem.step
    n = p.plant.shape[0]
    rows = p.steps + 1 if record else 1
    q_out, qd_out, u_out, x_out = np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, 2 * n))
    metrics = np.zeros((3, n))
    states = np.zeros((0, 2 * n)) if p.states is None else p.states
    state = s.state.copy()
    states_out = np.zeros((rows + 1 if record and s.logs is not None else 0, *state.shape))
    if states_out.shape[0]:
        states_out[0] = state
    # The loop's function-pointer argument asks the kernel's dispatcher for this overload; one it does not hold
    # yet would ready numba's whole compiler first, scipy.linalg's import included (~0.6 s of a process's first
    # compiled run here), though the cache holds the machine code. entry_point loads it from the cache.
    entry_point(s.kernel, *STEP_TYPES)
    status, step, joint, saturated = _loop()(
        s.kernel, p.plant, p.drive, s.constants, state, s.chain, np.zeros(max(int(s.work_size), 1)),
        p.ref_coefficients, p.commands, states, p.q0, p.qd0, p.ts, p.substeps, p.q_bound, p.noise, p.quantum,
        p.delay, record, q_out, qd_out, u_out, x_out, metrics, states_out,
    )  # fmt: skip
    extra: dict[str, Any] = {}
    if record:
        extra = {"t": np.arange(rows) * p.ts, "q": q_out, "qd": qd_out, "u": u_out, "x": x_out,
                 "states": states_out if states_out.shape[0] else None}  # fmt: skip
    return CompiledResult(int(status), int(step), int(joint), metrics[0].copy(), metrics[1].copy(),
                          metrics[2].copy(), saturated / (p.steps + 1), p.checks, state=state, **extra)  # fmt: skip


def command_samples(trajectory: ReferenceTrajectory, steps: int) -> np.ndarray:
    """R_k = command(k·Ts), k = 0 … N [rad], shape (N+1, n): the very calls the Pinocchio path's trajectory makes."""
    command, ts = trajectory.command, trajectory.model.ts
    return np.ascontiguousarray([command(k * ts) for k in range(steps + 1)], dtype=np.float64)


def _checked_step(step: CompiledStep, n: int, name: str) -> CompiledStep:
    """``step`` with C-contiguous float64 arrays, or a one-line refusal naming what is wrong."""
    if not isinstance(step, CompiledStep):
        raise AmfcPinError(f"controller {name!r}: its compiled step must be a CompiledStep, got {type(step).__name__}")
    if numba.config.DISABLE_JIT == 0 and not isinstance(step.kernel, Dispatcher):
        raise AmfcPinError(f"controller {name!r}: its compiled kernel must be a numba function (amfc_pin.jit.njit),"
                           f" got {type(step.kernel).__name__}")  # fmt: skip
    arrays = {}
    for label in ("constants", "state", "chain"):
        arr = np.ascontiguousarray(getattr(step, label), dtype=np.float64)
        if arr.ndim != 2:
            raise AmfcPinError(f"controller {name!r}: its compiled step's {label} must be 2-D, got shape {arr.shape}")
        arrays[label] = arr
    if arrays["chain"].shape not in ((n, P_WIDTH), (0, P_WIDTH)):
        raise AmfcPinError(f"controller {name!r}: its compiled step's chain has shape {arrays['chain'].shape};"
                           f" ({n}, {P_WIDTH}) or (0, {P_WIDTH}) is accepted")  # fmt: skip
    if int(step.work_size) < 0:
        raise AmfcPinError(f"controller {name!r}: its compiled step's work size is {step.work_size}; ≥ 0 is accepted")
    if step.logs is not None and not callable(step.logs):
        raise AmfcPinError(f"controller {name!r}: its compiled step's logs must be a function or None,"
                           f" got {type(step.logs).__name__}")  # fmt: skip
    return CompiledStep(step.kernel, arrays["constants"], arrays["state"], arrays["chain"], int(step.work_size),
                        step.logs)  # fmt: skip


def loop_problem(
    model: pinocchio.Model,
    step: CompiledStep,
    trajectory: ReferenceTrajectory,
    duration: float,
    q0: np.ndarray,
    ts: float,
    substeps: int = 1,
    torque_limit: np.ndarray | None = None,
    drive: Drive | None = None,
    sensor: Sensor | None = None,
    believed: pinocchio.Model | None = None,
    name: str = "?",
    commands: np.ndarray | None = None,
    qd0: np.ndarray | None = None,
    names: tuple[str, str] | None = None,
) -> LoopProblem:
    """The arrays of ``simulate(model, controller, duration, q0, ts=ts, ...)`` for a controller's compiled step.

    The plant, and the step's chain against ``believed``, are checked against ``pinocchio.aba`` first
    (:func:`~amfc_pin.engine.check.checked_chain`).

    Args:
        model: The plant.
        step: The controller's compiled step (its registry entry's ``compiled(controller)``).
        trajectory: The reference model and command the controller was built with.
        duration: Simulated time [s].
        q0: Initial positions [rad].
        qd0: Initial velocities [rad/s]; None for rest.
        ts: Sampling period [s].
        substeps: RK4 steps per sampling period.
        torque_limit: Per-joint saturation [N·m]; None for none.
        drive: The drive whose friction acts (its armature already in ``model``).
        sensor: Noise, quantization and delay; None for the true state.
        believed: The controller's believed model, against which a step's chain is checked.
        name: The controller's name, for messages.
        commands: :func:`command_samples` of ``trajectory`` for this run, if the caller keeps them.
        names: The caller's names of the plant and of the believed model with the step's chain, under
            which their checks are kept (:func:`~amfc_pin.engine.check.checked_chain`), if it rebuilds them.

    A :class:`~amfc_pin.control.reference.SampledReference` trajectory gives the loop its states too.

    Raises:
        AmfcPinError: if a chain fails its check, for a malformed step, or for arguments ``simulate`` would refuse.
    """
    n = model.nv
    step = _checked_step(step, n, name)
    q0 = np.ascontiguousarray(q0, dtype=np.float64).reshape(-1)
    if q0.shape != (n,):
        raise AmfcPinError(f"q0 must have {n} entries for this {n}-joint model")
    qd0 = np.zeros(n) if qd0 is None else np.ascontiguousarray(qd0, dtype=np.float64).reshape(-1)
    if qd0.shape != (n,):
        raise AmfcPinError(f"qd0 must have {n} entries for this {n}-joint model")
    if drive is not None and drive.has_friction and not np.array_equal(np.asarray(model.armature), drive.armature):
        raise AmfcPinError(f"the model's armature is not drive {drive.name!r}'s; apply the drive to the model")
    plant_name, believed_name = (None, None) if names is None else names
    plant, plant_check = checked_chain(model, name=plant_name)
    checks: tuple[PlantCheck, ...] = (plant_check,)
    if step.chain.shape[0]:
        if believed is None:
            raise AmfcPinError(f"controller {name!r}: its compiled step carries a chain; its believed model is needed")
        checks += (checked_chain(believed, step.chain, name=believed_name)[1],)
    steps = round(duration / ts)
    commands = command_samples(trajectory, steps) if commands is None else commands
    if commands.shape != (steps + 1, n):
        raise AmfcPinError(f"the commands have shape {commands.shape}; this run needs ({steps + 1}, {n})")
    states = None
    if isinstance(trajectory, SampledReference):
        states = trajectory.states
        if states.shape != (steps + 1, 2 * n):
            raise AmfcPinError(f"the sampled reference has shape {states.shape}; this run needs ({steps + 1}, {2 * n})")
    noise = np.zeros((2, steps + 1, n)) if sensor is None else np.ascontiguousarray(sensor.noise, dtype=np.float64)
    if noise.shape != (2, steps + 1, n):
        raise AmfcPinError(f"the sensor's noise has shape {noise.shape}; this run needs (2, {steps + 1}, {n})")
    return LoopProblem(
        plant=plant,
        drive=pack_drive(drive, n, torque_limit),
        step=step,
        ref_coefficients=np.ascontiguousarray(trajectory.model.per_joint_coefficients()),
        commands=commands,
        q0=q0,
        qd0=qd0,
        ts=float(ts),
        substeps=int(substeps),
        noise=noise,
        quantum=0.0 if sensor is None else float(sensor.quantum),
        delay=0 if sensor is None else int(sensor.delay),
        checks=checks,
        states=states,
    )
