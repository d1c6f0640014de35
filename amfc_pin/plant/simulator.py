"""Closed-loop simulation: sampled controller, zero-order hold, torque limits, friction, Pinocchio's ABA, RK4."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio

from ..control.base import Controller
from ..errors import AmfcPinError, SimulationDiverged
from ..validate import finite_number, instance, integer, short, whole_periods
from . import kernels
from .conditions import Sensor
from .drive import Drive

DEFAULT_TS = 1e-3  # [s] sampling period, our default (the paper gives none)
DEFAULT_Q_BOUND = 4 * math.pi  # [rad] |q| past two turns from zero is called a divergence
MAX_SAMPLES = 200_000  # duration / Ts above this is refused: ~1.3 kB of arrays and logs per sample, ~3 s per run
MAX_SUBSTEPS = 1_000  # RK4 steps per sampling period above this are refused
MAX_RK4_STEPS = 10 * MAX_SAMPLES  # samples × substeps above this are refused: ~1 min of ABA at most


@dataclass(frozen=True)
class SimulationResult:
    """Time series of one closed-loop run, sampled at the controller's calls.

    Attributes:
        t: Sample times, shape (N+1,) [s].
        q: Joint positions, shape (N+1, n) [rad].
        qd: Joint velocities, shape (N+1, n) [rad/s].
        u: Torque the controller commanded at each sample, shape (N+1, n) [N·m].
        logs: Whatever the controller recorded, each of first dimension N+1.
        applied: Torque applied to the plant (``u`` saturated at the torque limit), shape (N+1, n)
            [N·m]; the same array as ``u`` when there is no limit.
        saturated: Whether any joint's command exceeded its limit at each sample, shape (N+1,).
        friction_work: Work done on the arm by the drive's friction since t = 0, shape (N+1,) [J]
            (≤ 0; zero without friction), integrated by the same RK4 steps as the state.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    logs: dict[str, np.ndarray] = field(default_factory=dict)
    applied: np.ndarray | None = None
    saturated: np.ndarray | None = None
    friction_work: np.ndarray | None = None

    @property
    def saturated_fraction(self) -> float:
        """Share of the samples in which any joint's command exceeded its limit [-]."""
        return 0.0 if self.saturated is None else float(np.mean(self.saturated))


def _divergence(t: float, joint: int, q: np.ndarray, qd: np.ndarray, q_bound: float) -> SimulationDiverged:
    if not (np.isfinite(q[joint]) and np.isfinite(qd[joint])):
        return SimulationDiverged(
            f"simulation diverged at t = {t:.4f} s: joint {joint + 1} state is not finite", t, joint + 1
        )
    return SimulationDiverged(
        f"simulation diverged at t = {t:.4f} s: joint {joint + 1} position {q[joint]:.3g} rad"
        f" is past the bound ±{q_bound:.3g} rad",
        t,
        joint + 1,
    )


def _partial(rows: int, t: np.ndarray, q: np.ndarray, qd: np.ndarray, u: np.ndarray, applied: np.ndarray,
             saturated: np.ndarray, work: np.ndarray, controller: Controller) -> SimulationResult:  # fmt: skip
    """The first ``rows`` samples of a run that diverged (copies), with the controller's logs cut to them."""
    logs = {name: np.array(v[:rows]) for name, v in controller.logs().items()}
    return SimulationResult(t=t[:rows].copy(), q=q[:rows].copy(), qd=qd[:rows].copy(), u=u[:rows].copy(), logs=logs,
                            applied=applied[:rows].copy(), saturated=saturated[:rows].copy(),
                            friction_work=work[:rows].copy())  # fmt: skip


def _joint_vector(value: object, n: int, name: str) -> np.ndarray:
    """``value`` as a new float vector of ``n`` finite entries."""
    try:
        vector = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise AmfcPinError(f"{name} must be {n} numbers, got {short(value)}") from None
    if vector.shape != (n,) or not np.all(np.isfinite(vector)):
        raise AmfcPinError(f"{name} must be {n} finite numbers for this {n}-joint model, got {value!r}")
    return vector


