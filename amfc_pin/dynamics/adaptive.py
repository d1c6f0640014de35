"""The passivity law's and Slotine-Li's dynamics in O(n), compiled: the two-velocity recursive Newton-Euler.

One pass over the packed chain (:func:`amfc_pin.dynamics.chain.pack`) gives M(q) q̈_r + C(q, q̇) q̇_r + g(q),
C Christoffel-consistent: velocities from q̇, reference velocities from q̇_r, every product quadratic in the
velocity polarized (docs/methods.md). Slotine-Li's Y_SL θ̂ and its update θ̂ ← θ̂ - Ts Γ Y_SLᵀ s come from the
same pass, Y never formed; θ̂ stays in Pinocchio's parameter order and is turned link by link as it is used.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit
from .chain import P_ARM, P_G, P_H, P_IO, P_M, P_P, W_R, ChainArrays, _rotations, axis_frame

# columns of the (n, A_WIDTH) work array: R = R_J Rz(q) (row-major, as the chain kernels'), ω, v, ω_r, v_r,
# α, a (the polarized reference acceleration, gravity included), w_ω, w_l (s carried like a velocity), f, n,
# then ten values of scratch (Slotine-Li's θ'_k, then A_kᵀ w_k)
A_R, A_W, A_V, A_WR, A_VR, A_DW, A_A, A_SW, A_SV = 0, 9, 12, 15, 18, 21, 24, 27, 30
A_F, A_N, A_TH, A_WIDTH = 33, 36, 39, 49
# columns of the (n, T_WIDTH) parameter turns: Q_kᵀ (row-major, h' = Q_kᵀ h), then T_I (6×6, row-major,
# Ī' = Q_kᵀ Ī Q_k on (xx, xy, yy, xz, yz, zz))
T_H, T_I, T_WIDTH = 0, 9, 45
PARAMETERS = 10  # per link, Pinocchio's order: m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz
_SYM = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))  # (xx, xy, yy, xz, yz, zz): Pinocchio's order

assert A_R == W_R  # chain._rotations writes R where these kernels read it


def parameter_turns(arrays: ChainArrays) -> np.ndarray:
    """Per link, the map of Pinocchio's parameters into the packed frame: (n, T_WIDTH) [-].

    The packed frame of link k is Pinocchio's joint frame turned by Q_k (same origin, joint axis to z), so
    m' = m, h' = Q_kᵀ h and Ī' = Q_kᵀ Ī Q_k. For an axis-aligned joint both maps are signed permutations.
    """
    n = arrays.n
    out = np.zeros((n, T_WIDTH))
    for k in range(n):
        q_k = axis_frame(arrays.axis[k])
        out[k, T_H : T_H + 9] = q_k.T.ravel()
        t_i = np.zeros((6, 6))
        for j, (a, b) in enumerate(_SYM):
            unit = np.zeros((3, 3))
            unit[a, b] = unit[b, a] = 1.0
            turned = q_k.T @ unit @ q_k
            t_i[:, j] = [turned[c, d] for c, d in _SYM]
        out[k, T_I : T_I + 36] = t_i.ravel()
    return out


@njit(inline="always")
def _forward(p: np.ndarray, w: np.ndarray, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray, qdd_r: np.ndarray,
             s: np.ndarray, with_s: bool) -> None:  # fmt: skip
    """W's kinematics per link (R must be set): velocity, reference velocity, polarized reference acceleration.

    α_k, a_k = X_k (α, a)_λ + S q̈_r,k + ½[(X_k v_r,λ) × S q̇_k + (X_k v_λ) × S q̇_r,k], the base at rest
    accelerating at -g; with ``with_s`` also s carried like a velocity, w_k = X_k w_λ + S s_k.
    """
    n = q.shape[0]
    # the parent's ω, v, ω_r, v_r, α, a, w_ω, w_l; the base's: at rest, accelerating at -g
    wx, wy, wz, vx, vy, vz = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    rwx, rwy, rwz, rvx, rvy, rvz = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    dwx, dwy, dwz = 0.0, 0.0, 0.0
    ax, ay, az = -p[0, P_G], -p[0, P_G + 1], -p[0, P_G + 2]
    swx, swy, swz, svx, svy, svz = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for k in range(n):
        r00, r01, r02 = w[k, A_R], w[k, A_R + 1], w[k, A_R + 2]
        r10, r11, r12 = w[k, A_R + 3], w[k, A_R + 4], w[k, A_R + 5]
        r20, r21, r22 = w[k, A_R + 6], w[k, A_R + 7], w[k, A_R + 8]
        px, py, pz = p[k, P_P], p[k, P_P + 1], p[k, P_P + 2]
        # X v_λ: angular Rᵀ ω, linear Rᵀ (v - p × ω); the same for v_r and for (α, a)
        ox = r00 * wx + r10 * wy + r20 * wz
        oy = r01 * wx + r11 * wy + r21 * wz
        oz = r02 * wx + r12 * wy + r22 * wz
        ux, uy, uz = vx - (py * wz - pz * wy), vy - (pz * wx - px * wz), vz - (px * wy - py * wx)
        lx = r00 * ux + r10 * uy + r20 * uz
        ly = r01 * ux + r11 * uy + r21 * uz
        lz = r02 * ux + r12 * uy + r22 * uz
        rox = r00 * rwx + r10 * rwy + r20 * rwz
        roy = r01 * rwx + r11 * rwy + r21 * rwz
        roz = r02 * rwx + r12 * rwy + r22 * rwz
        ux, uy, uz = rvx - (py * rwz - pz * rwy), rvy - (pz * rwx - px * rwz), rvz - (px * rwy - py * rwx)
        rlx = r00 * ux + r10 * uy + r20 * uz
        rly = r01 * ux + r11 * uy + r21 * uz
        rlz = r02 * ux + r12 * uy + r22 * uz
        ux, uy, uz = ax - (py * dwz - pz * dwy), ay - (pz * dwx - px * dwz), az - (px * dwy - py * dwx)
        hq, hr = 0.5 * qd[k], 0.5 * qd_r[k]
        # + ½[(X v_r,λ) × e_z q̇ + (X v_λ) × e_z q̇_r]; u × e_z σ = (u_y σ, -u_x σ, 0)
        nax = r00 * ux + r10 * uy + r20 * uz + (rly * hq + ly * hr)
        nay = r01 * ux + r11 * uy + r21 * uz - (rlx * hq + lx * hr)
        naz = r02 * ux + r12 * uy + r22 * uz
        ndx = r00 * dwx + r10 * dwy + r20 * dwz + (roy * hq + oy * hr)
        ndy = r01 * dwx + r11 * dwy + r21 * dwz - (rox * hq + ox * hr)
        ndz = r02 * dwx + r12 * dwy + r22 * dwz + qdd_r[k]
        wx, wy, wz, vx, vy, vz = ox, oy, oz + qd[k], lx, ly, lz
        rwx, rwy, rwz, rvx, rvy, rvz = rox, roy, roz + qd_r[k], rlx, rly, rlz
        dwx, dwy, dwz, ax, ay, az = ndx, ndy, ndz, nax, nay, naz
        w[k, A_W], w[k, A_W + 1], w[k, A_W + 2] = wx, wy, wz
        w[k, A_V], w[k, A_V + 1], w[k, A_V + 2] = vx, vy, vz
        w[k, A_WR], w[k, A_WR + 1], w[k, A_WR + 2] = rwx, rwy, rwz
        w[k, A_VR], w[k, A_VR + 1], w[k, A_VR + 2] = rvx, rvy, rvz
        w[k, A_DW], w[k, A_DW + 1], w[k, A_DW + 2] = dwx, dwy, dwz
        w[k, A_A], w[k, A_A + 1], w[k, A_A + 2] = ax, ay, az
        if with_s:
            ox = r00 * swx + r10 * swy + r20 * swz
            oy = r01 * swx + r11 * swy + r21 * swz
            oz = r02 * swx + r12 * swy + r22 * swz
            ux, uy, uz = svx - (py * swz - pz * swy), svy - (pz * swx - px * swz), svz - (px * swy - py * swx)
            svx = r00 * ux + r10 * uy + r20 * uz
            svy = r01 * ux + r11 * uy + r21 * uz
            svz = r02 * ux + r12 * uy + r22 * uz
            swx, swy, swz = ox, oy, oz + s[k]
            w[k, A_SW], w[k, A_SW + 1], w[k, A_SW + 2] = swx, swy, swz
            w[k, A_SV], w[k, A_SV + 1], w[k, A_SV + 2] = svx, svy, svz


@njit(inline="always")
def _beta(w: np.ndarray, k: int) -> tuple[float, float, float]:
    """β = a + ½(ω × v_r + ω_r × v): the origin's reference acceleration with the polarized Coriolis part."""
    wx, wy, wz = w[k, A_W], w[k, A_W + 1], w[k, A_W + 2]
    vx, vy, vz = w[k, A_V], w[k, A_V + 1], w[k, A_V + 2]
    rwx, rwy, rwz = w[k, A_WR], w[k, A_WR + 1], w[k, A_WR + 2]
    rvx, rvy, rvz = w[k, A_VR], w[k, A_VR + 1], w[k, A_VR + 2]
    bx = w[k, A_A] + 0.5 * ((wy * rvz - wz * rvy) + (rwy * vz - rwz * vy))
    by = w[k, A_A + 1] + 0.5 * ((wz * rvx - wx * rvz) + (rwz * vx - rwx * vz))
    bz = w[k, A_A + 2] + 0.5 * ((wx * rvy - wy * rvx) + (rwx * vy - rwy * vx))
    return bx, by, bz


