"""What both closed loops share, once: friction, saturation, the RK4 stages and the delayed measurement.

:func:`amfc_pin.plant.simulator.simulate` (Pinocchio's ABA) calls these through their entry points; the
compiled loop (:mod:`amfc_pin.engine.loop`) calls them from numba. The two differ only in the dynamics call.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numba
import numpy as np

from ..jit import MAT, VEC, lazy_entry_points, njit
from .conditions import measure

TENSOR = numba.float64[:, :, ::1]  # a C-contiguous float64 array of three dimensions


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


# The entry points the Pinocchio loop calls, each made at its first use (amfc_pin.jit.lazy_entry_points).
ENTRY_POINTS = {
    "friction_call": (friction, VEC, MAT, VEC, VEC),
    "saturate_call": (saturate, VEC, VEC, VEC),
    "rk4_stage_call": (rk4_stage, VEC, VEC, VEC, VEC, numba.float64, VEC, VEC),
    "rk4_finish_call": (rk4_finish, *([VEC] * 9), numba.float64, numba.float64),
    "sense_call": (sense, numba.int64, VEC, VEC, TENSOR, numba.float64, numba.int64, TENSOR),
}
__getattr__ = lazy_entry_points(globals(), ENTRY_POINTS)

if TYPE_CHECKING:  # what __getattr__ gives: each kernel's compiled entry point, called with its one signature
    friction_call: Callable[..., float]
    saturate_call: Callable[..., bool]
    rk4_stage_call: Callable[..., None]
    rk4_finish_call: Callable[..., int]
    sense_call: Callable[..., int]
