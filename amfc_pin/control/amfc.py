"""Kim & Shin's adaptive model following control, eqs. (5)-(13).

u = (-K_y + ΔK_y) y + (K_r + ΔK_r) r with integral-and-proportional adaptive gains (eqs. 10-11);
:class:`DecoupledAmfc` (the default) and :class:`FullAmfc` share :class:`AmfcBase`. docs/architecture.md.
"""

from __future__ import annotations

import copy
import functools
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio

from ..dynamics.chain import P_WIDTH
from ..errors import AmfcPinError
from ..paper import Q_POSITION_WEIGHT, Q_VELOCITY_WEIGHT
from ..validate import choice, finite_number, short
from . import kernels, linalg, registry
from .base import measured_state
from .kernels import (
    ANTI_WINDUP,
    ANTI_WINDUP_FLAG,
    amfc_conditional_step,
    amfc_law,
    amfc_step,
    anti_windup_limit,
    full_amfc_conditional_step,
    full_amfc_conditional_work_size,
    full_amfc_step,
    full_amfc_work_size,
    reference_update,
)
from .reference import ReferenceTrajectory

FORMS = ("decoupled", "full")
GAIN_LOG_ROWS = 1024  # [steps] the gain log's first size, doubled when full (a choice: 1 s at Ts = 1 ms)
FULL_FORM_F_PRIME = 1.0  # F' = M' of the full form's default (tools/tune_amfc.py --form full; README)


Matrix = float | Sequence[float] | np.ndarray  # a scalar (times I), a diagonal, or a full matrix


def _flag(flag: str, help_text: str, kind: str = "number", **more: object) -> dict[str, object]:
    return {"flag": flag, "kind": kind, "help": help_text, **more}


def _prime_flag(flag: str, symbol: str) -> dict[str, object]:
    text = f"AMFC design {symbol}, every joint (10; {FULL_FORM_F_PRIME:g} with --form full)"
    return _flag(flag, text, label=f"AMFC {symbol}", tune=_PROPORTIONAL_RANGE, scale="inertia")


# Search boxes of ``tune``: from far below the paper-cell design's values (F = M = 5000 and F' = M' = 10,
# tools/tune_amfc.py) to a decade above; F' = 40 already diverged at Ts = 1 ms.
_INTEGRAL_RANGE = (10.0, 50000.0)
_PROPORTIONAL_RANGE = (0.1, 60.0)


_FORM_FLAG = _flag("--form", "AMFC form: decoupled|full (decoupled)", "choice", choices=FORMS)


