"""The adaptive controllers' dynamics as scalar loops on a :class:`~amfc_pin.opcount.dynamics.Chain`.

Passivity's one-pass torque and Slotine-Li's O(n) and O(n²) forms, written out so that counting
scalars give Table IV's counts. The polarization and the turned-frame parameters: docs/architecture.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .counting import cos, sin
from .dynamics import Chain, Link, rnea
from .spatial import (
    ZERO,
    Vec,
    add,
    cross,
    dense,
    dot,
    force_to_parent,
    force_to_parent_z,
    motion_to_child,
    mul,
    rotate_z,
    rz_t,
    scalars,
    scale,
    sub,
)

__all__ = [
    "Kinematics",
    "forward",
    "frame_maps",
    "gravity",
    "passivity_torque",
    "slotine_li_regressor",
    "slotine_li_torque",
    "slotine_li_torque_explicit",
    "turned_gain",
]

Scalar = Any
GAIN_ZERO = 1e-12  # |entry| ≤ this × max |Γ'| is a structural zero of Γ' = T Γ Tᵀ (T's rounding is ~1e-16)
_SYM = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))  # (xx, xy, yy, xz, yz, zz): Pinocchio's order


class _StructuralOne:
    """An entry that is one by the algorithm's structure (a unit parameter): ``ONE * x`` is x, free."""

    __slots__ = ()

    def __mul__(self, other: Scalar) -> Scalar:
        return other

    __rmul__ = __mul__

    def __repr__(self) -> str:
        return "ONE"


ONE = _StructuralOne()
"""A structural one: multiplying by it costs nothing (the unit columns of the body regressor)."""


def gravity(chain: Chain, q: Sequence[Scalar]) -> list[Scalar]:
    """ĝ(q) [N·m]: :func:`~amfc_pin.opcount.dynamics.rnea` with q̇ and q̈ structural zeros."""
    zeros = [ZERO] * chain.n
    return rnea(chain, q, zeros, zeros)


# --- Frames of the parameters ---------------------------------------------------------------------


def _sym_matrix(iota: np.ndarray) -> np.ndarray:
    out = np.zeros((3, 3))
    for value, (a, b) in zip(iota, _SYM, strict=True):
        out[a, b] = out[b, a] = value
    return out


def frame_maps(chain: Chain) -> list[np.ndarray]:
    """T_k (10×10) with θ'_k = T_k θ_k: link k's Pinocchio parameters in the chain's turned frame.

    The chain turns each joint frame by Q_k (:attr:`~amfc_pin.opcount.dynamics.Chain.axis_frames`,
    same origin), so m' = m, h' = Q_kᵀ h, Ī' = Q_kᵀ Ī Q_k. Then Y_SL = Y'_SL T (block-diagonal T).
    For axis-aligned joints (the PUMA, UR5, xArm7) T is a signed permutation.
    """
    maps = []
    for frame in chain.axis_frames:
        q_k = np.asarray(frame, dtype=float)
        t = np.zeros((10, 10))
        t[0, 0] = 1.0
        t[1:4, 1:4] = q_k.T
        for j in range(6):
            unit = np.zeros(6)
            unit[j] = 1.0
            turned = q_k.T @ _sym_matrix(unit) @ q_k
            t[4:, 4 + j] = [turned[a, b] for a, b in _SYM]
        maps.append(t)
    return maps


def turned_gain(t: np.ndarray, gain: np.ndarray, wrap: Any) -> list[list[Scalar]]:
    """Ts Γ'_k = T_k diag(``gain``) T_kᵀ as 10×10 scalars made by ``wrap``, :data:`ZERO` where structurally zero."""
    dense_gain = t @ np.diag(gain) @ t.T
    limit = GAIN_ZERO * float(np.max(np.abs(dense_gain))) if dense_gain.size else 0.0
    return [[ZERO if abs(v) <= limit else wrap(float(v)) for v in row] for row in dense_gain]


# --- The forward pass shared by passivity and Slotine-Li -------------------------------------------


