"""RNEA, CRBA and nonLinearEffects as scalar loops, for floats or :class:`~amfc_pin.opcount.counting.Counted`.

Equal to Pinocchio's to rounding, armature included, on the chain read by
:func:`amfc_pin.dynamics.chain.extract` with each link frame turned so its joint axis is z. How the
work is kept small, and the resulting counts: docs/architecture.md.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import numpy as np
import pinocchio

from ..dynamics.chain import ChainArrays, axis_frame, extract
from .counting import cos, sin
from .spatial import ZERO, Mat, Scalar, Vec
from .spatial import add as _add
from .spatial import cross as _cross
from .spatial import dense as _dense
from .spatial import dot as _dot
from .spatial import force_to_parent as _force_to_parent
from .spatial import force_to_parent_z as _force_to_parent_z
from .spatial import motion_to_child as _motion_to_child
from .spatial import mul as _mul
from .spatial import mul_t as _mul_t
from .spatial import rotate_z as _rotate_z
from .spatial import rz_t as _rz_t
from .spatial import scalars as _scalars

__all__ = ["ZERO", "Chain", "Link", "chain_from_arrays", "chain_from_model", "crba", "nonlinear_effects", "rnea"]


@dataclass(frozen=True)
class Link:
    """One joint and the body it carries, in the turned frame whose z axis is the joint axis.

    Attributes:
        rotation: R_J, rotation of the joint frame at q = 0 in the parent's frame (rows).
        translation: p_J, joint frame origin in the parent's frame [m].
        mass: m [kg].
        com: c, centre of mass [m].
        inertia_com: I_c, rotational inertia about the centre of mass [kg·m²] (rows).
        first_moment: h = m c [kg·m].
        inertia_origin: Ī = I_c - m [c]×[c]×, rotational inertia about the frame origin [kg·m²].
        subtree_mass: Mass of this link and all links after it [kg].
        armature: Rotor inertia added to the joint [kg·m²] (``model.armature``).
    """

    rotation: Mat
    translation: Vec
    mass: Scalar
    com: Vec
    inertia_com: Mat
    first_moment: Vec
    inertia_origin: Mat
    subtree_mass: Scalar
    armature: Scalar


@dataclass(frozen=True)
class Chain:
    """A serial chain of revolute joints, ready for :func:`rnea`, :func:`crba`, :func:`nonlinear_effects`.

    Attributes:
        links: Links from the base outwards.
        gravity_root: -g in the first joint's frame at q = 0 [m/s²] (R_J1ᵀ(-g): the base is at rest,
            so the first link's acceleration is Rz(q₁)ᵀ of it).
        has_armature: Whether any armature is non-zero (if not, no work is spent on it).
        axis_frames: Per joint, Q_k: the turned frame in Pinocchio's joint frame (Q_k e_z = the joint
            axis, same origin; rows). Offline constants, which :meth:`map` leaves as floats: they
            only convert parameters between Pinocchio's frames and the turned ones.
    """

    links: tuple[Link, ...]
    gravity_root: Vec
    has_armature: bool
    axis_frames: tuple[Mat, ...] = ()

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.links)

    def map(self, f: Callable[[float], Scalar]) -> Chain:
        """The same chain with ``f`` applied to every constant (e.g. ``Counted``)."""
        links = tuple(Link(**{fl.name: _map(getattr(link, fl.name), f) for fl in fields(Link)}) for link in self.links)
        return Chain(links, _map(self.gravity_root, f), self.has_armature, self.axis_frames)


def _map(value: object, f: Callable[[float], Scalar]) -> object:
    if isinstance(value, tuple):
        return tuple(_map(v, f) for v in value)
    return f(value)


def _rows(matrix: np.ndarray) -> Mat:
    return tuple(tuple(float(v) for v in row) for row in matrix)


def _vec(vector: np.ndarray) -> Vec:
    return tuple(float(v) for v in vector)


def chain_from_model(model: pinocchio.Model) -> Chain:
    """The chain constants of a Pinocchio model (done once, offline; no per-step work).

    Reads the model through :func:`amfc_pin.dynamics.chain.extract` and re-expresses each link in the
    frame turned so that its joint axis is z.

    Raises:
        AmfcPinError: unless the model is a serial chain of 1-dof revolute joints about fixed axes.
    """
    return chain_from_arrays(extract(model))


def chain_from_arrays(arrays: ChainArrays) -> Chain:
    """The counted form of a chain's constants, each link frame turned so that its joint axis is z.

    Args:
        arrays: The chain in Pinocchio's joint frames, from :func:`amfc_pin.dynamics.chain.extract`.

    Returns:
        Float constants; :meth:`Chain.map` turns them into counting scalars.
    """
    n = arrays.n
    frames = [np.eye(3)] + [axis_frame(arrays.axis[k]) for k in range(n)]
    masses = [arrays.mass[k] for k in range(n)]
    links = []
    for k in range(1, n + 1):
        q_parent, q_self = frames[k - 1], frames[k]
        m = float(arrays.mass[k - 1])
        c = q_self.T @ arrays.com[k - 1]
        i_c = q_self.T @ arrays.inertia[k - 1] @ q_self
        cx = pinocchio.skew(c)
        links.append(
            Link(
                rotation=_rows(q_parent.T @ arrays.rotation[k - 1] @ q_self),
                translation=_vec(q_parent.T @ arrays.translation[k - 1]),
                mass=m,
                com=_vec(c),
                inertia_com=_rows(i_c),
                first_moment=_vec(m * c),
                inertia_origin=_rows(i_c - m * cx @ cx),
                subtree_mass=float(sum(masses[k - 1 :])),
                armature=float(arrays.armature[k - 1]),
            )
        )
    gravity_root = np.asarray(links[0].rotation).T @ -arrays.gravity
    axis_frames = tuple(_rows(frame) for frame in frames[1:])
    return Chain(tuple(links), _vec(gravity_root), bool(np.any(arrays.armature != 0.0)), axis_frames)


def _com_acceleration(link: Link, lin: Vec, ang: Vec, acc_lin: Vec, acc_ang: Vec) -> Vec:
    """A + ω̇ × c + ω × v_c with v_c = v + ω × c: the centre of mass's acceleration [m/s²]."""
    c = link.com
    v_c = _add(lin, _cross(ang, c))
    return _add(_add(acc_lin, _cross(acc_ang, c)), _cross(ang, v_c))