@njit(inline="always")
def _body_force(w: np.ndarray, k: int, bx: float, by: float, bz: float, m: float, hx: float, hy: float, hz: float,
                ixx: float, ixy: float, iyy: float, ixz: float, iyz: float, izz: float) -> None:  # fmt: skip
    """W's f, n of link k: the polarized body force about its origin for θ' = (m, h, Ī) in its packed frame.

    f = m β + α × h + ½[ω_r (ω·h) + ω (ω_r·h)] - (ω·ω_r) h;  n = Ī α + ½[ω × Ī ω_r + ω_r × Ī ω] + h × β.
    """
    wx, wy, wz = w[k, A_W], w[k, A_W + 1], w[k, A_W + 2]
    rwx, rwy, rwz = w[k, A_WR], w[k, A_WR + 1], w[k, A_WR + 2]
    alx, aly, alz = w[k, A_DW], w[k, A_DW + 1], w[k, A_DW + 2]
    d = wx * rwx + wy * rwy + wz * rwz
    dh = 0.5 * (wx * hx + wy * hy + wz * hz)
    drh = 0.5 * (rwx * hx + rwy * hy + rwz * hz)
    w[k, A_F] = m * bx + (aly * hz - alz * hy) + (rwx * dh + wx * drh) - d * hx
    w[k, A_F + 1] = m * by + (alz * hx - alx * hz) + (rwy * dh + wy * drh) - d * hy
    w[k, A_F + 2] = m * bz + (alx * hy - aly * hx) + (rwz * dh + wz * drh) - d * hz
    iwx, iwy, iwz = ixx * wx + ixy * wy + ixz * wz, ixy * wx + iyy * wy + iyz * wz, ixz * wx + iyz * wy + izz * wz
    irx, iry, irz = (
        ixx * rwx + ixy * rwy + ixz * rwz,
        ixy * rwx + iyy * rwy + iyz * rwz,
        ixz * rwx + iyz * rwy + izz * rwz,
    )
    w[k, A_N] = (
        (ixx * alx + ixy * aly + ixz * alz)
        + 0.5 * ((wy * irz - wz * iry) + (rwy * iwz - rwz * iwy))
        + (hy * bz - hz * by)
    )
    w[k, A_N + 1] = (
        (ixy * alx + iyy * aly + iyz * alz)
        + 0.5 * ((wz * irx - wx * irz) + (rwz * iwx - rwx * iwz))
        + (hz * bx - hx * bz)
    )
    w[k, A_N + 2] = (
        (ixz * alx + iyz * aly + izz * alz)
        + 0.5 * ((wx * iry - wy * irx) + (rwx * iwy - rwy * iwx))
        + (hx * by - hy * bx)
    )