class Kinematics:
    """The forward pass of one step: per link, rotation, velocity, reference velocity and acceleration.

    Attributes:
        rotations: R_k = R_J Rz(q_k), parent to link k (the root's is unused and left empty).
        v: (lin, ang) velocity of each link [m/s, rad/s].
        v_r: (lin, ang) reference velocity, from q̇_r.
        a_r: (lin, ang) reference acceleration, polarized, gravity included (the base accelerates at -g).
        w: (lin, ang) of s propagated like a velocity, if asked for; else None.
    """

    __slots__ = ("a_r", "rotations", "v", "v_r", "w")

    def __init__(self, n: int) -> None:
        self.rotations: list = [()] * n
        self.v: list = [()] * n
        self.v_r: list = [()] * n
        self.a_r: list = [()] * n
        self.w: list | None = None


def forward(
    chain: Chain,
    q: Sequence[Scalar],
    qd: Sequence[Scalar],
    qd_r: Sequence[Scalar],
    qdd_r: Sequence[Scalar],
    s: Sequence[Scalar] | None = None,
) -> Kinematics:
    """Velocities from q̇, reference velocities from q̇_r, polarized reference accelerations from q̈_r.

    a_r,k = X_k a_r,λ + S q̈_r,k + ½[(X_k v_r,λ) × S q̇_k + (X_k v_λ) × S q̇_r,k]; with ``s``, also
    w_k = X_k w_λ + S s_k. The halves ½q̇_k, ½q̇_r,k cost 2 mult. per joint (root excepted).
    """
    q, qd, qd_r, qdd_r = scalars(q), scalars(qd), scalars(qd_r), scalars(qdd_r)
    n = chain.n
    kin = Kinematics(n)
    if s is not None:
        s = scalars(s)
        kin.w = [()] * n
    for k, link in enumerate(chain.links):
        c, sn = cos(q[k]), sin(q[k])
        if k == 0:  # base at rest: v = S q̇, v_r = S q̇_r, a_r = Rz(q₁)ᵀ(-g) + S q̈_r
            kin.v[0] = ((ZERO, ZERO, ZERO), (ZERO, ZERO, qd[0]))
            kin.v_r[0] = ((ZERO, ZERO, ZERO), (ZERO, ZERO, qd_r[0]))
            kin.a_r[0] = (rz_t(c, sn, chain.gravity_root), (ZERO, ZERO, qdd_r[0]))
            if kin.w is not None:
                kin.w[0] = ((ZERO, ZERO, ZERO), (ZERO, ZERO, s[0]))
            continue
        r = kin.rotations[k] = rotate_z(link.rotation, c, sn)
        p = link.translation
        lin, ang = motion_to_child(r, p, *kin.v[k - 1])
        lin_r, ang_r = motion_to_child(r, p, *kin.v_r[k - 1])
        acc_lin, acc_ang = motion_to_child(r, p, *kin.a_r[k - 1])
        hq, hr = 0.5 * qd[k], 0.5 * qd_r[k]
        # ½[(X v_r,λ) × e_z q̇ + (X v_λ) × e_z q̇_r], angular and linear; u × e_z σ = (u_y σ, -u_x σ, 0).
        acc_ang = (
            acc_ang[0] + (ang_r[1] * hq + ang[1] * hr),
            acc_ang[1] - (ang_r[0] * hq + ang[0] * hr),
            acc_ang[2] + qdd_r[k],
        )
        acc_lin = (
            acc_lin[0] + (lin_r[1] * hq + lin[1] * hr),
            acc_lin[1] - (lin_r[0] * hq + lin[0] * hr),
            acc_lin[2],
        )
        kin.v[k] = (lin, (ang[0], ang[1], ang[2] + qd[k]))
        kin.v_r[k] = (lin_r, (ang_r[0], ang_r[1], ang_r[2] + qd_r[k]))
        kin.a_r[k] = (acc_lin, acc_ang)
        if kin.w is not None:
            w_lin, w_ang = motion_to_child(r, p, *kin.w[k - 1])
            kin.w[k] = (w_lin, (w_ang[0], w_ang[1], w_ang[2] + s[k]))
    return kin