def _body_force(link: Link, lin: Vec, ang: Vec, acc_lin: Vec, acc_ang: Vec) -> tuple[Vec, Vec]:
    """F = I a + v ×* I v about the frame origin, via the centre of mass: f_lin = m a_c."""
    a_c, m = _com_acceleration(link, lin, ang, acc_lin, acc_ang), link.mass
    f_lin = (m * a_c[0], m * a_c[1], m * a_c[2])
    i_c = link.inertia_com
    moment = _add(_add(_mul(i_c, acc_ang), _cross(ang, _mul(i_c, ang))), _cross(link.com, f_lin))
    return f_lin, moment


def _body_moment_z(link: Link, ang: Vec, acc_ang: Vec, f_lin: tuple[Scalar, Scalar]) -> Scalar:
    """(I_c ω̇ + ω × I_c ω + c × f_lin)_z only, from f_lin's x and y."""
    i_c, c = link.inertia_com, link.com
    i_w = (_dot(i_c[0], ang), _dot(i_c[1], ang))
    return _dot(i_c[2], acc_ang) + (ang[0] * i_w[1] - ang[1] * i_w[0]) + (c[0] * f_lin[1] - c[1] * f_lin[0])


# --- The algorithms ------------------------------------------------------------------------------


def rnea(chain: Chain, q: Sequence[Scalar], qd: Sequence[Scalar], qdd: Sequence[Scalar]) -> list[Scalar]:
    """Inverse dynamics τ = M(q) q̈ + b(q, q̇) [N·m], Featherstone's RNEA in link coordinates.

    Args:
        chain: Model constants, from :func:`chain_from_model`.
        q: Joint positions [rad], n scalars.
        qd: Joint velocities [rad/s].
        qdd: Joint accelerations [rad/s²]; entries may be :data:`ZERO`.

    Returns:
        Joint torques [N·m], n scalars of the inputs' type.
    """
    q, qd, qdd = _scalars(q), _scalars(qd), _scalars(qdd)
    n = chain.n
    rotations: list[Mat] = [()] * n
    f_lin: list[Vec] = [()] * n
    f_ang: list[Vec] = [()] * n
    root_z: Scalar = ZERO
    for k, link in enumerate(chain.links):
        c, s = cos(q[k]), sin(q[k])
        if k == 0:  # base at rest: v = S q̇, a = X a_0 + S q̈ with a_0 = -g
            lin, ang = (ZERO, ZERO, ZERO), (ZERO, ZERO, qd[0])
            acc_lin, acc_ang = _rz_t(c, s, chain.gravity_root), (ZERO, ZERO, qdd[0])
            a_c = _com_acceleration(link, lin, ang, acc_lin, acc_ang)
            root_z = _body_moment_z(link, ang, acc_ang, (link.mass * a_c[0], link.mass * a_c[1]))
            continue
        r = rotations[k] = _rotate_z(link.rotation, c, s)
        p = link.translation
        lin, ang_x = _motion_to_child(r, p, lin, ang)  # v_k = X v_λ + S q̇
        acc_lin, acc_x = _motion_to_child(r, p, acc_lin, acc_ang)  # a_k = X a_λ + v_k × S q̇ + S q̈
        ang = (ang_x[0], ang_x[1], ang_x[2] + qd[k])
        acc_lin = (acc_lin[0] + lin[1] * qd[k], acc_lin[1] - lin[0] * qd[k], acc_lin[2])
        acc_ang = (acc_x[0] + ang[1] * qd[k], acc_x[1] - ang[0] * qd[k], acc_x[2] + qdd[k])
        f_lin[k], f_ang[k] = _body_force(link, lin, ang, acc_lin, acc_ang)
    tau: list[Scalar] = [ZERO] * n
    for k in range(n - 1, 0, -1):
        tau[k] = f_ang[k][2]  # Sᵀ f_k
        if k == 1:
            root_z = root_z + _force_to_parent_z(rotations[1], chain.links[1].translation, f_lin[1], f_ang[1])
        else:
            lin_p, ang_p = _force_to_parent(rotations[k], chain.links[k].translation, f_lin[k], f_ang[k])
            f_lin[k - 1] = _add(f_lin[k - 1], lin_p)
            f_ang[k - 1] = _add(f_ang[k - 1], ang_p)
    tau[0] = root_z
    if chain.has_armature:
        tau = [t + link.armature * a for t, link, a in zip(tau, chain.links, qdd, strict=True)]
    return [_dense(t) for t in tau]


