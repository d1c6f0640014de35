"""The compiled closed loop (issue 13): its plant against pinocchio.aba, its runs against the Pinocchio path."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio
import pytest

from amfc_pin.control.amfc import AmfcDesign
from amfc_pin.errors import AmfcPinError, SimulationDiverged
from amfc_pin.plant import compiled
from amfc_pin.plant.arms import load_robot
from amfc_pin.plant.drive import puma560
from amfc_pin.plant.puma600 import load_puma600
from amfc_pin.study.engine import compiled_problem, run_outcome
from amfc_pin.study.spec import RunSpec, joint_metrics, run

# Whole-trajectory agreement with the Pinocchio path (issue 13): the two plants differ only in rounding
# (RNEA + CRBA + Cholesky against ABA, ~1e-15 relative per step), which 4000 steps grow to ~1e-15 rad.
TRAJECTORY_ATOL = 1e-9  # [rad]
# "all": every condition at once, with limits below the rated torques so that every controller saturates.
ALL = dict(noise_q=2e-4, noise_qd=2e-3, encoder_counts=4096, delay=2, model_error=0.2, seed=7, drive="puma560")
CONDITIONS = {"ideal": {}, "all": {**ALL, "torque_limit": (60.0, 120.0, 40.0)}}


def test_check_covers_1000_seeded_states_to_1e_10() -> None:
    model = puma560().apply(load_puma600(5.0))  # with the drive's armature
    _, check = compiled.checked_chain(model)
    assert (check.states, check.rtol) == (1000, 1e-10)
    assert check.worst_rel_error < 1e-12  # rounding, of the order of pinocchio's own distance from the exact q̈
    assert "1000 states" in check.summary() and "rtol 1e-10" in check.summary()


def test_check_holds_on_a_chain_with_unaligned_axes() -> None:
    model = load_robot("chain-7").model  # RZ, RY, RX and RevoluteUnaligned joints
    model.armature = np.linspace(0.1, 0.7, model.nv)
    assert compiled.check_against_pinocchio(model, compiled.pack(compiled.extract(model))).worst_rel_error < 1e-12


def test_a_perturbed_model_is_refused() -> None:
    model = load_puma600(5.0)
    arrays = compiled.extract(model)
    mass = arrays.mass.copy()
    mass[1] *= 1.0 + 1e-6  # link 2 one part per million heavier: ~1e-7 relative in q̈, far above 1e-10
    wrong = compiled.pack(dataclasses.replace(arrays, mass=mass))
    with pytest.raises(AmfcPinError, match=r"compiled plant disagrees with pinocchio\.aba"):
        compiled.checked_chain(model, wrong)
    other = load_puma600(5.001)  # the arrays of 5 kg against a model of 5.001 kg
    with pytest.raises(AmfcPinError, match="disagrees"):
        compiled.checked_chain(other, compiled.pack(arrays))


def test_extract_refuses_a_tree_and_a_continuous_joint() -> None:
    tree = pinocchio.Model()
    a = tree.addJoint(0, pinocchio.JointModelRZ(), pinocchio.SE3.Identity(), "a")
    tree.addJoint(0, pinocchio.JointModelRZ(), pinocchio.SE3.Identity(), "b")
    tree.appendBodyToJoint(a, pinocchio.Inertia.Random(), pinocchio.SE3.Identity())
    with pytest.raises(AmfcPinError, match="'b' hangs from joint 0"):
        compiled.extract(tree)
    wheel = pinocchio.Model()
    wheel.addJoint(0, pinocchio.JointModelRUBZ(), pinocchio.SE3.Identity(), "wheel")
    with pytest.raises(AmfcPinError, match="'wheel'"):
        compiled.extract(wheel)


@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("controller", ["amfc", "computed-torque", "newton-euler"])
def test_whole_trajectories_match_the_pinocchio_path(controller: str, condition: str) -> None:
    spec = RunSpec(controller, "step", 5.0, **CONDITIONS[condition])
    problem = compiled_problem(spec)
    assert problem is not None
    fast = compiled.run_compiled(problem)
    ref = run(spec)
    assert fast.status == compiled.STATUS_OK
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=TRAJECTORY_ATOL)
    np.testing.assert_allclose(fast.qd, ref.qd, rtol=0, atol=1e3 * TRAJECTORY_ATOL)
    np.testing.assert_allclose(fast.x, ref.logs["x"], rtol=0, atol=TRAJECTORY_ATOL)
    assert fast.saturated_fraction == ref.saturated_fraction
    if condition == "all":
        assert ref.saturated_fraction > 0  # the limit was reached: the saturation path was compared too
    outcome = run_outcome(spec)
    assert outcome.engine == "compiled" and "1000 states" in outcome.plant_check
    for ours, theirs in zip(outcome.metrics, joint_metrics(ref), strict=True):
        assert ours.max_error_deg == pytest.approx(theirs.max_error_deg, rel=1e-6)
        assert ours.max_abs_torque_nm == pytest.approx(theirs.max_abs_torque_nm, rel=1e-9)


def test_divergence_is_an_outcome_at_the_pinocchio_paths_time_and_joint() -> None:
    spec = RunSpec("amfc", "step", 5.0, design=AmfcDesign(f_prime=200.0, m_prime=200.0))
    with pytest.raises(SimulationDiverged) as caught:
        run(spec)
    fast = run_outcome(spec, "compiled")
    slow = run_outcome(spec, "pinocchio")
    assert fast.status == slow.status == "diverged" and fast.metrics is None
    assert (fast.diverged_time_s, fast.diverged_joint) == pytest.approx((caught.value.time, caught.value.joint))
    assert (slow.diverged_time_s, slow.diverged_joint) == (caught.value.time, caught.value.joint)


def test_a_controller_without_a_compiled_step_runs_on_pinocchio() -> None:
    spec = RunSpec("amfc", "step", 0.0, duration=0.2, design=AmfcDesign(form="full"))
    assert compiled_problem(spec) is None
    assert run_outcome(spec).engine == "pinocchio"
    with pytest.raises(AmfcPinError, match="no compiled step"):
        run_outcome(spec, "compiled")