def _backward(chain: Chain, kin: Kinematics, f_lin: list, f_ang: list, root_z: Scalar) -> list[Scalar]:
    """τ_k = Sᵀ f_k after the children's forces are added (f_lin, f_ang of links 1 … n-1, modified)."""
    n = chain.n
    tau: list[Scalar] = [ZERO] * n
    for k in range(n - 1, 0, -1):
        tau[k] = f_ang[k][2]
        if k == 1:
            root_z = root_z + force_to_parent_z(kin.rotations[1], chain.links[1].translation, f_lin[1], f_ang[1])
        else:
            lin_p, ang_p = force_to_parent(kin.rotations[k], chain.links[k].translation, f_lin[k], f_ang[k])
            f_lin[k - 1] = add(f_lin[k - 1], lin_p)
            f_ang[k - 1] = add(f_ang[k - 1], ang_p)
    tau[0] = root_z
    return tau


# --- Passivity: model constants, body force via the centre of mass --------------------------------


def _passivity_body(link: Link, v: tuple, v_r: tuple, a_r: tuple, z_only: bool) -> tuple | Scalar:
    """Polarized body force of a known link: (f_lin, f_ang), or the axial moment alone if ``z_only``.

    a_c = a + α × c + ½(ω × v_c,r + ω_r × v_c), v_c = v + ω × c; f_lin = m a_c;
    f_ang = I_c α + ½(ω × I_c ω_r + ω_r × I_c ω) + c × f_lin.
    """
    (lin, ang), (lin_r, ang_r), (acc, alpha) = v, v_r, a_r
    c, m, i_c = link.com, link.mass, link.inertia_com
    v_c = add(lin, cross(ang, c))
    v_cr = add(lin_r, cross(ang_r, c))
    mix = add(cross(ang, v_cr), cross(ang_r, v_c))
    a_c = add(add(acc, cross(alpha, c)), scale(0.5, mix))
    if z_only:
        i_w, i_wr = (dot(i_c[0], ang), dot(i_c[1], ang)), (dot(i_c[0], ang_r), dot(i_c[1], ang_r))
        f_x, f_y = m * a_c[0], m * a_c[1]
        gyro_z = 0.5 * ((ang[0] * i_wr[1] - ang[1] * i_wr[0]) + (ang_r[0] * i_w[1] - ang_r[1] * i_w[0]))
        return dot(i_c[2], alpha) + gyro_z + (c[0] * f_y - c[1] * f_x)
    i_w, i_wr = mul(i_c, ang), mul(i_c, ang_r)
    f_lin = scale(m, a_c)
    gyro = scale(0.5, add(cross(ang, i_wr), cross(ang_r, i_w)))
    return f_lin, add(add(mul(i_c, alpha), gyro), cross(c, f_lin))


def passivity_torque(
    chain: Chain, q: Sequence[Scalar], qd: Sequence[Scalar], qd_r: Sequence[Scalar], qdd_r: Sequence[Scalar]
) -> list[Scalar]:
    """M(q) q̈_r + C(q, q̇) q̇_r + g(q) [N·m] in one pass, C Christoffel-consistent (armature included)."""
    kin = forward(chain, q, qd, qd_r, qdd_r)
    n = chain.n
    f_lin: list = [()] * n
    f_ang: list = [()] * n
    root_z = _passivity_body(chain.links[0], kin.v[0], kin.v_r[0], kin.a_r[0], z_only=True)
    for k in range(1, n):
        f_lin[k], f_ang[k] = _passivity_body(chain.links[k], kin.v[k], kin.v_r[k], kin.a_r[k], z_only=False)
    tau = _backward(chain, kin, f_lin, f_ang, root_z)
    if chain.has_armature:
        tau = [t + link.armature * a for t, link, a in zip(tau, chain.links, scalars(qdd_r), strict=True)]
    return [dense(t) for t in tau]


