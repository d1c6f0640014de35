"""Per-step arithmetic of every controller, outside Pinocchio, as scalar loops.

Plain Python compiled by numba; the uncompiled source runs the same lines on counting scalars for
Table IV, so kernels write into given arrays and allocate nothing. docs/architecture.md.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numba
import numpy as np

from ..dynamics.chain import V_BIAS, V_ZERO, _crba, _rnea, _rotations, work_views
from ..errors import AmfcPinError
from ..jit import MAT, TENSOR, VEC, lazy_entry_points, njit
from ..validate import short


@njit
def amfc_law(
    q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray, state: np.ndarray, u: np.ndarray
) -> None:
    """Decoupled AMFC law, eqs. (5)-(11) with diagonal design matrices, one loop per joint.

    Per joint i:
        e = x - y (eq. 5); v_i = h_p e_p + h_v e_v (eq. 7, H = B_mᵀP per joint);
        for each signal s ∈ {position q_i, velocity q̇_i, command r_i}:
            w = v_i·s;  k_s += a_s·w (integral term, rectangle rule);
            gain_s = k_s + b_s·w (proportional term);
        u_i = Σ_s gain_s · s (eq. 6).

    Args:
        q: Measured positions [rad], shape (n,).
        qd: Measured velocities [rad/s], shape (n,).
        x: Reference-model state [positions; velocities], shape (2n,).
        r: Command [rad], shape (n,).
        c: Constants, shape (8, n), rows h_p, h_v, a_p, a_v, a_r, b_p, b_v, b_r: H's per-joint
            entries, a = Ts·F·G (Ts·M·N for the command) and b = F'·G (M'·N).
        state: Shape (6, n), updated in place. Rows 0-2 are the integral state of the position,
            velocity and command gains, *including* the fixed gains (-K_y, +K_r): eqs. (8)-(9)'s
            ΔK(0) term, so the fixed part costs no addition per step. Rows 3-5 receive this step's
            total gains (-K_y + ΔK_y)_ii, (-K_y + ΔK_y)_i(n+i), (K_r + ΔK_r)_ii, for the logs
            (stores only, no arithmetic; one array rather than two saves an argument per call).
        u: Output torque [N·m], shape (n,).
    """
    n = q.shape[0]
    for i in range(n):
        yp = q[i]
        yv = qd[i]
        ri = r[i]
        vi = c[0, i] * (x[i] - yp) + c[1, i] * (x[n + i] - yv)
        wp = vi * yp
        wv = vi * yv
        wr = vi * ri
        kp = state[0, i] + c[2, i] * wp
        kv = state[1, i] + c[3, i] * wv
        kr = state[2, i] + c[4, i] * wr
        state[0, i] = kp
        state[1, i] = kv
        state[2, i] = kr
        gp = kp + c[5, i] * wp
        gv = kv + c[6, i] * wv
        gr = kr + c[7, i] * wr
        state[3, i] = gp
        state[4, i] = gv
        state[5, i] = gr
        u[i] = gp * yp + gv * yv + gr * ri


@njit
def amfc_law_logged(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray, state: np.ndarray,
                    u: np.ndarray, log: np.ndarray, row: int, conditional: bool) -> None:  # fmt: skip
    """:func:`amfc_law` (:func:`amfc_conditional_law` if ``conditional``), then its gains into ``log[row]``.

    ``log`` (., 3, n) receives ``state``'s rows 3-5, the gains this step used: the Pinocchio loop's one
    call per step for the law and its log.
    """
    if conditional:
        amfc_conditional_law(q, qd, x, r, c, state, u)
    else:
        amfc_law(q, qd, x, r, c, state, u)
    for s in range(3):
        for i in range(q.shape[0]):
            log[row, s, i] = state[3 + s, i]


ANTI_WINDUP = ("off", "conditional")
"""The adaptive laws' anti-windup options: ``off`` (the paper's law) or ``conditional`` integration."""
ANTI_WINDUP_FLAG = {
    "flag": "--anti-windup",
    "kind": "choice",
    "choices": ANTI_WINDUP,
    "help": "adaptive law's anti-windup: off (the paper's law) or conditional integration, which tells the"
    " controller the torque limit (off)",
}
"""Design-field metadata shared by ``amfc`` and ``slotine-li``: one flag sets both adaptive laws' anti-windup."""


