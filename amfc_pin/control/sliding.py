"""What Slotine-Li, passivity and PD + gravity share: per-joint gains, the sliding signals, a law behind the interface.

Each controller is a law behind a :class:`LawTracker`; q̇_r = ẋ + Λ e, s = q̇ - q̇_r (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
import pinocchio

from ..dynamics.adaptive import A_WIDTH
from ..errors import AmfcPinError
from ..jit import njit
from .base import measured_state
from .reference import ReferenceModel, ReferenceTrajectory

Gain = float | tuple[float, ...]  # one value for every joint, or one per joint

# Defaults, tuned on the PUMA 600's paper motion at Ts = 1 ms (docs/methods.md, "Defaults and why").
DEFAULT_LAMBDA = 20.0  # [1/s] sliding surface: e → 0 as e^{-Λt} on s = 0; Λ Ts = 0.02, Λ ≫ ω = 3-5 rad/s
DEFAULT_K_D = 200.0  # [N·m·s/rad] s-loop rate K_D/M: 33-280 1/s on the PUMA; K_D Ts / M_min = 0.28 < 1

# Search boxes of ``tune`` (log scale): Λ from well below the reference's ω to Λ Ts = 0.1; K_D from a
# soft s-loop (K_D/M₂₂ ≈ 2 1/s) up; its top is cut where the sampled s-loop leaves its stated bound on each
# arm (metadata ``sampled``; study.tune's sampling bound), below this declared 2000.
LAMBDA_RANGE = (2.0, 100.0)  # [1/s]
K_D_RANGE = (10.0, 2000.0)  # [N·m·s/rad]
DAMPING = {"sampled": "damping"}
"""Field metadata of a velocity gain in N·m·s/rad: its sampled loop bounds ``tune``'s box (registry.SAMPLED_KINDS)."""


INERTIA_SCALED = {"scale": "inertia"}
"""Field metadata of a gain in an inertia unit: on an arm other than the PUMA it is scaled per joint
by m_i/m_ref, m_i = 1/(M⁻¹)_ii (:func:`amfc_pin.control.registry.scaled_design`)."""


def flag(flag: str, label: str, default: str, tune: tuple[float, float] | None = None) -> dict[str, object]:
    """Field metadata of a number option: ``flag``, its label with unit, and optionally its ``tune`` box."""
    meta: dict[str, object] = {
        "flag": flag,
        "kind": "number",
        "label": label,
        "help": f"{label}, every joint ({default})",
    }
    if tune is not None:
        meta["tune"] = tune
    return meta


LAMBDA_FLAG = flag("--lambda", "sliding-surface Λ [1/s]", f"{DEFAULT_LAMBDA:g}", LAMBDA_RANGE)
K_D_FLAG = {**flag("--kd", "damping on s, K_D [N·m·s/rad]", f"{DEFAULT_K_D:g}", K_D_RANGE), **INERTIA_SCALED,
            **DAMPING}  # fmt: skip
"""Shared by ``slotine-li`` and ``passivity``: the same Λ and K_D in the same law, so one flag sets both."""


