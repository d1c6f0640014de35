"""The PUMA's drive train and rated torques: what the paper's bare arm (Table I) leaves out.

Neither is told to any controller. Sources: Armstrong, Khatib & Burdick (ICRA 1986) and Corke &
Armstrong-Hélouvry (ICRA 1994), ``shared/paper/DRIVE.md``; the friction model: docs/architecture.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio

from ..errors import AmfcPinError

# Armstrong, Khatib & Burdick 1986, Table 7 "Maximum Torque (N-m)", joints 1-3.
RATED_TORQUE_NM = (97.6, 186.4, 89.4)

# Corke & Armstrong-Hélouvry 1994 (motor side), joints 1-3.
MOTOR_INERTIA = (200e-6, 200e-6, 200e-6)  # Jm [kg·m²]
GEAR_RATIO = (-62.6111, 107.815, -53.7063)  # G [-]
MOTOR_VISCOUS = (1.48e-3, 0.817e-3, 1.38e-3)  # B [N·m·s/rad]
MOTOR_COULOMB = ((0.395, -0.435), (0.126, -0.071), (0.132, -0.105))  # Tc [N·m] for (q̇ > 0, q̇ < 0)

# Our choice: the Coulomb term's velocity scale. 0.02 rad/s (1.1 °/s) is far below the
# motions' speeds (about 1 rad/s); halving it changes the tracking errors by less than max(0.01°, 3 %)
# (tests/test_drive.py; 2.3 % measured, on the saturated 5 kg step). The friction's slope |G|·Tc/v_s,
# up to 1.4e3 N·m·s/rad on joint 1, sets the RK4 step: a run takes enough substeps to keep
# h·slope/inertia ≤ 0.5 (:meth:`amfc_pin.study.spec.RunSpec.resolved_substeps`).
COULOMB_VELOCITY_SCALE = 0.02  # [rad/s]
DRIVES = ("ideal", "puma560")


@dataclass(frozen=True)
class Drive:
    """A drive train referred to the joints.

    Attributes:
        name: ``ideal`` (the paper's bare arm) or ``puma560``.
        armature: Reflected rotor inertia Jm·G² per joint [kg·m²].
        viscous: Viscous friction B·G² per joint [N·m·s/rad].
        coulomb_positive: |G|·Tc⁺, the Coulomb torque magnitude for q̇ > 0 [N·m] (≥ 0).
        coulomb_negative: |G|·|Tc⁻|, its magnitude for q̇ < 0 [N·m] (≥ 0).
        velocity_scale: v_s of the regularized Coulomb term [rad/s].
    """

    name: str
    armature: tuple[float, ...]
    viscous: tuple[float, ...]
    coulomb_positive: tuple[float, ...]
    coulomb_negative: tuple[float, ...]
    velocity_scale: float = COULOMB_VELOCITY_SCALE

    @property
    def has_friction(self) -> bool:
        """Whether any friction term is non-zero."""
        return any(self.viscous) or any(self.coulomb_positive) or any(self.coulomb_negative)

    def friction_parameters(self) -> np.ndarray:
        """The (4, n) array of the simulator's friction kernel: B·G², |G|·Tc⁺, |G|·|Tc⁻|, 1/v_s."""
        n = len(self.viscous)
        return np.array([self.viscous, self.coulomb_positive, self.coulomb_negative, [1.0 / self.velocity_scale] * n])

    def friction_torque(self, qd: np.ndarray) -> np.ndarray:
        """τ_f(q̇) [N·m] for joint velocities ``qd`` [rad/s], shape (n,) or (..., n): the simulators' own kernel.

        Raises:
            AmfcPinError: if the last dimension of ``qd`` is not this drive's n joints.
        """
        from .kernels import friction_call  # numba's, loaded at first use

        n = len(self.viscous)
        velocities = np.asarray(qd, dtype=float)
        if velocities.ndim == 0 or velocities.shape[-1] != n:
            raise AmfcPinError(f"drive {self.name!r} is for {n} joints; got velocities of shape {velocities.shape}")
        rows = np.ascontiguousarray(velocities.reshape(-1, n))
        out = np.empty_like(rows)
        parameters, zero = self.friction_parameters(), np.full(n, -0.0)  # -0.0 + τ_f is τ_f, its sign included
        for v, tau_f in zip(rows, out, strict=True):
            friction_call(v, parameters, zero, tau_f)
        return out.reshape(velocities.shape)

    def apply(self, model: pinocchio.Model) -> pinocchio.Model:
        """``model`` with this drive's armature (in place; returns it).

        Raises:
            AmfcPinError: if the drive is for another number of joints.
        """
        if len(self.armature) != model.nv:
            raise AmfcPinError(f"drive {self.name!r} is for {len(self.armature)} joints; the model has {model.nv}")
        model.armature = np.asarray(self.armature, dtype=float)
        return model


def ideal(n: int) -> Drive:
    """The paper's drive: no rotor inertia, no friction."""
    zero = (0.0,) * n
    return Drive("ideal", zero, zero, zero, zero)


def puma560(velocity_scale: float = COULOMB_VELOCITY_SCALE) -> Drive:
    """The PUMA 560 drive train of Corke & Armstrong-Hélouvry (1994), joints 1-3, referred to the joints."""
    g = np.asarray(GEAR_RATIO)
    tc = np.asarray(MOTOR_COULOMB)
    return Drive(
        "puma560",
        armature=tuple(float(v) for v in np.asarray(MOTOR_INERTIA) * g**2),
        viscous=tuple(float(v) for v in np.asarray(MOTOR_VISCOUS) * g**2),
        coulomb_positive=tuple(float(v) for v in np.abs(g) * tc[:, 0]),
        coulomb_negative=tuple(float(v) for v in np.abs(g) * np.abs(tc[:, 1])),
        velocity_scale=velocity_scale,
    )


def drive(name: str, n: int = 3) -> Drive:
    """The drive ``name`` (:data:`DRIVES`) for an ``n``-joint arm.

    Raises:
        AmfcPinError: for an unknown name, or ``puma560`` on an arm that is not the PUMA's 3 joints.
    """
    if name == "ideal":
        return ideal(n)
    if name == "puma560":
        if n != 3:
            raise AmfcPinError(f"the puma560 drive is the PUMA's first three joints; this arm has {n}")
        return puma560()
    raise AmfcPinError(f"unknown drive {name!r}; accepted: {', '.join(DRIVES)}")