@dataclass(frozen=True)
class AmfcDesign:
    """The AMFC's design: its form, the design matrices of eqs. (10)-(11) and Q of eq. (13).

    Each of F, F', M, M', N is given as a scalar (that value times I), one value per joint (a
    diagonal), or an n×n matrix; G is ``diag(g_position…, g_velocity…)``, or ``g_matrix`` (2n×2n)
    when given. The decoupled form takes diagonal matrices only; the full form takes any.

    The paper gives no values ("a tune-up stage ... is needed"). The defaults come from the sweep of
    ``tools/tune_amfc.py`` (README, "How the defaults were chosen"): for the decoupled form
    F = M = 5000, F' = M' = 10, G = N = I puts every published cell at ≤ 23 % of the paper's error
    for a peak torque of about 380 N·m; F' = 40 diverges at Ts = 1 ms. The full form's coupled
    adaptation has a lower sampling limit (F' = 5 diverges), so its default F' = M' is
    :data:`FULL_FORM_F_PRIME` = 1. Units make each term of u a torque: with v = H e, gains on q are
    in [N·m/rad], on q̇ in [N·m·s/rad].

    Attributes:
        form: ``decoupled`` (:class:`DecoupledAmfc`) or ``full`` (:class:`FullAmfc`).
        f: F, integral rate of the feedback gains, positive definite.
        f_prime: F', proportional weight of the feedback gains, positive semidefinite; None for the
            form's default (10 decoupled, 1 full).
        m: M, integral rate of the feed-forward gain, positive definite.
        m_prime: M', proportional weight of the feed-forward gain, positive semidefinite; None for
            the form's default.
        g_position: G's diagonal entries on the positions, > 0.
        g_velocity: G's diagonal entries on the velocities, > 0.
        n_command: N, positive definite.
        g_matrix: A full G (2n×2n, positive definite) instead of the two diagonals; full form only.
        q_weights: (position, velocity) weights of Q = diag(POS…, VEL…) in eq. (13), each > 0.
        q_matrix: A full Q (2n×2n, symmetric positive definite) instead of ``q_weights``.
        coupled_adaptation: Full form only: adapt every entry of ΔK_y, ΔK_r as eqs. (10)-(11) read
            (True), or each joint's own entries only (False).
        anti_windup: ``off``: eqs. (10)-(11) as the paper writes them. ``conditional``: conditional
            integration; on joint i, the sample's increment of the integral parts of ΔK_y and ΔK_r
            (row i) is not applied when the command it gives, u_i*, has |u_i*| ≥ τ_max,i and the
            increment's share of it, δ_i = Ts (F W_y)_i y + Ts (M W_r)_i r, has the sign of u_i* (it
            pushes further into saturation). The controller is then told τ_max
            (:class:`~amfc_pin.control.registry.Setup`'s ``torque_limit``), and a run without a
            torque limit is refused.
    """

    form: str = field(default="decoupled", metadata=_FORM_FLAG)
    f: Matrix = field(default=5000.0, metadata=_flag("--f", "AMFC design F, every joint (5000)", label="AMFC F",
                                                     tune=_INTEGRAL_RANGE, scale="inertia"))  # fmt: skip
    f_prime: Matrix | None = field(default=None, metadata=_prime_flag("--f-prime", "F'"))
    m: Matrix = field(default=5000.0, metadata=_flag("--m", "AMFC design M, every joint (5000)", label="AMFC M",
                                                     tune=_INTEGRAL_RANGE, scale="inertia"))  # fmt: skip
    m_prime: Matrix | None = field(default=None, metadata=_prime_flag("--m-prime", "M'"))
    g_position: Matrix = 1.0
    g_velocity: Matrix = 1.0
    n_command: Matrix = 1.0
    g_matrix: np.ndarray | None = None
    q_weights: tuple[float, float] = field(default=(Q_POSITION_WEIGHT, Q_VELOCITY_WEIGHT), metadata=_flag(
        "--q", "Q = diag(POS…, VEL…) of eq. (13) (10,1)", "pair", metavar="POS,VEL", label="Q weight"))  # fmt: skip
    q_matrix: np.ndarray | None = None
    coupled_adaptation: bool = True
    anti_windup: str = field(default="off", metadata=ANTI_WINDUP_FLAG)

    def __post_init__(self) -> None:
        choice(self.form, "AMFC form", FORMS)
        choice(self.anti_windup, "AMFC anti_windup", ANTI_WINDUP)
        for name, label in (*_LABELS.items(), ("g_position", "G (positions)"), ("g_velocity", "G (velocities)"),
                            ("g_matrix", "G"), ("q_matrix", "Q")):  # fmt: skip
            value = getattr(self, name)
            if value is not None:
                _finite_array(value, f"AMFC design matrix {label}")
        weights = self.q_weights
        if isinstance(weights, (str, bytes)) or np.ndim(weights) != 1 or len(weights) != 2:
            raise AmfcPinError(f"AMFC q_weights take two numbers (position, velocity), e.g. (10, 1); got {weights!r}")
        for value, what in zip(weights, ("position", "velocity"), strict=True):
            finite_number(value, f"Q {what} weight", minimum=0.0, strict=True)
        if not isinstance(self.coupled_adaptation, bool):
            raise AmfcPinError(f"coupled_adaptation must be True or False, got {self.coupled_adaptation!r}")

    def resolved(self, name: str) -> Matrix:
        """The value of design matrix ``name``, with F' and M' defaulted by the form."""
        value = getattr(self, name)
        if value is None and name in ("f_prime", "m_prime"):
            return FULL_FORM_F_PRIME if self.form == "full" else 10.0
        return value

    def summary(self) -> str:
        """A short text of the design for reports, e.g. ``F=5000 F'=10 M=5000 M'=10 Gq=1 Gv=1 N=1``.

        ``anti-windup=conditional`` is appended for that variant; ``off`` adds nothing.
        """

        def text(value: object) -> str:
            arr = np.asarray(value, dtype=float)
            return f"{float(arr):g}" if arr.ndim == 0 else "[" + " ".join(f"{v:g}" for v in arr.ravel()) + "]"

        g = f"G={text(self.g_matrix)}" if self.g_matrix is not None else (
            f"Gq={text(self.g_position)} Gv={text(self.g_velocity)}")  # fmt: skip
        r = self.resolved
        windup = "" if self.anti_windup == "off" else f" anti-windup={self.anti_windup}"  # off: the paper's text
        return (f"F={text(r('f'))} F'={text(r('f_prime'))} M={text(r('m'))} M'={text(r('m_prime'))} {g}"
                f" N={text(r('n_command'))}{windup}")  # fmt: skip

    def q(self, n: int) -> np.ndarray:
        """Q of eq. (13) for ``n`` joints: ``q_matrix``, or diag(POS…, VEL…) from ``q_weights``."""
        if self.q_matrix is not None:
            return np.asarray(self.q_matrix, dtype=float)
        pos, vel = (float(w) for w in self.q_weights)
        return np.diag(np.r_[np.full(n, pos), np.full(n, vel)])

    def matrices(self, n: int) -> dict[str, np.ndarray]:
        """F, F', M, M', N (n×n) and G (2n×2n), checked: F, M, G, N positive definite, F', M' semidefinite.

        Raises:
            AmfcPinError: naming the matrix, for a wrong shape, a non-finite or asymmetric entry, or
                an eigenvalue of the wrong sign.
        """
        out = {name: _square(self.resolved(name), n, label) for name, label in _LABELS.items()}
        if self.g_matrix is None:
            out["g"] = np.diag(np.r_[_diagonal(self.g_position, n, "G (positions)"),
                                     _diagonal(self.g_velocity, n, "G (velocities)")])  # fmt: skip
        else:
            out["g"] = _square(self.g_matrix, 2 * n, "G")
        for name, label in (*_LABELS.items(), ("g", "G")):
            _require_definite(out[name], label, semi=name in ("f_prime", "m_prime"))
        return out

    def report_fields(self) -> dict[str, object]:
        """What tracking.csv's ``amfc_form``, ``amfc_design`` and ``q_weights`` columns say of this design."""
        q_text = "matrix" if self.q_matrix is not None else " ".join(f"{float(w):g}" for w in self.q_weights)
        return {"amfc_form": self.form, "amfc_design": self.summary(), "q_weights": q_text}