def simulate(
    model: pinocchio.Model,
    controller: Controller,
    duration: float,
    q0: np.ndarray,
    qd0: np.ndarray | None = None,
    ts: float = DEFAULT_TS,
    substeps: int = 1,
    q_bound: float = DEFAULT_Q_BOUND,
    torque_limit: np.ndarray | None = None,
    drive: Drive | None = None,
    sensor: Sensor | None = None,
) -> SimulationResult:
    """Run ``controller`` on the plant ``model`` for ``duration``.

    The controller is called at t_k = k·Ts, k = 0 … N (N = duration / Ts, a whole number); its torque,
    saturated at ``torque_limit``, is held over [t_k, t_k+1) while the plant is integrated by
    ``substeps`` fixed RK4 steps of Pinocchio's forward dynamics (ABA), with the drive's friction
    torque added at every RK4 stage (its rotor inertia is the model's ``armature``).

    Args:
        model: The plant (e.g. :func:`amfc_pin.load_puma600`), the true dynamics.
        controller: Any :class:`~amfc_pin.control.base.Controller`.
        duration: Simulated time [s], > 0: a whole number N of sampling periods, 1 ≤ N ≤ 200 000.
        q0: Initial joint positions [rad].
        qd0: Initial joint velocities [rad/s]; zero by default.
        ts: Sampling period Ts [s], > 0.
        substeps: RK4 steps per sampling period, ≥ 1.
        q_bound: A position with |q_i| above this [rad] stops the run as diverged.
        torque_limit: Symmetric per-joint saturation of the commanded torque [N·m], shape (n,),
            each > 0; None for no limit.
        drive: The drive train whose friction acts on the joints (:mod:`amfc_pin.plant.drive`);
            None or a frictionless drive for none. Its armature must already be in ``model``
            (:meth:`~amfc_pin.plant.drive.Drive.apply`).
        sensor: What the controller measures instead of the true state (noise, encoder quantization,
            delay: :mod:`amfc_pin.plant.conditions`); None for the true state. Its noise has shape
            (2, N+1, n).

    Raises:
        SimulationDiverged: at the first sample where the state is non-finite or past ``q_bound``,
            or the controller's torque is non-finite; the message names the time and joint, and its
            ``partial`` holds the samples recorded until then.
        AmfcPinError: for a bad argument (naming it and what is accepted), or a controller that
            returns a torque of the wrong shape or type (naming the controller).
    """
    if not isinstance(model, pinocchio.Model):
        raise AmfcPinError(f"model must be a pinocchio.Model (e.g. load_puma600()), got {type(model).__name__}")
    if not isinstance(controller, Controller):
        raise AmfcPinError(
            "controller must implement the Controller protocol (name, reset, step, logs),"
            f" got {type(controller).__name__}"
        )
    ts = finite_number(ts, "Ts [s]", minimum=0.0, strict=True, exact=True)
    duration = finite_number(duration, "duration [s]", minimum=0.0, strict=True, exact=True)
    substeps = integer(substeps, "substeps", minimum=1, maximum=MAX_SUBSTEPS)
    instance(drive, "drive", Drive, "a Drive (amfc_pin.plant.drive.drive('puma560'))", optional=True)
    instance(sensor, "sensor", Sensor, "a Sensor (amfc_pin.plant.conditions.sensor(...))", optional=True)
    q_bound = finite_number(q_bound, "q_bound [rad]", minimum=0.0, strict=True)
    n = model.nv
    if model.nq != n:
        raise AmfcPinError(f"the model has nq = {model.nq}, nv = {n}; a model of revolute joints (nq = nv) is needed")
    q = _joint_vector(q0, n, "q0 (initial positions [rad])")
    qd = np.zeros(n) if qd0 is None else _joint_vector(qd0, n, "qd0 (initial velocities [rad/s])")
    steps = whole_periods(duration, ts, MAX_SAMPLES)
    if steps * substeps > MAX_RK4_STEPS:
        raise AmfcPinError(f"{steps:,} samples × substeps {substeps} is {steps * substeps:,} RK4 steps;"
                           f" at most {MAX_RK4_STEPS:,} are accepted")  # fmt: skip
    limit = None
    if torque_limit is not None:
        try:
            limit = np.array(torque_limit, dtype=float).reshape(-1)
        except (TypeError, ValueError, OverflowError):
            raise AmfcPinError(f"torque_limit needs {n} numbers > 0 [N·m] or None, got {short(torque_limit)}") from None
        if limit.shape != (n,) or not np.all(limit > 0.0):
            raise AmfcPinError(f"torque_limit needs {n} values > 0 [N·m] (inf for none), got {limit.tolist()}")
    friction = None
    if drive is not None and drive.has_friction:
        friction = drive.friction_parameters()
        if friction.shape != (4, n):
            raise AmfcPinError(f"drive {drive.name!r} is for {friction.shape[1]} joints; the model has {n}")
        if not np.allclose(np.asarray(model.armature), drive.armature, rtol=0, atol=0):
            raise AmfcPinError(f"the model's armature is not drive {drive.name!r}'s; apply the drive to the model")
    if sensor is not None:
        integer(sensor.delay, "sensor.delay [samples] (below the run's samples)", minimum=0, maximum=max(0, steps - 1))
        finite_number(sensor.quantum, "sensor.quantum [rad]", minimum=0.0)
        if not isinstance(sensor.noise, np.ndarray) or sensor.noise.shape != (2, steps + 1, n):
            raise AmfcPinError(
                f"the sensor's noise has shape {np.shape(sensor.noise)}; this run needs (2, {steps + 1}, {n})"
            )
        noise = np.ascontiguousarray(sensor.noise, dtype=np.float64)
        quantum, delay = float(sensor.quantum), int(sensor.delay)
        ring = np.empty((delay + 1, 2, n))
    data = model.createData()
    h = ts / substeps
    half = 0.5 * h
    aba = pinocchio.aba
    finish = kernels.finish_rows_call  # loaded at first use
    hold, hold_saturated = (kernels.hold_torque_call, None) if limit is None else (None, kernels.hold_saturated_call)
    stage = kernels.stage_rows_call
    friction_call = None if friction is None else kernels.friction_call
    sense_call = kernels.sense_call if sensor is not None else None

    t_out = np.arange(steps + 1) * ts
    times = t_out.tolist()  # the same values as Python floats, read once per sample
    q_out = np.empty((steps + 1, n))
    qd_out = np.empty((steps + 1, n))
    u_out = np.empty((steps + 1, n))
    applied_out = u_out if limit is None else np.empty((steps + 1, n))
    saturated = np.zeros(steps + 1, dtype=bool)
    work_out = np.zeros(steps + 1)
    work = 0.0
    # The state and the RK4 points are rows of one array (kernels.WORK_ROWS); ABA is given views of them.
    w = np.zeros((kernels.WORK_ROWS, n))
    w[kernels.Q], w[kernels.QD] = q, qd
    q, qd, q2, v2, q3, v3, q4, v4 = (w[row] for row in (kernels.Q, kernels.QD, kernels.Q2, kernels.V2, kernels.Q3,
                                                        kernels.V3, kernels.Q4, kernels.V4))  # fmt: skip
    held = w[kernels.TAU]  # the applied torque, held over the period
    total = np.empty(n)
    q_out[0], qd_out[0] = q, qd
    shape = (n,)
    step = controller.step
    controller.reset(q.copy(), qd.copy())
    for k in range(steps + 1):
        t = times[k]
        if sensor is None:
            out = step(t, q_out[k], qd_out[k])
        else:  # the measurement of sample k, then the one d samples old goes to the controller
            used = sense_call(k, q, qd, noise, quantum, delay, ring)
            out = step(t, ring[used, 0].copy(), ring[used, 1].copy())
        try:
            tau = np.asarray(out, dtype=float)
        except (TypeError, ValueError) as exc:
            raise AmfcPinError(f"controller {controller.name!r} returned a torque that is not numbers: {exc}") from None
        if tau.shape != shape:
            raise AmfcPinError(
                f"controller {controller.name!r} returned a torque of shape {tau.shape} at t = {t:.4f} s;"
                f" the {n}-joint model needs shape ({n},) [N·m]"
            )
        if limit is None:
            j = hold(k, tau, u_out, w)
        else:
            j = hold_saturated(k, tau, limit, u_out, applied_out, saturated, w)
        if j >= 0:  # the command, before saturation; the partial run ends with this sample
            raise SimulationDiverged(
                f"simulation diverged at t = {t:.4f} s: joint {j + 1} torque from {controller.name} is not finite",
                t,
                j + 1,
                _partial(k + 1, t_out, q_out, qd_out, u_out, applied_out, saturated, work_out, controller),
            )
        if k == steps:
            break
        for _ in range(substeps):
            if friction is None:
                a1 = aba(model, data, q, qd, held)
                stage(w, a1, half, 1)
                a2 = aba(model, data, q2, v2, held)
                stage(w, a2, half, 2)
                a3 = aba(model, data, q3, v3, held)
                stage(w, a3, h, 3)
                a4 = aba(model, data, q4, v4, held)
            else:  # friction is a function of the stage's velocity; its power is integrated alongside
                p1 = friction_call(qd, friction, held, total)
                a1 = aba(model, data, q, qd, total)
                stage(w, a1, half, 1)
                p2 = friction_call(v2, friction, held, total)
                a2 = aba(model, data, q2, v2, total)
                stage(w, a2, half, 2)
                p3 = friction_call(v3, friction, held, total)
                a3 = aba(model, data, q3, v3, total)
                stage(w, a3, h, 3)
                p4 = friction_call(v4, friction, held, total)
                a4 = aba(model, data, q4, v4, total)
                work += (h / 6.0) * (p1 + 2.0 * p2 + 2.0 * p3 + p4)
            bad = finish(w, a4, h, q_bound, q_out, qd_out, k + 1)
            if bad >= 0:
                exc = _divergence(t + ts, bad, q, qd, q_bound)
                exc.partial = _partial(k + 1, t_out, q_out, qd_out, u_out, applied_out, saturated, work_out,
                                       controller)  # fmt: skip
                raise exc
        if friction is not None:  # without friction the work stays zero: nothing per sample
            work_out[k + 1] = work
    return SimulationResult(t=t_out, q=q_out, qd=qd_out, u=u_out, logs=controller.logs(), applied=applied_out,
                            saturated=saturated, friction_work=work_out)  # fmt: skip
