"""The compiled closed loop: the plant, the controllers' steps and the sensor in one numba function.

Sweeps run thousands of closed loops; Pinocchio's ABA called from Python costs most of a step there.
This module turns a Pinocchio model of a serial chain of 1-dof revolute joints into plain float64
arrays once (:func:`extract`, :func:`pack`) and runs the whole loop in compiled code:

* **Plant.** Forward dynamics q̈ = M(q)⁻¹(τ - b(q, q̇)), with b from RNEA (q̈ = 0, gravity on), M from
  CRBA (armature included) and an in-place Cholesky solve; the drive's friction and the torque limit
  enter as in :func:`amfc_pin.plant.simulator.simulate` (the same expressions). Before a chain is used
  it is checked against ``pinocchio.aba`` (:func:`check_against_pinocchio`: 1000 seeded states, 1e-10
  relative); a chain that disagrees is refused.
* **Controllers.** The decoupled AMFC (:func:`~amfc_pin.control.kernels.amfc_law`), computed torque
  and Newton-Euler: the very kernels of their controllers, the baselines' CRBA and RNEA compiled on
  the believed chain's arrays. Any other controller (the full-form AMFC, a plug-in) has no compiled
  step: :func:`loop_problem` returns None and the caller runs Pinocchio's path.
* **Loop.** Per sample k = 0 … N, as ``simulate``: record (q, q̇); measure (:mod:`amfc_pin.plant.conditions`:
  noise, quantization, delay); u = controller(measurement, x_k, r_k); stop if u is not finite;
  x_{k+1} = reference update; hold sat(u) over ``substeps`` RK4 steps with ``simulate``'s stage arithmetic.

Pinocchio stays the plant of :func:`~amfc_pin.plant.simulator.simulate` (and so of ``simulate`` and
``reproduce`` on the command line) and the reference of everything here: the tests compare whole
compiled trajectories with the Pinocchio path to 1e-9 rad.

Conventions (Pinocchio's): motion vectors are (linear; angular), each link's quantities are in its
own joint frame, joint k is placed in its parent's frame by (R_J, p_J) and turns about its unit axis
by q_k, gravity enters as the base acceleration -g. The numba functions are cached on disk
(``cache=True``, like every kernel of the package); numba's cache does not see a change in the
kernels this module imports from :mod:`amfc_pin.control.kernels`, so after editing one, clear
``__pycache__`` (a fresh install starts clean).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio

from ..control.amfc import DecoupledAmfc
from ..control.base import Controller
from ..control.computed_torque import ComputedTorqueController
from ..control.kernels import amfc_law, mass_times_plus, reference_update, tracking_acceleration
from ..control.motion import Command
from ..control.newton_euler import NewtonEulerController
from ..dynamics.chain import (  # noqa: F401  (re-exported for the loop's callers)
    P_WIDTH,
    V_BIAS,
    V_TAU,
    V_ZERO,
    W_WIDTH,
    ChainArrays,
    _cholesky_solve,
    _crba,
    _rnea,
    _rotations,
    extract,
    make_work,
    pack,
)
from ..errors import AmfcPinError
from ..jit import njit
from .conditions import Sensor, measure
from .drive import Drive

CONTROLLER_AMFC = 0  # decoupled AMFC: amfc_law + reference_update
CONTROLLER_COMPUTED_TORQUE = 1  # M_b(q)(ẍ + K_v ė + K_p e) + b_b(q, q̇) on the believed chain
CONTROLLER_NEWTON_EULER = 2  # RNEA_b(q, q̇, ẍ + K_v ė + K_p e) on the believed chain
DEFAULT_Q_BOUND = 4 * math.pi  # [rad] as the simulator's: |q| past two turns is a divergence
CHECK_STATES = 1000  # seeded states of the check against pinocchio.aba (issue 13: at least 1000)
CHECK_RTOL = 1e-10  # accepted relative error: rounding is ~cond(M)·ε ≤ 1e-12 for these arms; any real
# parameter error (1e-6 in one mass) shows at ~1e-7
CHECK_SEED = 13  # seed of the check's states
STATUS_OK, STATUS_DIVERGED, STATUS_TORQUE = 0, 1, 2


def pack_drive(drive: Drive | None, n: int, torque_limit: np.ndarray | None) -> np.ndarray:
    """The loop's (5, n) drive array: the simulator's friction rows (B·G², |G|·Tc⁺, |G|·|Tc⁻|, 1/v_s), then τ_max.

    Without a drive (or a frictionless one) the friction rows are zero, which adds exactly -0 to the
    torque; without a limit τ_max is inf.
    """
    out = np.zeros((5, n))
    out[3] = 1.0
    if drive is not None and drive.has_friction:
        out[:4] = drive.friction_parameters()
    out[4] = np.inf if torque_limit is None else np.asarray(torque_limit, dtype=float)
    return out


@njit(inline="always")
def _joint_torque(d: np.ndarray, qd: np.ndarray, u: np.ndarray, v: np.ndarray, row: int) -> None:
    """v[row] = u + τ_f(q̇) [N·m], τ_f as the simulator's ``_friction`` (the same expressions)."""
    for i in range(u.shape[0]):
        sigma = np.tanh(qd[i] * d[3, i])
        coulomb = d[1, i] * sigma if sigma > 0.0 else d[2, i] * sigma
        f = -(d[0, i] * qd[i] + coulomb)
        v[row, i] = u[i] + f


