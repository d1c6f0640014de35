"""Kim & Shin's adaptive model following control, eqs. (5)-(13).

u = (-K_y + ΔK_y) y + (K_r + ΔK_r) r (eq. 6), with e = x - y (eq. 5), v = H e (eq. 7),
H = B_mᵀ P (eq. 12), A_mᵀ P + P A_m = -Q (eq. 13), and each adaptive gain an integral plus a
proportional term in v (eqs. 10-11). K_y and K_r are fixed, from the nominal inertia at a typical
pose; the payload is never known to the controller.

Two forms share the design:

* ``decoupled`` (default): one adaptation loop per joint with diagonal design matrices, the form
  Table IV's 14n/13n counts describe; its step is :func:`amfc_pin.kernels.amfc_law`.
* ``full``: eqs. (10)-(11) as matrices, F v (G y)ᵀ and M v (N r)ᵀ. With ``coupled_adaptation``
  (the literal equations) every gain entry adapts, ΔK_y[i, j] for all joints j; without, the
  adaptation is masked to each joint's own entries, which with diagonal design matrices is
  exactly the decoupled law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio
import scipy.linalg

from ..errors import AmfcPinError
from ..kernels import amfc_law_call
from ..reference import ReferenceTrajectory

FORMS = ("decoupled", "full")
# Section III, item (2) (READING.md: the scan lost one 10): weight 10 on each position error, 1 on
# each velocity error.
Q_POSITION_WEIGHT = 10.0
Q_VELOCITY_WEIGHT = 1.0


@dataclass(frozen=True)
class AmfcDesign:
    """Diagonal design matrices of eqs. (10)-(11); each field is one value per joint or a scalar.

    The paper gives no values ("a tune-up stage ... is needed"). The defaults, F = M = 5000 and
    F' = M' = 10 with G = N = I, come from the sweep of ``tools/tune_amfc.py`` (README, "How the
    AMFC defaults were chosen"): every published cell at ≤ 23 % of the paper's error, for a peak
    torque of about 380 N·m, with a factor two of margin on each gain before the 1 ms sampling
    destabilizes the proportional term (F' = 40 diverges at Ts = 1 ms). Units make each term of u a
    torque: with v in [rad·s⁻¹·(rad/s²)] (H e), gains on q in [N·m/rad], on q̇ in [N·m·s/rad].

    Attributes:
        f: F, integral rate of the feedback gains, > 0.
        f_prime: F', proportional weight of the feedback gains, ≥ 0.
        m: M, integral rate of the feed-forward gain, > 0.
        m_prime: M', proportional weight of the feed-forward gain, ≥ 0.
        g_position: G's diagonal entries on the positions, > 0.
        g_velocity: G's diagonal entries on the velocities, > 0.
        n_command: N's diagonal, > 0.
    """

    f: float | tuple[float, ...] = 5000.0
    f_prime: float | tuple[float, ...] = 10.0
    m: float | tuple[float, ...] = 5000.0
    m_prime: float | tuple[float, ...] = 10.0
    g_position: float | tuple[float, ...] = 1.0
    g_velocity: float | tuple[float, ...] = 1.0
    n_command: float | tuple[float, ...] = 1.0

    def vectors(self, n: int) -> dict[str, np.ndarray]:
        """Each field as an array of shape (n,), checked: F, M, G, N > 0 and F', M' ≥ 0."""
        out = {}
        for name, strict in (
            ("f", True),
            ("f_prime", False),
            ("m", True),
            ("m_prime", False),
            ("g_position", True),
            ("g_velocity", True),
            ("n_command", True),
        ):
            raw = np.asarray(getattr(self, name), dtype=float)
            arr = np.full(n, float(raw)) if raw.ndim == 0 else raw
            if arr.shape != (n,):
                raise AmfcPinError(f"AMFC design {name} needs 1 or {n} values, got {arr.size}")
            label = _MATRIX_NAME[name]
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0 if strict else arr < 0):
                need = "positive definite (every diagonal entry > 0)" if strict else "positive semidefinite (≥ 0)"
                raise AmfcPinError(f"AMFC design matrix {label} must be {need}, got diagonal {arr.tolist()}")
            out[name] = arr
        return out


_MATRIX_NAME = {
    "f": "F",
    "f_prime": "F'",
    "m": "M",
    "m_prime": "M'",
    "g_position": "G (positions)",
    "g_velocity": "G (velocities)",
    "n_command": "N",
}


def default_q(n: int) -> np.ndarray:
    """Q = diag(10 … 10, 1 … 1) (Section III, item 2)."""
    return np.diag(np.r_[np.full(n, Q_POSITION_WEIGHT), np.full(n, Q_VELOCITY_WEIGHT)])


def lyapunov_gain(a_m: np.ndarray, b_m: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P solving A_mᵀ P + P A_m = -Q (eq. 13) and H = B_mᵀ P (eq. 12).

    Raises:
        AmfcPinError: unless Q and P are symmetric positive definite (the hyperstability condition).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != a_m.shape:
        raise AmfcPinError(f"Q must be {a_m.shape[0]}×{a_m.shape[0]}, got shape {q.shape}")
    _require_spd(q, "Q")
    p = scipy.linalg.solve_continuous_lyapunov(a_m.T, -q)
    p = 0.5 * (p + p.T)
    _require_spd(p, "P (Lyapunov solution for this A_m and Q)")
    return p, b_m.T @ p


def _require_spd(a: np.ndarray, name: str) -> None:
    if not np.all(np.isfinite(a)) or not np.allclose(a, a.T, rtol=1e-12, atol=1e-12):
        raise AmfcPinError(f"{name} must be a finite symmetric matrix")
    smallest = float(np.linalg.eigvalsh(a)[0])
    if smallest <= 0.0:
        raise AmfcPinError(f"{name} must be positive definite; its smallest eigenvalue is {smallest:.3g}")


def nominal_inertia(model: pinocchio.Model, pose: np.ndarray) -> np.ndarray:
    """D(q) [kg·m²] of the nominal (believed) model at ``pose`` [rad], from CRBA."""
    data = model.createData()
    m = pinocchio.crba(model, data, np.asarray(pose, dtype=float)).copy()
    return np.triu(m) + np.triu(m, 1).T


def model_following_gains(d: np.ndarray, zeta: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear model-following gains K_y = -B_p⁺(A_m - A_p), K_r = B_p⁺ B_m (Section II).

    With B_p = [0; D⁻¹], B_p⁺ = [0 D], so K_y = D [ω², 2ζω] (n × 2n) and K_r = D ω² (n × n).
    """
    return np.hstack([d * omega**2, d * (2 * zeta * omega)]), d * omega**2


class AmfcController:
    """The AMFC law behind the :class:`~amfc_pin.controllers.base.Controller` interface.

    Args:
        trajectory: Reference model and command (the desired motion).
        d_nominal: Nominal inertia D [kg·m²] at the typical pose, for K_y and K_r; computed once,
            offline, never updated. The decoupled form uses its diagonal.
        design: Design matrices F, F', M, M', G, N.
        q_weight: Q of eq. (13); default diag(10 … 10, 1 … 1).
        form: ``"decoupled"`` or ``"full"``.
        coupled_adaptation: Full form only: adapt every entry of ΔK_y, ΔK_r as eqs. (10)-(11) read
            (True), or each joint's own entries only (False).
        record: Keep per-step logs (reference state, command, adaptive gains).
    """

    name = "amfc"

    def __init__(
        self,
        trajectory: ReferenceTrajectory,
        d_nominal: np.ndarray,
        design: AmfcDesign | None = None,
        q_weight: np.ndarray | None = None,
        form: str = "decoupled",
        coupled_adaptation: bool = True,
        record: bool = True,
    ) -> None:
        if form not in FORMS:
            raise AmfcPinError(f"unknown AMFC form {form!r}; accepted: {', '.join(FORMS)}")
        ref = trajectory.model
        n = ref.n
        d = np.asarray(d_nominal, dtype=float)
        if d.shape != (n, n):
            raise AmfcPinError(f"nominal inertia must be {n}×{n}, got shape {d.shape}")
        self.trajectory = trajectory
        self.form = form
        self.coupled_adaptation = coupled_adaptation
        self.record = record
        self.design = design or AmfcDesign()
        dv = self.design.vectors(n)
        self.p, self.h = lyapunov_gain(ref.a_m, ref.b_m, default_q(n) if q_weight is None else q_weight)
        d_used = np.diag(np.diag(d)) if form == "decoupled" else d
        self.k_y, self.k_r = model_following_gains(d_used, ref.zeta, ref.omega)
        ts = ref.ts
        if form == "decoupled":
            idx = np.arange(n)
            off = self.h.copy()
            off[idx, idx] = 0.0
            off[idx, n + idx] = 0.0
            if np.any(off != 0.0):
                raise AmfcPinError("the decoupled AMFC needs a per-joint H; give a Q that is diagonal per joint")
            g = np.vstack([dv["g_position"], dv["g_velocity"], dv["n_command"]])
            self.kernel_constants = np.vstack(
                [
                    self.h[idx, idx],
                    self.h[idx, n + idx],
                    ts * np.vstack([dv["f"], dv["f"], dv["m"]]) * g,
                    np.vstack([dv["f_prime"], dv["f_prime"], dv["m_prime"]]) * g,
                ]
            )
            """The (8, n) constants of :func:`amfc_pin.kernels.amfc_law`."""
        else:
            self._f, self._fp = np.diag(dv["f"]), np.diag(dv["f_prime"])
            self._m, self._mp = np.diag(dv["m"]), np.diag(dv["m_prime"])
            self._g = np.diag(np.r_[dv["g_position"], dv["g_velocity"]])
            self._n = np.diag(dv["n_command"])
            self._mask_y = np.ones((n, 2 * n)) if coupled_adaptation else np.hstack([np.eye(n), np.eye(n)])
            self._mask_r = np.ones((n, n)) if coupled_adaptation else np.eye(n)
        self._u = np.zeros(n)
        self._log: dict[str, list[np.ndarray]] = {}
        self.reset(trajectory.x[:n], trajectory.x[n:])

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Reference model to the plant's state, adaptive gains to zero (ΔK(0) = 0)."""
        n = self.trajectory.model.n
        self.trajectory.reset(q0, qd0)
        if self.form == "decoupled":
            idx = np.arange(n)
            self._k_int = np.vstack([-self.k_y[idx, idx], -self.k_y[idx, n + idx], self.k_r[idx, idx]])
        else:
            self._ky_int = np.zeros((n, 2 * n))  # integral part of ΔK_y
            self._kr_int = np.zeros((n, n))
            self._dky = np.zeros((n, 2 * n))
            self._dkr = np.zeros((n, n))
        self._log = {"x": [], "r": [], "y": [], "k_int": [], "delta_k": []}

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Eq. (6) at the current sample, then the reference model one period on [N·m]."""
        traj = self.trajectory
        x, r = traj.x, traj.r
        if self.form == "decoupled":
            u = np.empty_like(self._u)
            amfc_law_call(q, qd, x, r, self.kernel_constants, self._k_int, u)
        else:
            u = self._full_step(q, qd, x, r)
        if self.record:
            self._record(x, r, q, qd)
        traj.advance()
        return u

    def _full_step(self, q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        ts = self.trajectory.model.ts
        y = np.concatenate([q, qd])
        v = self.h @ (x - y)  # eqs. (5), (7)
        w_y = np.outer(v, self._g @ y) * self._mask_y
        w_r = np.outer(v, self._n @ r) * self._mask_r
        self._ky_int += ts * (self._f @ w_y)  # eq. (10), integral term
        self._kr_int += ts * (self._m @ w_r)  # eq. (11)
        self._dky = self._ky_int + self._fp @ w_y
        self._dkr = self._kr_int + self._mp @ w_r
        return (-self.k_y + self._dky) @ y + (self.k_r + self._dkr) @ r  # eq. (6)

    def _record(self, x: np.ndarray, r: np.ndarray, q: np.ndarray, qd: np.ndarray) -> None:
        log = self._log
        log["x"].append(x.copy())
        log["r"].append(r.copy())
        log["y"].append(np.concatenate([q, qd]))
        if self.form == "decoupled":
            log["k_int"].append(self._k_int.copy())
        else:
            n = self.trajectory.model.n
            idx = np.arange(n)
            log["delta_k"].append(np.vstack([self._dky[idx, idx], self._dky[idx, n + idx], self._dkr[idx, idx]]))

    def logs(self) -> dict[str, np.ndarray]:
        """Per-step logs, one row per step.

        Returns:
            ``x`` reference state [rad, rad/s] (N+1, 2n); ``r`` command [rad] (N+1, n);
            ``delta_k_position`` ΔK_y,ii [N·m/rad], ``delta_k_velocity`` ΔK_y,i(n+i) [N·m·s/rad] and
            ``delta_k_r`` ΔK_r,ii [N·m/rad], each (N+1, n): the adaptive gains used at each step.
        """
        if not self._log["x"]:
            return {}
        n = self.trajectory.model.n
        x, r, y = (np.array(self._log[k]) for k in ("x", "r", "y"))
        if self.form == "decoupled":
            idx = np.arange(n)
            k_int = np.array(self._log["k_int"])  # (N+1, 3, n), fixed gains included
            c = self.kernel_constants
            v = c[0] * (x[:, :n] - y[:, :n]) + c[1] * (x[:, n:] - y[:, n:])
            signals = np.stack([y[:, :n], y[:, n:], r], axis=1)
            total = k_int + c[5:8] * v[:, None, :] * signals
            fixed = np.vstack([-self.k_y[idx, idx], -self.k_y[idx, n + idx], self.k_r[idx, idx]])
            delta = total - fixed
        else:
            delta = np.array(self._log["delta_k"])
        return {
            "x": x,
            "r": r,
            "delta_k_position": delta[:, 0],
            "delta_k_velocity": delta[:, 1],
            "delta_k_r": delta[:, 2],
        }