# --- Slotine-Li: estimated parameters, body force and its regressor about the frame origin --------


def _beta(v: tuple, v_r: tuple, a_r: tuple) -> Vec:
    """β = a + ½(ω × v_r + ω_r × v): the origin's acceleration with the polarized Coriolis part."""
    (lin, ang), (lin_r, ang_r) = v, v_r
    return add(a_r[0], scale(0.5, add(cross(ang, lin_r), cross(ang_r, lin))))


def _sym(x: Vec, y: Vec) -> tuple:
    """XᵀE_j y for Ī's basis (xx, xy, yy, xz, yz, zz): (x₀y₀, x₀y₁ + x₁y₀, x₁y₁, x₀y₂ + x₂y₀, x₁y₂ + x₂y₁, x₂y₂)."""
    return (
        x[0] * y[0],
        x[0] * y[1] + x[1] * y[0],
        x[1] * y[1],
        x[0] * y[2] + x[2] * y[0],
        x[1] * y[2] + x[2] * y[1],
        x[2] * y[2],
    )


def _sym_mul(iota: Sequence[Scalar], y: Vec) -> Vec:
    """Ī y for Ī given as (xx, xy, yy, xz, yz, zz): 9 mult., 6 add."""
    xx, xy, yy, xz, yz, zz = iota
    return (xx * y[0] + xy * y[1] + xz * y[2], xy * y[0] + yy * y[1] + yz * y[2], xz * y[0] + yz * y[1] + zz * y[2])


def _sym_mul_xy(iota: Sequence[Scalar], y: Vec) -> tuple:
    """The x and y entries of Ī y only: 6 mult., 4 add."""
    xx, xy, yy, xz, yz, _ = iota
    return (xx * y[0] + xy * y[1] + xz * y[2], xy * y[0] + yy * y[1] + yz * y[2])


def _estimated_body(theta: Sequence[Scalar], v: tuple, v_r: tuple, a_r: tuple, beta: Vec, z_only: bool) -> tuple:
    """F = A_k θ (formulas in the module docstring): (f_lin, f_ang), or the axial moment if ``z_only``."""
    m, h, iota = theta[0], tuple(theta[1:4]), theta[4:10]
    ang, ang_r, alpha = v[1], v_r[1], a_r[1]
    if z_only:
        i_w, i_wr = _sym_mul_xy(iota, ang), _sym_mul_xy(iota, ang_r)
        i_a_z = iota[3] * alpha[0] + iota[4] * alpha[1] + iota[5] * alpha[2]
        gyro_z = 0.5 * ((ang[0] * i_wr[1] - ang[1] * i_wr[0]) + (ang_r[0] * i_w[1] - ang_r[1] * i_w[0]))
        return i_a_z + gyro_z + (h[0] * beta[1] - h[1] * beta[0])
    i_w, i_wr = _sym_mul(iota, ang), _sym_mul(iota, ang_r)
    d, d_h, d_rh = dot(ang, ang_r), 0.5 * dot(ang, h), 0.5 * dot(ang_r, h)
    sym_h = sub(add(scale(d_h, ang_r), scale(d_rh, ang)), scale(d, h))
    f_lin = add(add(scale(m, beta), cross(alpha, h)), sym_h)
    gyro = scale(0.5, add(cross(ang, i_wr), cross(ang_r, i_w)))
    f_ang = add(add(_sym_mul(iota, alpha), gyro), cross(h, beta))
    return f_lin, f_ang


