"""What the model-based baselines share: the believed model, the PD gains, the desired acceleration."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio

from ..dynamics.chain import extract, pack, work_size
from ..errors import AmfcPinError
from ..validate import short
from . import kernels, registry
from .base import measured_state
from .kernels import tracking_acceleration
from .reference import ReferenceTrajectory

Gain = float | tuple[float, ...]  # one value for every joint, or one per joint


def _gain_flag(flag: str, label: str, default: str, tune: tuple[float, float]) -> dict[str, object]:
    help_text = f"baseline {label}, every joint ({default})"
    return {"flag": flag, "kind": "number", "label": label, "help": help_text, "tune": tune}


# Search boxes of ``tune``: closed-loop ω_c = √K_p from 1 to 300 rad/s, and K_v from 1 to 1000 1/s
# (ζ_c = K_v / (2ω_c) from far under- to far over-damped); Ts = 1 ms bounds what is stable: K_v's top is cut
# at the sampled loop's bound (metadata ``sampled = "rate"``; study.tune), K_v Ts ≤ 1 at Ts = 1 ms.
_KP_RANGE = (1.0, 9.0e4)  # [1/s²]
_KV_RANGE = (1.0, 1.0e3)  # [1/s]


@dataclass(frozen=True)
class TrackingGains:
    """PD gains on the tracking error; None means the reference model's own ω² and 2ζω.

    Attributes:
        k_p: Position gain K_p [1/s²], every joint or per joint.
        k_v: Velocity gain K_v [1/s], every joint or per joint.
    """

    k_p: Gain | None = field(default=None, metadata=_gain_flag("--kp", "K_p [1/s²]", "ω²", _KP_RANGE))
    k_v: Gain | None = field(default=None, metadata={**_gain_flag("--kv", "K_v [1/s]", "2ζω", _KV_RANGE),
                                                     "sampled": "rate"})  # fmt: skip

    def __post_init__(self) -> None:
        for name in ("k_p", "k_v"):
            value = getattr(self, name)
            if value is None:
                continue
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError, OverflowError):
                raise AmfcPinError(f"{name} must be a number or one per joint, got {short(value)}") from None
            if arr.ndim > 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise AmfcPinError(f"{name} must be finite and > 0 (one value, or one per joint), got {value!r}")

    def report_fields(self) -> dict[str, object]:
        """No tracking.csv columns of its own (the AMFC's columns stay empty)."""
        return {}

    def resolved_values(self, omega: float, zeta: float) -> dict[str, object]:
        """K_p [1/s²] and K_v [1/s] as they run under a reference model of ``omega`` [rad/s] and ``zeta`` [-]."""
        return {"k_p": omega**2 if self.k_p is None else self.k_p,
                "k_v": 2 * zeta * omega if self.k_v is None else self.k_v}  # fmt: skip


class ModelBasedTracker:
    """Base of the model-based baselines: a believed model tracking the reference trajectory.

    Args:
        trajectory: Reference model and command; (x, ẋ, ẍ) is the desired motion.
        model: The model the controller believes in: by default the unloaded PUMA (a real
            controller is not told the payload); the true model is an option.
        gains: K_p, K_v; default ω², 2ζω of the reference model.
        record: Keep per-step logs of the reference state and command.
    """

    name = "model-based"
    step_kernel: Any = None
    """The compiled step's kernel (``kernel(q, qd, x, r, constants, state, chain, work, u)``); each baseline sets it."""

    def __init__(
        self,
        trajectory: ReferenceTrajectory,
        model: pinocchio.Model,
        gains: TrackingGains | None = None,
        record: bool = True,
    ) -> None:
        if not isinstance(trajectory, ReferenceTrajectory):
            raise AmfcPinError(f"trajectory must be a ReferenceTrajectory, got {type(trajectory).__name__}")
        if not isinstance(model, pinocchio.Model):
            raise AmfcPinError(f"model must be a pinocchio.Model (the believed model), got {type(model).__name__}")
        if gains is not None and not isinstance(gains, TrackingGains):
            raise AmfcPinError(f"gains must be a TrackingGains or None, got {type(gains).__name__}")
        if not isinstance(record, bool):
            raise AmfcPinError(f"record must be True or False, got {record!r}")
        ref = trajectory.model
        n = ref.n
        if model.nv != n:
            raise AmfcPinError(f"the believed model has {model.nv} joints; the reference model has {n}")
        gains = gains or TrackingGains()
        self.k_p = _per_joint(ref.omega**2 if gains.k_p is None else gains.k_p, n, "K_p")
        self.k_v = _per_joint(2 * ref.zeta * ref.omega if gains.k_v is None else gains.k_v, n, "K_v")
        self.trajectory = trajectory
        self.model = model
        self.data = model.createData()
        self.record = record
        self.kernel_constants = np.vstack([ref.omega**2, 2 * ref.zeta * ref.omega, self.k_p, self.k_v])
        """The (4, n) constants of :func:`amfc_pin.control.kernels.tracking_acceleration`: ω², 2ζω, K_p, K_v."""
        self._a = np.zeros(n)
        self._acceleration = kernels.tracking_acceleration_call

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Reference model to the plant's initial state."""
        self.trajectory.reset(q0, qd0)

    def desired_acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """ẍ + K_v ė + K_p e at the current sample [rad/s²]."""
        return self._desired_acceleration(*measured_state(q, qd, self.trajectory.model.n))

    def _desired_acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        traj = self.trajectory
        self._acceleration(q, qd, traj.x, traj.r, self.kernel_constants, self._a)
        return self._a

    def torque(self, q: np.ndarray, qd: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The model-based torque for desired acceleration ``a`` [N·m]; each baseline defines it."""
        raise NotImplementedError

    def compiled_step(self) -> registry.CompiledStep:
        """:attr:`step_kernel` on :attr:`kernel_constants` and the believed model's packed chain."""
        n = self.trajectory.model.n
        return registry.CompiledStep(self.step_kernel, self.kernel_constants, np.zeros((1, n)),
                                     pack(extract(self.model)), work_size(n) + n)  # fmt: skip

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Torque for the current sample [N·m], then the reference model one period on."""
        q, qd = measured_state(q, qd, self.trajectory.model.n)
        u = self.torque(q, qd, self._desired_acceleration(q, qd))
        self.trajectory.advance()
        return u

    def logs(self) -> dict[str, np.ndarray]:
        """Per-step reference state x [rad, rad/s] and command r [rad] (the trajectory's, one row per step)."""
        steps = self.trajectory.index  # one advance per step since reset
        if not (self.record and steps):
            return {}
        x, r = self.trajectory.recorded(steps)
        return {"x": x, "r": r}


def _per_joint(value: Gain | np.ndarray, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0 or arr.shape == (1,):
        return np.full(n, float(arr.reshape(-1)[0]))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise AmfcPinError(f"{name} needs 1 or {n} finite values > 0, got {arr.tolist()}")
    return arr.copy()


def build(cls: type[ModelBasedTracker]) -> Callable[[registry.Setup, TrackingGains], ModelBasedTracker]:
    """The registry's ``build`` for baseline class ``cls``: the believed model and the gains."""

    def make(setup: registry.Setup, gains: TrackingGains) -> ModelBasedTracker:
        return cls(setup.trajectory, setup.believed, gains, record=setup.record)

    return make


def counted_acceleration(controller: ModelBasedTracker, inputs: registry.StepInputs,
                         dyn: registry.CountedDynamics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Counted q, q̇ and the desired acceleration ẍ + K_v ė + K_p e, the uncompiled kernel's source."""
    w = dyn.wrap
    q, qd = w(inputs.q), w(inputs.qd)
    a = dyn.empty(inputs.q.shape[0])
    tracking_acceleration.py_func(q, qd, w(inputs.x), w(inputs.r), w(controller.kernel_constants), a)
    return q, qd, a