def anti_windup_limit(mode: str, torque_limit: object, n: int, who: str) -> np.ndarray | None:
    """τ_max [N·m] (n,) for conditional integration, checked; None for ``off`` (which is told no limit).

    Raises:
        AmfcPinError: naming ``anti_windup``, if ``conditional`` has no torque limit (or one of the
            wrong size or sign), or ``off`` is given one.
    """
    if mode == "off":
        if torque_limit is not None:
            raise AmfcPinError(f"{who}: a torque limit is told only to anti_windup 'conditional'; this design is 'off'")
        return None
    if torque_limit is None:
        raise AmfcPinError(f"{who}: anti_windup {mode!r} needs a torque limit (--torque-limit rated or N1,…,Nn);"
                           " this run has none")  # fmt: skip
    try:
        limit = np.array(torque_limit, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise AmfcPinError(
            f"{who}: anti_windup's torque limit must be {n} numbers [N·m], got {short(torque_limit)}"
        ) from None
    if limit.shape != (n,) or np.any(np.isnan(limit)) or np.any(limit <= 0.0):
        raise AmfcPinError(f"{who}: anti_windup's torque limit needs {n} values > 0 [N·m], got {short(torque_limit)}")
    return np.ascontiguousarray(limit)


@njit
def amfc_conditional_law(
    q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray, state: np.ndarray, u: np.ndarray
) -> None:
    """:func:`amfc_law` with conditional integration: a joint's integral increment waits while it winds up.

    Per joint i, as :func:`amfc_law`, the increments of the integral parts of ΔK_y,ii, ΔK_y,i(n+i) and
    ΔK_r,ii (a_s·w for s ∈ {q_i, q̇_i, r_i}) give the command u_i* and its share δ_i = Σ_s a_s·w·s of it.
    If |u_i*| ≥ τ_max,i and δ_i·u_i* > 0 (the increment pushes u_i further into saturation), the
    increments are not applied: the integral state keeps its value and u_i is eq. (6) with the
    proportional terms alone moving. Otherwise the step is :func:`amfc_law`'s, to the bit.

    Args:
        q: Measured positions [rad], shape (n,).
        qd: Measured velocities [rad/s], shape (n,).
        x: Reference-model state [positions; velocities], shape (2n,).
        r: Command [rad], shape (n,).
        c: Constants, shape (9, n): :func:`amfc_law`'s eight rows, then τ_max [N·m] per joint.
        state: As :func:`amfc_law`'s, shape (6, n), updated in place.
        u: Output torque [N·m], shape (n,).
    """
    n = q.shape[0]
    for i in range(n):
        yp = q[i]
        yv = qd[i]
        ri = r[i]
        vi = c[0, i] * (x[i] - yp) + c[1, i] * (x[n + i] - yv)
        wp = vi * yp
        wv = vi * yv
        wr = vi * ri
        dp = c[2, i] * wp
        dv = c[3, i] * wv
        dr = c[4, i] * wr
        kp = state[0, i] + dp
        kv = state[1, i] + dv
        kr = state[2, i] + dr
        gp = kp + c[5, i] * wp
        gv = kv + c[6, i] * wv
        gr = kr + c[7, i] * wr
        ui = gp * yp + gv * yv + gr * ri
        if abs(ui) >= c[8, i] and (dp * yp + dv * yv + dr * ri) * ui > 0.0:
            kp = state[0, i]
            kv = state[1, i]
            kr = state[2, i]
            gp = kp + c[5, i] * wp
            gv = kv + c[6, i] * wv
            gr = kr + c[7, i] * wr
            ui = gp * yp + gv * yv + gr * ri
        state[0, i] = kp
        state[1, i] = kv
        state[2, i] = kr
        state[3, i] = gp
        state[4, i] = gv
        state[5, i] = gr
        u[i] = ui


@njit
def reference_update(x: np.ndarray, r_now: np.ndarray, r_next: np.ndarray, c: np.ndarray, x_out: np.ndarray) -> None:
    """Reference model one sampling period on, eq. (4) discretized exactly, joint by joint.

    ``c`` (8, n) from :meth:`ReferenceModel.per_joint_coefficients`; writes ``x_out`` (2n,).
    """
    n = r_now.shape[0]
    for i in range(n):
        xp = x[i]
        xv = x[n + i]
        x_out[i] = c[0, i] * xp + c[1, i] * xv + c[4, i] * r_now[i] + c[5, i] * r_next[i]
        x_out[n + i] = c[2, i] * xp + c[3, i] * xv + c[6, i] * r_now[i] + c[7, i] * r_next[i]


@njit
def reference_run(states: np.ndarray, commands: np.ndarray, c: np.ndarray, first: int, last: int) -> None:
    """Rows ``first`` … ``last - 1`` of ``states`` (., 2n), each :func:`reference_update` of the row before.

    Row k is x_k [rad, rad/s], from x_{k-1}, r_{k-1} and r_k (rows of ``commands`` (., n) [rad]); ``c`` as
    :func:`reference_update`'s.
    """
    for k in range(first, last):
        reference_update(states[k - 1], commands[k - 1], commands[k], c, states[k])


@njit
def tracking_acceleration(
    q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray, a_out: np.ndarray
) -> None:
    """Desired acceleration of the model-based baselines: ẍ + K_v ė + K_p e [rad/s²].

    ẍ = ω²(r - x) - 2ζω ẋ is the reference model's own acceleration (eq. 3), e = x - q and
    ė = ẋ - q̇. ``c`` has shape (4, n), rows ω², 2ζω, K_p, K_v. Writes ``a_out`` (n,).
    """
    n = q.shape[0]
    for i in range(n):
        xp = x[i]
        xv = x[n + i]
        a_out[i] = c[0, i] * (r[i] - xp) - c[1, i] * xv + c[3, i] * (xv - qd[i]) + c[2, i] * (xp - q[i])


@njit
def mass_times_plus(m: np.ndarray, a: np.ndarray, b: np.ndarray, u: np.ndarray) -> None:
    """U = M a + b for symmetric M (n, n) [N·m]."""
    n = a.shape[0]
    for i in range(n):
        acc = b[i]
        for j in range(n):
            acc = acc + m[i, j] * a[j]
        u[i] = acc


# --- Slotine-Li, passivity, PD + gravity ---------------------------------------------------------
# Per joint i: e = x_i - q_i, ė = ẋ_i - q̇_i, ẍ = ω²(r - x) - 2ζω ẋ (the reference model's own
# acceleration, eq. 3), q̇_r = ẋ + Λ e, q̈_r = ẍ + Λ ė and s = q̇ - q̇_r = -(ė + Λ e).


@njit
def sliding_reference(
    q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray, out: np.ndarray
) -> None:
    """Reference velocity, reference acceleration and sliding variable: 4 mult., 7 add. per joint.

    Args:
        q: Measured positions [rad], shape (n,).
        qd: Measured velocities [rad/s], shape (n,).
        x: Reference-model state [rad; rad/s], shape (2n,).
        r: Command [rad], shape (n,).
        c: Constants, shape (3, n), rows ω² [1/s²], 2ζω [1/s], Λ [1/s].
        out: Shape (3, n), rows q̇_r [rad/s], q̈_r [rad/s²], s [rad/s].
    """
    n = q.shape[0]
    for i in range(n):
        xp = x[i]
        xv = x[n + i]
        lam = c[2, i]
        qd_r = xv + lam * (xp - q[i])
        out[0, i] = qd_r
        out[1, i] = c[0, i] * (r[i] - xp) - c[1, i] * xv + lam * (xv - qd[i])
        out[2, i] = qd[i] - qd_r


@njit
def sliding_reference_halves(
    q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray, out: np.ndarray
) -> None:
    """What the two-call Pinocchio form needs: q̈_r, s, v₊ = ½(q̇ + q̇_r), v₋ = ½(q̇ - q̇_r).

    Same constants as :func:`sliding_reference`. ``out`` has shape (4, n), rows q̈_r [rad/s²],
    s [rad/s], v₊ [rad/s], v₋ [rad/s] (v₋ = ½s, v₊ = q̇ - ½s). 5 mult., 8 add. per joint.
    """
    n = q.shape[0]
    for i in range(n):
        xp = x[i]
        xv = x[n + i]
        lam = c[2, i]
        s = qd[i] - (xv + lam * (xp - q[i]))
        half = 0.5 * s
        out[0, i] = c[0, i] * (r[i] - xp) - c[1, i] * xv + lam * (xv - qd[i])
        out[1, i] = s
        out[2, i] = qd[i] - half
        out[3, i] = half


@njit
def damped(tau: np.ndarray, s: np.ndarray, k_d: np.ndarray, u: np.ndarray) -> None:
    """U = τ - K_D s [N·m] (diagonal K_D [N·m·s/rad]): 1 mult., 1 add. per joint."""
    for i in range(tau.shape[0]):
        u[i] = tau[i] - k_d[i] * s[i]


@njit
def damped_difference(tau_a: np.ndarray, tau_b: np.ndarray, s: np.ndarray, k_d: np.ndarray, u: np.ndarray) -> None:
    """U = τ_a - τ_b - K_D s [N·m]: the passivity torque from two RNEA calls."""
    for i in range(tau_a.shape[0]):
        u[i] = tau_a[i] - tau_b[i] - k_d[i] * s[i]


@njit
def slotine_li_law(
    y_a: np.ndarray, y_b: np.ndarray, s: np.ndarray, k_d: np.ndarray, gain: np.ndarray, theta: np.ndarray, u: np.ndarray
) -> None:
    """Slotine-Li's torque and adaptation from two regressor calls; Y_SL = Y_a - Y_b is never stored.

    u = Y_SL θ̂ - K_D s with the current θ̂, then θ̂ ← θ̂ - Ts Γ Y_SLᵀ s (explicit Euler, the same
    Y_SL and s). Only the blocks a serial chain fills are read: joint i's row of link k's ten
    columns is zero for k < i (link k does not move with joint i), and Pinocchio leaves it so.

    Args:
        y_a: Regressor Y(q, v₊, q̈_r) of the believed model, shape (n, 10n).
        y_b: Regressor Y₀(q, v₋, 0) of the same model without gravity, shape (n, 10n).
        s: Sliding variable [rad/s], shape (n,).
        k_d: Diagonal of K_D [N·m·s/rad], shape (n,).
        gain: Diagonal of Ts·Γ, shape (10n,).
        theta: θ̂ (Pinocchio's dynamic parameters, ten per link), shape (10n,), updated in place.
        u: Output torque [N·m], shape (n,).
    """
    n = s.shape[0]
    for i in range(n):
        u[i] = -k_d[i] * s[i]
    for k in range(n):
        for j in range(10 * k, 10 * k + 10):
            th = theta[j]
            y = y_a[0, j] - y_b[0, j]
            u[0] = u[0] + y * th
            grad = y * s[0]
            for i in range(1, k + 1):
                y = y_a[i, j] - y_b[i, j]
                u[i] = u[i] + y * th
                grad = grad + y * s[i]
            theta[j] = th - gain[j] * grad


@njit
def slotine_li_conditional_law(
    y_a: np.ndarray, y_b: np.ndarray, s: np.ndarray, k_d: np.ndarray, gain: np.ndarray, theta: np.ndarray,
    limit: np.ndarray, s_used: np.ndarray, u: np.ndarray,
) -> None:  # fmt: skip
    """:func:`slotine_li_law` with conditional integration: saturated joints pushing out leave θ̂'s update.

    u = Y_SL θ̂ - K_D s with the current θ̂, as :func:`slotine_li_law`; then s̃_i = 0 on each joint with
    |u_i| ≥ τ_max,i and s_i·u_i < 0 (its own term -Ts Γ Y_SL,iᵀ s_i would move the next u_i by
    -Ts s_i Y_SL,i Γ Y_SL,iᵀ, further out), s̃_i = s_i elsewhere, and θ̂ ← θ̂ - Ts Γ Y_SLᵀ s̃.

    Args:
        y_a: As :func:`slotine_li_law`.
        y_b: As :func:`slotine_li_law`.
        s: Sliding variable [rad/s], shape (n,).
        k_d: Diagonal of K_D [N·m·s/rad], shape (n,).
        gain: Diagonal of Ts·Γ, shape (10n,).
        theta: θ̂, shape (10n,), updated in place.
        limit: τ_max [N·m] per joint, shape (n,).
        s_used: Output: s̃ [rad/s], shape (n,).
        u: Output torque [N·m], shape (n,).
    """
    n = s.shape[0]
    for i in range(n):
        u[i] = -k_d[i] * s[i]
    for k in range(n):
        for j in range(10 * k, 10 * k + 10):
            th = theta[j]
            for i in range(k + 1):
                u[i] = u[i] + (y_a[i, j] - y_b[i, j]) * th
    for i in range(n):
        s_used[i] = 0.0 if abs(u[i]) >= limit[i] and s[i] * u[i] < 0.0 else s[i]
    for k in range(n):
        for j in range(10 * k, 10 * k + 10):
            grad = (y_a[0, j] - y_b[0, j]) * s_used[0]
            for i in range(1, k + 1):
                grad = grad + (y_a[i, j] - y_b[i, j]) * s_used[i]
            theta[j] = theta[j] - gain[j] * grad


@njit
def pd_gravity(q: np.ndarray, qd: np.ndarray, x: np.ndarray, c: np.ndarray, g: np.ndarray, u: np.ndarray) -> None:
    """U = K_p (x - q) + K_d (ẋ - q̇) + ĝ(q) [N·m]: 2 mult., 4 add. per joint.

    ``c`` has shape (2, n), rows K_p [N·m/rad], K_d [N·m·s/rad]; ``g`` is ĝ(q) [N·m].
    """
    n = q.shape[0]
    for i in range(n):
        u[i] = c[0, i] * (x[i] - q[i]) + c[1, i] * (x[n + i] - qd[i]) + g[i]


# --- Compiled steps: kernel(q, qd, x, r, constants, state, chain, work, u) ------------------------
# The one signature of :class:`amfc_pin.control.registry.CompiledStep`, which the compiled closed loop
# calls blind. Model-based steps carve the chain's work arrays out of ``work``
# (:func:`amfc_pin.dynamics.chain.work_views`) and use the scratch after them.


@njit
def amfc_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray, state: np.ndarray,
              chain: np.ndarray, work: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """The decoupled AMFC: :func:`amfc_law` (no chain, no scratch)."""
    amfc_law(q, qd, x, r, c, state, u)


@njit
def amfc_conditional_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray,
                          state: np.ndarray, chain: np.ndarray, work: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """The decoupled AMFC with conditional integration: :func:`amfc_conditional_law`."""
    amfc_conditional_law(q, qd, x, r, c, state, u)


def full_amfc_work_size(n: int) -> int:
    """Scratch values of :func:`full_amfc_step` for n joints: y, v, G y, N r, W_y, W_r."""
    return 6 * n + 3 * n * n


@njit
def full_amfc_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray, state: np.ndarray,
                   chain: np.ndarray, work: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """The full-matrix AMFC, eqs. (5)-(11): u = (-K_y + ΔK_y) y + (K_r + ΔK_r) r.

    v = H (x - y); W_y = (v (G y)ᵀ) ∘ mask_y, W_r = (v (N r)ᵀ) ∘ mask_r; ΔK_y = Ts Σ F W_y + F' W_y and
    ΔK_r = Ts Σ M W_r + M' W_r (the sums are the integral state, updated first).

    Args:
        q: Measured positions [rad], shape (n,).
        qd: Measured velocities [rad/s], shape (n,).
        x: Reference-model state [rad; rad/s], shape (2n,).
        r: Command [rad], shape (n,).
        c: Constants, shape (9n + 1, 2n), row blocks of n rows: H; G (2n rows); [F | N]; [F' | M];
            [M' | K_r]; -K_y; mask_y; [mask_r | 0]; then one row [Ts, 0, …].
        state: Shape (2n, 2n): rows 0 … n-1 the integral part of ΔK_y, rows n … 2n-1 [that of ΔK_r | 0].
        chain: Not used (the AMFC uses no model in its step).
        work: :func:`full_amfc_work_size` values of scratch.
        u: Output torque [N·m], shape (n,).
    """
    n = q.shape[0]
    m = 2 * n
    y = work[:m]
    v = work[m : m + n]
    gy = work[m + n : 2 * m + n]
    nr = work[2 * m + n : 3 * m]
    wy = work[3 * m : 3 * m + n * m].reshape((n, m))
    wr = work[3 * m + n * m : 3 * m + n * m + n * n].reshape((n, n))
    ts = c[9 * n, 0]
    for i in range(n):
        y[i] = q[i]
        y[n + i] = qd[i]
    for i in range(n):
        acc = 0.0
        for j in range(m):
            acc += c[i, j] * (x[j] - y[j])
        v[i] = acc
    for i in range(m):
        acc = 0.0
        for j in range(m):
            acc += c[n + i, j] * y[j]
        gy[i] = acc
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += c[3 * n + i, n + j] * r[j]
        nr[i] = acc
    for i in range(n):
        for j in range(m):
            wy[i, j] = v[i] * gy[j] * c[7 * n + i, j]
        for j in range(n):
            wr[i, j] = v[i] * nr[j] * c[8 * n + i, j]
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += c[3 * n + i, k] * wy[k, j]
            state[i, j] += ts * acc
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += c[4 * n + i, n + k] * wr[k, j]
            state[n + i, j] += ts * acc
    for i in range(n):
        total = 0.0
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += c[4 * n + i, k] * wy[k, j]
            total += (c[6 * n + i, j] + state[i, j] + acc) * y[j]
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += c[5 * n + i, k] * wr[k, j]
            total += (c[5 * n + i, n + j] + state[n + i, j] + acc) * r[j]
        u[i] = total


def full_amfc_conditional_work_size(n: int) -> int:
    """Scratch of :func:`full_amfc_conditional_step`: :func:`full_amfc_work_size`'s, then one row's increments."""
    return full_amfc_work_size(n) + 3 * n


@njit
def full_amfc_conditional_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray,
                               state: np.ndarray, chain: np.ndarray, work: np.ndarray,
                               u: np.ndarray) -> None:  # fmt: skip
    """:func:`full_amfc_step` with conditional integration, row by row of ΔK_y and ΔK_r.

    Row i of the gains drives u_i alone. Its integral increments Ts (F W_y)_i and Ts (M W_r)_i give the
    command u_i* and its share δ_i = Ts (F W_y)_i y + Ts (M W_r)_i r. If |u_i*| ≥ τ_max,i and δ_i·u_i* > 0,
    row i's integral parts keep their values and u_i is eq. (6) with the proportional terms alone moving.

    Args:
        q: Measured positions [rad], shape (n,).
        qd: Measured velocities [rad/s], shape (n,).
        x: Reference-model state [rad; rad/s], shape (2n,).
        r: Command [rad], shape (n,).
        c: Constants, shape (9n + 2, 2n): :func:`full_amfc_step`'s, then one row [τ_max [N·m] per joint, 0, …].
        state: As :func:`full_amfc_step`'s, updated in place.
        chain: Not used.
        work: :func:`full_amfc_conditional_work_size` values of scratch.
        u: Output torque [N·m], shape (n,).
    """
    n = q.shape[0]
    m = 2 * n
    y = work[:m]
    v = work[m : m + n]
    gy = work[m + n : 2 * m + n]
    nr = work[2 * m + n : 3 * m]
    wy = work[3 * m : 3 * m + n * m].reshape((n, m))
    wr = work[3 * m + n * m : 3 * m + n * m + n * n].reshape((n, n))
    inc = work[3 * m + n * m + n * n : 3 * m + n * m + n * n + m + n]
    ts = c[9 * n, 0]
    for i in range(n):
        y[i] = q[i]
        y[n + i] = qd[i]
    for i in range(n):
        acc = 0.0
        for j in range(m):
            acc += c[i, j] * (x[j] - y[j])
        v[i] = acc
    for i in range(m):
        acc = 0.0
        for j in range(m):
            acc += c[n + i, j] * y[j]
        gy[i] = acc
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += c[3 * n + i, n + j] * r[j]
        nr[i] = acc
    for i in range(n):
        for j in range(m):
            wy[i, j] = v[i] * gy[j] * c[7 * n + i, j]
        for j in range(n):
            wr[i, j] = v[i] * nr[j] * c[8 * n + i, j]
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += c[3 * n + i, k] * wy[k, j]
            inc[j] = ts * acc
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += c[4 * n + i, n + k] * wr[k, j]
            inc[m + j] = ts * acc
        total = 0.0
        fixed = 0.0
        push = 0.0
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += c[4 * n + i, k] * wy[k, j]
            total += (c[6 * n + i, j] + (state[i, j] + inc[j]) + acc) * y[j]
            fixed += (c[6 * n + i, j] + state[i, j] + acc) * y[j]
            push += inc[j] * y[j]
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += c[5 * n + i, k] * wr[k, j]
            total += (c[5 * n + i, n + j] + (state[n + i, j] + inc[m + j]) + acc) * r[j]
            fixed += (c[5 * n + i, n + j] + state[n + i, j] + acc) * r[j]
            push += inc[m + j] * r[j]
        if abs(total) >= c[9 * n + 1, i] and push * total > 0.0:
            u[i] = fixed
        else:
            for j in range(m):
                state[i, j] += inc[j]
            for j in range(n):
                state[n + i, j] += inc[m + j]
            u[i] = total