def nonlinear_effects(chain: Chain, q: Sequence[Scalar], qd: Sequence[Scalar]) -> list[Scalar]:
    """b(q, q̇) = C(q, q̇) q̇ + g(q) [N·m]: :func:`rnea` with q̈ a structural zero."""
    return rnea(chain, q, qd, [ZERO] * chain.n)


def _inertia_to_parent(
    r: Mat, p: Vec, m: Scalar, h: Vec, i_o: Mat
) -> tuple[Vec, tuple[Scalar, Scalar, Scalar, Scalar, Scalar, Scalar]]:
    """(h', Ī') of an inertia (m, h, Ī) moved to the parent frame, Ī' as (xx, yy, zz, xy, xz, yz).

    h' = R h + m p and Ī' = R Ī Rᵀ + (y·p + p·h') 1 - y pᵀ - p h'ᵀ with y = R h.
    """
    y = _mul(r, h)
    h_p = (y[0] + m * p[0], y[1] + m * p[1], y[2] + m * p[2])
    b = tuple(_mul_t(i_o, row) for row in r)  # rows of R Ī (Ī symmetric)
    d = _dot(y, p) + _dot(p, h_p)

    def entry(i: int, j: int) -> Scalar:
        rotated = _dot(b[i], r[j])
        shift = y[i] * p[j] + p[i] * h_p[j]
        return rotated + d - shift if i == j else rotated - shift

    return h_p, (entry(0, 0), entry(1, 1), entry(2, 2), entry(0, 1), entry(0, 2), entry(1, 2))