_LABELS = {"f": "F", "f_prime": "F'", "m": "M", "m_prime": "M'", "n_command": "N"}


def _finite_array(value: object, label: str) -> None:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise AmfcPinError(f"{label} must be a number, a list of numbers or a matrix, got {short(value)}") from None
    if not np.all(np.isfinite(arr)):
        raise AmfcPinError(f"{label} must be finite, got {short(value)}")


def _square(value: Matrix | None, n: int, label: str) -> np.ndarray:
    raw = np.asarray(value, dtype=float)
    if raw.ndim == 0:
        return float(raw) * np.eye(n)
    if raw.shape == (n,):
        return np.diag(raw)
    if raw.shape == (n, n):
        return raw.copy()
    raise AmfcPinError(f"AMFC design matrix {label} needs 1 value, {n} values or {n}×{n}, got shape {raw.shape}")


def _diagonal(value: Matrix, n: int, label: str) -> np.ndarray:
    raw = np.asarray(value, dtype=float)
    if raw.ndim == 0:
        return np.full(n, float(raw))
    if raw.shape == (n,):
        return raw.copy()
    raise AmfcPinError(f"AMFC design {label} takes 1 or {n} values (a full G goes in g_matrix), got shape {raw.shape}")


def _require_definite(a: np.ndarray, label: str, semi: bool) -> None:
    need = "positive semidefinite" if semi else "positive definite"
    if not np.all(np.isfinite(a)):
        raise AmfcPinError(f"AMFC design matrix {label} must be finite and {need}")
    if not np.allclose(a, a.T, rtol=1e-12, atol=0.0):
        raise AmfcPinError(f"AMFC design matrix {label} must be symmetric and {need}")
    smallest = float(np.linalg.eigvalsh(a)[0])
    scale = max(1.0, float(np.max(np.abs(a))))
    if smallest < -1e-12 * scale if semi else smallest <= 0.0:
        raise AmfcPinError(f"AMFC design matrix {label} must be {need}; its smallest eigenvalue is {smallest:.4g}")