@njit(inline="always")
def _fd(p: np.ndarray, d: np.ndarray, w: np.ndarray, mm: np.ndarray, v: np.ndarray, q: np.ndarray, qd: np.ndarray,
        u: np.ndarray, qdd: np.ndarray) -> None:  # fmt: skip
    """q̈ = M(q)⁻¹ (u + τ_f(q̇) - b(q, q̇)) [rad/s²]: RNEA bias + CRBA + Cholesky, inlined where used."""
    _rotations(p, w, q)
    _rnea(p, w, q, qd, v[V_ZERO], True, v[V_BIAS])
    _crba(p, w, mm)
    _joint_torque(d, qd, u, v, V_TAU)
    for i in range(q.shape[0]):
        v[V_TAU, i] -= v[V_BIAS, i]
    _cholesky_solve(mm, v, V_TAU, qdd)


@njit
def fd_kernel(p: np.ndarray, d: np.ndarray, w: np.ndarray, mm: np.ndarray, v: np.ndarray, q: np.ndarray,
              qd: np.ndarray, u: np.ndarray, qdd: np.ndarray) -> None:  # fmt: skip
    """Forward dynamics of the chain ``p`` (:func:`pack`) with drive ``d`` (:func:`pack_drive`; u already saturated)."""
    _fd(p, d, w, mm, v, q, qd, u, qdd)


@njit
def rnea_kernel(p: np.ndarray, w: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, out: np.ndarray) -> None:
    """τ = M(q) q̈ + C(q, q̇) q̇ + g(q) [N·m] of the chain ``p`` (``pinocchio.rnea``)."""
    _rotations(p, w, q)
    _rnea(p, w, q, qd, qdd, True, out)


