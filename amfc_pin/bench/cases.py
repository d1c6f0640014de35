"""What the benchmarks time: each registered controller's per-step computation, ready to call.

Also a process pool's task, :func:`compiled_runs`: one run on the compiled loop, repeated, in each
of one or two processes at once, for what this machine gives per core when both are busy.

A step case (:func:`step_case`) is a no-argument function over preallocated arrays running exactly
the code the operation counts (:mod:`amfc_pin.opcount`) describe: the controller's registry entry
gives it (``timed``). ``benchmarks/`` times them; ``tests/test_bench.py`` checks that they compute
the same torque as the controllers' own :meth:`step`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..control import registry
from ..opcount.count import build_controllers, sample_inputs, trajectory
from ..plant.arms import Robot

if TYPE_CHECKING:  # only for the annotation: study/ is loaded by the pool's task itself
    from ..study.spec import RunSpec

BENCH_ROBOTS = ("puma600", "ur5", "xarm7")  # n = 3, 6, 7
REFERENCE_RTOL = 1e-12  # the reference is another evaluation of the same arithmetic: rounding only


@dataclass(frozen=True)
class StepCase:
    """One controller's per-step computation on one robot, ready to time.

    Attributes:
        robot: Robot name.
        n: Number of joints.
        controller: Step name (:func:`amfc_pin.control.registry.step_names`).
        step: The timed call; returns the torque [N·m] (the next reference state [rad, rad/s] for
            ``amfc-reference-model``).
        reset: Restores the state ``step`` updates in place (the AMFC's integral gains).
        reference: What the first ``step`` after ``reset`` must return: the controller's own
            :meth:`step` torque (or its reference model's next state) for the same inputs.
    """

    robot: str
    n: int
    controller: str
    step: Callable[[], np.ndarray]
    reset: Callable[[], None]
    reference: np.ndarray

    def check_first(self) -> None:
        """Raise AssertionError unless the first call after :attr:`reset` gives :attr:`reference`."""
        self.reset()
        result = np.array(self.step())
        self.reset()
        message = f"the timed {self.controller} step on {self.robot} is not the controller's"
        np.testing.assert_allclose(result, self.reference, rtol=REFERENCE_RTOL, atol=REFERENCE_RTOL, err_msg=message)

    def check(self, result: np.ndarray, calls: int) -> None:
        """Raise AssertionError unless ``result`` is finite and what ``calls`` calls after a reset return.

        The replay runs the same step ``calls`` times from :attr:`reset`: the timing loop must not
        have changed what it computes.
        """
        where = f"{self.controller} on {self.robot} after {calls} calls"
        if not np.all(np.isfinite(result)):
            raise AssertionError(f"{where}: non-finite result {result}")
        result = np.array(result)
        self.reset()
        for _ in range(calls):
            replay = self.step()
        self.reset()
        if not np.array_equal(result, replay):
            raise AssertionError(f"{where}: {result} differs from a replay, {replay}")


def step_case(robot: Robot, controller: str) -> StepCase:
    """The timed step ``controller`` on ``robot``, with the reference its result must match.

    Controllers, constants and signals are the operation counts' own
    (:func:`amfc_pin.opcount.count.build_controllers`, :func:`~amfc_pin.opcount.count.sample_inputs`):
    the controllers built through the registry, reset to the typical pose at rest, given a seeded
    measured state off the reference.

    Raises:
        AmfcPinError: for an unknown step name.
    """
    entry, extra = registry.step_owner(controller)
    ctrl = build_controllers(robot)[entry.name]
    inputs = sample_inputs(trajectory(robot))
    if extra is not None:
        timed = extra.timed(ctrl, inputs, robot.model)
        reference = np.array(extra.reference(ctrl, inputs), dtype=float)
    else:
        timed = entry.timed(ctrl, inputs, robot.model)
        reference = np.array(ctrl.step(0.0, inputs.q.copy(), inputs.qd.copy()), dtype=float)
    return StepCase(robot.name, robot.n, controller, timed.step, timed.reset, reference)


_START = None  # this pool process's barrier: its tasks start with the other process's (join_pool)
START_TIMEOUT_S = 120.0  # [s] a process that never comes to the barrier fails the task instead of hanging


def join_pool(start: Any) -> None:
    """A process pool's initializer: each later :func:`compiled_runs` waits at ``start`` (a Barrier) first."""
    global _START
    _START = start


def compiled_runs(spec: RunSpec, count: int) -> tuple[int, np.ndarray]:
    """Run ``spec`` ``count`` times on the compiled loop, in this process.

    A process pool's task: after the pool's barrier (:func:`join_pool`), if it has one, so the tasks of
    one round run at once, each in its own process. Returns this process's id and the last run's worst
    error per joint [rad].
    """
    from ..engine.loop import run_compiled
    from ..study.engine import compiled_problem

    problem = compiled_problem(spec)
    if _START is not None:
        _START.wait(START_TIMEOUT_S)
    for _ in range(count):
        result = run_compiled(problem, False)
    return os.getpid(), np.asarray(result.max_error)
