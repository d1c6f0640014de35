"""Per-step arithmetic of every controller, outside Pinocchio, as scalar loops.

Each kernel is plain Python over arrays, compiled by numba for the timed and simulated runs. The
uncompiled original (``kernel.py_func``) runs the very same lines on arrays of counting scalars to
give Table IV's operation counts (:mod:`amfc_pin.opcount`). So every kernel writes into an output
array it is given and allocates nothing: a counting scalar must never be cast to float.

Hot loops (the controllers, the benchmarks) call the ``*_call`` names: the compiled entry point of
each kernel for its one signature (:func:`amfc_pin.jit.entry_point`).
"""

from __future__ import annotations

import numpy as np

from ..jit import MAT, VEC, entry_point, njit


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


amfc_law_call = entry_point(amfc_law, VEC, VEC, VEC, VEC, MAT, MAT, VEC)
reference_update_call = entry_point(reference_update, VEC, VEC, VEC, MAT, VEC)
tracking_acceleration_call = entry_point(tracking_acceleration, VEC, VEC, VEC, VEC, MAT, VEC)
mass_times_plus_call = entry_point(mass_times_plus, MAT, VEC, VEC, VEC)