@njit(inline="always")
def _backward(p: np.ndarray, w: np.ndarray, tau: np.ndarray) -> None:
    """τ_k = Sᵀ n_k [N·m] after each link's f, n is carried into its parent's (W's f, n are modified)."""
    n = tau.shape[0]
    for k in range(n - 1, 0, -1):
        fx, fy, fz = w[k, A_F], w[k, A_F + 1], w[k, A_F + 2]
        mx, my, mz = w[k, A_N], w[k, A_N + 1], w[k, A_N + 2]
        tau[k] = mz
        r00, r01, r02 = w[k, A_R], w[k, A_R + 1], w[k, A_R + 2]
        r10, r11, r12 = w[k, A_R + 3], w[k, A_R + 4], w[k, A_R + 5]
        r20, r21, r22 = w[k, A_R + 6], w[k, A_R + 7], w[k, A_R + 8]
        px, py, pz = p[k, P_P], p[k, P_P + 1], p[k, P_P + 2]
        gx = r00 * fx + r01 * fy + r02 * fz
        gy = r10 * fx + r11 * fy + r12 * fz
        gz = r20 * fx + r21 * fy + r22 * fz
        w[k - 1, A_F] += gx
        w[k - 1, A_F + 1] += gy
        w[k - 1, A_F + 2] += gz
        w[k - 1, A_N] += r00 * mx + r01 * my + r02 * mz + (py * gz - pz * gy)
        w[k - 1, A_N + 1] += r10 * mx + r11 * my + r12 * mz + (pz * gx - px * gz)
        w[k - 1, A_N + 2] += r20 * mx + r21 * my + r22 * mz + (px * gy - py * gx)
    tau[0] = w[0, A_N + 2]


