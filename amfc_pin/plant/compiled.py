"""The compiled closed loop: the plant, the controllers' steps and the sensor in one numba function.

Sweeps run thousands of closed loops; Pinocchio's ABA called from Python costs most of a step there.
This module turns a Pinocchio model of a serial chain of 1-dof revolute joints into plain float64
arrays once (:func:`extract`, :func:`pack`) and runs the whole loop in compiled code:

* **Plant.** Forward dynamics q̈ = M(q)⁻¹(τ - b(q, q̇)), with b from RNEA (q̈ = 0, gravity on), M from
  CRBA (armature included) and an in-place Cholesky solve; the drive's friction and the torque limit
  enter as in :func:`amfc_pin.plant.simulator.simulate` (the same expressions). Before a chain is used
  it is checked against ``pinocchio.aba`` (:func:`check_against_pinocchio`: 1000 seeded states, 1e-10
  relative); a chain that disagrees is refused.
* **Controllers.** The decoupled AMFC (:func:`~amfc_pin.control.kernels.amfc_law`), computed torque
  and Newton-Euler: the very kernels of their controllers, the baselines' CRBA and RNEA compiled on
  the believed chain's arrays. Any other controller (the full-form AMFC, a plug-in) has no compiled
  step: :func:`loop_problem` returns None and the caller runs Pinocchio's path.
* **Loop.** Per sample k = 0 … N, as ``simulate``: record (q, q̇); measure (:mod:`amfc_pin.plant.conditions`:
  noise, quantization, delay); u = controller(measurement, x_k, r_k); stop if u is not finite;
  x_{k+1} = reference update; hold sat(u) over ``substeps`` RK4 steps with ``simulate``'s stage arithmetic.

Pinocchio stays the plant of :func:`~amfc_pin.plant.simulator.simulate` (and so of ``simulate`` and
``reproduce`` on the command line) and the reference of everything here: the tests compare whole
compiled trajectories with the Pinocchio path to 1e-9 rad.

Conventions (Pinocchio's): motion vectors are (linear; angular), each link's quantities are in its
own joint frame, joint k is placed in its parent's frame by (R_J, p_J) and turns about its unit axis
by q_k, gravity enters as the base acceleration -g. The numba functions are cached on disk
(``cache=True``, like every kernel of the package); numba's cache does not see a change in the
kernels this module imports from :mod:`amfc_pin.control.kernels`, so after editing one, clear
``__pycache__`` (a fresh install starts clean).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio

from ..control.amfc import DecoupledAmfc
from ..control.base import Controller
from ..control.computed_torque import ComputedTorqueController
from ..control.kernels import amfc_law, mass_times_plus, reference_update, tracking_acceleration
from ..control.motion import Command
from ..control.newton_euler import NewtonEulerController
from ..errors import AmfcPinError
from ..jit import njit
from .conditions import Sensor, measure
from .drive import Drive

REVOLUTE_JOINT_TYPES = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
AXIS_TOLERANCE = 1e-12  # |S_linear| and ||S_angular| - 1| above this: not a revolute joint (float rounding)
CONTROLLER_AMFC = 0  # decoupled AMFC: amfc_law + reference_update
CONTROLLER_COMPUTED_TORQUE = 1  # M_b(q)(ẍ + K_v ė + K_p e) + b_b(q, q̇) on the believed chain
CONTROLLER_NEWTON_EULER = 2  # RNEA_b(q, q̇, ẍ + K_v ė + K_p e) on the believed chain
DEFAULT_Q_BOUND = 4 * math.pi  # [rad] as the simulator's: |q| past two turns is a divergence
CHECK_STATES = 1000  # seeded states of the check against pinocchio.aba (issue 13: at least 1000)
CHECK_RTOL = 1e-10  # accepted relative error: rounding is ~cond(M)·ε ≤ 1e-12 for these arms; any real
# parameter error (1e-6 in one mass) shows at ~1e-7
CHECK_SEED = 13  # seed of the check's states
STATUS_OK, STATUS_DIVERGED, STATUS_TORQUE = 0, 1, 2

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

    def kernel_tuple(self) -> tuple[np.ndarray, ...]:
        """The arrays in the kernels' order: (rotation, translation, axis, mass, com, inertia, armature, gravity)."""
        return (self.rotation, self.translation, self.axis, self.mass, self.com, self.inertia, self.armature,
                self.gravity)  # fmt: skip

    def with_armature(self, armature: np.ndarray) -> ChainArrays:
        """The same chain with another armature [kg·m²], shape (n,)."""
        return replace(self, armature=_vector(armature, self.n, "armature [kg·m²]"))


