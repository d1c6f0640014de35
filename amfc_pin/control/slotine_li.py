"""Slotine & Li's adaptive controller (IJRR 6(3), 1987) on a believed Pinocchio model.

u = Y_SL θ̂ - K_D s, θ̂̇ = -Γ Y_SLᵀ s, explicit Euler at Ts. The timed step uses two regressor calls;
the counted and compiled steps the O(n) form (docs/architecture.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio

from ..dynamics.adaptive import A_WIDTH, PARAMETERS, T_WIDTH, parameter_turns, slotine_li_torque
from ..dynamics.chain import extract, pack
from ..errors import AmfcPinError
from ..jit import njit
from ..validate import choice, finite_number, float_array, instance
from . import kernels, registry
from .kernels import ANTI_WINDUP, ANTI_WINDUP_FLAG, anti_windup_limit, damped, sliding_reference
from .reference import ReferenceModel, ReferenceTrajectory
from .regressor import dynamic_parameters, without_gravity
from .sliding import (
    C_K_D,
    C_OWN,
    DEFAULT_K_D,
    DEFAULT_LAMBDA,
    K_D_FLAG,
    LAMBDA_FLAG,
    SIGNALS,
    Gain,
    LawTracker,
    check_gain,
    flag,
    per_joint,
    sequence_of_numbers,
    sliding_constants,
    step_constants,
    step_signals,
    step_work_size,
)

# (γ_m, γ_h, γ_I) = γ_m (1, L², L⁴) with L = 0.32 m, the PUMA's link-length scale, rounded: masses,
# first moments and inertias then adapt at comparable relative rates (docs/methods.md).
DEFAULT_GAMMA = (20.0, 2.0, 0.2)  # [kg²/(N·m·rad)], [(kg·m)²/(N·m·rad)], [(kg·m²)²/(N·m·rad)]
GAMMA_SCALE_RANGE = (0.05, 20.0)  # [-] tune's box: Γ from 1/20 to 20 times the default (2.5× overshoots m₃)
# Γ's inertia block for three values: γ_I times the inverse of the Frobenius metric of (I_xx, I_xy,
# I_yy, I_xz, I_yz, I_zz), so that Γ is the same in every link frame (T Γ Tᵀ = Γ for a frame turn T).
INERTIA_METRIC_INVERSE = (1.0, 0.5, 1.0, 0.5, 0.5, 1.0)


@dataclass(frozen=True)
class SlotineLiGains:
    """Gains of the Slotine-Li adaptive controller.

    Attributes:
        lambda_: Λ [1/s], every joint or per joint: on s = 0 the error decays as e^{-Λt}.
        k_d: K_D [N·m·s/rad], every joint or per joint: the damping on s.
        gamma_scale: Γ's scale [-]: Γ = ``gamma_scale`` × the Γ of ``gamma``; 0 switches adaptation
            off (Slotine-Li is then the passivity controller on θ̂(0)).
        gamma: Γ's shape, in Pinocchio's parameter coordinates (m, h_x, h_y, h_z, I_xx, I_xy, I_yy,
            I_xz, I_yz, I_zz per link). Three values (γ_m [kg²/(N·m·rad)], γ_h [(kg·m)²/(N·m·rad)],
            γ_I [(kg·m²)²/(N·m·rad)]) give every link diag(γ_m, γ_h I₃, γ_I W⁻¹), W⁻¹ =
            diag(1, ½, 1, ½, ½, 1) (:data:`INERTIA_METRIC_INVERSE`), the same in every link frame;
            ten values apply to every link, 10n to each. θ̂̇ = -Γ Y_SLᵀ s is in θ per second and
            Y_SLᵀ s in N·m·rad/(θ·s), so Γ's unit is θ² per N·m·rad.
        anti_windup: ``off``: θ̂̇ = -Γ Y_SLᵀ s, the published law. ``conditional``: θ̂ is shared by
            every joint, so the saturated joints' share of the update is projected out: with u the
            command of this sample (from θ̂ before the update), s̃_i = 0 on each joint with
            |u_i| ≥ τ_max,i and s_i·u_i < 0 (its own term moves the next u_i by -Ts s_i Y_SL,i Γ
            Y_SL,iᵀ, further into saturation), s̃_i = s_i on the others, and θ̂ ← θ̂ - Ts Γ Y_SLᵀ s̃.
            The controller is then told τ_max; a run without a torque limit is refused.
    """

    lambda_: Gain = field(default=DEFAULT_LAMBDA, metadata=LAMBDA_FLAG)
    k_d: Gain = field(default=DEFAULT_K_D, metadata=K_D_FLAG)
    gamma_scale: float = field(
        default=1.0, metadata={**flag("--gamma", "Slotine-Li Γ scale [-] of (γ_m, γ_h, γ_I) = (20, 2, 0.2)", "1",
                                      GAMMA_SCALE_RANGE), "scale": "inertia", "per_joint": False}
    )  # fmt: skip
    gamma: tuple[float, ...] = DEFAULT_GAMMA
    anti_windup: str = field(default="off", metadata=ANTI_WINDUP_FLAG)

    def __post_init__(self) -> None:
        choice(self.anti_windup, "Slotine-Li anti_windup", ANTI_WINDUP)
        check_gain(self.lambda_, "Λ [1/s]")
        check_gain(self.k_d, "K_D [N·m·s/rad]")
        finite_number(self.gamma_scale, "Γ scale", minimum=0.0)
        values = sequence_of_numbers(self.gamma, "Γ (gamma)")
        if len(values) not in (3, 10) and (len(values) == 0 or len(values) % 10):
            raise AmfcPinError(f"Γ (gamma) takes 3, 10 or 10n values, got {len(values)}")

    def report_fields(self) -> dict[str, object]:
        """No tracking.csv columns of its own (the AMFC's columns stay empty)."""
        return {}


def gamma_diagonal(gains: SlotineLiGains, n: int) -> np.ndarray:
    """Γ's diagonal (10n,) from ``gains`` (:attr:`SlotineLiGains.gamma` times its scale).

    Raises:
        AmfcPinError: if ``gamma`` has 10n values for another n.
    """
    g = np.asarray(gains.gamma, dtype=float).ravel()
    if g.size == 3:
        g = np.concatenate([[g[0]], np.full(3, g[1]), g[2] * np.asarray(INERTIA_METRIC_INVERSE)])
    if g.size == 10:
        g = np.tile(g, n)
    if g.size != 10 * n:
        raise AmfcPinError(f"Γ (gamma) needs 3, 10 or {10 * n} values for {n} joints, got {g.size}")
    return np.ascontiguousarray(float(gains.gamma_scale) * g)


class SlotineLiLaw:
    """Slotine-Li's step on preallocated buffers: one kernel, two regressor calls, one kernel.

    Args:
        model: The believed model: its kinematics and gravity build Y_SL, its parameters are θ̂(0).
        reference: The reference model (ω, ζ, Ts).
        gains: Λ, K_D, Γ.
        theta0: θ̂(0) (10n,); default the believed model's own parameters.
        torque_limit: τ_max [N·m] (n,), for ``gains.anti_windup = "conditional"`` only (required there).

    Raises:
        AmfcPinError: for a gain or θ̂(0) of the wrong size or sign, or a torque limit not as above.
    """

    def __init__(
        self, model: pinocchio.Model, reference: ReferenceModel, gains: SlotineLiGains,
        theta0: np.ndarray | None = None, torque_limit: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        n = model.nv
        self.model, self.data = model, model.createData()
        self.model0 = without_gravity(model)
        self.data0 = self.model0.createData()
        self.gains = gains
        self.constants = sliding_constants(reference, gains.lambda_)
        """(3, n) constants of the sliding kernels: ω², 2ζω, Λ."""
        self.k_d = per_joint(gains.k_d, n, "K_D [N·m·s/rad]")
        self.gamma = gamma_diagonal(gains, n)
        self.gain = np.ascontiguousarray(reference.ts * self.gamma)
        """Ts Γ's diagonal: the explicit-Euler step of θ̂̇ = -Γ Y_SLᵀ s."""
        theta0 = dynamic_parameters(model) if theta0 is None else np.asarray(theta0, dtype=float)
        if theta0.shape != (10 * n,) or not np.all(np.isfinite(theta0)):
            raise AmfcPinError(f"θ̂(0) needs {10 * n} finite values, got shape {theta0.shape}")
        self.theta0 = np.ascontiguousarray(theta0.copy())
        self.theta = self.theta0.copy()
        """θ̂, in Pinocchio's parameter order; updated in place by every :meth:`torque`."""
        self.signals = np.zeros((4, n))
        """Rows q̈_r [rad/s²], s [rad/s], v₊, v₋ [rad/s] of the last step."""
        self.torque_limit = anti_windup_limit(gains.anti_windup, torque_limit, n, "Slotine-Li")
        """τ_max [N·m] (n,) for conditional integration; None with ``anti_windup = "off"``."""
        self._s_used = np.zeros(n)
        self._zero = np.zeros(n)
        self.u = np.zeros(n)
        self._signals = kernels.sliding_reference_halves_call
        self._law = (kernels.slotine_li_law_call if self.torque_limit is None
                     else kernels.slotine_li_conditional_law_call)  # fmt: skip

    def reset(self) -> None:
        """θ̂ back to θ̂(0)."""
        self.theta[:] = self.theta0

    def torque(self, q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """U [N·m] with the current θ̂, then θ̂ one explicit-Euler step on (the returned array is reused)."""
        sig = self.signals
        self._signals(q, qd, x, r, self.constants, sig)
        y_a = pinocchio.computeJointTorqueRegressor(self.model, self.data, q, sig[2], sig[0])
        y_b = pinocchio.computeJointTorqueRegressor(self.model0, self.data0, q, sig[3], self._zero)
        if self.torque_limit is not None:
            self._law(y_a, y_b, sig[1], self.k_d, self.gain, self.theta, self.torque_limit, self._s_used, self.u)
        else:
            self._law(y_a, y_b, sig[1], self.k_d, self.gain, self.theta, self.u)
        return self.u

    def state_logs(self) -> dict[str, np.ndarray]:
        """θ̂ before the step: the estimate this step's torque uses."""
        return {"theta": self.theta}

    def signal_logs(self) -> dict[str, np.ndarray]:
        """S [rad/s] of the step."""
        return {"s": self.signals[1]}


class SlotineLiController(LawTracker):
    """Slotine-Li adaptive control (``slotine-li``) of the believed model's arm.

    Args:
        trajectory: Reference model and command.
        model: The believed model (by default the unloaded PUMA: the payload is not told).
        gains: Λ, K_D, Γ; default :class:`SlotineLiGains`.
        theta0: θ̂(0) (10n,); default the believed model's parameters.
        record: Keep per-step logs: ``x``, ``r``, ``theta`` (θ̂ used at each step, (N+1, 10n)), ``s``.
        torque_limit: τ_max [N·m] (n,), for ``gains.anti_windup = "conditional"`` only.
    """

    name = "slotine-li"

    def __init__(
        self, trajectory: ReferenceTrajectory, model: pinocchio.Model, gains: SlotineLiGains | None = None,
        theta0: np.ndarray | None = None, record: bool = True, torque_limit: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        instance(trajectory, "trajectory", ReferenceTrajectory, "a ReferenceTrajectory")
        instance(model, "model", pinocchio.Model, "a pinocchio.Model (the believed model)")
        instance(gains, "gains", SlotineLiGains, "a SlotineLiGains", optional=True)
        instance(record, "record", bool, "True or False")
        if theta0 is not None:
            theta0 = float_array(theta0, "theta0 (θ̂(0))")
        self.gains = gains or SlotineLiGains()
        law = SlotineLiLaw(model, trajectory.model, self.gains, theta0, torque_limit)
        super().__init__(trajectory, law, record)


# --- Registry entry ----------------------------------------------------------------------------


def _build(setup: registry.Setup, gains: SlotineLiGains) -> SlotineLiController:
    """θ̂(0) and Y_SL's kinematics from the believed model; τ_max for anti-windup only."""
    return SlotineLiController(setup.trajectory, setup.believed, gains, record=setup.record,
                               torque_limit=setup.torque_limit)  # fmt: skip


def counted_step(
    ctrl: SlotineLiController, inputs: registry.StepInputs, dyn: registry.CountedDynamics, theta: np.ndarray
) -> np.ndarray:
    """The counted step from θ̂ = ``theta`` (floats, Pinocchio's order), which it updates in place.

    :func:`~amfc_pin.control.kernels.sliding_reference`, the O(n) Slotine-Li pass
    (:meth:`~amfc_pin.control.registry.CountedDynamics.slotine_li_torque`: Y_SL θ̂ and the update,
    Y never formed) and :func:`~amfc_pin.control.kernels.damped`. Returns u [N·m] (counted).
    """
    w, law, n = dyn.wrap, ctrl.law, inputs.q.shape[0]
    q, qd = w(inputs.q), w(inputs.qd)
    ref = np.empty((3, n), dtype=object)
    sliding_reference.py_func(q, qd, w(inputs.x), w(inputs.r), w(law.constants), ref)
    tau = dyn.empty(n)
    tau[:] = dyn.slotine_li_torque(q, qd, ref[0], ref[1], ref[2], theta, law.gain)
    u = dyn.empty(n)
    damped.py_func(tau, ref[2], w(law.k_d), u)
    return u


def _count(ctrl: SlotineLiController, inputs: registry.StepInputs, dyn: registry.CountedDynamics) -> np.ndarray:
    """One step from θ̂(0): the sliding signals, the O(n) pass and its update, the damping."""
    return counted_step(ctrl, inputs, dyn, ctrl.law.theta0.copy())


def _timed(ctrl: SlotineLiController, inputs: registry.StepInputs, model: pinocchio.Model) -> registry.TimedStep:
    """The controller's own law on ``model``, fresh: θ̂ moves on at every call; ``reset`` restores θ̂(0)."""
    q, qd, x, r = inputs.q, inputs.qd, inputs.x, inputs.r
    law = SlotineLiLaw(model, ctrl.trajectory.model, ctrl.gains, ctrl.law.theta0, ctrl.law.torque_limit)

    def slotine_li_step() -> np.ndarray:
        return law.torque(q, qd, x, r)

    return registry.TimedStep(slotine_li_step, law.reset)


C_GAIN = C_OWN  # the compiled step's constants: Ts Γ's diagonal per link (10 columns, Pinocchio's order) …
C_TURN = C_GAIN + PARAMETERS  # … then the link's parameter turn (T_WIDTH columns)
C_LIMIT = C_TURN + T_WIDTH  # … then, with conditional integration, τ_max [N·m]


@njit
def slotine_li_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, constants: np.ndarray,
                    state: np.ndarray, chain: np.ndarray, work: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """The compiled step (:class:`~amfc_pin.control.registry.CompiledStep`'s signature): u = Y_SL θ̂ - K_D s.

    Then θ̂ ← θ̂ - Ts Γ Y_SLᵀ s (explicit Euler, the torque using the θ̂ from before), all in O(n).

    Args:
        q: Measured positions [rad], (n,).
        qd: Measured velocities [rad/s], (n,).
        x: Reference-model state [rad, rad/s], (2n,).
        r: Command [rad], (n,).
        constants: (n, C_TURN + T_WIDTH): :func:`~amfc_pin.control.sliding.step_constants`, Ts Γ, the turns.
        state: θ̂, (n, 10), row k link k's parameters in Pinocchio's order; updated in place.
        chain: The packed believed chain (its kinematics and gravity; its parameters are not read).
        work: :func:`~amfc_pin.control.sliding.step_work_size` values of scratch.
        u: Output torque [N·m], (n,).
    """
    n = q.shape[0]
    w = work[: n * A_WIDTH].reshape((n, A_WIDTH))
    v = work[n * A_WIDTH : n * (A_WIDTH + SIGNALS)].reshape((SIGNALS, n))
    step_signals(q, qd, x, r, constants, v)
    gain = constants[:, C_GAIN : C_GAIN + PARAMETERS]
    turn = constants[:, C_TURN : C_TURN + T_WIDTH]
    slotine_li_torque(chain, w, q, qd, v[0], v[1], v[2], state, gain, turn, v[3])
    for i in range(n):
        u[i] = v[3, i] - constants[i, C_K_D] * v[2, i]


@njit
def slotine_li_conditional_step(q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, constants: np.ndarray,
                                state: np.ndarray, chain: np.ndarray, work: np.ndarray,
                                u: np.ndarray) -> None:  # fmt: skip
    """:func:`slotine_li_step` with conditional integration (:attr:`SlotineLiGains.anti_windup`).

    The O(n) pass runs with s, giving u from θ̂ before the update; if a joint has |u_i| ≥ τ_max,i and
    s_i·u_i < 0, θ̂ is restored and the pass runs again with s̃ (those s_i zero): the same u, θ̂ updated by
    -Ts Γ Y_SLᵀ s̃. Otherwise the step is :func:`slotine_li_step`'s.

    Args:
        q: Measured positions [rad], (n,).
        qd: Measured velocities [rad/s], (n,).
        x: Reference-model state [rad, rad/s], (2n,).
        r: Command [rad], (n,).
        constants: (n, C_LIMIT + 1): :func:`slotine_li_step`'s, then τ_max [N·m].
        state: θ̂, (n, 10), updated in place.
        chain: The packed believed chain.
        work: :func:`conditional_work_size` values of scratch.
        u: Output torque [N·m], (n,).
    """
    n = q.shape[0]
    w = work[: n * A_WIDTH].reshape((n, A_WIDTH))
    v = work[n * A_WIDTH : n * (A_WIDTH + SIGNALS)].reshape((SIGNALS, n))
    rest = work[n * (A_WIDTH + SIGNALS) :]
    before = rest[: n * PARAMETERS].reshape((n, PARAMETERS))
    s_used = rest[n * PARAMETERS : n * (PARAMETERS + 1)]
    step_signals(q, qd, x, r, constants, v)
    gain = constants[:, C_GAIN : C_GAIN + PARAMETERS]
    turn = constants[:, C_TURN : C_TURN + T_WIDTH]
    for k in range(n):
        for j in range(PARAMETERS):
            before[k, j] = state[k, j]
    slotine_li_torque(chain, w, q, qd, v[0], v[1], v[2], state, gain, turn, v[3])
    held = False
    for i in range(n):
        u[i] = v[3, i] - constants[i, C_K_D] * v[2, i]
        s_used[i] = v[2, i]
        if abs(u[i]) >= constants[i, C_LIMIT] and v[2, i] * u[i] < 0.0:
            s_used[i] = 0.0
            held = True
    if held:
        for k in range(n):
            for j in range(PARAMETERS):
                state[k, j] = before[k, j]
        slotine_li_torque(chain, w, q, qd, v[0], v[1], s_used, state, gain, turn, v[3])


def conditional_work_size(n: int) -> int:
    """Scratch values [-] of :func:`slotine_li_conditional_step`: :func:`step_work_size`'s, θ̂ before, s̃."""
    return step_work_size(n) + n * (PARAMETERS + 1)


def compiled_step(ctrl: SlotineLiController) -> registry.CompiledStep:
    """Its :class:`~amfc_pin.control.registry.CompiledStep`: :func:`slotine_li_step` from θ̂(0).

    The state is θ̂ as (n, 10) in Pinocchio's order: ``state.ravel()`` is the ``theta`` the Pinocchio path
    logs (before a step: the estimate that step uses), with no conversion.
    """
    law = ctrl.law
    n = law.model.nv
    arrays = extract(law.model)
    constants = np.hstack([step_constants(law.constants, law.k_d), law.gain.reshape(n, PARAMETERS),
                           parameter_turns(arrays)])  # fmt: skip
    conditional = law.torque_limit is not None
    if conditional:
        constants = np.hstack([constants, law.torque_limit[:, None]])
    return registry.CompiledStep(
        kernel=slotine_li_conditional_step if conditional else slotine_li_step,
        constants=np.ascontiguousarray(constants),
        state=np.ascontiguousarray(law.theta0.reshape(n, PARAMETERS).copy()),
        chain=pack(arrays),
        work_size=conditional_work_size(n) if conditional else step_work_size(n),
        logs=theta_logs,
    )


def theta_logs(states: np.ndarray) -> dict[str, np.ndarray]:
    """``theta``, θ̂ before each sample (as the Pinocchio path logs it), from the compiled step's states (K+1, n, 10)."""
    return {"theta": states[:-1].reshape(states.shape[0] - 1, -1)}


ENTRY = registry.register(
    registry.ControllerType(
        name="slotine-li",
        summary="Slotine & Li 1987: u = Y_SL(q, q̇, q̇_r, q̈_r) θ̂ - K_D s, θ̂̇ = -Γ Y_SLᵀ s (explicit Euler at Ts)",
        knows="the model's structure (kinematics, gravity's direction) and the believed parameters as θ̂(0),"
        " which it adapts; no joint acceleration, no inverse inertia (with --anti-windup conditional, also the"
        " actuators' torque limits)",
        needs=("yes (regressor)", "all, as θ̂(0), adapted", "yes (in Y θ̂)", "reference ẍ (in q̈_r)"),
        design_type=SlotineLiGains,
        build=_build,
        count=_count,
        timed=_timed,
        compiled=compiled_step,
    )
)