def check_gain(value: object, name: str) -> None:
    """Refuse a gain that is not one finite value > 0, or a 1-D list of them.

    Raises:
        AmfcPinError: naming the gain.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise AmfcPinError(f"{name} must be a number or one per joint, got {value!r}") from None
    if arr.ndim > 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise AmfcPinError(f"{name} must be finite and > 0 (one value, or one per joint), got {value!r}")


def per_joint(value: Gain, n: int, name: str) -> np.ndarray:
    """``value`` as n per-joint values (C-contiguous float64).

    Raises:
        AmfcPinError: unless it is 1 or n finite values > 0.
    """
    out = np.asarray(value, dtype=float).ravel()
    out = np.full(n, out[0]) if out.size == 1 else out
    if out.shape != (n,) or not np.all(np.isfinite(out)) or np.any(out <= 0):
        raise AmfcPinError(f"{name} needs 1 or {n} finite values > 0, got {value!r}")
    return np.ascontiguousarray(out)


def sliding_constants(reference: ReferenceModel, lambda_: Gain) -> np.ndarray:
    """(3, n): ω² [1/s²], 2ζω [1/s] of the reference model and Λ [1/s], for the sliding kernels."""
    n = reference.n
    rows = [reference.omega**2, 2 * reference.zeta * reference.omega, per_joint(lambda_, n, "Λ [1/s]")]
    return np.ascontiguousarray(np.vstack(rows))


# --- The compiled steps' shared part (passivity, Slotine-Li) -----------------------------------------
# Columns of their (n, ·) constants, one row per joint: ω² [1/s²], 2ζω [1/s] of the reference model, Λ [1/s],
# K_D [N·m·s/rad]; Slotine-Li's own columns follow from C_OWN.
C_OMEGA2, C_DAMPING, C_LAMBDA, C_K_D, C_OWN = 0, 1, 2, 3, 4
SIGNALS = 4  # rows of the steps' vector scratch: q̇_r [rad/s], q̈_r [rad/s²], s [rad/s], τ [N·m]


def step_constants(constants: np.ndarray, k_d: np.ndarray) -> np.ndarray:
    """The compiled steps' (n, C_OWN) constants from a law's (3, n) :func:`sliding_constants` and K_D (n,)."""
    return np.ascontiguousarray(np.column_stack([np.asarray(constants).T, k_d]), dtype=np.float64)


def step_work_size(n: int) -> int:
    """Scratch values [-] of a compiled step on n joints: the (n, A_WIDTH) link work, then SIGNALS rows of n."""
    return n * (A_WIDTH + SIGNALS)


@njit(inline="always")
def step_signals(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, c: np.ndarray, v: np.ndarray) -> None:
    """Rows 0-2 of ``v``: q̇_r = ẋ + Λ e, q̈_r = ẍ + Λ ė, s = q̇ - q̇_r, ẍ = ω²(r - x) - 2ζω ẋ (eq. 3).

    The same expressions as :func:`~amfc_pin.control.kernels.sliding_reference_halves` for q̈_r and s, so the
    compiled and Pinocchio-path steps start from the same numbers. ``c`` is (n, ≥ C_OWN) of :func:`step_constants`.
    """
    n = q.shape[0]
    for i in range(n):
        xp = x[i]
        xv = x[n + i]
        lam = c[i, C_LAMBDA]
        qd_r = xv + lam * (xp - q[i])
        v[0, i] = qd_r
        v[1, i] = c[i, C_OMEGA2] * (r[i] - xp) - c[i, C_DAMPING] * xv + lam * (xv - qd[i])
        v[2, i] = qd[i] - qd_r


class Law(Protocol):
    """A per-step law on preallocated buffers (see the module docstring)."""

    model: pinocchio.Model

    def reset(self) -> None:
        """Its state (if any) back to the initial value."""
        ...

    def torque(self, q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The torque [N·m] for measured q [rad], q̇ [rad/s], reference state x and command r."""
        ...

    def state_logs(self) -> dict[str, np.ndarray]:
        """State to log before the step (the estimate the step's torque uses)."""
        ...

    def signal_logs(self) -> dict[str, np.ndarray]:
        """Signals to log after the step (e.g. s)."""
        ...


class LawTracker:
    """A law tracking a reference trajectory, behind the :class:`~amfc_pin.control.base.Controller` interface.

    Args:
        trajectory: Reference model and command; (x, ẋ, ẍ) is the desired motion.
        law: The per-step law, on the believed model.
        record: Keep per-step logs.

    Raises:
        AmfcPinError: if the law's model and the reference model differ in size.
    """

    name = "law-tracker"

    def __init__(self, trajectory: ReferenceTrajectory, law: Law, record: bool = True) -> None:
        if law.model.nv != trajectory.model.n:
            raise AmfcPinError(
                f"the believed model has {law.model.nv} joints; the reference model has {trajectory.model.n}"
            )
        self.trajectory = trajectory
        self.law = law
        self.record = record
        self._log: dict[str, list[np.ndarray]] = {}

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Reference model to the plant's initial state; the law's state to its initial value."""
        self.trajectory.reset(q0, qd0)
        self.law.reset()
        self._log = {}

    def _append(self, logs: dict[str, np.ndarray]) -> None:
        for key, value in logs.items():
            self._log.setdefault(key, []).append(np.array(value, copy=True))

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Torque for the current sample [N·m], then the reference model one period on."""
        traj = self.trajectory
        q, qd = measured_state(q, qd, traj.model.n)
        if self.record:
            self._append(self.law.state_logs())
        u = self.law.torque(q, qd, traj.x, traj.r).copy()
        if self.record:
            self._append(self.law.signal_logs())
        traj.advance()
        return u

    def logs(self) -> dict[str, np.ndarray]:
        """Per step: reference state ``x`` [rad, rad/s], command ``r`` [rad] (the trajectory's), and the law's logs."""
        steps = self.trajectory.index  # one advance per step since reset
        out = {}
        if self.record and steps:
            out["x"], out["r"] = self.trajectory.recorded(steps)
        return out | {k: np.array(v) for k, v in self._log.items() if v}


def sequence_of_numbers(value: object, name: str) -> tuple[float, ...]:
    """``value`` as a tuple of finite numbers ≥ 0.

    Raises:
        AmfcPinError: naming ``name``.
    """
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence | np.ndarray):
        raise AmfcPinError(f"{name} takes a list of numbers, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise AmfcPinError(f"{name} takes a list of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise AmfcPinError(f"{name} must be finite and ≥ 0, got {value!r}")
    return tuple(float(v) for v in arr)