def _vector(value: object, n: int, label: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (n,))).copy()
    if arr.shape != (n,):
        raise AmfcPinError(f"{label} needs {n} values, got shape {np.shape(value)}")
    return arr


def extract(model: pinocchio.Model) -> ChainArrays:
    """The chain constants of a Pinocchio model of a serial chain of 1-dof revolute joints (once, offline).

    Args:
        model: Joints RX, RY, RZ or RevoluteUnaligned (URDF ``revolute``; a ``continuous`` joint is
            Pinocchio's RevoluteUnbounded with nq = 2 and is refused), joint k's parent joint k - 1.

    Returns:
        The arrays, copies (later changes to ``model`` do not reach them).

    Raises:
        ValueError: naming the first joint that is not a 1-dof revolute joint of a serial chain, or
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
                f"joint {name!r} is {kind} (nq={joint.nq}, nv={joint.nv}); only 1-dof revolute joints"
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
# rows of the (4, n) vector work array
V_ZERO, V_TAU, V_BIAS, V_SCRATCH = 0, 1, 2, 3


def _axis_frame(axis: np.ndarray) -> np.ndarray:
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
    frames = [np.eye(3)] + [_axis_frame(arrays.axis[k]) for k in range(n)]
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


def make_work(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernels' work arrays for an n-joint chain: (W (n, W_WIDTH), M (n, n), V (4, n)); V row 0 stays zero."""
    return np.zeros((n, W_WIDTH)), np.zeros((n, n)), np.zeros((4, n))


def pack_drive(drive: Drive | None, n: int, torque_limit: np.ndarray | None) -> np.ndarray:
    """The loop's (5, n) drive array: the simulator's friction rows (B·G², |G|·Tc⁺, |G|·|Tc⁻|, 1/v_s), then τ_max.

    Without a drive (or a frictionless one) the friction rows are zero, which adds exactly -0 to the
    torque; without a limit τ_max is inf.
    """
    out = np.zeros((5, n))
    out[3] = 1.0
    if drive is not None and drive.has_friction:
        out[:4] = drive.friction_parameters()
    out[4] = np.inf if torque_limit is None else np.asarray(torque_limit, dtype=float)
    return out


@njit(inline="always")
def _joint_torque(d: np.ndarray, qd: np.ndarray, u: np.ndarray, v: np.ndarray, row: int) -> None:
    """v[row] = u + τ_f(q̇) [N·m], τ_f as the simulator's ``_friction`` (the same expressions)."""
    for i in range(u.shape[0]):
        sigma = np.tanh(qd[i] * d[3, i])
        coulomb = d[1, i] * sigma if sigma > 0.0 else d[2, i] * sigma
        f = -(d[0, i] * qd[i] + coulomb)
        v[row, i] = u[i] + f


@njit(inline="always")
def _fd(p: np.ndarray, d: np.ndarray, w: np.ndarray, mm: np.ndarray, v: np.ndarray, q: np.ndarray, qd: np.ndarray,
        u: np.ndarray, qdd: np.ndarray) -> None:  # fmt: skip
    """q̈ = M(q)⁻¹ (u + τ_f(q̇) - b(q, q̇)) [rad/s²]: RNEA bias + CRBA + Cholesky, inlined where used."""
    _rotations(p, w, q)
    _rnea(p, w, q, qd, v[V_ZERO], True, v[V_BIAS])
    _crba(p, w, mm)
    _joint_torque(d, qd, u, v, V_TAU)
    for i in range(q.shape[0]):
        v[V_TAU, i] -= v[V_BIAS, i]
    _cholesky_solve(mm, v, V_TAU, qdd)


@njit
def fd_kernel(p: np.ndarray, d: np.ndarray, w: np.ndarray, mm: np.ndarray, v: np.ndarray, q: np.ndarray,
              qd: np.ndarray, u: np.ndarray, qdd: np.ndarray) -> None:  # fmt: skip
    """Forward dynamics of the chain ``p`` (:func:`pack`) with drive ``d`` (:func:`pack_drive`; u already saturated)."""
    _fd(p, d, w, mm, v, q, qd, u, qdd)