@njit(inline="always")
def passivity_torque(p: np.ndarray, w: np.ndarray, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                     qdd_r: np.ndarray, tau: np.ndarray) -> None:  # fmt: skip
    """τ = M(q) q̈_r + C(q, q̇) q̇_r + g(q) [N·m], C Christoffel-consistent, armature included, in O(n).

    Args:
        p: The packed believed chain, (n, P_WIDTH).
        w: Work, (n, A_WIDTH); overwritten.
        q: Positions [rad], (n,).
        qd: Velocities q̇ [rad/s], (n,).
        qd_r: Reference velocities q̇_r [rad/s], (n,).
        qdd_r: Reference accelerations q̈_r [rad/s²], (n,).
        tau: Output [N·m], (n,).
    """
    _rotations(p, w, q)
    _forward(p, w, q, qd, qd_r, qdd_r, qd, False)
    for k in range(q.shape[0]):
        bx, by, bz = _beta(w, k)
        # Ī about the origin: pack's (xx yy zz xy xz yz) in the body force's (xx, xy, yy, xz, yz, zz)
        xx, yy, zz = p[k, P_IO], p[k, P_IO + 1], p[k, P_IO + 2]
        xy, xz, yz = p[k, P_IO + 3], p[k, P_IO + 4], p[k, P_IO + 5]
        _body_force(w, k, bx, by, bz, p[k, P_M], p[k, P_H], p[k, P_H + 1], p[k, P_H + 2], xx, xy, yy, xz, yz, zz)
    _backward(p, w, tau)
    for k in range(q.shape[0]):
        tau[k] += p[k, P_ARM] * qdd_r[k]  # Pinocchio's rnea adds armature × acceleration


