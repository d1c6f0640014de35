"""Closed-loop simulation: sampled controller, zero-order hold, Pinocchio forward dynamics, RK4."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio

from .controllers.base import Controller
from .errors import AmfcPinError, SimulationDiverged
from .validate import finite_number

DEFAULT_TS = 1e-3  # [s] sampling period (issue: Ts = 1 ms by default; the paper gives none)
DEFAULT_Q_BOUND = 4 * math.pi  # [rad] |q| past two turns from zero is called a divergence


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


def _diverged(t: float, q: np.ndarray, qd: np.ndarray, q_bound: float) -> SimulationDiverged | None:
    bad = ~(np.isfinite(q) & np.isfinite(qd))
    if bad.any():
        j = int(np.argmax(bad))
        return SimulationDiverged(f"simulation diverged at t = {t:.4f} s: joint {j + 1} state is not finite", t, j + 1)
    over = np.abs(q) > q_bound
    if over.any():
        j = int(np.argmax(over))
        return SimulationDiverged(
            f"simulation diverged at t = {t:.4f} s: joint {j + 1} position {q[j]:.3g} rad"
            f" is past the bound ±{q_bound:.3g} rad",
            t,
            j + 1,
        )
    return None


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

    The controller is called at t_k = k·Ts, k = 0 … N (N = round(duration / Ts)); its torque is held
    over [t_k, t_k+1) while the plant is integrated by ``substeps`` fixed RK4 steps of Pinocchio's
    forward dynamics (ABA). No friction.

    Args:
        model: The plant (e.g. :func:`amfc_pin.load_puma600`), the true dynamics.
        controller: Any :class:`~amfc_pin.controllers.base.Controller`.
        duration: Simulated time [s], > 0.
        q0: Initial joint positions [rad].
        qd0: Initial joint velocities [rad/s]; zero by default.
        ts: Sampling period Ts [s], > 0.
        substeps: RK4 steps per sampling period, ≥ 1.
        q_bound: A position with |q_i| above this [rad] stops the run as diverged.

    Raises:
        SimulationDiverged: at the first sample where the state is non-finite or past ``q_bound``,
            or the controller's torque is non-finite; the message names the time and joint.
        AmfcPinError: for a bad argument.
    """
    ts = finite_number(ts, "Ts [s]", minimum=0.0, strict=True)
    duration = finite_number(duration, "duration [s]", minimum=0.0, strict=True)
    if not isinstance(substeps, int) or substeps < 1:
        raise AmfcPinError(f"substeps must be an integer ≥ 1, got {substeps!r}")
    n = model.nv
    q = np.array(q0, dtype=float).reshape(-1)
    qd = np.zeros(n) if qd0 is None else np.array(qd0, dtype=float).reshape(-1)
    if q.shape != (model.nq,) or qd.shape != (n,) or model.nq != n:
        raise AmfcPinError(f"q0 and qd0 must have {n} entries each for this {n}-joint model")
    steps = max(1, round(duration / ts))
    data = model.createData()
    h = ts / substeps

    def accel(qq: np.ndarray, vv: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return pinocchio.aba(model, data, qq, vv, tau).copy()

    t_out = np.arange(steps + 1) * ts
    q_out = np.empty((steps + 1, n))
    qd_out = np.empty((steps + 1, n))
    u_out = np.empty((steps + 1, n))
    controller.reset(q.copy(), qd.copy())
    for k in range(steps + 1):
        t = float(t_out[k])
        q_out[k], qd_out[k] = q, qd
        tau = np.asarray(controller.step(t, q.copy(), qd.copy()), dtype=float)
        bad = ~np.isfinite(tau)
        if bad.any():
            j = int(np.argmax(bad))
            raise SimulationDiverged(
                f"simulation diverged at t = {t:.4f} s: joint {j + 1} torque from {controller.name} is not finite",
                t,
                j + 1,
            )
        u_out[k] = tau
        if k == steps:
            break
        for _ in range(substeps):
            a1 = accel(q, qd, tau)
            q2, v2 = q + 0.5 * h * qd, qd + 0.5 * h * a1
            a2 = accel(q2, v2, tau)
            q3, v3 = q + 0.5 * h * v2, qd + 0.5 * h * a2
            a3 = accel(q3, v3, tau)
            q4, v4 = q + h * v3, qd + h * a3
            a4 = accel(q4, v4, tau)
            q = q + (h / 6.0) * (qd + 2.0 * v2 + 2.0 * v3 + v4)
            qd = qd + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        error = _diverged(t + ts, q, qd, q_bound)
        if error is not None:
            raise error
    return SimulationResult(t=t_out, q=q_out, qd=qd_out, u=u_out, logs=controller.logs())