@njit
def rnea_kernel(p: np.ndarray, w: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, out: np.ndarray) -> None:
    """τ = M(q) q̈ + C(q, q̇) q̇ + g(q) [N·m] of the chain ``p`` (``pinocchio.rnea``)."""
    _rotations(p, w, q)
    _rnea(p, w, q, qd, qdd, True, out)


@njit
def crba_kernel(p: np.ndarray, w: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """M(q) [kg·m²] of the chain ``p``, both triangles, armature included (``pinocchio.crba``)."""
    _rotations(p, w, q)
    _crba(p, w, out)


@njit(inline="always")
def _rk4_step(p: np.ndarray, d: np.ndarray, w: np.ndarray, mm: np.ndarray, v: np.ndarray, q: np.ndarray,
              qd: np.ndarray, u: np.ndarray, h: float, qs: np.ndarray, vel: np.ndarray, acc: np.ndarray,
              q_bound: float) -> int:  # fmt: skip
    """One RK4 step of h [s] under the held, saturated u, in place; -1, or the first bad joint.

    The stages and their arithmetic are the simulator's (``_rk4_stage``, ``_rk4_finish``); ``vel`` and
    ``acc`` (4, n) hold the stages' velocities and accelerations, ``qs`` (n,) the stage position.
    """
    n = q.shape[0]
    for i in range(n):
        vel[0, i] = qd[i]
        qs[i] = q[i]
    for stage in range(4):
        if stage > 0:
            hs = h if stage == 3 else 0.5 * h
            for i in range(n):
                qs[i] = q[i] + hs * vel[stage - 1, i]
                vel[stage, i] = qd[i] + hs * acc[stage - 1, i]
        _fd(p, d, w, mm, v, qs, vel[stage], u, acc[stage])
    bad = -1
    w6 = h / 6.0
    for i in range(n):
        q[i] = q[i] + w6 * (vel[0, i] + 2.0 * vel[1, i] + 2.0 * vel[2, i] + vel[3, i])
        qd[i] = qd[i] + w6 * (acc[0, i] + 2.0 * acc[1, i] + 2.0 * acc[2, i] + acc[3, i])
        if bad < 0 and not (np.isfinite(q[i]) and np.isfinite(qd[i]) and abs(q[i]) <= q_bound):
            bad = i
    return bad


@njit
def _controller(kind: int, q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, const: np.ndarray,
                state: np.ndarray, believed: np.ndarray, bw: np.ndarray, bmm: np.ndarray, bv: np.ndarray,
                a: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """U [N·m] of controller ``kind`` for the measured (q, q̇); a new controller is a new code and branch here."""
    if kind == CONTROLLER_AMFC:
        amfc_law(q, qd, x, r, const, state, u)
    elif kind == CONTROLLER_COMPUTED_TORQUE:
        tracking_acceleration(q, qd, x, r, const, a)
        _rotations(believed, bw, q)
        _rnea(believed, bw, q, qd, bv[V_ZERO], True, bv[V_BIAS])  # b = nonLinearEffects
        _crba(believed, bw, bmm)
        mass_times_plus(bmm, a, bv[V_BIAS], u)
    else:
        tracking_acceleration(q, qd, x, r, const, a)
        _rotations(believed, bw, q)
        _rnea(believed, bw, q, qd, a, True, u)


@njit
def _closed_loop(
    plant: np.ndarray, drive: np.ndarray, believed: np.ndarray, kind: int, const: np.ndarray, state: np.ndarray,
    ref_coef: np.ndarray, r_all: np.ndarray, q0: np.ndarray, qd0: np.ndarray, ts: float, substeps: int,
    q_bound: float, noise: np.ndarray, quantum: float, delay: int, record: bool, q_out: np.ndarray,
    qd_out: np.ndarray, u_out: np.ndarray, x_out: np.ndarray, metrics: np.ndarray,
) -> tuple:  # fmt: skip
    """The whole run; returns (status, step, joint, saturated samples), status :data:`STATUS_OK` … ``STATUS_TORQUE``.

    metrics (3, n): max |x_p - q| [rad], rms (x_p - q) [rad], max |u| [N·m] over the samples (true q).
    """
    n = q0.shape[0]
    steps = r_all.shape[0] - 1
    w = np.zeros((n, W_WIDTH))
    mm = np.zeros((n, n))
    v = np.zeros((4, n))
    nb = believed.shape[0]
    bw = np.zeros((nb, W_WIDTH))
    bmm = np.zeros((nb, nb))
    bv = np.zeros((4, nb))
    a = np.zeros(n)
    q = q0.copy()
    qd = qd0.copy()
    x = np.empty(2 * n)
    x_next = np.empty(2 * n)
    for i in range(n):
        x[i] = q0[i]
        x[n + i] = qd0[i]
    u = np.empty(n)
    applied = np.empty(n)
    ring = np.empty((delay + 1, 2, n))
    qs, vel, acc = np.empty(n), np.empty((4, n)), np.empty((4, n))
    metrics[:, :] = 0.0
    saturated = 0
    h = ts / substeps
    for k in range(steps + 1):
        r = r_all[k]
        slot = k % (delay + 1)
        measure(q, qd, noise[0, k], noise[1, k], quantum, ring[slot, 0], ring[slot, 1])
        used = (k - delay) % (delay + 1) if k >= delay else 0
        _controller(kind, ring[used, 0], ring[used, 1], x, r, const, state, believed, bw, bmm, bv, a, u)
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
        over = False
        for i in range(n):
            lim = drive[4, i]
            ui = u[i]
            if ui > lim or ui < -lim:
                over = True
            applied[i] = min(max(ui, -lim), lim)
        if over:
            saturated += 1
        if k == steps:
            break
        reference_update(x, r, r_all[k + 1], ref_coef, x_next)
        x, x_next = x_next, x
        for _ in range(substeps):
            bad = _rk4_step(plant, drive, w, mm, v, q, qd, applied, h, qs, vel, acc, q_bound)
            if bad >= 0:
                return STATUS_DIVERGED, k + 1, bad, saturated
    for i in range(n):
        metrics[1, i] = math.sqrt(metrics[1, i] / (steps + 1))
    return STATUS_OK, steps, -1, saturated


# --------------------------------------------------------------------------------------------------
# The check against Pinocchio
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantCheck:
    """The compiled forward dynamics of one chain against ``pinocchio.aba``: what was checked and found.

    Attributes:
        states: Seeded states compared.
        seed: Seed of ``numpy.random.default_rng`` that drew them.
        rtol: Accepted relative error [-].
        worst_rel_error: Worst state's max_i |q̈_c,i - q̈_pin,i| / max_i |q̈_pin,i| [-].
        pinocchio_vs_exact: The same error of ``pinocchio.aba`` against the exact q̈ (for scale) [-].
    """

    states: int
    seed: int
    rtol: float
    worst_rel_error: float
    pinocchio_vs_exact: float

    def summary(self) -> str:
        """One line for a report's metadata, e.g. ``aba 1000 states seed 13 rtol 1e-10 worst 3.1e-15``."""
        return f"aba {self.states} states seed {self.seed} rtol {self.rtol:g} worst {self.worst_rel_error:.2g}"


def check_against_pinocchio(model: pinocchio.Model, packed: np.ndarray, states: int = CHECK_STATES,
                            seed: int = CHECK_SEED, rtol: float = CHECK_RTOL, speed: float = 2.0,
                            acceleration: float = 10.0) -> PlantCheck:  # fmt: skip
    """Compare the compiled forward dynamics of ``packed`` with ``pinocchio.aba`` on ``model`` (armature, no friction).

    States: q uniform in [-π, π] [rad], q̇ in ±``speed`` [rad/s], and τ = ``pinocchio.rnea``(q, q̇, a)
    for a uniform in ±``acceleration`` [rad/s²]: the exact answer is q̈ = a, never near zero, so the
    relative error of every state is meaningful.

    Raises:
        AmfcPinError: if a state's error exceeds ``rtol`` or is not finite ("the compiled plant disagrees").
    """
    n = packed.shape[0]
    if model.nv != n or states < 1:
        raise AmfcPinError(f"the model has {model.nv} joints, the compiled chain {n}; {states} states asked")
    rng = np.random.default_rng(seed)
    data = model.createData()
    d = pack_drive(None, n, None)
    w, mm, v = make_work(n)
    out = np.empty(n)
    qs = rng.uniform(-math.pi, math.pi, (states, n))
    qds = rng.uniform(-speed, speed, (states, n))
    accs = rng.uniform(-acceleration, acceleration, (states, n))
    errors = np.empty(states)
    exact = np.empty(states)
    rnea, aba = pinocchio.rnea, pinocchio.aba
    for s in range(states):
        q, qd, a = qs[s], qds[s], accs[s]
        tau = np.array(rnea(model, data, q, qd, a))
        ref = aba(model, data, q, qd, tau)
        fd_kernel(packed, d, w, mm, v, q, qd, tau, out)
        scale = np.max(np.abs(ref))
        errors[s] = np.max(np.abs(out - ref)) / scale
        exact[s] = np.max(np.abs(ref - a)) / scale
    worst = int(np.argmax(np.where(np.isfinite(errors), errors, np.inf)))
    if not errors[worst] <= rtol:
        raise AmfcPinError(
            f"the compiled plant disagrees with pinocchio.aba: relative error {errors[worst]:.3g} > {rtol:g} at"
            f" state {worst} of {states} (seed {seed}); it does not describe this model, so it is not used"
        )
    return PlantCheck(states, seed, rtol, float(errors[worst]), float(np.max(exact)))


_CHECKED: dict[str, PlantCheck] = {}


def checked_chain(model: pinocchio.Model, packed: np.ndarray | None = None) -> tuple[np.ndarray, PlantCheck]:
    """``pack(extract(model))`` (or ``packed``, for a test), checked against ``model`` once per process and chain.

    Raises:
        AmfcPinError: if the chain is not a serial revolute chain, or the check fails.
    """
    own = pack(extract(model))
    packed = own if packed is None else np.ascontiguousarray(packed, dtype=np.float64)
    key = hashlib.sha1(own.tobytes() + packed.tobytes()).hexdigest()
    if key not in _CHECKED:
        _CHECKED[key] = check_against_pinocchio(model, packed)
    return packed, _CHECKED[key]


# --------------------------------------------------------------------------------------------------
# One run
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LoopProblem:
    """Everything one compiled closed-loop run needs, as arrays.

    Attributes:
        plant: :func:`pack` of the true chain (checked).
        drive: :func:`pack_drive`: friction and the torque limit.
        believed: :func:`pack` of the controller's chain (checked; the plant's for the AMFC, unused).
        controller: :data:`CONTROLLER_AMFC`, :data:`CONTROLLER_COMPUTED_TORQUE` or :data:`CONTROLLER_NEWTON_EULER`.
        constants: The kernel's constants (AMFC (8, n); baselines (4, n): ω², 2ζω, K_p, K_v).
        initial_state: The kernel's initial state (AMFC (6, n)); copied per run.
        ref_coefficients: (8, n) of :meth:`ReferenceModel.per_joint_coefficients`.
        commands: r_k = r(k·Ts), k = 0 … N, shape (N+1, n) [rad].
        q0: Initial positions [rad]; the reference model starts at [q0; q̇0].
        qd0: Initial velocities [rad/s].
        ts: Sampling period [s].
        substeps: RK4 steps per sampling period.
        noise: (2, N+1, n): noise added to the measured q [rad] and q̇ [rad/s] at each sample.
        quantum: Encoder step [rad]; 0 for none.
        delay: Measurement delay [samples].
        checks: The checks of the plant and believed chains against ``pinocchio.aba``.
        q_bound: |q| above this [rad] is a divergence.
    """

    plant: np.ndarray
    drive: np.ndarray
    believed: np.ndarray
    controller: int
    constants: np.ndarray
    initial_state: np.ndarray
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


def run_compiled(problem: LoopProblem, record: bool = True) -> CompiledResult:
    """Run ``problem``'s closed loop in one compiled call.

    Args:
        problem: The arrays of the run.
        record: Return the trajectories too (else only the per-joint metrics, for sweeps).
    """
    p = problem
    n = p.plant.shape[0]
    rows = p.steps + 1 if record else 1
    q_out, qd_out, u_out, x_out = np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, 2 * n))
    metrics = np.zeros((3, n))
    status, step, joint, saturated = _closed_loop(
        p.plant, p.drive, p.believed, p.controller, p.constants, p.initial_state.copy(), p.ref_coefficients,
        p.commands, p.q0, p.qd0, p.ts, p.substeps, p.q_bound, p.noise, p.quantum, p.delay, record,
        q_out, qd_out, u_out, x_out, metrics,
    )  # fmt: skip
    extra: dict[str, Any] = {}
    if record:
        extra = {"t": np.arange(rows) * p.ts, "q": q_out, "qd": qd_out, "u": u_out, "x": x_out}
    return CompiledResult(int(status), int(step), int(joint), metrics[0].copy(), metrics[1].copy(),
                          metrics[2].copy(), saturated / (p.steps + 1), p.checks, **extra)  # fmt: skip