def _regressor_transpose(v: tuple, v_r: tuple, a_r: tuple, beta: Vec, w: tuple) -> list[Scalar]:
    """A_kᵀ w (10 numbers): ∂(w·f)/∂θ_k for the body force of :func:`_estimated_body`.

    m: w_l·β; h: w_l × α + ½[ω_r (ω·w_l) + ω (ω_r·w_l)] - (ω·ω_r) w_l + β × w_ω;
    Ī: sym(w_ω, α) + sym(½ w_ω × ω, ω_r) + sym(½ w_ω × ω_r, ω).
    """
    ang, ang_r, alpha = v[1], v_r[1], a_r[1]
    w_l, w_w = w
    d = dot(ang, ang_r)
    d_l, d_rl = 0.5 * dot(ang, w_l), 0.5 * dot(ang_r, w_l)
    g_h = add(sub(add(cross(w_l, alpha), add(scale(d_l, ang_r), scale(d_rl, ang))), scale(d, w_l)), cross(beta, w_w))
    half_w = scale(0.5, w_w)
    parts = zip(_sym(w_w, alpha), _sym(cross(half_w, ang), ang_r), _sym(cross(half_w, ang_r), ang), strict=True)
    return [dot(w_l, beta), *g_h, *(a + b + c for a, b, c in parts)]


def _update(theta: list, gain: Sequence[Sequence[Scalar]], grad: Sequence[Scalar]) -> None:
    """θ̂' ← θ̂' - (Ts Γ') grad in place; ``gain`` is 10×10 with :data:`ZERO` off its structure."""
    for j in range(10):
        step = ZERO
        for i in range(10):
            step = step + gain[j][i] * grad[i]
        theta[j] = theta[j] - step


def slotine_li_torque(
    chain: Chain,
    q: Sequence[Scalar],
    qd: Sequence[Scalar],
    qd_r: Sequence[Scalar],
    qdd_r: Sequence[Scalar],
    s: Sequence[Scalar],
    theta: list[list[Scalar]],
    gains: Sequence[Sequence[Sequence[Scalar]]],
) -> list[Scalar]:
    """Y_SL θ̂' [N·m] in O(n), then θ̂' ← θ̂' - Ts Γ' Y_SLᵀ s, Y never formed (the counted ``slotine-li``).

    Args:
        chain: Model constants (only its kinematics and gravity matter; the link parameters are θ̂').
        q: Positions [rad].
        qd: Velocities [rad/s].
        qd_r: Reference velocities [rad/s].
        qdd_r: Reference accelerations [rad/s²].
        s: Sliding variable [rad/s].
        theta: Per link θ̂'_k (ten scalars each, turned frames), updated in place.
        gains: Per link Ts Γ'_k (10×10 nested; :data:`ZERO` where structurally zero), :func:`turned_gain`.

    Returns:
        Y_SL θ̂' with the θ̂' from before the update, n scalars.
    """
    n = chain.n
    kin = forward(chain, q, qd, qd_r, qdd_r, s)
    f_lin: list = [()] * n
    f_ang: list = [()] * n
    root_z: Scalar = ZERO
    for k in range(n):
        beta = _beta(kin.v[k], kin.v_r[k], kin.a_r[k])
        grad = _regressor_transpose(kin.v[k], kin.v_r[k], kin.a_r[k], beta, kin.w[k])
        if k == 0:
            root_z = _estimated_body(theta[0], kin.v[0], kin.v_r[0], kin.a_r[0], beta, z_only=True)
        else:
            f_lin[k], f_ang[k] = _estimated_body(theta[k], kin.v[k], kin.v_r[k], kin.a_r[k], beta, z_only=False)
        _update(theta[k], gains[k], grad)  # after f_k: the torque uses the current θ̂ (explicit Euler)
    return [dense(t) for t in _backward(chain, kin, f_lin, f_ang, root_z)]


# --- Slotine-Li with Y formed (O(n²)): the recursive regressor --------------------------------------


def _unit_inertia_times(unit: Sequence[Scalar], y: Vec) -> Vec:
    xx, xy, yy, xz, yz, zz = unit
    return (xx * y[0] + xy * y[1] + xz * y[2], xy * y[0] + yy * y[1] + yz * y[2], xz * y[0] + yz * y[1] + zz * y[2])


