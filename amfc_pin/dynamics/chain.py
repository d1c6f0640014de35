"""A serial chain of revolute joints as plain arrays, and its rigid-body algorithms compiled by numba.

:func:`extract` reads a Pinocchio model once; :func:`pack` turns it into the kernels' constants, each link
frame turned so its joint axis is z. The kernels (RNEA, CRBA, a Cholesky solve) follow Pinocchio's
conventions and are checked against Pinocchio wherever they are used (docs/methods.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio

from ..errors import AmfcPinError
from ..jit import njit

# Pinocchio's one-degree-of-freedom revolute joints (a URDF "continuous" joint becomes a *Unbounded* one).
REVOLUTE_JOINT_TYPES = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
AXIS_TOLERANCE = 1e-12  # |S_linear| and ||S_angular| - 1| above this: not a revolute joint (float rounding)

# --------------------------------------------------------------------------------------------------
# Chain constants
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChainArrays:
    """A serial chain of n revolute joints as plain float64 arrays (C-contiguous), Pinocchio's conventions.

    Attributes:
        names: Joint names, base outwards (for messages only; not passed to the kernels).
        rotation: R_J, joint frame at q = 0 in the parent joint's frame, shape (n, 3, 3).
        translation: p_J, joint frame origin in the parent joint's frame, shape (n, 3) [m].
        axis: Unit joint axis in the joint's own frame, shape (n, 3).
        mass: Link masses, shape (n,) [kg].
        com: Link centres of mass in the joint frame, shape (n, 3) [m].
        inertia: Rotational inertia about the centre of mass, in the joint frame, shape (n, 3, 3) [kg·m²].
        armature: Rotor inertia added to each joint's diagonal (``model.armature``), shape (n,) [kg·m²].
        gravity: Gravity in the base frame, shape (3,) [m/s²].
    """

    names: tuple[str, ...]
    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    armature: np.ndarray
    gravity: np.ndarray

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.mass.shape[0])


def extract(model: pinocchio.Model) -> ChainArrays:
    """The chain constants of a Pinocchio model of a serial chain of 1-dof revolute joints (once, offline).

    Args:
        model: Joints RX, RY, RZ or RevoluteUnaligned (URDF ``revolute``; a ``continuous`` joint is
            Pinocchio's RevoluteUnbounded with nq = 2 and is refused), joint k's parent joint k - 1.

    Returns:
        The arrays, copies (later changes to ``model`` do not reach them).

    Raises:
        AmfcPinError: naming the first joint that is not a 1-dof revolute joint of a serial chain, or
            for a model whose gravity has an angular part.
    """
    n = model.njoints - 1
    if n < 1:
        raise AmfcPinError(f"model {model.name!r} has no joints")
    names = tuple(str(model.names[k]) for k in range(1, n + 1))
    axes = np.empty((n, 3))
    for k in range(1, n + 1):
        joint = model.joints[k]
        name, kind = names[k - 1], joint.shortname()
        if model.parents[k] != k - 1:
            raise AmfcPinError(
                f"joint {name!r} hangs from joint {model.parents[k]}, not {k - 1}: only a serial chain is accepted"
            )
        if kind not in REVOLUTE_JOINT_TYPES or joint.nq != 1 or joint.nv != 1:
            raise AmfcPinError(
                f"joint {name!r} is {kind} (nq={joint.nq}, nv={joint.nv}), not revolute; only 1-dof revolute joints"
                f" ({', '.join(REVOLUTE_JOINT_TYPES)}) are accepted"
            )
        data = joint.createData()
        joint.calc(data, np.zeros(1))
        s = np.asarray(data.S).reshape(6)
        if np.linalg.norm(s[:3]) > AXIS_TOLERANCE or abs(np.linalg.norm(s[3:]) - 1.0) > AXIS_TOLERANCE:
            raise AmfcPinError(f"joint {name!r} ({kind}) has motion subspace {s}; not a pure unit rotation")
        axes[k - 1] = s[3:]
    if model.nq != n or model.nv != n:
        raise AmfcPinError(f"model {model.name!r} has nq={model.nq}, nv={model.nv} for {n} joints")
    if np.any(np.asarray(model.gravity.angular) != 0.0):
        raise AmfcPinError("model gravity has an angular part; only a linear gravity is accepted")
    f64 = np.float64
    return ChainArrays(
        names=names,
        rotation=np.ascontiguousarray([model.jointPlacements[k].rotation for k in range(1, n + 1)], dtype=f64),
        translation=np.ascontiguousarray([model.jointPlacements[k].translation for k in range(1, n + 1)], dtype=f64),
        axis=np.ascontiguousarray(axes, dtype=f64),
        mass=np.ascontiguousarray([model.inertias[k].mass for k in range(1, n + 1)], dtype=f64),
        com=np.ascontiguousarray([model.inertias[k].lever for k in range(1, n + 1)], dtype=f64),
        inertia=np.ascontiguousarray([model.inertias[k].inertia for k in range(1, n + 1)], dtype=f64),
        armature=np.ascontiguousarray(model.armature, dtype=f64).copy(),
        gravity=np.ascontiguousarray(model.gravity.linear, dtype=f64).copy(),
    )


# --------------------------------------------------------------------------------------------------
# Packed constants: each link frame turned so that its joint axis is z (done once, offline), so the
# joint rotation is R_J Rz(q) (12 mult.) and S = e_z picks single entries. One (n, P_WIDTH) array of
# constants, one (5, n) array of drive parameters and three work arrays keep the kernels' argument
# lists short: every array argument of a numba call costs reference counting on each call.
# --------------------------------------------------------------------------------------------------

# columns of pack(): R_J (row-major), p_J, mass, com, I_c (xx yy zz xy xz yz), h = m c, Ī about the origin
# (xx yy zz xy xz yz), armature, gravity (base frame; the same in every row)
P_R, P_P, P_M, P_C, P_I, P_H, P_IO, P_ARM, P_G, P_WIDTH = 0, 9, 12, 13, 16, 22, 25, 31, 32, 35
# columns of the (n, W_WIDTH) work array: R = R_J Rz(q) (row-major), ω, v, ω̇, a, f, n, composite h, m, Ī
W_R, W_W, W_V, W_DW, W_A, W_F, W_N, W_CH, W_CM, W_CI, W_WIDTH = 0, 9, 12, 15, 18, 21, 24, 27, 30, 31, 37
# rows of the (3, n) vector work array: zeros (never written), a torque, the bias b(q, q̇)
V_ZERO, V_TAU, V_BIAS, V_ROWS = 0, 1, 2, 3


def axis_frame(axis: np.ndarray) -> np.ndarray:
    """A rotation Q with Q e_z = ``axis``: exact (a signed permutation) for ± a coordinate axis."""
    a = np.asarray(axis, dtype=np.float64)
    big = int(np.argmax(np.abs(a)))
    if abs(a[big]) == 1.0:
        s = float(np.sign(a[big]))
        q = np.zeros((3, 3))
        q[big, 2] = s  # z' = s e_i
        q[(big + 1) % 3, 0] = 1.0  # x' = e_(i+1)
        q[(big + 2) % 3, 1] = s  # y' = z' × x' = s e_(i+2)
        return q
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    x = np.cross(helper, a)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(a, x), a])


def pack(arrays: ChainArrays) -> np.ndarray:
    """The kernels' (n, P_WIDTH) constants of ``arrays``, in frames turned so each joint axis is z."""
    n = arrays.n
    out = np.zeros((n, P_WIDTH))
    frames = [np.eye(3)] + [axis_frame(arrays.axis[k]) for k in range(n)]
    for k in range(n):
        q_parent, q_self = frames[k], frames[k + 1]
        m = float(arrays.mass[k])
        c = q_self.T @ arrays.com[k]
        i_c = q_self.T @ arrays.inertia[k] @ q_self
        i_o = i_c + m * (c @ c * np.eye(3) - np.outer(c, c))
        out[k, P_R : P_R + 9] = (q_parent.T @ arrays.rotation[k] @ q_self).ravel()
        out[k, P_P : P_P + 3] = q_parent.T @ arrays.translation[k]
        out[k, P_M] = m
        out[k, P_C : P_C + 3] = c
        out[k, P_I : P_I + 6] = (i_c[0, 0], i_c[1, 1], i_c[2, 2], i_c[0, 1], i_c[0, 2], i_c[1, 2])
        out[k, P_H : P_H + 3] = m * c
        out[k, P_IO : P_IO + 6] = (i_o[0, 0], i_o[1, 1], i_o[2, 2], i_o[0, 1], i_o[0, 2], i_o[1, 2])
        out[k, P_ARM] = arrays.armature[k]
        out[k, P_G : P_G + 3] = arrays.gravity
    return out


@njit(inline="always")
def _rotations(p: np.ndarray, w: np.ndarray, q: np.ndarray) -> None:
    """W's R_k = R_J,k Rz(q_k): joint frame k in its parent's."""
    for k in range(q.shape[0]):
        c = math.cos(q[k])
        s = math.sin(q[k])
        for i in range(3):
            r0 = p[k, P_R + 3 * i]
            r1 = p[k, P_R + 3 * i + 1]
            w[k, W_R + 3 * i] = r0 * c + r1 * s
            w[k, W_R + 3 * i + 1] = r1 * c - r0 * s
            w[k, W_R + 3 * i + 2] = p[k, P_R + 3 * i + 2]


@njit(inline="always")
def _rnea(p: np.ndarray, w: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, gravity_on: bool,
          tau: np.ndarray) -> None:  # fmt: skip
    """τ = M(q) q̈ + C(q, q̇) q̇ + g(q) [N·m] (g only if ``gravity_on``), armature included; W's R must be set.

    Featherstone's RNEA in the turned link frames (S = e_z), body forces taken about the centre of mass.
    """
    n = q.shape[0]
    g = 1.0 if gravity_on else 0.0
    for k in range(n):
        r00, r01, r02 = w[k, W_R], w[k, W_R + 1], w[k, W_R + 2]
        r10, r11, r12 = w[k, W_R + 3], w[k, W_R + 4], w[k, W_R + 5]
        r20, r21, r22 = w[k, W_R + 6], w[k, W_R + 7], w[k, W_R + 8]
        if k == 0:  # the base is at rest and accelerates at -g: ω = S q̇, v = 0, ω̇ = S q̈, a = Rᵀ(-g)
            gx, gy, gz = -g * p[0, P_G], -g * p[0, P_G + 1], -g * p[0, P_G + 2]
            s = qd[0]
            nax = r00 * gx + r10 * gy + r20 * gz
            nay = r01 * gx + r11 * gy + r21 * gz
            naz = r02 * gx + r12 * gy + r22 * gz
            ndz = qdd[0]
            w[0, W_W], w[0, W_W + 1], w[0, W_W + 2] = 0.0, 0.0, s
            w[0, W_V], w[0, W_V + 1], w[0, W_V + 2] = 0.0, 0.0, 0.0
            w[0, W_DW], w[0, W_DW + 1], w[0, W_DW + 2] = 0.0, 0.0, ndz
            w[0, W_A], w[0, W_A + 1], w[0, W_A + 2] = nax, nay, naz
            # only f_x, f_y and n_z of the root are needed (its torque is the z moment)
            cx, cy = p[0, P_C], p[0, P_C + 1]
            m = p[0, P_M]
            fx = m * (nax - ndz * cy - s * s * cx)
            fy = m * (nay + ndz * cx - s * s * cy)
            w[0, W_F], w[0, W_F + 1], w[0, W_F + 2] = fx, fy, 0.0
            w[0, W_N], w[0, W_N + 1] = 0.0, 0.0
            w[0, W_N + 2] = p[0, P_I + 2] * ndz + (cx * fy - cy * fx)
            continue
        wx, wy, wz = w[k - 1, W_W], w[k - 1, W_W + 1], w[k - 1, W_W + 2]
        vx, vy, vz = w[k - 1, W_V], w[k - 1, W_V + 1], w[k - 1, W_V + 2]
        dwx, dwy, dwz = w[k - 1, W_DW], w[k - 1, W_DW + 1], w[k - 1, W_DW + 2]
        ax, ay, az = w[k - 1, W_A], w[k - 1, W_A + 1], w[k - 1, W_A + 2]
        px, py, pz = p[k, P_P], p[k, P_P + 1], p[k, P_P + 2]
        # linear parts at the child's origin (v - p × ω), then Rᵀ of everything
        ux, uy, uz = vx - (py * wz - pz * wy), vy - (pz * wx - px * wz), vz - (px * wy - py * wx)
        bx, by, bz = ax - (py * dwz - pz * dwy), ay - (pz * dwx - px * dwz), az - (px * dwy - py * dwx)
        nvx = r00 * ux + r10 * uy + r20 * uz
        nvy = r01 * ux + r11 * uy + r21 * uz
        nvz = r02 * ux + r12 * uy + r22 * uz
        s = qd[k]
        nwx = r00 * wx + r10 * wy + r20 * wz
        nwy = r01 * wx + r11 * wy + r21 * wz
        nwz = r02 * wx + r12 * wy + r22 * wz + s
        # + v × S q̇ and + ω × S q̇ + S q̈, with S = e_z
        nax = r00 * bx + r10 * by + r20 * bz + nvy * s
        nay = r01 * bx + r11 * by + r21 * bz - nvx * s
        naz = r02 * bx + r12 * by + r22 * bz
        ndx = r00 * dwx + r10 * dwy + r20 * dwz + nwy * s
        ndy = r01 * dwx + r11 * dwy + r21 * dwz - nwx * s
        ndz = r02 * dwx + r12 * dwy + r22 * dwz + qdd[k]
        w[k, W_W], w[k, W_W + 1], w[k, W_W + 2] = nwx, nwy, nwz
        w[k, W_V], w[k, W_V + 1], w[k, W_V + 2] = nvx, nvy, nvz
        w[k, W_DW], w[k, W_DW + 1], w[k, W_DW + 2] = ndx, ndy, ndz
        w[k, W_A], w[k, W_A + 1], w[k, W_A + 2] = nax, nay, naz
        # f = m a_c with a_c = a + ω̇ × c + ω × (v + ω × c); n = I_c ω̇ + ω × I_c ω + c × f
        cx, cy, cz = p[k, P_C], p[k, P_C + 1], p[k, P_C + 2]
        vcx, vcy, vcz = nvx + (nwy * cz - nwz * cy), nvy + (nwz * cx - nwx * cz), nvz + (nwx * cy - nwy * cx)
        m = p[k, P_M]
        fx = m * (nax + (ndy * cz - ndz * cy) + (nwy * vcz - nwz * vcy))
        fy = m * (nay + (ndz * cx - ndx * cz) + (nwz * vcx - nwx * vcz))
        fz = m * (naz + (ndx * cy - ndy * cx) + (nwx * vcy - nwy * vcx))
        ixx, iyy, izz = p[k, P_I], p[k, P_I + 1], p[k, P_I + 2]
        ixy, ixz, iyz = p[k, P_I + 3], p[k, P_I + 4], p[k, P_I + 5]
        iwx = ixx * nwx + ixy * nwy + ixz * nwz
        iwy = ixy * nwx + iyy * nwy + iyz * nwz
        iwz = ixz * nwx + iyz * nwy + izz * nwz
        w[k, W_F], w[k, W_F + 1], w[k, W_F + 2] = fx, fy, fz
        w[k, W_N] = ixx * ndx + ixy * ndy + ixz * ndz + (nwy * iwz - nwz * iwy) + (cy * fz - cz * fy)
        w[k, W_N + 1] = ixy * ndx + iyy * ndy + iyz * ndz + (nwz * iwx - nwx * iwz) + (cz * fx - cx * fz)
        w[k, W_N + 2] = ixz * ndx + iyz * ndy + izz * ndz + (nwx * iwy - nwy * iwx) + (cx * fy - cy * fx)
    for k in range(n - 1, -1, -1):
        mz = w[k, W_N + 2]
        tau[k] = mz + p[k, P_ARM] * qdd[k]
        if k > 0:
            fx, fy, fz = w[k, W_F], w[k, W_F + 1], w[k, W_F + 2]
            mx, my = w[k, W_N], w[k, W_N + 1]
            r00, r01, r02 = w[k, W_R], w[k, W_R + 1], w[k, W_R + 2]
            r10, r11, r12 = w[k, W_R + 3], w[k, W_R + 4], w[k, W_R + 5]
            r20, r21, r22 = w[k, W_R + 6], w[k, W_R + 7], w[k, W_R + 8]
            px, py, pz = p[k, P_P], p[k, P_P + 1], p[k, P_P + 2]
            gx = r00 * fx + r01 * fy + r02 * fz
            gy = r10 * fx + r11 * fy + r12 * fz
            w[k - 1, W_N + 2] += r20 * mx + r21 * my + r22 * mz + (px * gy - py * gx)
            if k > 1:  # the root needs only its z moment
                gz = r20 * fx + r21 * fy + r22 * fz
                w[k - 1, W_F] += gx
                w[k - 1, W_F + 1] += gy
                w[k - 1, W_F + 2] += gz
                w[k - 1, W_N] += r00 * mx + r01 * my + r02 * mz + (py * gz - pz * gy)
                w[k - 1, W_N + 1] += r10 * mx + r11 * my + r12 * mz + (pz * gx - px * gz)


@njit(inline="always")
def _crba(p: np.ndarray, w: np.ndarray, mm: np.ndarray) -> None:
    """Joint-space inertia M(q) [kg·m²] into ``mm`` (both triangles), armature included; W's R must be set.

    Composite inertias as (first moment h = m c, mass, inertia about the frame origin Ī as xx yy zz xy xz yz).
    """
    n = mm.shape[0]
    for k in range(n):
        for j in range(3):
            w[k, W_CH + j] = p[k, P_H + j]
        w[k, W_CM] = p[k, P_M]
        for j in range(6):
            w[k, W_CI + j] = p[k, P_IO + j]
    for k in range(n - 1, 0, -1):
        r00, r01, r02 = w[k, W_R], w[k, W_R + 1], w[k, W_R + 2]
        r10, r11, r12 = w[k, W_R + 3], w[k, W_R + 4], w[k, W_R + 5]
        r20, r21, r22 = w[k, W_R + 6], w[k, W_R + 7], w[k, W_R + 8]
        px, py, pz = p[k, P_P], p[k, P_P + 1], p[k, P_P + 2]
        hx, hy, hz, m = w[k, W_CH], w[k, W_CH + 1], w[k, W_CH + 2], w[k, W_CM]
        jxx, jyy, jzz = w[k, W_CI], w[k, W_CI + 1], w[k, W_CI + 2]
        jxy, jxz, jyz = w[k, W_CI + 3], w[k, W_CI + 4], w[k, W_CI + 5]
        yx = r00 * hx + r01 * hy + r02 * hz
        yy = r10 * hx + r11 * hy + r12 * hz
        yz = r20 * hx + r21 * hy + r22 * hz
        w[k - 1, W_CH] += yx + m * px
        w[k - 1, W_CH + 1] += yy + m * py
        w[k - 1, W_CH + 2] += yz + m * pz
        w[k - 1, W_CM] += m
        # rows of B = R Ī (Ī symmetric); Ī' = B Rᵀ + (2 p·y + m|p|²) 1 - y pᵀ - p yᵀ - m p pᵀ
        b00 = r00 * jxx + r01 * jxy + r02 * jxz
        b01 = r00 * jxy + r01 * jyy + r02 * jyz
        b02 = r00 * jxz + r01 * jyz + r02 * jzz
        b10 = r10 * jxx + r11 * jxy + r12 * jxz
        b11 = r10 * jxy + r11 * jyy + r12 * jyz
        b12 = r10 * jxz + r11 * jyz + r12 * jzz
        b20 = r20 * jxx + r21 * jxy + r22 * jxz
        b21 = r20 * jxy + r21 * jyy + r22 * jyz
        b22 = r20 * jxz + r21 * jyz + r22 * jzz
        diag = 2.0 * (px * yx + py * yy + pz * yz) + m * (px * px + py * py + pz * pz)
        w[k - 1, W_CI] += b00 * r00 + b01 * r01 + b02 * r02 + diag - 2.0 * yx * px - m * px * px
        w[k - 1, W_CI + 1] += b10 * r10 + b11 * r11 + b12 * r12 + diag - 2.0 * yy * py - m * py * py
        w[k - 1, W_CI + 2] += b20 * r20 + b21 * r21 + b22 * r22 + diag - 2.0 * yz * pz - m * pz * pz
        w[k - 1, W_CI + 3] += b00 * r10 + b01 * r11 + b02 * r12 - yx * py - px * yy - m * px * py
        w[k - 1, W_CI + 4] += b00 * r20 + b01 * r21 + b02 * r22 - yx * pz - px * yz - m * px * pz
        w[k - 1, W_CI + 5] += b10 * r20 + b11 * r21 + b12 * r22 - yy * pz - py * yz - m * py * pz
    for i in range(n):
        # F = I_i^c S = (e_z × h, Ī e_z); M_ii = Ī_zz + armature
        fx, fy, fz = -w[i, W_CH + 1], w[i, W_CH], 0.0
        mx, my, mz = w[i, W_CI + 4], w[i, W_CI + 5], w[i, W_CI + 2]
        mm[i, i] = mz + p[i, P_ARM]
        for j in range(i, 0, -1):
            r00, r01, r02 = w[j, W_R], w[j, W_R + 1], w[j, W_R + 2]
            r10, r11, r12 = w[j, W_R + 3], w[j, W_R + 4], w[j, W_R + 5]
            r20, r21, r22 = w[j, W_R + 6], w[j, W_R + 7], w[j, W_R + 8]
            px, py, pz = p[j, P_P], p[j, P_P + 1], p[j, P_P + 2]
            gx = r00 * fx + r01 * fy + r02 * fz
            gy = r10 * fx + r11 * fy + r12 * fz
            gz = r20 * fx + r21 * fy + r22 * fz
            nz = r20 * mx + r21 * my + r22 * mz + (px * gy - py * gx)
            if j > 1:
                nx = r00 * mx + r01 * my + r02 * mz + (py * gz - pz * gy)
                ny = r10 * mx + r11 * my + r12 * mz + (pz * gx - px * gz)
                fx, fy, fz, mx, my = gx, gy, gz, nx, ny
            mz = nz
            mm[i, j - 1] = nz
            mm[j - 1, i] = nz


@njit(inline="always")
def _cholesky_solve(mm: np.ndarray, v: np.ndarray, row: int, x: np.ndarray) -> None:
    """X = M⁻¹ v[row] for symmetric positive definite M; overwrites M's lower triangle with its Cholesky factor."""
    n = x.shape[0]
    for j in range(n):
        d = mm[j, j]
        for k in range(j):
            d -= mm[j, k] * mm[j, k]
        d = math.sqrt(d)
        mm[j, j] = d
        for i in range(j + 1, n):
            s = mm[i, j]
            for k in range(j):
                s -= mm[i, k] * mm[j, k]
            mm[i, j] = s / d
    for i in range(n):
        s = v[row, i]
        for k in range(i):
            s -= mm[i, k] * x[k]
        x[i] = s / mm[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= mm[k, i] * x[k]
        x[i] = s / mm[i, i]


@njit(inline="always")
def _forward_dynamics(p: np.ndarray, w: np.ndarray, mm: np.ndarray, v: np.ndarray, q: np.ndarray, qd: np.ndarray,
                      qdd: np.ndarray) -> None:  # fmt: skip
    """Q̈ = M(q)⁻¹ (v[V_TAU] - b(q, q̇)) [rad/s²]: RNEA bias, CRBA, Cholesky; v[V_TAU] is overwritten."""
    _rotations(p, w, q)
    _rnea(p, w, q, qd, v[V_ZERO], True, v[V_BIAS])
    _crba(p, w, mm)
    for i in range(q.shape[0]):
        v[V_TAU, i] -= v[V_BIAS, i]
    _cholesky_solve(mm, v, V_TAU, qdd)


def make_work(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernels' work arrays for an n-joint chain: (W (n, W_WIDTH), M (n, n), V (3, n)); V row 0 stays zero."""
    return np.zeros((n, W_WIDTH)), np.zeros((n, n)), np.zeros((V_ROWS, n))


def work_size(n: int) -> int:
    """Float64 values :func:`work_views` carves out of one flat scratch array for an n-joint chain."""
    return n * W_WIDTH + n * n + V_ROWS * n


@njit(inline="always")
def work_views(work: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The (W, M, V) of :func:`make_work` as views of the flat zeroed ``work``, and the scratch left after them.

    ``work`` needs :func:`work_size` values or more; V's row 0 must stay zero.
    """
    a = n * W_WIDTH
    b = a + n * n
    c = b + V_ROWS * n
    return work[:a].reshape((n, W_WIDTH)), work[a:b].reshape((n, n)), work[b:c].reshape((V_ROWS, n)), work[c:]
