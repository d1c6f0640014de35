"""A run's compiled closed loop: its controller's compiled step (built once per process) and the loop's arrays.

:func:`compiled_problem` is None for a controller without a compiled step; such a run takes the
Pinocchio path (:func:`amfc_pin.study.result.run`). Both are the same run to rounding (docs/methods.md).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..control import registry
from ..plant.arms import is_path
from .spec import RunSpec, build_controller, told_torque_limit

if TYPE_CHECKING:
    from ..engine.loop import LoopProblem

ENGINES = ("auto", "compiled", "pinocchio")


_STEPS: dict[tuple[registry.ControllerType, str], registry.CompiledStep] = {}
_STEP_CACHE = 256


def compiled_step(spec: RunSpec) -> registry.CompiledStep | None:
    """The compiled step of ``spec``'s controller (its registry entry's ``compiled``), or None if it has none.

    Built once per process for the fields a controller depends on: the loop copies a step's state and
    never changes its constants, so runs that differ only in plant conditions (payload, drive, limit,
    noise, delay) share one. The believed model depends on the payload only with ``belief = "true"``,
    and on the seed only with a model error; the step on the torque limit only with anti-windup (it is told it).
    """
    entry = registry.get(spec.controller)
    if entry.compiled is None:
        return None
    key = entry, build_key(spec)
    if key not in _STEPS:
        if len(_STEPS) >= _STEP_CACHE:
            _STEPS.clear()
        _STEPS[key] = entry.compiled(build_controller(spec))
    return _STEPS[key]


def build_key(spec: RunSpec) -> str:
    """The fields ``spec``'s controller, its compiled step and its believed model depend on, as one string."""
    return repr((spec.controller, spec.command, spec.ts, spec.belief, spec.omega, spec.zeta, spec.design,
                 spec.urdf, spec.start, spec.goal, spec.model_error, spec.seed if spec.model_error else None,
                 spec.payload if spec.belief == "true" else None, spec.robot,
                 spec.payload_frame if spec.belief == "true" else None, repr(spec.reference),
                 told_torque_limit(spec)))  # fmt: skip


_COMMANDS: dict[str, np.ndarray] = {}


def compiled_problem(spec: RunSpec) -> LoopProblem | None:
    """The compiled loop's arrays for ``spec``, or None if its controller has no compiled step.

    The command samples are kept per process and motion (command, poses, Ts, N), as the step is, and the
    checks of the plant and the believed model per the fields each is built from (of a shipped or
    example-robot-data arm; one from a URDF file is checked by its content).
    """
    from ..engine.loop import command_samples, loop_problem  # only a compiled run loads the compiled loop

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
    # a robot from a file is checked by content at each run: the file may change while the process lives
    from_file = spec.urdf is not None or is_path(spec.robot)
    names = None if from_file else (repr(("plant", spec.robot, spec.payload, spec.payload_frame, spec.drive)),
                                    repr(("believed", spec.controller, build_key(spec))))  # fmt: skip
    return loop_problem(plant, step, trajectory, spec.duration, q0, spec.ts, spec.resolved_substeps(plant, drive),
                        limit, drive, spec.sensor(plant.nv), believed, spec.controller, _COMMANDS[key],
                        qd0, names)  # fmt: skip


__all__ = ["ENGINES", "build_key", "compiled_problem", "compiled_step"]
