"""Spatial algebra on scalars along a serial chain, for floats or counting scalars.

The building blocks of :mod:`amfc_pin.opcount.dynamics` and :mod:`amfc_pin.opcount.adaptive`:
3-vectors and 3×3 rotations as tuples of scalars, the structural :data:`ZERO`, and the motion and
force transforms along one joint. Each states its cost (R u: 9 mult., 6 add.; a × b: 6 mult., 3 add.).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "ZERO",
    "add",
    "cross",
    "dense",
    "dot",
    "force_to_parent",
    "force_to_parent_z",
    "motion_to_child",
    "mul",
    "mul_t",
    "rotate_z",
    "rz_t",
    "scalars",
    "scale",
    "sub",
]

Scalar = Any  # a float, a Counted, or ZERO
Vec = tuple  # three scalars
Mat = tuple  # three rows of three scalars


class _StructuralZero:
    """An entry that is zero by the algorithm's structure: every operation on it is skipped."""

    __slots__ = ()

    def __add__(self, other: Scalar) -> Scalar:
        return other

    __radd__ = __add__

    def __sub__(self, other: Scalar) -> Scalar:
        return -other

    def __rsub__(self, other: Scalar) -> Scalar:
        return other

    def __mul__(self, other: Scalar) -> _StructuralZero:
        return self

    __rmul__ = __mul__

    def __neg__(self) -> _StructuralZero:
        return self

    def __repr__(self) -> str:
        return "ZERO"


ZERO = _StructuralZero()
"""A structural zero: ``ZERO * x`` is ZERO and ``ZERO + x`` is x, at no cost."""


# --- 3-vector algebra on scalars (R u: 9 mult., 6 add.; a × b: 6 mult., 3 add.) -----------------


def add(a: Vec, b: Vec) -> Vec:
    """A + b: 3 add."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec, b: Vec) -> Vec:
    """A - b: 3 add."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a: Vec, b: Vec) -> Vec:
    """A × b: 6 mult., 3 add."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a: Vec, b: Vec) -> Scalar:
    """A · b: 3 mult., 2 add."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def mul(r: Mat, u: Vec) -> Vec:
    """R u."""
    return (dot(r[0], u), dot(r[1], u), dot(r[2], u))


def mul_t(r: Mat, u: Vec) -> Vec:
    """Rᵀ u."""
    return tuple(r[0][j] * u[0] + r[1][j] * u[1] + r[2][j] * u[2] for j in range(3))


def rotate_z(r: Mat, c: Scalar, s: Scalar) -> Mat:
    """R Rz(q) for cos q = c, sin q = s: 12 mult., 6 add."""
    return tuple((row[0] * c + row[1] * s, row[1] * c - row[0] * s, row[2]) for row in r)


def rz_t(c: Scalar, s: Scalar, u: Vec) -> Vec:
    """Rz(q)ᵀ u: 4 mult., 2 add."""
    return (c * u[0] + s * u[1], c * u[1] - s * u[0], u[2])


def dense(x: Scalar) -> Scalar:
    """``x``, or 0.0 for a structural zero (an output entry)."""
    return 0.0 if x is ZERO else x


def scalars(x: Sequence[Scalar] | np.ndarray) -> list:
    """``x`` as a list of scalars (a float array as Python floats)."""
    return x.tolist() if isinstance(x, np.ndarray) and x.dtype != object else list(x)


# --- Transforms along one joint (parent λ, child k; R, p the child's placement in λ) ------------


def motion_to_child(r: Mat, p: Vec, lin: Vec, ang: Vec) -> tuple[Vec, Vec]:
    """X v: (Rᵀ(v - p × ω), Rᵀ ω)."""
    return mul_t(r, sub(lin, cross(p, ang))), mul_t(r, ang)


def force_to_parent(r: Mat, p: Vec, lin: Vec, ang: Vec) -> tuple[Vec, Vec]:
    """X* f: (R f, R n + p × R f)."""
    lin_p = mul(r, lin)
    return lin_p, add(mul(r, ang), cross(p, lin_p))


def force_to_parent_z(r: Mat, p: Vec, lin: Vec, ang: Vec) -> Scalar:
    """The z moment of X* f only, (R n + p × R f)_z: what the root link needs."""
    fx, fy = dot(r[0], lin), dot(r[1], lin)
    return dot(r[2], ang) + (p[0] * fy - p[1] * fx)


def scale(a: Scalar, u: Vec) -> Vec:
    """A u: 3 mult."""
    return (a * u[0], a * u[1], a * u[2])
