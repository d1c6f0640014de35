"""One run reduced to its metrics: on the compiled closed loop when its controller has a compiled step, else Pinocchio.

:func:`run_outcome` runs a :class:`~amfc_pin.study.spec.RunSpec` on :mod:`amfc_pin.engine.loop` when the
controller's registry entry gives a compiled step, and on :func:`~amfc_pin.study.spec.run` otherwise; its
``engine`` says which. Both are the same run to rounding (docs/methods.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control import registry
from ..engine.loop import STATUS_OK, CompiledResult, LoopProblem, command_samples, loop_problem, run_compiled
from ..errors import AmfcPinError, SimulationDiverged
from .spec import JointMetrics, RunSpec, build_controller, joint_metrics, run

ENGINES = ("auto", "compiled", "pinocchio")


@dataclass(frozen=True)
class Outcome:
    """What a sweep keeps of a run.

    Attributes:
        metrics: Per-joint metrics, or None if the run diverged.
        status: ``ok`` or ``diverged``.
        saturated_fraction: Share of samples with a command beyond a limit [-]; None if diverged.
        diverged_time_s: When the run diverged [s]; None if it did not.
        diverged_joint: The 1-based joint that diverged; None if none.
        engine: ``compiled`` or ``pinocchio``.
        plant_check: The compiled chains' checks against ``pinocchio.aba`` (states, seed, tolerance,
            worst error), one text; empty on Pinocchio.
    """

    metrics: list[JointMetrics] | None
    status: str
    saturated_fraction: float | None
    diverged_time_s: float | None
    diverged_joint: int | None
    engine: str
    plant_check: str = ""


_STEPS: dict[tuple[registry.ControllerType, str], registry.CompiledStep] = {}
_STEP_CACHE = 256


def compiled_step(spec: RunSpec) -> registry.CompiledStep | None:
    """The compiled step of ``spec``'s controller (its registry entry's ``compiled``), or None if it has none.

    Built once per process for the fields a controller depends on: the loop copies a step's state and
    never changes its constants, so runs that differ only in plant conditions (payload, drive, limit,
    noise, delay) share one. The believed model depends on the payload only with ``belief = "true"``,
    and on the seed only with a model error.
    """
    entry = registry.get(spec.controller)
    if entry.compiled is None:
        return None
    key = entry, repr((spec.controller, spec.command, spec.ts, spec.belief, spec.omega, spec.zeta, spec.design,
                       spec.urdf, spec.start, spec.goal, spec.model_error, spec.seed if spec.model_error else None,
                       spec.payload if spec.belief == "true" else None, spec.robot,
                       spec.payload_frame if spec.belief == "true" else None, repr(spec.reference)))  # fmt: skip
    if key not in _STEPS:
        if len(_STEPS) >= _STEP_CACHE:
            _STEPS.clear()
        _STEPS[key] = entry.compiled(build_controller(spec))
    return _STEPS[key]


_COMMANDS: dict[str, np.ndarray] = {}


def compiled_problem(spec: RunSpec) -> LoopProblem | None:
    """The compiled loop's arrays for ``spec``, or None if its controller has no compiled step.

    The command samples are kept per process and motion (command, poses, Ts, N), as the step is.
    """
    step = compiled_step(spec)
    if step is None:
        return None
    plant, drive = spec.plant()
    limit = None if spec.torque_limit is None else np.array(spec.torque_limit, dtype=float)
    believed = spec.believed() if np.shape(step.chain)[0] else None
    trajectory = spec.reference_trajectory()
    key = repr((spec.robot, spec.command, spec.start, spec.goal, spec.ts, spec.steps, spec.reference, spec.omega,
                spec.zeta))  # fmt: skip
    if key not in _COMMANDS:
        if len(_COMMANDS) >= _STEP_CACHE:
            _COMMANDS.clear()
        _COMMANDS[key] = command_samples(trajectory, spec.steps)
    q0, qd0 = spec.initial_state()
    return loop_problem(plant, step, trajectory, spec.duration, q0, spec.ts, spec.resolved_substeps(plant, drive),
                        limit, drive, spec.sensor(plant.nv), believed, spec.controller, _COMMANDS[key],
                        qd0)  # fmt: skip


def _from_compiled(result: CompiledResult, ts: float) -> Outcome:
    checks = "; ".join(check.summary() for check in result.checks)
    if result.status != STATUS_OK:
        time = result.step * ts
        joint = result.joint + 1
        return Outcome(None, "diverged", None, time, joint, "compiled", checks)
    metrics = [JointMetrics(float(np.degrees(e)), float(np.degrees(r)), float(u))
               for e, r, u in zip(result.max_error, result.rms_error, result.max_torque, strict=True)]  # fmt: skip
    return Outcome(metrics, "ok", result.saturated_fraction, None, None, "compiled", checks)


def run_outcome(spec: RunSpec, engine: str = "auto") -> Outcome:
    """Run ``spec`` and keep its metrics; a divergence is an outcome, not an exception.

    Args:
        spec: The run.
        engine: ``auto`` (compiled where the controller has a compiled step), ``compiled`` (refuse
            a controller without one) or ``pinocchio``.

    Raises:
        AmfcPinError: for an unknown engine, ``compiled`` for a controller without a compiled
            step, or a compiled plant that fails its check against ``pinocchio.aba``.
    """
    if engine not in ENGINES:
        raise AmfcPinError(f"unknown engine {engine!r}; accepted: {', '.join(ENGINES)}")
    if engine != "pinocchio":
        problem = compiled_problem(spec)
        if problem is not None:
            return _from_compiled(run_compiled(problem, record=False), spec.ts)
        if engine == "compiled":
            raise AmfcPinError(f"controller {spec.controller!r} has no compiled step; use engine auto or pinocchio")
    try:
        result = run(spec)
    except SimulationDiverged as exc:
        return Outcome(None, "diverged", None, exc.time, exc.joint, "pinocchio")
    return Outcome(joint_metrics(result), "ok", result.saturated_fraction, None, None, "pinocchio")


__all__ = ["ENGINES", "Outcome", "compiled_problem", "compiled_step", "run_outcome"]