def _commands(command: Callable[[float], np.ndarray], ts: float, steps: int) -> np.ndarray:
    """r_k = command(k·Ts), k = 0 … N [rad]: vectorized for the paper's commands (the same arithmetic)."""
    if isinstance(command, Command):
        t = np.arange(steps + 1) * ts
        if command.kind == "step":
            return np.ascontiguousarray(np.broadcast_to(command.goal, (steps + 1, command.goal.shape[0])), dtype=float)
        fraction = np.minimum(t / command.ramp_time, 1.0)[:, None]
        return np.ascontiguousarray(command.start + (command.goal - command.start) * fraction, dtype=np.float64)
    return np.ascontiguousarray([command(k * ts) for k in range(steps + 1)], dtype=np.float64)


def compiled_kind(controller: Controller) -> int | None:
    """The loop's code of ``controller``, or None if it has no compiled step."""
    if isinstance(controller, DecoupledAmfc):
        return CONTROLLER_AMFC
    if type(controller) is ComputedTorqueController:
        return CONTROLLER_COMPUTED_TORQUE
    if type(controller) is NewtonEulerController:
        return CONTROLLER_NEWTON_EULER
    return None


def loop_problem(
    model: pinocchio.Model,
    controller: Controller,
    duration: float,
    q0: np.ndarray,
    ts: float,
    substeps: int = 1,
    torque_limit: np.ndarray | None = None,
    drive: Drive | None = None,
    sensor: Sensor | None = None,
) -> LoopProblem | None:
    """The arrays of ``simulate(model, controller, duration, q0, ts=ts, ...)``, or None without a compiled step.

    The plant (and a baseline's believed model) are checked against ``pinocchio.aba`` first
    (:func:`checked_chain`). The controller is read, not run: its constants, its initial kernel state
    and its reference trajectory (command and reference model).

    Raises:
        AmfcPinError: if a chain fails its check, or for arguments ``simulate`` would refuse.
    """
    kind = compiled_kind(controller)
    if kind is None:
        return None
    n = model.nv
    q0 = np.ascontiguousarray(q0, dtype=np.float64).reshape(-1)
    if q0.shape != (n,):
        raise AmfcPinError(f"q0 must have {n} entries for this {n}-joint model")
    if drive is not None and drive.has_friction and not np.array_equal(np.asarray(model.armature), drive.armature):
        raise AmfcPinError(f"the model's armature is not drive {drive.name!r}'s; apply the drive to the model")
    plant, plant_check = checked_chain(model)
    checks = (plant_check,)
    trajectory = controller.trajectory  # type: ignore[attr-defined]
    steps = round(duration / ts)
    commands = _commands(trajectory.command, trajectory.model.ts, steps)
    if kind == CONTROLLER_AMFC:
        believed = plant
        constants = controller.kernel_constants  # type: ignore[attr-defined]
        state = controller.initial_kernel_state()  # type: ignore[attr-defined]
    else:
        believed, believed_check = checked_chain(controller.model)  # type: ignore[attr-defined]
        checks += (believed_check,)
        constants = controller.kernel_constants  # type: ignore[attr-defined]
        state = np.zeros((1, n))
    noise = np.zeros((2, steps + 1, n)) if sensor is None else sensor.noise
    if noise.shape != (2, steps + 1, n):
        raise AmfcPinError(f"the sensor's noise has shape {noise.shape}; this run needs (2, {steps + 1}, {n})")
    return LoopProblem(
        plant=plant,
        drive=pack_drive(drive, n, torque_limit),
        believed=believed,
        controller=kind,
        constants=np.ascontiguousarray(constants, dtype=np.float64),
        initial_state=np.ascontiguousarray(state, dtype=np.float64),
        ref_coefficients=np.ascontiguousarray(trajectory.model.per_joint_coefficients()),
        commands=commands,
        q0=q0,
        qd0=np.zeros(n),
        ts=float(ts),
        substeps=int(substeps),
        noise=noise,
        quantum=0.0 if sensor is None else sensor.quantum,
        delay=0 if sensor is None else sensor.delay,
        checks=checks,
    )
