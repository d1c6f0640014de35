"""Per-step wall time of every controller on every robot: the code the operation counts describe.

Group ``step-<robot>``: the counted step of each controller (:func:`amfc_pin.bench.cases.step_case`),
timed with many calls per round since one call takes well under a few microseconds. Group
``controller-step-<robot>``: a whole :meth:`Controller.step` (counted step, the reference model's
update, the command and the copy of the torque), as the simulator calls it.
"""

from __future__ import annotations

import numpy as np
import pytest

from amfc_pin.bench.cases import BENCH_ROBOTS, step_case
from amfc_pin.control import registry
from amfc_pin.opcount.count import build_controllers, sample_inputs, trajectory

STEP_ROUNDS = 500
STEP_WARMUP_ROUNDS = 50
# 200 calls per round: 0.1-0.6 ms, far above the timer's resolution, short enough for the median to skip
# the rounds another process preempted.
STEP_ITERATIONS = 200
CONTROLLER_STEP_ROUNDS = 50
CONTROLLER_STEP_WARMUP_ROUNDS = 5
CONTROLLER_STEP_ITERATIONS = 300


@pytest.mark.parametrize("controller", registry.step_names())
@pytest.mark.parametrize("robot_name", BENCH_ROBOTS)
def test_step(benchmark, counted_pedantic, robot, op_counts, robot_name: str, controller: str) -> None:
    arm = robot(robot_name)
    case = step_case(arm, controller)
    case.check_first()
    benchmark.group = f"step-{robot_name}"
    benchmark.extra_info.update(
        benchmark="step", robot=robot_name, n=arm.n, controller=controller, **op_counts(robot_name)[controller]
    )
    result, calls = counted_pedantic(case.step, STEP_ROUNDS, STEP_WARMUP_ROUNDS, STEP_ITERATIONS)
    case.check(result, calls)


@pytest.mark.parametrize("controller", registry.names())
@pytest.mark.parametrize("robot_name", BENCH_ROBOTS)
def test_controller_step(benchmark, counted_pedantic, robot, robot_name: str, controller: str) -> None:
    arm = robot(robot_name)
    pose, rest = arm.typical_pose, np.zeros(arm.n)
    ctrl = build_controllers(arm)[controller]
    inputs = sample_inputs(trajectory(arm))
    q, qd = inputs.q, inputs.qd
    np.testing.assert_array_equal(ctrl.step(0.0, q, qd), step_case(arm, controller).reference)
    ctrl.reset(pose, rest)
    benchmark.group = f"controller-step-{robot_name}"
    benchmark.extra_info.update(benchmark="controller-step", robot=robot_name, n=arm.n, controller=controller)
    result, _ = counted_pedantic(
        ctrl.step,
        CONTROLLER_STEP_ROUNDS,
        CONTROLLER_STEP_WARMUP_ROUNDS,
        CONTROLLER_STEP_ITERATIONS,
        args=(0.0, q, qd),
    )
    assert result.shape == (arm.n,)
    assert np.all(np.isfinite(result))
