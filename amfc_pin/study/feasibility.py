"""What a run's reference motion demands of the actuators: the true model's inverse dynamics along it.

Any controller that tracked the reference exactly would apply this torque; so a motion whose need
exceeds the torque limit cannot be tracked by any controller, and tracking quality and graceful
saturation are two different questions. Computed with the *true* plant: the payload and
the drive train (rotor inertia and friction) included.
"""

from __future__ import annotations

import numpy as np
import pinocchio

from .spec import RunSpec

FEASIBLE_SHARE = 0.8  # [-] a choice: a scenario is feasible when its need is ≤ 80 % of the limit on every joint


def nominal_torque(spec: RunSpec) -> np.ndarray:
    """τ(t_k) = RNEA(x, ẋ, ẍ) - τ_f(ẋ) of the true plant along the reference, shape (N+1, n) [N·m].

    The reference (x, ẋ) is the run's reference model driven by its command from the start at
    rest, and ẍ = ω²(r - x) - 2ζω ẋ is its own acceleration (eq. 3).
    """
    plant, drive = spec.plant()
    data = plant.createData()
    trajectory = spec.reference_trajectory()
    model = trajectory.model
    n = plant.nv
    trajectory.reset(spec.motion().start, np.zeros(n))
    steps = round(spec.duration / spec.ts)
    states = np.empty((steps + 1, 2 * n))
    commands = np.empty((steps + 1, n))
    for k in range(steps + 1):
        states[k], commands[k] = trajectory.x, trajectory.r
        if k < steps:
            trajectory.advance()
    positions, velocities = states[:, :n], states[:, n:]
    accelerations = model.omega**2 * (commands - positions) - 2.0 * model.zeta * model.omega * velocities
    out = -drive.friction_torque(velocities)
    rnea = pinocchio.rnea
    for k in range(steps + 1):
        out[k] += rnea(plant, data, positions[k], velocities[k], accelerations[k])
    return out


def nominal_peak_torque(spec: RunSpec) -> np.ndarray:
    """max_k |τ_i(t_k)| of :func:`nominal_torque`, per joint [N·m]."""
    return nominal_need(spec)[0]


def nominal_saturated_fraction(spec: RunSpec) -> float:
    """Share of samples in which the nominal torque exceeds the run's limit on some joint [-] (0 without one)."""
    return nominal_need(spec)[1]


def nominal_need(spec: RunSpec) -> tuple[np.ndarray, float]:
    """:func:`nominal_peak_torque` [N·m] and :func:`nominal_saturated_fraction` [-], from one inverse-dynamics pass."""
    need = np.abs(nominal_torque(spec))
    share = 0.0 if spec.torque_limit is None else float(np.mean(np.any(need > np.asarray(spec.torque_limit), axis=1)))
    return np.max(need, axis=0), share


def feasible(peak: np.ndarray, limit: tuple[float, ...] | None) -> bool:
    """Whether a need of ``peak`` [N·m] is within :data:`FEASIBLE_SHARE` of ``limit`` on every joint."""
    return limit is None or bool(np.all(peak <= FEASIBLE_SHARE * np.asarray(limit)))


MARGINAL_SHARE = 1.0  # a need above 80 % and up to 100 % of the limit on some joint: marginal; above: infeasible
SCENARIO_CLASSES = ("feasible", "marginal", "infeasible")
FAILURE_ERROR_DEG = 90.0  # [deg] a max error past a quarter turn is no tracking at all (our choice)
FAILURE_TORQUE_FACTOR = 10.0  # [-] a commanded peak past 10× the limit is no usable command (our choice)


def scenario_class(peak: np.ndarray, limit: tuple[float, ...] | None) -> str:
    """``feasible``, ``marginal`` or ``infeasible``: the need ``peak`` [N·m] against ``limit`` [N·m].

    Feasible: ≤ :data:`FEASIBLE_SHARE` of the limit on every joint; marginal: ≤ :data:`MARGINAL_SHARE`
    on every joint but not feasible; infeasible: above the limit on some joint. Without a limit, feasible.
    """
    if limit is None:
        return "feasible"
    share = np.max(np.asarray(peak, dtype=float) / np.asarray(limit, dtype=float))
    if share <= FEASIBLE_SHARE:
        return "feasible"
    return "marginal" if share <= MARGINAL_SHARE else "infeasible"


def run_failed(
    diverged: bool, max_error_deg: float | None, peak_command_nm: np.ndarray | None, limit: tuple[float, ...] | None
) -> bool:
    """Whether a run failed: it diverged, or its max error or its commanded torque passed a bound.

    Args:
        diverged: The simulator stopped the run (state not finite, or |q| past its bound).
        max_error_deg: Max tracking error over joints and samples [deg] (None when diverged).
        peak_command_nm: Per-joint peak commanded |u| [N·m] (None when diverged).
        limit: Per-joint torque limit [N·m], or None (then only the error bound applies).

    A failed run is counted in every table and never averaged in silently.
    """
    if diverged or max_error_deg is None or not np.isfinite(max_error_deg):
        return True
    if max_error_deg > FAILURE_ERROR_DEG:
        return True
    if limit is None or peak_command_nm is None:
        return False
    return bool(np.any(np.asarray(peak_command_nm, dtype=float) > FAILURE_TORQUE_FACTOR * np.asarray(limit)))