@njit(inline="always")
def slotine_li_torque(p: np.ndarray, w: np.ndarray, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                      qdd_r: np.ndarray, s: np.ndarray, theta: np.ndarray, gain: np.ndarray, turn: np.ndarray,
                      tau: np.ndarray) -> None:  # fmt: skip
    """τ = Y_SL(q, q̇, q̇_r, q̈_r) θ̂ [N·m] with the current θ̂, then θ̂ ← θ̂ - Ts Γ Y_SLᵀ s, in O(n).

    Per link k the body regressor A_k (f_k = A_k θ'_k in the packed frame) gives the body force, and
    (Y_SLᵀ s)_k = T_kᵀ A_kᵀ w_k with w_k = s carried like a velocity (J_k s); θ̂ stays in Pinocchio's order.
    Armature is no parameter of Y_SL (as in ``computeJointTorqueRegressor``).

    Args:
        p: The packed chain (only its kinematics and gravity matter; the link parameters are θ̂'s).
        w: Work, (n, A_WIDTH); overwritten.
        q: Positions [rad], (n,).
        qd: Velocities q̇ [rad/s], (n,).
        qd_r: Reference velocities q̇_r [rad/s], (n,).
        qdd_r: Reference accelerations q̈_r [rad/s²], (n,).
        s: Sliding variable s = q̇ - q̇_r [rad/s], (n,).
        theta: θ̂, (n, 10), row k link k's parameters in Pinocchio's order; updated in place.
        gain: Ts Γ's diagonal, (n, 10), in the same order.
        turn: :func:`parameter_turns` of the chain, (n, T_WIDTH).
        tau: Output [N·m], (n,).
    """
    n = q.shape[0]
    _rotations(p, w, q)
    _forward(p, w, q, qd, qd_r, qdd_r, s, True)
    for k in range(n):
        # θ'_k = T_k θ_k into W's θ' columns: m' = m, h' = Qᵀ h, Ī' = T_I Ī
        w[k, A_TH] = theta[k, 0]
        for i in range(3):
            w[k, A_TH + 1 + i] = (
                turn[k, T_H + 3 * i] * theta[k, 1]
                + turn[k, T_H + 3 * i + 1] * theta[k, 2]
                + (turn[k, T_H + 3 * i + 2] * theta[k, 3])
            )
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += turn[k, T_I + 6 * i + j] * theta[k, 4 + j]
            w[k, A_TH + 4 + i] = acc
        bx, by, bz = _beta(w, k)
        _body_force(w, k, bx, by, bz, w[k, A_TH], w[k, A_TH + 1], w[k, A_TH + 2], w[k, A_TH + 3], w[k, A_TH + 4],
                    w[k, A_TH + 5], w[k, A_TH + 6], w[k, A_TH + 7], w[k, A_TH + 8], w[k, A_TH + 9])  # fmt: skip
        # A_kᵀ w_k in the packed frame, into W's θ' columns (no longer needed):
        #   m: w_l·β;  h: w_l × α + ½[ω_r (ω·w_l) + ω (ω_r·w_l)] - (ω·ω_r) w_l + β × w_ω;
        #   Ī: sym(w_ω, α) + sym(½ w_ω × ω, ω_r) + sym(½ w_ω × ω_r, ω), sym(x, y)_j = xᵀ E_j y
        wx, wy, wz = w[k, A_W], w[k, A_W + 1], w[k, A_W + 2]
        rwx, rwy, rwz = w[k, A_WR], w[k, A_WR + 1], w[k, A_WR + 2]
        alx, aly, alz = w[k, A_DW], w[k, A_DW + 1], w[k, A_DW + 2]
        sx, sy, sz = w[k, A_SW], w[k, A_SW + 1], w[k, A_SW + 2]
        lx, ly, lz = w[k, A_SV], w[k, A_SV + 1], w[k, A_SV + 2]
        d = wx * rwx + wy * rwy + wz * rwz
        dl = 0.5 * (wx * lx + wy * ly + wz * lz)
        drl = 0.5 * (rwx * lx + rwy * ly + rwz * lz)
        hx, hy, hz = 0.5 * sx, 0.5 * sy, 0.5 * sz
        ex, ey, ez = hy * wz - hz * wy, hz * wx - hx * wz, hx * wy - hy * wx  # ½ w_ω × ω
        fx, fy, fz = hy * rwz - hz * rwy, hz * rwx - hx * rwz, hx * rwy - hy * rwx  # ½ w_ω × ω_r
        w[k, A_TH] = lx * bx + ly * by + lz * bz
        w[k, A_TH + 1] = (ly * alz - lz * aly) + (rwx * dl + wx * drl) - d * lx + (by * sz - bz * sy)
        w[k, A_TH + 2] = (lz * alx - lx * alz) + (rwy * dl + wy * drl) - d * ly + (bz * sx - bx * sz)
        w[k, A_TH + 3] = (lx * aly - ly * alx) + (rwz * dl + wz * drl) - d * lz + (bx * sy - by * sx)
        w[k, A_TH + 4] = sx * alx + ex * rwx + fx * wx
        w[k, A_TH + 5] = (sx * aly + sy * alx) + (ex * rwy + ey * rwx) + (fx * wy + fy * wx)
        w[k, A_TH + 6] = sy * aly + ey * rwy + fy * wy
        w[k, A_TH + 7] = (sx * alz + sz * alx) + (ex * rwz + ez * rwx) + (fx * wz + fz * wx)
        w[k, A_TH + 8] = (sy * alz + sz * aly) + (ey * rwz + ez * rwy) + (fy * wz + fz * wy)
        w[k, A_TH + 9] = sz * alz + ez * rwz + fz * wz
        # (Y_SLᵀ s)_k = T_kᵀ A_kᵀ w_k (h: Q g'_h; Ī: T_Iᵀ g'_Ī), then the explicit-Euler step
        theta[k, 0] -= gain[k, 0] * w[k, A_TH]
        for j in range(3):
            grad = (
                turn[k, T_H + j] * w[k, A_TH + 1]
                + turn[k, T_H + 3 + j] * w[k, A_TH + 2]
                + (turn[k, T_H + 6 + j] * w[k, A_TH + 3])
            )
            theta[k, 1 + j] -= gain[k, 1 + j] * grad
        for j in range(6):
            grad = 0.0
            for i in range(6):
                grad += turn[k, T_I + 6 * i + j] * w[k, A_TH + 4 + i]
            theta[k, 4 + j] -= gain[k, 4 + j] * grad
    _backward(p, w, tau)
