"""The reference model, eqs. (3)-(4): one critically damped second-order system per joint."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import AmfcPinError
from ..validate import finite_number, integer, short
from . import kernels, linalg
from .motion import Command

MAX_OMEGA_TS = 0.5  # [-] ω·Ts above this samples the model too coarsely to call it continuous (a choice)


class ReferenceModel:
    """ẍ_i + 2ζ_i ω_i ẋ_i + ω_i² x_i = ω_i² r_i (eq. 3), as ẋ = A_m x + B_m r (eq. 4).

    The state is ``x = [positions; velocities]`` (x_{n+i} = ẋ_i). It is discretized exactly for
    the sampling period Ts with a first-order hold on r (matrix exponential): exact for any r that
    is linear between samples, so for the step and the saturated ramp whose corner falls on a sample.

    Args:
        zeta: Damping ratios ζ_i [-], > 0; a scalar applies to every joint.
        omega: Natural frequencies ω_i [rad/s], > 0.
        ts: Sampling period Ts [s]; ω_i·Ts must be ≤ 0.5.
        n: Number of joints when ``zeta`` and ``omega`` are scalars.
    """

    def __init__(self, zeta: float | np.ndarray, omega: float | np.ndarray, ts: float, n: int) -> None:
        self.ts = finite_number(ts, "Ts [s]", minimum=0.0, strict=True)
        n = integer(n, "n (number of joints)", minimum=1)
        self.zeta = _positive_vector(zeta, n, "ζ (damping ratio)")
        self.omega = _positive_vector(omega, n, "ω (natural frequency) [rad/s]")
        worst = float(np.max(self.omega)) * self.ts
        if worst > MAX_OMEGA_TS:
            raise AmfcPinError(
                f"Ts = {self.ts:g} s is too coarse for ω = {np.max(self.omega):g} rad/s"
                f" (ω·Ts = {worst:.3g}); ω·Ts ≤ {MAX_OMEGA_TS} is accepted"
            )
        self.n = n
        w2 = np.diag(self.omega**2)
        self.a_m = np.block([[np.zeros((n, n)), np.eye(n)], [-w2, -np.diag(2 * self.zeta * self.omega)]])
        self.b_m = np.vstack([np.zeros((n, n)), w2])
        # First-order-hold discretization: exp([[A, B, 0], [0, 0, I], [0, 0, 0]]·Ts).
        aug = np.zeros((4 * n, 4 * n))
        aug[: 2 * n, : 2 * n] = self.a_m
        aug[: 2 * n, 2 * n : 3 * n] = self.b_m
        aug[2 * n : 3 * n, 3 * n :] = np.eye(n)
        phi = linalg.expm(aug * self.ts)
        gamma1 = phi[: 2 * n, 2 * n : 3 * n]
        gamma2 = phi[: 2 * n, 3 * n :] / self.ts
        self.a_d = phi[: 2 * n, : 2 * n]
        """x_{k+1} = a_d x_k + b_d0 r_k + b_d1 r_{k+1}."""
        self.b_d0 = gamma1 - gamma2
        self.b_d1 = gamma2

    def command_for(self, x: np.ndarray, xd: np.ndarray, xdd: np.ndarray) -> np.ndarray:
        """The command r [rad] under which eq. (3) holds for the motion x, ẋ, ẍ: r = x + (ẍ + 2ζω ẋ)/ω².

        Args:
            x: Positions [rad], shape (..., n).
            xd: Velocities [rad/s], the same shape.
            xdd: Accelerations [rad/s²], the same shape.

        Every controller reads the reference's acceleration as ẍ = ω²(r - x) - 2ζω ẋ (eq. 3) from the
        state (x, ẋ) and r it is given; this r gives back ẍ at every sample, to rounding.
        """
        w2 = self.omega**2
        return x + (xdd + 2.0 * self.zeta * self.omega * xd) / w2

    def per_joint_coefficients(self) -> np.ndarray:
        """Coefficients of the decoupled update, shape (8, n) — rows: a_pp, a_pv, a_vp, a_vv, b0_p, b1_p, b0_v, b1_v.

        x_p' = a_pp x_p + a_pv x_v + b0_p r_k + b1_p r_{k+1}, and likewise x_v' (the 2×2 block of joint i).
        """
        n, i = self.n, np.arange(self.n)
        return np.array(
            [
                self.a_d[i, i],
                self.a_d[i, n + i],
                self.a_d[n + i, i],
                self.a_d[n + i, n + i],
                self.b_d0[i, i],
                self.b_d1[i, i],
                self.b_d0[n + i, i],
                self.b_d1[n + i, i],
            ]
        )


def _positive_vector(value: float | np.ndarray, n: int, name: str) -> np.ndarray:
    try:
        arr = (
            np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
            if np.ndim(value) == 0
            else np.asarray(value, dtype=float)
        )
    except (TypeError, ValueError, OverflowError):
        raise AmfcPinError(f"{name} must be a number or {n} numbers, got {short(value)}") from None
    if arr.shape != (n,):
        raise AmfcPinError(f"{name} needs 1 or {n} values, got {arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise AmfcPinError(f"{name} must be finite and > 0, got {arr.tolist()}")
    return arr


LOOKAHEAD = 256  # [samples] a :class:`Command`'s reference computed at once, ahead of its use (a choice: ~0.1 ms)


class ReferenceTrajectory:
    """The reference model driven by a command: the desired motion every controller tracks.

    Holds the model state x_k at sample k and the command r_k = r(k·Ts). Each controller asks for
    (x_k, r_k) in its step, then calls :meth:`advance`. The states and commands since :meth:`reset`
    are kept (:meth:`recorded`, the controllers' logs). For a :class:`~amfc_pin.control.motion.Command`
    they are computed :data:`LOOKAHEAD` samples at a time, ahead of their use, by the same update and
    to the same bits; any other command is called at each sample as it is reached.

    Args:
        model: The discretized reference model.
        command: r(t) [rad], a callable of time [s] (e.g. :class:`amfc_pin.control.motion.Command`).
    """

    def __init__(self, model: ReferenceModel, command: Callable[[float], np.ndarray]) -> None:
        if not isinstance(model, ReferenceModel):
            raise AmfcPinError(f"model must be a ReferenceModel, got {type(model).__name__}")
        if not callable(command):
            raise AmfcPinError(f"command must be a callable r(t) [rad], got {type(command).__name__}")
        self.model = model
        self.command = command
        shape = np.shape(command(0.0))
        if shape != (model.n,):
            raise AmfcPinError(f"the command gives {shape} values; the reference model has {model.n} joints")
        self._coefficients = model.per_joint_coefficients()
        self._block = LOOKAHEAD if isinstance(command, Command) and command.samples_exact() else 1
        self._start(np.zeros(2 * model.n), np.zeros(model.n))

    def _start(self, x0: np.ndarray, r0: np.ndarray) -> None:
        """Sample 0 is (x0, r0); nothing later is computed yet."""
        n = self.model.n
        self._states = np.empty((1 + self._block, 2 * n))
        self._commands = np.empty((1 + self._block, n))
        self._states[0], self._commands[0] = x0, r0
        self._filled = 1  # samples computed
        self._k = 0
        self.x, self.r = self._states[0], self._commands[0]

    @property
    def index(self) -> int:
        """k, the sample the trajectory is at: the number of :meth:`advance` calls since :meth:`reset`."""
        return self._k

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Start the model at the plant's initial state: x_0 = [q0; q̇0]."""
        x0 = np.concatenate([np.asarray(q0, dtype=float).ravel(), np.asarray(qd0, dtype=float).ravel()])
        if x0.shape != (2 * self.model.n,):
            raise AmfcPinError(f"the initial state needs {self.model.n} positions and velocities, got {x0.size}")
        self._start(x0, np.asarray(self.command(0.0), dtype=float))

    def advance(self) -> None:
        """Move to the next sample: x_{k+1} from x_k, r_k and r_{k+1}."""
        k = self._k + 1
        if k == self._filled:
            self._extend()
        self._k = k
        self.x = self._states[k]
        self.r = self._commands[k]

    def _extend(self) -> None:
        """Compute the next samples: their commands, then each state from the one before (one kernel call)."""
        first = self._filled
        last = first + self._block
        if last > self._states.shape[0]:  # grow by doubling: the copies cost O(1) per sample
            rows = max(last, 2 * self._states.shape[0])
            self._states = np.concatenate([self._states, np.empty((rows - self._states.shape[0], 2 * self.model.n))])
            self._commands = np.concatenate([self._commands, np.empty((rows - self._commands.shape[0], self.model.n))])
        ts = self.model.ts
        if self._block > 1:
            self._commands[first:last] = self.command.samples(np.arange(first, last) * ts)
        else:
            self._commands[first] = np.asarray(self.command(first * ts), dtype=float)
        kernels.reference_run_call(self._states, self._commands, self._coefficients, first, last)
        self._filled = last

    def recorded(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Copies of x_0 … x_{count-1} [rad, rad/s] (count, 2n) and r_0 … r_{count-1} [rad] (count, n).

        ``count`` is at most :attr:`index` + 1 (the samples reached since :meth:`reset`).
        """
        return self._states[:count].copy(), self._commands[:count].copy()


class SampledReference(ReferenceTrajectory):
    """A desired motion given as samples: the state x_k is read, not integrated; r_k comes with it.

    Every controller reads (x_k, r_k) as from :class:`ReferenceTrajectory`, so each tracks the given
    samples as it tracks the reference model's output. The model stays the controllers' design model
    (the AMFC's A_m, B_m, the baselines' default gains ω², 2ζω).

    Args:
        model: The discretized reference model the controllers are designed with.
        states: x_k = [positions [rad]; velocities [rad/s]], k = 0 … N, shape (N+1, 2n).
        commands: r_k [rad], shape (N+1, n) (e.g. :meth:`ReferenceModel.command_for` of the motion).
    """

    def __init__(self, model: ReferenceModel, states: np.ndarray, commands: np.ndarray) -> None:
        if not isinstance(model, ReferenceModel):
            raise AmfcPinError(f"model must be a ReferenceModel, got {type(model).__name__}")
        states = np.ascontiguousarray(states, dtype=np.float64)
        commands = np.ascontiguousarray(commands, dtype=np.float64)
        n = model.n
        if states.ndim != 2 or states.shape[1] != 2 * n or states.shape[0] < 2:
            raise AmfcPinError(f"states must have shape (N+1, {2 * n}) with N ≥ 1 for {n} joints, got {states.shape}")
        if commands.shape != (states.shape[0], n):
            raise AmfcPinError(f"commands must have shape ({states.shape[0]}, {n}), got {commands.shape}")
        if not (np.all(np.isfinite(states)) and np.all(np.isfinite(commands))):
            raise AmfcPinError("states and commands must be finite")
        self.states = states
        """x_k [rad, rad/s], (N+1, 2n): what the controllers track."""
        self.commands = commands
        """r_k [rad], (N+1, n)."""
        super().__init__(model, self._command_at)

    def _command_at(self, t: float) -> np.ndarray:
        """The command at the sample nearest ``t`` [s], the last one past the end."""
        k = min(max(round(t / self.model.ts), 0), self.commands.shape[0] - 1)
        return self.commands[k].copy()

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Start at the first sample, x_0 (the run starts the plant there); ``q0``, ``qd0`` are only checked."""
        given = np.concatenate([np.asarray(q0, dtype=float).ravel(), np.asarray(qd0, dtype=float).ravel()])
        if given.shape != (2 * self.model.n,):
            raise AmfcPinError(f"the initial state needs {self.model.n} positions and velocities, got {given.size}")
        self._k = 0
        self.x = self.states[0].copy()
        self.r = self.commands[0].copy()

    def advance(self) -> None:
        """Move to the next sample (the last one is held past the end, where no controller reads it)."""
        self._k += 1
        k = min(self._k, self.states.shape[0] - 1)
        self.x = self.states[k].copy()
        self.r = self.commands[k].copy()

    def recorded(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Copies of x_k and r_k for k = 0 … count-1, the last sample held past the end."""
        rows = np.minimum(np.arange(count), self.states.shape[0] - 1)
        return self.states[rows], self.commands[rows]
