"""What both closed loops share, once: friction, saturation, the RK4 stages and the delayed measurement.

:func:`amfc_pin.plant.simulator.simulate` (Pinocchio's ABA) calls these through their entry points; the
compiled loop (:mod:`amfc_pin.engine.loop`) calls them from numba. The two differ only in the dynamics call.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numba
import numpy as np

from ..jit import MAT, TENSOR, VEC, lazy_entry_points, njit
from .conditions import measure

ANY_VEC = numba.float64[:]  # a float64 vector of any strides (a controller's torque, as returned)


@njit
def friction(v: np.ndarray, c: np.ndarray, tau: np.ndarray, total: np.ndarray) -> float:
    """Write tau + τ_f(v) into ``total`` [N·m] and return the friction power τ_f·v [W].

    τ_f = -(B v + Tc⁺ max(σ, 0) + |Tc⁻| min(σ, 0)) with σ = tanh(v / v_s) [N·m].

    ``c`` (≥ 4, n): rows B·G² [N·m·s/rad], |G|·Tc⁺ [N·m], |G|·|Tc⁻| [N·m], 1/v_s [s/rad]
    (:meth:`amfc_pin.plant.drive.Drive.friction_parameters`); further rows are not read.
    """
    power = 0.0
    for i in range(v.shape[0]):
        sigma = np.tanh(v[i] * c[3, i])
        coulomb = c[1, i] * sigma if sigma > 0.0 else c[2, i] * sigma
        f = -(c[0, i] * v[i] + coulomb)
        total[i] = tau[i] + f
        power += f * v[i]
    return power


@njit
def saturate(u: np.ndarray, limit: np.ndarray, applied: np.ndarray) -> bool:
    """Applied = clip(u, -limit, limit) [N·m]; returns whether any |u_i| exceeded its limit."""
    over = False
    for i in range(u.shape[0]):
        ui = u[i]
        lim = limit[i]
        if ui > lim or ui < -lim:
            over = True
        applied[i] = min(max(ui, -lim), lim)
    return over


@njit
def rk4_stage(
    q: np.ndarray, v: np.ndarray, dq: np.ndarray, dv: np.ndarray, h: float, q_out: np.ndarray, v_out: np.ndarray
) -> None:
    """Q_out = q + h·dq, v_out = v + h·dv (an intermediate RK4 point)."""
    for i in range(q.shape[0]):
        q_out[i] = q[i] + h * dq[i]
        v_out[i] = v[i] + h * dv[i]


@njit
def rk4_finish(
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


@njit
def sense(k: int, q: np.ndarray, qd: np.ndarray, noise: np.ndarray, quantum: float, delay: int,
          ring: np.ndarray) -> int:  # fmt: skip
    """Measure sample k into the ring and return the ring slot the law uses: sample max(k - delay, 0).

    ``ring`` (delay + 1, 2, n) holds the last measurements, positions [rad] then velocities [rad/s];
    ``noise`` (2, N+1, n) as :class:`amfc_pin.plant.conditions.Sensor`'s.
    """
    slot = k % (delay + 1)
    measure(q, qd, noise[0, k], noise[1, k], quantum, ring[slot, 0], ring[slot, 1])
    return (k - delay) % (delay + 1) if k >= delay else 0


# --- The Pinocchio loop's steps on one work array (simulate) ------------------------------------
# Rows of the (WORK_ROWS, n) work array: the state, the three inner RK4 points, the first three stages'
# accelerations and the torque held over the period. ``simulate`` hands Pinocchio's ABA views of its
# rows, so a step allocates nothing of its own and each call passes few arrays.
Q, QD, Q2, V2, Q3, V3, Q4, V4, A1, A2, A3, TAU = range(12)
WORK_ROWS = 12


@njit
def hold_torque(k: int, tau: np.ndarray, u_out: np.ndarray, w: np.ndarray) -> int:
    """Record sample k's command ``tau`` [N·m] (float64, any strides) in ``u_out[k]`` and hold it in row TAU.

    Returns the 0-based first joint whose command is not finite, or -1.
    """
    bad = -1
    for i in range(tau.shape[0]):
        u = tau[i]
        u_out[k, i] = u
        w[TAU, i] = u
        if bad < 0 and not np.isfinite(u):
            bad = i
    return bad


@njit
def hold_saturated(k: int, tau: np.ndarray, limit: np.ndarray, u_out: np.ndarray, applied_out: np.ndarray,
                   saturated: np.ndarray, w: np.ndarray) -> int:  # fmt: skip
    """:func:`hold_torque` under a torque limit: ``applied_out[k]`` and row TAU hold ``tau`` :func:`saturate`'d.

    ``saturated[k]`` says whether any |tau_i| exceeded ``limit`` [N·m]. Returns the 0-based first joint
    whose command (before saturation) is not finite, or -1.
    """
    n = tau.shape[0]
    for i in range(n):
        u_out[k, i] = tau[i]
    saturated[k] = saturate(u_out[k], limit, applied_out[k])
    bad = -1
    for i in range(n):
        w[TAU, i] = applied_out[k, i]
        if bad < 0 and not np.isfinite(u_out[k, i]):
            bad = i
    return bad


@njit
def stage_rows(w: np.ndarray, a: np.ndarray, h: float, stage: int) -> None:
    """RK4 stage 1, 2 or 3 of the work array: from its velocity row and ABA's ``a``, the next point; keeps ``a``.

    :func:`rk4_stage` on rows (Q, QD, velocity, a) → the next (position, velocity) rows: stage 1 from QD
    to (Q2, V2), 2 from V2 to (Q3, V3), 3 from V3 to (Q4, V4); ``a`` is kept in row A1, A2 or A3.
    """
    velocity = 2 * stage - 1
    rk4_stage(w[Q], w[QD], w[velocity], a, h, w[velocity + 1], w[velocity + 2])
    keep = A1 + stage - 1
    for i in range(a.shape[0]):
        w[keep, i] = a[i]


@njit
def finish_rows(w: np.ndarray, a4: np.ndarray, h: float, q_bound: float, q_out: np.ndarray, qd_out: np.ndarray,
                row: int) -> int:  # fmt: skip
    """:func:`rk4_finish` of the work array's rows and ``a4``; the new state also goes to row ``row`` of the outputs."""
    bad = rk4_finish(w[Q], w[QD], w[V2], w[V3], w[V4], w[A1], w[A2], w[A3], a4, h, q_bound)
    for i in range(a4.shape[0]):
        q_out[row, i] = w[Q, i]
        qd_out[row, i] = w[QD, i]
    return bad


# The entry points the Pinocchio loop calls, each made at its first use (amfc_pin.jit.lazy_entry_points).
ENTRY_POINTS = {
    "friction_call": (friction, VEC, MAT, VEC, VEC),
    "sense_call": (sense, numba.int64, VEC, VEC, TENSOR, numba.float64, numba.int64, TENSOR),
    "hold_torque_call": (hold_torque, numba.int64, ANY_VEC, MAT, MAT),
    "hold_saturated_call": (hold_saturated, numba.int64, ANY_VEC, VEC, MAT, MAT, numba.boolean[::1], MAT),
    "stage_rows_call": (stage_rows, MAT, VEC, numba.float64, numba.int64),
    "finish_rows_call": (finish_rows, MAT, VEC, numba.float64, numba.float64, MAT, MAT, numba.int64),
}
__getattr__ = lazy_entry_points(globals(), ENTRY_POINTS)

if TYPE_CHECKING:  # what __getattr__ gives: each kernel's compiled entry point, called with its one signature
    friction_call: Callable[..., float]
    sense_call: Callable[..., int]
    hold_torque_call: Callable[..., int]
    hold_saturated_call: Callable[..., int]
    stage_rows_call: Callable[..., None]
    finish_rows_call: Callable[..., int]