def _body_regressor(v: tuple, v_r: tuple, a_r: tuple) -> list[tuple[Vec, Vec]]:
    """A_k as ten columns (f_lin, f_ang), each the body force of one unit parameter (ZERO-structured)."""
    ang, ang_r, alpha = v[1], v_r[1], a_r[1]
    beta = _beta(v, v_r, a_r)
    zero3 = (ZERO, ZERO, ZERO)
    cols: list[tuple[Vec, Vec]] = [(beta, zero3)]
    d = dot(ang, ang_r)
    half = scale(0.5, ang)
    for j in range(3):  # h_j: f_lin = K e_j, K = [α]× + ω_r (½ω)ᵀ + (½ω) ω_rᵀ - (ω·ω_r) 1; f_ang = e_j × β
        e = tuple(ONE if i == j else ZERO for i in range(3))
        k_col = add(cross(alpha, e), tuple(ang_r[i] * half[j] + half[i] * ang_r[j] for i in range(3)))
        k_col = tuple(k_col[i] - d if i == j else k_col[i] for i in range(3))
        cols.append((k_col, cross(e, beta)))
    for j in range(6):  # Ī_j: f_ang = E_j α + (½ω) × E_j ω_r + ω_r × E_j (½ω)
        unit = [ONE if i == j else ZERO for i in range(6)]
        e_alpha, e_wr, e_half = (_unit_inertia_times(unit, y) for y in (alpha, ang_r, half))
        cols.append((zero3, add(add(e_alpha, cross(half, e_wr)), cross(ang_r, e_half))))
    return cols


def slotine_li_regressor(
    chain: Chain, q: Sequence[Scalar], qd: Sequence[Scalar], qd_r: Sequence[Scalar], qdd_r: Sequence[Scalar]
) -> list[list[list[Scalar] | None]]:
    """Y'_SL by the recursive regressor: ``y[i][k]`` is joint i's row of link k's ten columns (k ≥ i).

    Parameters in the turned frames: Y_SL = Y' T (:func:`frame_maps`). Entries for k < i are
    structurally zero and left out (``y[i][k]`` is None there).
    """
    kin = forward(chain, q, qd, qd_r, qdd_r)
    n = chain.n
    y: list[list] = [[None] * n for _ in range(n)]
    for k in range(n):
        cols = _body_regressor(kin.v[k], kin.v_r[k], kin.a_r[k])
        y[k][k] = [f_ang[2] for _, f_ang in cols]
        for i in range(k, 0, -1):  # X* from link i to its parent i - 1
            r, p = kin.rotations[i], chain.links[i].translation
            if i == 1:
                y[0][k] = [force_to_parent_z(r, p, f_lin, f_ang) for f_lin, f_ang in cols]
            else:
                cols = [force_to_parent(r, p, f_lin, f_ang) for f_lin, f_ang in cols]
                y[i - 1][k] = [f_ang[2] for _, f_ang in cols]
    return y


def slotine_li_torque_explicit(
    chain: Chain,
    q: Sequence[Scalar],
    qd: Sequence[Scalar],
    qd_r: Sequence[Scalar],
    qdd_r: Sequence[Scalar],
    s: Sequence[Scalar],
    theta: list[list[Scalar]],
    gains: Sequence[Sequence[Sequence[Scalar]]],
) -> list[Scalar]:
    """:func:`slotine_li_torque` with Y formed: Y θ̂' and Yᵀ s as sums over Y's n(n+1)/2 filled blocks."""
    n = chain.n
    s = scalars(s)
    y = slotine_li_regressor(chain, q, qd, qd_r, qdd_r)
    tau = []
    for i in range(n):
        acc = ZERO
        for k in range(i, n):
            for j in range(10):
                acc = acc + y[i][k][j] * theta[k][j]
        tau.append(acc)
    for k in range(n):
        grad = []
        for j in range(10):
            acc = ZERO
            for i in range(k + 1):
                acc = acc + y[i][k][j] * s[i]
            grad.append(acc)
        _update(theta[k], gains[k], grad)
    return [dense(t) for t in tau]