@njit
def computed_torque_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray,
                         state: np.ndarray, chain: np.ndarray, work: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """U = M̂(q) a + b̂(q, q̇), a = :func:`tracking_acceleration`; CRBA and RNEA on the believed ``chain``."""
    n = q.shape[0]
    w, mm, v, rest = work_views(work, n)
    a = rest[:n]
    tracking_acceleration(q, qd, x, r, c, a)
    _rotations(chain, w, q)
    _rnea(chain, w, q, qd, v[V_ZERO], True, v[V_BIAS])
    _crba(chain, w, mm)
    mass_times_plus(mm, a, v[V_BIAS], u)


@njit
def newton_euler_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray,
                      state: np.ndarray, chain: np.ndarray, work: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """U = RNEÂ(q, q̇, a), a = :func:`tracking_acceleration`, on the believed ``chain``."""
    n = q.shape[0]
    w, _mm, _v, rest = work_views(work, n)
    a = rest[:n]
    tracking_acceleration(q, qd, x, r, c, a)
    _rotations(chain, w, q)
    _rnea(chain, w, q, qd, a, True, u)


@njit
def pd_gravity_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray,
                    state: np.ndarray, chain: np.ndarray, work: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """:func:`pd_gravity` with ĝ(q) = RNEÂ(q, 0, 0) on the believed ``chain``."""
    n = q.shape[0]
    w, _mm, v, _rest = work_views(work, n)
    _rotations(chain, w, q)
    _rnea(chain, w, q, v[V_ZERO], v[V_ZERO], True, v[V_BIAS])
    pd_gravity(q, qd, x, c, v[V_BIAS], u)