@njit
def crba_kernel(p: np.ndarray, w: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """M(q) [kg·m²] of the chain ``p``, both triangles, armature included (``pinocchio.crba``)."""
    _rotations(p, w, q)
    _crba(p, w, out)


@njit(inline="always")
def _rk4_step(p: np.ndarray, d: np.ndarray, w: np.ndarray, mm: np.ndarray, v: np.ndarray, q: np.ndarray,
              qd: np.ndarray, u: np.ndarray, h: float, qs: np.ndarray, vel: np.ndarray, acc: np.ndarray,
              q_bound: float) -> int:  # fmt: skip
    """One RK4 step of h [s] under the held, saturated u, in place; -1, or the first bad joint.

    The stages and their arithmetic are the simulator's (``_rk4_stage``, ``_rk4_finish``); ``vel`` and
    ``acc`` (4, n) hold the stages' velocities and accelerations, ``qs`` (n,) the stage position.
    """
    n = q.shape[0]
    for i in range(n):
        vel[0, i] = qd[i]
        qs[i] = q[i]
    for stage in range(4):
        if stage > 0:
            hs = h if stage == 3 else 0.5 * h
            for i in range(n):
                qs[i] = q[i] + hs * vel[stage - 1, i]
                vel[stage, i] = qd[i] + hs * acc[stage - 1, i]
        _fd(p, d, w, mm, v, qs, vel[stage], u, acc[stage])
    bad = -1
    w6 = h / 6.0
    for i in range(n):
        q[i] = q[i] + w6 * (vel[0, i] + 2.0 * vel[1, i] + 2.0 * vel[2, i] + vel[3, i])
        qd[i] = qd[i] + w6 * (acc[0, i] + 2.0 * acc[1, i] + 2.0 * acc[2, i] + acc[3, i])
        if bad < 0 and not (np.isfinite(q[i]) and np.isfinite(qd[i]) and abs(q[i]) <= q_bound):
            bad = i
    return bad


@njit
def _controller(kind: int, q: np.ndarray, qd: np.ndarray, x: np.ndarray, r: np.ndarray, const: np.ndarray,
                state: np.ndarray, believed: np.ndarray, bw: np.ndarray, bmm: np.ndarray, bv: np.ndarray,
                a: np.ndarray, u: np.ndarray) -> None:  # fmt: skip
    """U [N·m] of controller ``kind`` for the measured (q, q̇); a new controller is a new code and branch here."""
    if kind == CONTROLLER_AMFC:
        amfc_law(q, qd, x, r, const, state, u)
    elif kind == CONTROLLER_COMPUTED_TORQUE:
        tracking_acceleration(q, qd, x, r, const, a)
        _rotations(believed, bw, q)
        _rnea(believed, bw, q, qd, bv[V_ZERO], True, bv[V_BIAS])  # b = nonLinearEffects
        _crba(believed, bw, bmm)
        mass_times_plus(bmm, a, bv[V_BIAS], u)
    else:
        tracking_acceleration(q, qd, x, r, const, a)
        _rotations(believed, bw, q)
        _rnea(believed, bw, q, qd, a, True, u)


@njit
def _closed_loop(
    plant: np.ndarray, drive: np.ndarray, believed: np.ndarray, kind: int, const: np.ndarray, state: np.ndarray,
    ref_coef: np.ndarray, r_all: np.ndarray, q0: np.ndarray, qd0: np.ndarray, ts: float, substeps: int,
    q_bound: float, noise: np.ndarray, quantum: float, delay: int, record: bool, q_out: np.ndarray,
    qd_out: np.ndarray, u_out: np.ndarray, x_out: np.ndarray, metrics: np.ndarray,
) -> tuple:  # fmt: skip
    """The whole run; returns (status, step, joint, saturated samples), status :data:`STATUS_OK` … ``STATUS_TORQUE``.

    metrics (3, n): max |x_p - q| [rad], rms (x_p - q) [rad], max |u| [N·m] over the samples (true q).
    """
    n = q0.shape[0]
    steps = r_all.shape[0] - 1
    w = np.zeros((n, W_WIDTH))
    mm = np.zeros((n, n))
    v = np.zeros((4, n))
    nb = believed.shape[0]
    bw = np.zeros((nb, W_WIDTH))
    bmm = np.zeros((nb, nb))
    bv = np.zeros((4, nb))
    a = np.zeros(n)
    q = q0.copy()
    qd = qd0.copy()
    x = np.empty(2 * n)
    x_next = np.empty(2 * n)
    for i in range(n):
        x[i] = q0[i]
        x[n + i] = qd0[i]
    u = np.empty(n)
    applied = np.empty(n)
    ring = np.empty((delay + 1, 2, n))
    qs, vel, acc = np.empty(n), np.empty((4, n)), np.empty((4, n))
    metrics[:, :] = 0.0
    saturated = 0
    h = ts / substeps
    for k in range(steps + 1):
        r = r_all[k]
        slot = k % (delay + 1)
        measure(q, qd, noise[0, k], noise[1, k], quantum, ring[slot, 0], ring[slot, 1])
        used = (k - delay) % (delay + 1) if k >= delay else 0
        _controller(kind, ring[used, 0], ring[used, 1], x, r, const, state, believed, bw, bmm, bv, a, u)
        for i in range(n):
            e = abs(x[i] - q[i])
            if e > metrics[0, i]:
                metrics[0, i] = e
            metrics[1, i] += e * e
            if abs(u[i]) > metrics[2, i]:
                metrics[2, i] = abs(u[i])
        if record:
            for i in range(n):
                q_out[k, i] = q[i]
                qd_out[k, i] = qd[i]
                u_out[k, i] = u[i]
                x_out[k, i] = x[i]
                x_out[k, n + i] = x[n + i]
        for i in range(n):
            if not np.isfinite(u[i]):
                return STATUS_TORQUE, k, i, saturated
        over = False
        for i in range(n):
            lim = drive[4, i]
            ui = u[i]
            if ui > lim or ui < -lim:
                over = True
            applied[i] = min(max(ui, -lim), lim)
        if over:
            saturated += 1
        if k == steps:
            break
        reference_update(x, r, r_all[k + 1], ref_coef, x_next)
        x, x_next = x_next, x
        for _ in range(substeps):
            bad = _rk4_step(plant, drive, w, mm, v, q, qd, applied, h, qs, vel, acc, q_bound)
            if bad >= 0:
                return STATUS_DIVERGED, k + 1, bad, saturated
    for i in range(n):
        metrics[1, i] = math.sqrt(metrics[1, i] / (steps + 1))
    return STATUS_OK, steps, -1, saturated


# --------------------------------------------------------------------------------------------------
# The check against Pinocchio
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantCheck:
    """The compiled forward dynamics of one chain against ``pinocchio.aba``: what was checked and found.

    Attributes:
        states: Seeded states compared.
        seed: Seed of ``numpy.random.default_rng`` that drew them.
        rtol: Accepted relative error [-].
        worst_rel_error: Worst state's max_i |q̈_c,i - q̈_pin,i| / max_i |q̈_pin,i| [-].
        pinocchio_vs_exact: The same error of ``pinocchio.aba`` against the exact q̈ (for scale) [-].
    """

    states: int
    seed: int
    rtol: float
    worst_rel_error: float
    pinocchio_vs_exact: float

    def summary(self) -> str:
        """One line for a report's metadata, e.g. ``aba 1000 states seed 13 rtol 1e-10 worst 3.1e-15``."""
        return f"aba {self.states} states seed {self.seed} rtol {self.rtol:g} worst {self.worst_rel_error:.2g}"


def check_against_pinocchio(model: pinocchio.Model, packed: np.ndarray, states: int = CHECK_STATES,
                            seed: int = CHECK_SEED, rtol: float = CHECK_RTOL, speed: float = 2.0,
                            acceleration: float = 10.0) -> PlantCheck:  # fmt: skip
    """Compare the compiled forward dynamics of ``packed`` with ``pinocchio.aba`` on ``model`` (armature, no friction).

    States: q uniform in [-π, π] [rad], q̇ in ±``speed`` [rad/s], and τ = ``pinocchio.rnea``(q, q̇, a)
    for a uniform in ±``acceleration`` [rad/s²]: the exact answer is q̈ = a, never near zero, so the
    relative error of every state is meaningful.

    Raises:
        AmfcPinError: if a state's error exceeds ``rtol`` or is not finite ("the compiled plant disagrees").
    """
    n = packed.shape[0]
    if model.nv != n or states < 1:
        raise AmfcPinError(f"the model has {model.nv} joints, the compiled chain {n}; {states} states asked")
    rng = np.random.default_rng(seed)
    data = model.createData()
    d = pack_drive(None, n, None)
    w, mm, v = make_work(n)
    out = np.empty(n)
    qs = rng.uniform(-math.pi, math.pi, (states, n))
    qds = rng.uniform(-speed, speed, (states, n))
    accs = rng.uniform(-acceleration, acceleration, (states, n))
    errors = np.empty(states)
    exact = np.empty(states)
    rnea, aba = pinocchio.rnea, pinocchio.aba
    for s in range(states):
        q, qd, a = qs[s], qds[s], accs[s]
        tau = np.array(rnea(model, data, q, qd, a))
        ref = aba(model, data, q, qd, tau)
        fd_kernel(packed, d, w, mm, v, q, qd, tau, out)
        scale = np.max(np.abs(ref))
        errors[s] = np.max(np.abs(out - ref)) / scale
        exact[s] = np.max(np.abs(ref - a)) / scale
    worst = int(np.argmax(np.where(np.isfinite(errors), errors, np.inf)))
    if not errors[worst] <= rtol:
        raise AmfcPinError(
            f"the compiled plant disagrees with pinocchio.aba: relative error {errors[worst]:.3g} > {rtol:g} at"
            f" state {worst} of {states} (seed {seed}); it does not describe this model, so it is not used"
        )
    return PlantCheck(states, seed, rtol, float(errors[worst]), float(np.max(exact)))


_CHECKED: dict[str, PlantCheck] = {}


def checked_chain(model: pinocchio.Model, packed: np.ndarray | None = None) -> tuple[np.ndarray, PlantCheck]:
    """``pack(extract(model))`` (or ``packed``, for a test), checked against ``model`` once per process and chain.

    Raises:
        AmfcPinError: if the chain is not a serial revolute chain, or the check fails.
    """
    own = pack(extract(model))
    packed = own if packed is None else np.ascontiguousarray(packed, dtype=np.float64)
    key = hashlib.sha1(own.tobytes() + packed.tobytes()).hexdigest()
    if key not in _CHECKED:
        _CHECKED[key] = check_against_pinocchio(model, packed)
    return packed, _CHECKED[key]


# --------------------------------------------------------------------------------------------------
# One run
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LoopProblem:
    """Everything one compiled closed-loop run needs, as arrays.

    Attributes:
        plant: :func:`pack` of the true chain (checked).
        drive: :func:`pack_drive`: friction and the torque limit.
        believed: :func:`pack` of the controller's chain (checked; the plant's for the AMFC, unused).
        controller: :data:`CONTROLLER_AMFC`, :data:`CONTROLLER_COMPUTED_TORQUE` or :data:`CONTROLLER_NEWTON_EULER`.
        constants: The kernel's constants (AMFC (8, n); baselines (4, n): ω², 2ζω, K_p, K_v).
        initial_state: The kernel's initial state (AMFC (6, n)); copied per run.
        ref_coefficients: (8, n) of :meth:`ReferenceModel.per_joint_coefficients`.
        commands: r_k = r(k·Ts), k = 0 … N, shape (N+1, n) [rad].
        q0: Initial positions [rad]; the reference model starts at [q0; q̇0].
        qd0: Initial velocities [rad/s].
        ts: Sampling period [s].
        substeps: RK4 steps per sampling period.
        noise: (2, N+1, n): noise added to the measured q [rad] and q̇ [rad/s] at each sample.
        quantum: Encoder step [rad]; 0 for none.
        delay: Measurement delay [samples].
        checks: The checks of the plant and believed chains against ``pinocchio.aba``.
        q_bound: |q| above this [rad] is a divergence.
    """

    plant: np.ndarray
    drive: np.ndarray
    believed: np.ndarray
    controller: int
    constants: np.ndarray
    initial_state: np.ndarray
    ref_coefficients: np.ndarray
    commands: np.ndarray
    q0: np.ndarray
    qd0: np.ndarray
    ts: float
    substeps: int
    noise: np.ndarray
    quantum: float = 0.0
    delay: int = 0
    checks: tuple[PlantCheck, ...] = field(default=())
    q_bound: float = DEFAULT_Q_BOUND

    @property
    def steps(self) -> int:
        """N, the number of sampling periods."""
        return self.commands.shape[0] - 1


@dataclass(frozen=True)
class CompiledResult:
    """One compiled run.

    Attributes:
        status: :data:`STATUS_OK`, :data:`STATUS_DIVERGED` (state non-finite or past the bound) or
            :data:`STATUS_TORQUE` (the controller's torque not finite).
        step: Sample index at which it stopped (N when finished).
        joint: 0-based joint that diverged, -1 when finished.
        max_error: Per joint max_k |x_k - q_k| [rad].
        rms_error: Per joint rms of x_k - q_k [rad] (meaningful only when finished).
        max_torque: Per joint max_k |u_k| [N·m], commanded (before saturation).
        saturated_fraction: Share of the samples whose command exceeded a limit [-].
        checks: The plant checks the run relied on.
        t: Sample times (N+1,) [s] when recorded, else None.
        q: (N+1, n) [rad] when recorded (rows past a divergence are zero).
        qd: (N+1, n) [rad/s].
        u: (N+1, n) commanded torque [N·m].
        x: (N+1, 2n) reference-model state [rad, rad/s].
    """

    status: int
    step: int
    joint: int
    max_error: np.ndarray
    rms_error: np.ndarray
    max_torque: np.ndarray
    saturated_fraction: float
    checks: tuple[PlantCheck, ...] = ()
    t: np.ndarray | None = None
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    u: np.ndarray | None = None
    x: np.ndarray | None = None


def run_compiled(problem: LoopProblem, record: bool = True) -> CompiledResult:
    """Run ``problem``'s closed loop in one compiled call.

    Args:
        problem: The arrays of the run.
        record: Return the trajectories too (else only the per-joint metrics, for sweeps).
    """
    p = problem
    n = p.plant.shape[0]
    rows = p.steps + 1 if record else 1
    q_out, qd_out, u_out, x_out = np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, n)), np.zeros((rows, 2 * n))
    metrics = np.zeros((3, n))
    status, step, joint, saturated = _closed_loop(
        p.plant, p.drive, p.believed, p.controller, p.constants, p.initial_state.copy(), p.ref_coefficients,
        p.commands, p.q0, p.qd0, p.ts, p.substeps, p.q_bound, p.noise, p.quantum, p.delay, record,
        q_out, qd_out, u_out, x_out, metrics,
    )  # fmt: skip
    extra: dict[str, Any] = {}
    if record:
        extra = {"t": np.arange(rows) * p.ts, "q": q_out, "qd": qd_out, "u": u_out, "x": x_out}
    return CompiledResult(int(status), int(step), int(joint), metrics[0].copy(), metrics[1].copy(),
                          metrics[2].copy(), saturated / (p.steps + 1), p.checks, **extra)  # fmt: skip


