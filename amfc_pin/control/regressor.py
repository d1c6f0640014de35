"""Slotine-Li's regressor from Pinocchio, and the dynamic parameters θ it multiplies.

Y_SL = Y(q, v₊, q̈_r) - Y₀(q, v₋, 0), two regressor calls (v± = ½(q̇ ± q̇_r), Y₀ without gravity),
checked against the five-call form. The derivation: docs/architecture.md.
"""

from __future__ import annotations

import numpy as np
import pinocchio

__all__ = ["dynamic_parameters", "slotine_li_regressor", "slotine_li_regressor_direct", "without_gravity"]


def dynamic_parameters(model: pinocchio.Model) -> np.ndarray:
    """θ of ``model``: ``inertias[k].toDynamicParameters()`` for k = 1 … n, stacked, shape (10n,)."""
    return np.concatenate([np.asarray(model.inertias[k].toDynamicParameters()) for k in range(1, model.njoints)])


def without_gravity(model: pinocchio.Model) -> pinocchio.Model:
    """A copy of ``model`` with zero gravity: its RNEA(q, v, 0) is c(v) = C(q, v) v alone."""
    copy = pinocchio.Model(model)
    copy.gravity = pinocchio.Motion.Zero()
    return copy


def slotine_li_regressor(
    model: pinocchio.Model,
    data: pinocchio.Data,
    model0: pinocchio.Model,
    data0: pinocchio.Data,
    q: np.ndarray,
    qd: np.ndarray,
    qd_r: np.ndarray,
    qdd_r: np.ndarray,
) -> np.ndarray:
    """Y_SL = Y(q, v₊, q̈_r) - Y₀(q, v₋, 0), shape (n, 10n) (see the module docstring).

    Args:
        model: The model (only its kinematics and gravity enter Y, not its parameters).
        data: ``model``'s data.
        model0: :func:`without_gravity` of ``model``.
        data0: ``model0``'s data.
        q: Positions [rad].
        qd: Velocities q̇ [rad/s].
        qd_r: Reference velocities q̇_r [rad/s].
        qdd_r: Reference accelerations q̈_r [rad/s²].
    """
    plus, minus = 0.5 * (qd + qd_r), 0.5 * (qd - qd_r)
    y = pinocchio.computeJointTorqueRegressor(model, data, q, plus, qdd_r).copy()
    return y - pinocchio.computeJointTorqueRegressor(model0, data0, q, minus, np.zeros_like(q))


def slotine_li_regressor_direct(
    model: pinocchio.Model, data: pinocchio.Data, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray, qdd_r: np.ndarray
) -> np.ndarray:
    """Y(q,0,q̈_r) + ½[Y(q,q̇+q̇_r,0) - Y(q,q̇,0) - Y(q,q̇_r,0)] + ½Y(q,0,0): the five-call form."""
    z = np.zeros_like(q)

    def y(v: np.ndarray, a: np.ndarray) -> np.ndarray:
        return pinocchio.computeJointTorqueRegressor(model, data, q, v, a).copy()

    return y(z, qdd_r) + 0.5 * (y(qd + qd_r, z) - y(qd, z) - y(qd_r, z)) + 0.5 * y(z, z)