def lyapunov_gain(a_m: np.ndarray, b_m: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P solving A_mᵀ P + P A_m = -Q (eq. 13) and H = B_mᵀ P (eq. 12).

    Raises:
        AmfcPinError: unless Q and P are symmetric positive definite (the hyperstability condition).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != a_m.shape:
        raise AmfcPinError(f"Q must be {a_m.shape[0]}×{a_m.shape[0]}, got shape {q.shape}")
    _require_spd(q, "Q")
    # The residual below is the check; scipy's and numpy's warnings about the same trouble would only
    # add lines to the one-line error.
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = linalg.solve_continuous_lyapunov(a_m.T, -q)
        p = 0.5 * (p + p.T)
        residual = np.linalg.norm(a_m.T @ p + p @ a_m + q) / np.linalg.norm(q)
    # 1e-8: a well-posed 2n×2n Lyapunov solve is exact to ~1e-14; overflow or a nearly singular A_m
    # (ω or ζ far out of scale) shows as a residual of order 1.
    if not np.isfinite(residual) or residual > 1e-8:
        raise AmfcPinError(
            "eq. (13) A_mᵀP + PA_m = -Q has no accurate solution for this reference model and Q"
            f" (relative residual {residual:.2g}); keep ω, ζ and Q within a few decades of 1"
        )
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
    return pinocchio.crba(model, model.createData(), np.asarray(pose, dtype=float)).copy()  # Pinocchio 4: full M


def model_following_gains(d: np.ndarray, zeta: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear model-following gains K_y = -B_p⁺(A_m - A_p), K_r = B_p⁺ B_m (Section II).

    With B_p = [0; D⁻¹], B_p⁺ = [0 D], so K_y = D [ω², 2ζω] (n × 2n) and K_r = D ω² (n × n).
    """
    return np.hstack([d * omega**2, d * (2 * zeta * omega)]), d * omega**2


class AmfcBase:
    """What both AMFC forms share: the reference model, P and H (eqs. 12-13), the fixed gains, the logs.

    Args:
        trajectory: Reference model and command (the desired motion).
        d_nominal: Nominal inertia D [kg·m²] at the typical pose, for K_y and K_r; computed once,
            offline, never updated. The decoupled form uses its diagonal.
        design: The design; None for the default :class:`AmfcDesign` of the subclass's form.
        record: Keep per-step logs (reference state, command, adaptive gains).
        torque_limit: τ_max [N·m] per joint, shape (n,): told only to ``anti_windup = "conditional"``
            (required there, refused otherwise).
    """

    name = "amfc"
    form = "decoupled"

    def __init__(
        self, trajectory: ReferenceTrajectory, d_nominal: np.ndarray, design: AmfcDesign | None = None,
        record: bool = True, torque_limit: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        if not isinstance(trajectory, ReferenceTrajectory):
            raise AmfcPinError(f"trajectory must be a ReferenceTrajectory, got {type(trajectory).__name__}")
        ref = trajectory.model
        n = ref.n
        try:
            d = np.asarray(d_nominal, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise AmfcPinError(
                f"nominal inertia D must be a {n}×{n} matrix of numbers [kg·m²], got {short(d_nominal)}"
            ) from None
        if d.shape != (n, n) or not np.all(np.isfinite(d)):
            raise AmfcPinError(f"nominal inertia D must be a finite {n}×{n} matrix [kg·m²], got shape {d.shape}")
        if design is not None and not isinstance(design, AmfcDesign):
            raise AmfcPinError(f"design must be an AmfcDesign or None, got {type(design).__name__}")
        if not isinstance(record, bool):
            raise AmfcPinError(f"record must be True or False, got {record!r}")
        design = AmfcDesign(form=self.form) if design is None else design
        if design.form != self.form:
            raise AmfcPinError(f"{type(self).__name__} runs the {self.form} form; the design says {design.form!r}")
        self.trajectory = trajectory
        self.record = record
        self.design = design
        self.torque_limit = anti_windup_limit(design.anti_windup, torque_limit, n, "AMFC")
        """τ_max [N·m] (n,) for conditional integration; None with ``anti_windup = "off"``."""
        self.p, self.h = lyapunov_gain(ref.a_m, ref.b_m, design.q(n))
        self.k_y, self.k_r = model_following_gains(self._used_inertia(d), ref.zeta, ref.omega)
        self._gains = np.zeros((3, n))
        self._gain_log = np.empty((0, 3, n))

    def _used_inertia(self, d: np.ndarray) -> np.ndarray:
        return d

    def fixed_gain_rows(self) -> np.ndarray:
        """Each joint's own fixed gains, shape (3, n): -K_y,ii, -K_y,i(n+i), K_r,ii (eq. 6's fixed part)."""
        n = self.trajectory.model.n
        idx = np.arange(n)
        return np.vstack([-self.k_y[idx, idx], -self.k_y[idx, n + idx], self.k_r[idx, idx]])

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Reference model to the plant's state, adaptive gains to zero (ΔK(0) = 0)."""
        self.trajectory.reset(q0, qd0)
        self._reset_gains()
        self._gain_log = np.empty((GAIN_LOG_ROWS, 3, self.trajectory.model.n))
        """The gains each step used (:attr:`_gains`), one (3, n) row per step; doubled when full."""

    def _gain_log_at(self, k: int) -> np.ndarray:
        """The gain log, holding at least k + 1 rows."""
        if k >= self._gain_log.shape[0]:
            self._gain_log = np.concatenate([self._gain_log, np.empty_like(self._gain_log)])
        return self._gain_log

    def _reset_gains(self) -> None:
        raise NotImplementedError

    def compiled_step(self) -> registry.CompiledStep:
        """This form's step for the compiled closed loop (:class:`~amfc_pin.control.registry.CompiledStep`)."""
        raise NotImplementedError

    def _law(self, q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Eq. (6) at the current sample, then the reference model one period on [N·m]."""
        traj = self.trajectory
        q, qd = measured_state(q, qd, traj.model.n)
        u = self._law(q, qd, traj.x, traj.r)
        if self.record:
            k = traj.index
            self._gain_log_at(k)[k] = self._gains
        traj.advance()
        return u

    def logs(self) -> dict[str, np.ndarray]:
        """Per-step logs, one row per step.

        Returns:
            ``x`` reference state [rad, rad/s] (N+1, 2n); ``r`` command [rad] (N+1, n);
            ``delta_k_position`` ΔK_y,ii [N·m/rad], ``delta_k_velocity`` ΔK_y,i(n+i) [N·m·s/rad] and
            ``delta_k_r`` ΔK_r,ii [N·m/rad], each (N+1, n): each joint's own adaptive gains as used
            at each step.
        """
        steps = self.trajectory.index  # one advance per step since reset
        if not (self.record and steps):
            return {}
        x, r = self.trajectory.recorded(steps)
        return {"x": x, "r": r, **gain_logs(self.fixed_gain_rows(), self._gain_log[:steps])}


def gain_logs(fixed: np.ndarray, gains: np.ndarray) -> dict[str, np.ndarray]:
    """The ΔK logs of :meth:`AmfcBase.logs` from each step's total gains ``gains`` (K, 3, n) and ``fixed`` (3, n).

    Rows: -K_y,ii + ΔK_y,ii, -K_y,i(n+i) + ΔK_y,i(n+i), K_r,ii + ΔK_r,ii (:meth:`~AmfcBase.fixed_gain_rows` without
    ΔK). Returns ΔK_y,ii [N·m/rad], ΔK_y,i(n+i) [N·m·s/rad] and ΔK_r,ii [N·m/rad], each (K, n).
    """
    delta = gains - fixed
    return {"delta_k_position": delta[:, 0], "delta_k_velocity": delta[:, 1], "delta_k_r": delta[:, 2]}


def _compiled_gain_logs(fixed: np.ndarray, states: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`gain_logs` from the decoupled step's states (K+1, 6, n): rows 3-5 after a sample, the gains it used."""
    return gain_logs(fixed, states[1:, 3:])


class DecoupledAmfc(AmfcBase):
    """The decoupled AMFC: one adaptation loop per joint, diagonal design matrices, D's diagonal.

    Its step is the compiled :func:`amfc_pin.control.kernels.amfc_law` on :attr:`kernel_constants`
    and :attr:`kernel_state`.
    """

    form = "decoupled"

    def __init__(
        self, trajectory: ReferenceTrajectory, d_nominal: np.ndarray, design: AmfcDesign | None = None,
        record: bool = True, torque_limit: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        super().__init__(trajectory, d_nominal, design, record, torque_limit)
        ref = trajectory.model
        n = ref.n
        mats = self.design.matrices(n)
        idx = np.arange(n)
        _require_per_joint(self.h, "H = B_mᵀP", "give a Q that is diagonal per joint")
        for name, label in (*_LABELS.items(), ("g", "G")):
            _require_per_joint(mats[name], label, "use --form full for a coupled design")
        f, fp, m, mp, nn, g = (np.diag(mats[k]) for k in ("f", "f_prime", "m", "m_prime", "n_command", "g"))
        signal_weight = np.vstack([g[:n], g[n:], nn])  # G's and N's diagonals, per signal
        self.kernel_constants = np.vstack(
            [
                self.h[idx, idx],
                self.h[idx, n + idx],
                ref.ts * np.vstack([f, f, m]) * signal_weight,
                np.vstack([fp, fp, mp]) * signal_weight,
            ]
        )
        """The (8, n) constants of :func:`amfc_pin.control.kernels.amfc_law`: h_p, h_v, Ts·F·G, F'·G rows."""
        self._conditional = None if self.torque_limit is None else np.ascontiguousarray(
            np.vstack([self.kernel_constants, self.torque_limit]))  # fmt: skip
        self._constants = self.kernel_constants if self._conditional is None else self._conditional
        self._logged_law = kernels.amfc_law_logged_call  # the one kernel this controller loads
        self._windup = self._conditional is not None  # the law with conditional integration
        self._scratch_log = np.empty((1, 3, n))  # where an unrecorded step's gains go
        self.reset(trajectory.x[:n], trajectory.x[n:])

    def _used_inertia(self, d: np.ndarray) -> np.ndarray:
        return np.diag(np.diag(d))

    def initial_kernel_state(self) -> np.ndarray:
        """The kernel's (6, n) state after :meth:`reset`.

        Its integral rows hold the fixed gains (ΔK(0) = 0), and so do its last-gains rows.
        """
        return np.vstack([self.fixed_gain_rows()] * 2)

    def compiled_step(self) -> registry.CompiledStep:
        """:func:`~amfc_pin.control.kernels.amfc_law` on :attr:`kernel_constants`, from :meth:`initial_kernel_state`.

        With conditional integration, :func:`~amfc_pin.control.kernels.amfc_conditional_law` on those rows and τ_max.
        """
        logs = functools.partial(_compiled_gain_logs, self.fixed_gain_rows())
        if self._conditional is not None:
            return registry.CompiledStep(amfc_conditional_step, self._conditional, self.initial_kernel_state(),
                                         _NO_CHAIN, logs=logs)  # fmt: skip
        return registry.CompiledStep(amfc_step, self.kernel_constants, self.initial_kernel_state(), _NO_CHAIN,
                                     logs=logs)  # fmt: skip

    def _reset_gains(self) -> None:
        self.kernel_state = self.initial_kernel_state()
        """The kernel's (6, n) state: fixed gains plus the integral terms of eqs. (10)-(11), then the
        total gains of the last step (``_gains`` is a view of those)."""
        self._gains = self.kernel_state[3:]

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Eq. (6) at the current sample, then the reference model one period on [N·m].

        The law and the log of its gains are one kernel call
        (:func:`~amfc_pin.control.kernels.amfc_law_logged`).
        """
        traj = self.trajectory
        q, qd = measured_state(q, qd, traj.model.n)
        u = np.empty_like(q)
        if self.record:
            k = traj.index
            log = self._gain_log if k < self._gain_log.shape[0] else self._gain_log_at(k)
        else:
            k, log = 0, self._scratch_log
        self._logged_law(q, qd, traj.x, traj.r, self._constants, self.kernel_state, u, log, k, self._windup)
        traj.advance()
        return u


class FullAmfc(AmfcBase):
    """The full-matrix AMFC: eqs. (10)-(11) as matrices, with the full D (numpy, not counted)."""

    form = "full"

    def __init__(
        self, trajectory: ReferenceTrajectory, d_nominal: np.ndarray, design: AmfcDesign | None = None,
        record: bool = True, torque_limit: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        super().__init__(trajectory, d_nominal, design, record, torque_limit)
        n = trajectory.model.n
        mats = self.design.matrices(n)
        self._f, self._fp, self._m, self._mp = mats["f"], mats["f_prime"], mats["m"], mats["m_prime"]
        self._g, self._n = mats["g"], mats["n_command"]
        coupled = self.design.coupled_adaptation
        self._mask_y = np.ones((n, 2 * n)) if coupled else np.hstack([np.eye(n), np.eye(n)])
        self._mask_r = np.ones((n, n)) if coupled else np.eye(n)
        self.reset(trajectory.x[:n], trajectory.x[n:])

    def compiled_step(self) -> registry.CompiledStep:
        """:func:`~amfc_pin.control.kernels.full_amfc_step`: these matrices packed, the integral state zero."""
        n = self.trajectory.model.n
        zero = np.zeros((n, n))
        constants = np.vstack([
            self.h, self._g, np.hstack([self._f, self._n]), np.hstack([self._fp, self._m]),
            np.hstack([self._mp, self.k_r]), -self.k_y, self._mask_y, np.hstack([self._mask_r, zero]),
            np.r_[self.trajectory.model.ts, np.zeros(2 * n - 1)][None, :],
        ])  # fmt: skip
        if self.torque_limit is not None:  # conditional integration: one more row, τ_max
            constants = np.vstack([constants, np.r_[self.torque_limit, np.zeros(n)][None, :]])
            work = full_amfc_conditional_work_size(n)
            return registry.CompiledStep(full_amfc_conditional_step, np.ascontiguousarray(constants),
                                         np.zeros((2 * n, 2 * n)), _NO_CHAIN, work)  # fmt: skip
        return registry.CompiledStep(full_amfc_step, np.ascontiguousarray(constants), np.zeros((2 * n, 2 * n)),
                                     _NO_CHAIN, full_amfc_work_size(n))  # fmt: skip

    def _reset_gains(self) -> None:
        n = self.trajectory.model.n
        self._ky_int = np.zeros((n, 2 * n))  # integral part of ΔK_y
        self._kr_int = np.zeros((n, n))
        self._gains = self.fixed_gain_rows()

    def _law(self, q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        ts = self.trajectory.model.ts
        n = self.trajectory.model.n
        y = np.concatenate([q, qd])
        v = self.h @ (x - y)  # eqs. (5), (7)
        w_y = np.outer(v, self._g @ y) * self._mask_y
        w_r = np.outer(v, self._n @ r) * self._mask_r
        if self.torque_limit is not None:
            self._hold_winding_rows(ts * (self._f @ w_y), ts * (self._m @ w_r), w_y, w_r, y, r)
        else:
            self._ky_int += ts * (self._f @ w_y)  # eq. (10), integral term
            self._kr_int += ts * (self._m @ w_r)  # eq. (11)
        k_y = -self.k_y + self._ky_int + self._fp @ w_y  # -K_y + ΔK_y
        k_r = self.k_r + self._kr_int + self._mp @ w_r  # K_r + ΔK_r
        idx = np.arange(n)
        self._gains = np.vstack([k_y[idx, idx], k_y[idx, n + idx], k_r[idx, idx]])
        return k_y @ y + k_r @ r  # eq. (6)

    def _hold_winding_rows(
        self, inc_y: np.ndarray, inc_r: np.ndarray, w_y: np.ndarray, w_r: np.ndarray, y: np.ndarray, r: np.ndarray
    ) -> None:  # fmt: skip
        """Conditional integration (:attr:`AmfcDesign.anti_windup`): apply the increments of the rows not winding up.

        Row i is held when u_i* (eq. 6 with the increments) has |u_i*| ≥ τ_max,i and δ_i u_i* > 0,
        δ_i = inc_y,i y + inc_r,i r its increments' share of u_i*.
        """
        k_y = -self.k_y + (self._ky_int + inc_y) + self._fp @ w_y
        k_r = self.k_r + (self._kr_int + inc_r) + self._mp @ w_r
        u = k_y @ y + k_r @ r
        push = inc_y @ y + inc_r @ r
        keep = ~((np.abs(u) >= self.torque_limit) & (push * u > 0.0))
        self._ky_int += inc_y * keep[:, None]
        self._kr_int += inc_r * keep[:, None]


def amfc_controller(
    trajectory: ReferenceTrajectory, d_nominal: np.ndarray, design: AmfcDesign | None = None, record: bool = True,
    torque_limit: np.ndarray | None = None,
) -> AmfcBase:  # fmt: skip
    """The AMFC of ``design.form`` (:class:`DecoupledAmfc` by default, or :class:`FullAmfc`).

    ``torque_limit`` [N·m] (n,) is for ``anti_windup = "conditional"`` only (:class:`AmfcBase`).
    """
    design = AmfcDesign() if design is None else design
    if not isinstance(design, AmfcDesign):
        raise AmfcPinError(f"design must be an AmfcDesign or None, got {type(design).__name__}")
    cls = FullAmfc if design.form == "full" else DecoupledAmfc
    return cls(trajectory, d_nominal, design, record, torque_limit)


def _require_per_joint(a: np.ndarray, label: str, hint: str) -> None:
    """Refuse entries coupling joints: a must be diagonal, or (n × 2n) diagonal in each n × n block."""
    rows = a.shape[0]
    mask = np.zeros_like(a, dtype=bool)
    for block in range(a.shape[1] // rows):
        mask[:, block * rows : (block + 1) * rows] = np.eye(rows, dtype=bool)
    if np.any(a[~mask] != 0.0):
        raise AmfcPinError(f"the decoupled AMFC needs a per-joint {label}; {hint}")


# --- Registry entry ----------------------------------------------------------------------------


def _build(setup: registry.Setup, design: AmfcDesign) -> AmfcBase:
    """K_y, K_r from the believed model's inertia at the typical pose; τ_max for anti-windup only."""
    return amfc_controller(setup.trajectory, nominal_inertia(setup.believed, setup.typical_pose), design,
                           record=setup.record, torque_limit=setup.torque_limit)  # fmt: skip


def _decoupled(controller: AmfcBase) -> DecoupledAmfc:
    if not isinstance(controller, DecoupledAmfc):
        raise AmfcPinError("Table IV counts and times the decoupled AMFC; the full form is numpy, not a kernel")
    return controller


def _count(controller: AmfcBase, inputs: registry.StepInputs, dyn: registry.CountedDynamics) -> np.ndarray:
    """The decoupled law alone: :func:`~amfc_pin.control.kernels.amfc_law`'s uncompiled source."""
    ctrl = _decoupled(controller)
    w = dyn.wrap
    u = dyn.empty(inputs.q.shape[0])
    amfc_law.py_func(w(inputs.q), w(inputs.qd), w(inputs.x), w(inputs.r), w(ctrl.kernel_constants),
                     w(ctrl.initial_kernel_state()), u)  # fmt: skip
    return u


def _timed(controller: AmfcBase, inputs: registry.StepInputs, model: pinocchio.Model) -> registry.TimedStep:
    """The compiled law on preallocated buffers; its integral gains move on at every call."""
    ctrl = _decoupled(controller)
    q, qd, x, r = inputs.q, inputs.qd, inputs.x, inputs.r
    c = ctrl.kernel_constants
    state0 = ctrl.initial_kernel_state()
    state = state0.copy()
    u = np.zeros(q.shape[0])
    amfc_law_call = kernels.amfc_law_call

    def amfc_step() -> np.ndarray:
        amfc_law_call(q, qd, x, r, c, state, u)
        return u

    def reset() -> None:
        state[:] = state0

    return registry.TimedStep(amfc_step, reset)


def _compiled(controller: AmfcBase) -> registry.CompiledStep:
    """The step of the controller's form for the compiled closed loop."""
    return controller.compiled_step()


_NO_CHAIN = np.zeros((0, P_WIDTH))  # the AMFC uses no model in its step


def _count_reference(controller: AmfcBase, inputs: registry.StepInputs, dyn: registry.CountedDynamics) -> np.ndarray:
    """The reference model's update, :func:`~amfc_pin.control.kernels.reference_update`'s source."""
    w = dyn.wrap
    x_out = dyn.empty(2 * inputs.q.shape[0])
    reference_update.py_func(w(inputs.x), w(inputs.r), w(inputs.r_next),
                             w(controller.trajectory.model.per_joint_coefficients()), x_out)  # fmt: skip
    return x_out


def _timed_reference(
    controller: AmfcBase, inputs: registry.StepInputs, model: pinocchio.Model
) -> registry.TimedStep:  # fmt: skip
    x, r, r_next = inputs.x, inputs.r, inputs.r_next
    coefficients = controller.trajectory.model.per_joint_coefficients()
    x_out = np.zeros(2 * inputs.q.shape[0])
    reference_update_call = kernels.reference_update_call

    def reference_step() -> np.ndarray:
        reference_update_call(x, r, r_next, coefficients, x_out)
        return x_out

    return registry.TimedStep(reference_step)


def _reference_next(controller: AmfcBase, inputs: registry.StepInputs) -> np.ndarray:
    """The next state of a copy of the controller's trajectory (its own ``advance``), which ``inputs`` sample."""
    trajectory = copy.deepcopy(controller.trajectory)
    trajectory.advance()
    return trajectory.x.copy()


REFERENCE_MODEL_STEP = registry.ExtraStep("amfc-reference-model", _count_reference, _timed_reference, _reference_next)
"""The reference model's update (eq. 4, discretized), which Table IV counts apart from the law."""

ENTRY = registry.register(
    registry.ControllerType(
        name="amfc",
        summary="Kim & Shin's adaptive model following control, eqs. (5)-(13): fixed model-following gains from"
        " D at one pose plus integral-and-proportional adaptive gains",
        knows="the believed (unloaded) model's inertia D at the typical pose, for K_y and K_r; nothing else"
        " (with --anti-windup conditional, also the actuators' torque limits)",
        needs=("no", "D(q) at one pose, once (for K_y, K_r)", "no (adapted)", "no"),
        design_type=AmfcDesign,
        build=_build,
        count=_count,
        timed=_timed,
        extra_steps=(REFERENCE_MODEL_STEP,),
        compiled=_compiled,
    )
)
