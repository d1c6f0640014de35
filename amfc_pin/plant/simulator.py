"""Closed-loop simulation: sampled controller, zero-order hold, Pinocchio forward dynamics, RK4."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
import pinocchio

from ..control.base import Controller
from ..errors import AmfcPinError, SimulationDiverged
from ..jit import VEC, entry_point, njit
from ..validate import finite_number, integer, short, whole_periods

DEFAULT_TS = 1e-3  # [s] sampling period (issue: Ts = 1 ms by default; the paper gives none)
DEFAULT_Q_BOUND = 4 * math.pi  # [rad] |q| past two turns from zero is called a divergence
MAX_SAMPLES = 200_000  # duration / Ts above this is refused: ~1.3 kB of arrays and logs per sample, ~3 s per run


@dataclass(frozen=True)
class SimulationResult:
    """Time series of one closed-loop run, sampled at the controller's calls.

    Attributes:
        t: Sample times, shape (N+1,) [s].
        q: Joint positions, shape (N+1, n) [rad].
        qd: Joint velocities, shape (N+1, n) [rad/s].
        u: Torque the controller returned at each sample, shape (N+1, n) [N·m].
        logs: Whatever the controller recorded, each of first dimension N+1.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    logs: dict[str, np.ndarray] = field(default_factory=dict)


@njit
def _rk4_stage(
    q: np.ndarray, v: np.ndarray, dq: np.ndarray, dv: np.ndarray, h: float, q_out: np.ndarray, v_out: np.ndarray
) -> None:
    """q_out = q + h·dq, v_out = v + h·dv (an intermediate RK4 point)."""
    for i in range(q.shape[0]):
        q_out[i] = q[i] + h * dq[i]
        v_out[i] = v[i] + h * dv[i]


@njit
def _rk4_finish(
    q: np.ndarray, v: np.ndarray, v2: np.ndarray, v3: np.ndarray, v4: np.ndarray,
    a1: np.ndarray, a2: np.ndarray, a3: np.ndarray, a4: np.ndarray, h: float, q_bound: float,
) -> int:  # fmt: skip
    """Advance (q, v) in place by the RK4 weights; return -1, or the 0-based first bad joint.

    A joint is bad when its position or velocity is non-finite or |q| exceeds ``q_bound`` [rad].
    """
    bad = -1
    w = h / 6.0
    for i in range(q.shape[0]):
        q[i] = q[i] + w * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        v[i] = v[i] + w * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
        if bad < 0 and not (np.isfinite(q[i]) and np.isfinite(v[i]) and abs(q[i]) <= q_bound):
            bad = i
    return bad


_rk4_stage_call = entry_point(_rk4_stage, VEC, VEC, VEC, VEC, numba.float64, VEC, VEC)
_rk4_finish_call = entry_point(_rk4_finish, *([VEC] * 9), numba.float64, numba.float64)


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
) -> SimulationResult:
    """Run ``controller`` on the plant ``model`` for ``duration``.

    The controller is called at t_k = k·Ts, k = 0 … N (N = duration / Ts, a whole number); its torque is held
    over [t_k, t_k+1) while the plant is integrated by ``substeps`` fixed RK4 steps of Pinocchio's
    forward dynamics (ABA). No friction.

    Args:
        model: The plant (e.g. :func:`amfc_pin.load_puma600`), the true dynamics.
        controller: Any :class:`~amfc_pin.control.base.Controller`.
        duration: Simulated time [s], > 0: a whole number N of sampling periods, 1 ≤ N ≤ 200 000.
        q0: Initial joint positions [rad].
        qd0: Initial joint velocities [rad/s]; zero by default.
        ts: Sampling period Ts [s], > 0.
        substeps: RK4 steps per sampling period, ≥ 1.
        q_bound: A position with |q_i| above this [rad] stops the run as diverged.

    Raises:
        SimulationDiverged: at the first sample where the state is non-finite or past ``q_bound``,
            or the controller's torque is non-finite; the message names the time and joint.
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
    ts = finite_number(ts, "Ts [s]", minimum=0.0, strict=True)
    duration = finite_number(duration, "duration [s]", minimum=0.0, strict=True)
    substeps = integer(substeps, "substeps", minimum=1)
    q_bound = finite_number(q_bound, "q bound [rad]", minimum=0.0, strict=True)
    n = model.nv
    if model.nq != n:
        raise AmfcPinError(f"the model has nq = {model.nq}, nv = {n}; a model of revolute joints (nq = nv) is needed")
    q = _joint_vector(q0, n, "q0 (initial positions [rad])")
    qd = np.zeros(n) if qd0 is None else _joint_vector(qd0, n, "qd0 (initial velocities [rad/s])")
    steps = whole_periods(duration, ts, MAX_SAMPLES)
    data = model.createData()
    h = ts / substeps
    aba = pinocchio.aba

    t_out = np.arange(steps + 1) * ts
    q_out = np.empty((steps + 1, n))
    qd_out = np.empty((steps + 1, n))
    u_out = np.empty((steps + 1, n))
    q2, q3, q4 = np.empty(n), np.empty(n), np.empty(n)
    v2, v3, v4 = np.empty(n), np.empty(n), np.empty(n)
    shape = (n,)
    controller.reset(q.copy(), qd.copy())
    for k in range(steps + 1):
        t = float(t_out[k])
        q_out[k] = q
        qd_out[k] = qd
        out = controller.step(t, q_out[k], qd_out[k])
        try:
            tau = np.asarray(out, dtype=float)
        except (TypeError, ValueError) as exc:
            raise AmfcPinError(f"controller {controller.name!r} returned a torque that is not numbers: {exc}") from None
        if tau.shape != shape:
            raise AmfcPinError(
                f"controller {controller.name!r} returned a torque of shape {tau.shape} at t = {t:.4f} s;"
                f" the {n}-joint model needs shape ({n},) [N·m]"
            )
        u_out[k] = tau
        if not np.isfinite(tau).all():
            j = int(np.argmax(~np.isfinite(tau)))
            raise SimulationDiverged(
                f"simulation diverged at t = {t:.4f} s: joint {j + 1} torque from {controller.name} is not finite",
                t,
                j + 1,
            )
        if k == steps:
            break
        for _ in range(substeps):
            a1 = aba(model, data, q, qd, tau)
            _rk4_stage_call(q, qd, qd, a1, 0.5 * h, q2, v2)
            a2 = aba(model, data, q2, v2, tau)
            _rk4_stage_call(q, qd, v2, a2, 0.5 * h, q3, v3)
            a3 = aba(model, data, q3, v3, tau)
            _rk4_stage_call(q, qd, v3, a3, h, q4, v4)
            a4 = aba(model, data, q4, v4, tau)
            bad = _rk4_finish_call(q, qd, v2, v3, v4, a1, a2, a3, a4, h, q_bound)
            if bad >= 0:
                raise _divergence(t + ts, bad, q, qd, q_bound)
    return SimulationResult(t=t_out, q=q_out, qd=qd_out, u=u_out, logs=controller.logs())