def _inertia_zz_to_parent(r: Mat, p: Vec, m: Scalar, h: Vec, i_o: Mat) -> Scalar:
    """Ī'_zz only, (R Ī Rᵀ)_zz + p_x (y_x + h'_x) + p_y (y_y + h'_y): what the root link needs."""
    y = (_dot(r[0], h), _dot(r[1], h))
    shift = p[0] * (y[0] + (y[0] + m * p[0])) + p[1] * (y[1] + (y[1] + m * p[1]))
    return _dot(r[2], _mul(i_o, r[2])) + shift


def crba(chain: Chain, q: Sequence[Scalar]) -> list[list[Scalar]]:
    """Joint-space inertia M(q) [kg·m²], both triangles, by Featherstone's CRBA in link coordinates.

    Args:
        chain: Model constants, from :func:`chain_from_model`.
        q: Joint positions [rad], n scalars (M does not depend on q₁, which is not used).

    Returns:
        M as n rows of n scalars; M[i][j] and M[j][i] are the same object.
    """
    q = _scalars(q)
    n = chain.n
    links = chain.links
    rotations: list[Mat] = [()] * n
    for k in range(1, n):
        rotations[k] = _rotate_z(links[k].rotation, cos(q[k]), sin(q[k]))
    # Composite inertias (h, Ī as xx, yy, zz, xy, xz, yz), from the tip inwards; the root needs Ī_zz.
    first: list[Vec] = [link.first_moment for link in links]
    inertia: list[tuple] = [
        (i[0][0], i[1][1], i[2][2], i[0][1], i[0][2], i[1][2]) for i in (link.inertia_origin for link in links)
    ]
    root_zz = inertia[0][2]
    for k in range(n - 1, 0, -1):
        link = links[k]
        xx, yy, zz, xy, xz, yz = inertia[k]
        i_o = ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))
        if k == 1:
            root_zz = root_zz + _inertia_zz_to_parent(rotations[1], link.translation, link.subtree_mass, first[1], i_o)
        else:
            h_p, i_p = _inertia_to_parent(rotations[k], link.translation, link.subtree_mass, first[k], i_o)
            first[k - 1] = _add(first[k - 1], h_p)
            inertia[k - 1] = tuple(a + b for a, b in zip(inertia[k - 1], i_p, strict=True))
    m: list[list[Scalar]] = [[ZERO] * n for _ in range(n)]
    m[0][0] = root_zz
    for i in range(1, n):
        h, (_, _, zz, _, xz, yz) = first[i], inertia[i]
        lin, ang = (-h[1], h[0], ZERO), (xz, yz, zz)  # F = I_i^c S
        m[i][i] = zz
        for j in range(i, 1, -1):
            lin, ang = _force_to_parent(rotations[j], links[j].translation, lin, ang)
            m[i][j - 1] = m[j - 1][i] = ang[2]
        m[i][0] = m[0][i] = _force_to_parent_z(rotations[1], links[1].translation, lin, ang)
    if chain.has_armature:
        for i, link in enumerate(links):
            m[i][i] = m[i][i] + link.armature
    return [[_dense(v) for v in row] for row in m]