# The entry points hot loops call, each made at its first use (amfc_pin.jit.lazy_entry_points): a run loads
# only the kernels of its controller, and none before it starts.
ENTRY_POINTS = {
    "amfc_law_call": (amfc_law, VEC, VEC, VEC, VEC, MAT, MAT, VEC),
    "amfc_law_logged_call": (amfc_law_logged, VEC, VEC, VEC, VEC, MAT, MAT, VEC, TENSOR, numba.int64, numba.boolean),
    "reference_update_call": (reference_update, VEC, VEC, VEC, MAT, VEC),
    "reference_run_call": (reference_run, MAT, MAT, MAT, numba.int64, numba.int64),
    "tracking_acceleration_call": (tracking_acceleration, VEC, VEC, VEC, VEC, MAT, VEC),
    "mass_times_plus_call": (mass_times_plus, MAT, VEC, VEC, VEC),
    "sliding_reference_call": (sliding_reference, VEC, VEC, VEC, VEC, MAT, MAT),
    "sliding_reference_halves_call": (sliding_reference_halves, VEC, VEC, VEC, VEC, MAT, MAT),
    "damped_call": (damped, VEC, VEC, VEC, VEC),
    "damped_difference_call": (damped_difference, VEC, VEC, VEC, VEC, VEC),
    "slotine_li_law_call": (slotine_li_law, MAT, MAT, VEC, VEC, VEC, VEC, VEC),
    "slotine_li_conditional_law_call": (slotine_li_conditional_law, MAT, MAT, VEC, VEC, VEC, VEC, VEC, VEC, VEC),
    "pd_gravity_call": (pd_gravity, VEC, VEC, VEC, MAT, VEC, VEC),
}
__getattr__ = lazy_entry_points(globals(), ENTRY_POINTS)

if TYPE_CHECKING:  # what __getattr__ gives: each kernel's compiled entry point, called with its one signature
    amfc_law_call: Callable[..., None]
    amfc_law_logged_call: Callable[..., None]
    reference_update_call: Callable[..., None]
    reference_run_call: Callable[..., None]
    tracking_acceleration_call: Callable[..., None]
    mass_times_plus_call: Callable[..., None]
    sliding_reference_call: Callable[..., None]
    sliding_reference_halves_call: Callable[..., None]
    damped_call: Callable[..., None]
    damped_difference_call: Callable[..., None]
    slotine_li_law_call: Callable[..., None]
    slotine_li_conditional_law_call: Callable[..., None]
    pd_gravity_call: Callable[..., None]