def _commands(command: Callable[[float], np.ndarray], ts: float, steps: int) -> np.ndarray:
    """r_k = command(k·Ts), k = 0 … N [rad]: vectorized for the paper's commands (the same arithmetic)."""
    if isinstance(command, Command):
        t = np.arange(steps + 1) * ts
        if command.kind == "step":
            return np.ascontiguousarray(np.broadcast_to(command.goal, (steps + 1, command.goal.shape[0])), dtype=float)
        fraction = np.minimum(t / command.ramp_time, 1.0)[:, None]
        return np.ascontiguousarray(command.start + (command.goal - command.start) * fraction, dtype=np.float64)
    return np.ascontiguousarray([command(k * ts) for k in range(steps + 1)], dtype=np.float64)


def compiled_kind(controller: Controller) -> int | None:
    """The loop's code of ``controller``, or None if it has no compiled step."""
    if isinstance(controller, DecoupledAmfc):
        return CONTROLLER_AMFC
    if type(controller) is ComputedTorqueController:
        return CONTROLLER_COMPUTED_TORQUE
    if type(controller) is NewtonEulerController:
        return CONTROLLER_NEWTON_EULER
    return None


def loop_problem(
    model: pinocchio.Model,
    controller: Controller,
    duration: float,
    q0: np.ndarray,
    ts: float,
    substeps: int = 1,
    torque_limit: np.ndarray | None = None,
    drive: Drive | None = None,
    sensor: Sensor | None = None,
) -> LoopProblem | None:
    """The arrays of ``simulate(model, controller, duration, q0, ts=ts, ...)``, or None without a compiled step.

    The plant (and a baseline's believed model) are checked against ``pinocchio.aba`` first
    (:func:`checked_chain`). The controller is read, not run: its constants, its initial kernel state
    and its reference trajectory (command and reference model).

    Raises:
        AmfcPinError: if a chain fails its check, or for arguments ``simulate`` would refuse.
    """
    kind = compiled_kind(controller)
    if kind is None:
        return None
    n = model.nv
    q0 = np.ascontiguousarray(q0, dtype=np.float64).reshape(-1)
    if q0.shape != (n,):
        raise AmfcPinError(f"q0 must have {n} entries for this {n}-joint model")
    if drive is not None and drive.has_friction and not np.array_equal(np.asarray(model.armature), drive.armature):
        raise AmfcPinError(f"the model's armature is not drive {drive.name!r}'s; apply the drive to the model")
    plant, plant_check = checked_chain(model)
    checks = (plant_check,)
    trajectory = controller.trajectory  # type: ignore[attr-defined]
    steps = round(duration / ts)
    commands = _commands(trajectory.command, trajectory.model.ts, steps)
    if kind == CONTROLLER_AMFC:
        believed = plant
        constants = controller.kernel_constants  # type: ignore[attr-defined]
        state = controller.initial_kernel_state()  # type: ignore[attr-defined]
    else:
        believed, believed_check = checked_chain(controller.model)  # type: ignore[attr-defined]
        checks += (believed_check,)
        constants = controller.kernel_constants  # type: ignore[attr-defined]
        state = np.zeros((1, n))
    noise = np.zeros((2, steps + 1, n)) if sensor is None else sensor.noise
    if noise.shape != (2, steps + 1, n):
        raise AmfcPinError(f"the sensor's noise has shape {noise.shape}; this run needs (2, {steps + 1}, {n})")
    return LoopProblem(
        plant=plant,
        drive=pack_drive(drive, n, torque_limit),
        believed=believed,
        controller=kind,
        constants=np.ascontiguousarray(constants, dtype=np.float64),
        initial_state=np.ascontiguousarray(state, dtype=np.float64),
        ref_coefficients=np.ascontiguousarray(trajectory.model.per_joint_coefficients()),
        commands=commands,
        q0=q0,
        qd0=np.zeros(n),
        ts=float(ts),
        substeps=int(substeps),
        noise=noise,
        quantum=0.0 if sensor is None else sensor.quantum,
        delay=0 if sensor is None else sensor.delay,
        checks=checks,
    )
