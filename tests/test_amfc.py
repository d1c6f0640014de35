"""The AMFC law: Lyapunov gain, forms, linear model-following limit, a closed-loop bound."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from amfc_pin import AmfcPinError, load_puma600, simulate
from amfc_pin.control.amfc import (
    AmfcBase,
    AmfcDesign,
    amfc_controller,
    lyapunov_gain,
    model_following_gains,
    nominal_inertia,
)
from amfc_pin.control.motion import paper_command
from amfc_pin.control.reference import ReferenceModel, ReferenceTrajectory
from amfc_pin.paper import TABLE_II, TYPICAL_POSE_DEG
from amfc_pin.study.spec import RunSpec, joint_metrics, run

D_NOMINAL = nominal_inertia(load_puma600(), np.radians(TYPICAL_POSE_DEG))


def make(kind: str = "step", design: AmfcDesign | None = None, q_weight=None, **changes) -> AmfcBase:
    """An AMFC on the paper's ``kind`` command; ``changes`` (form, coupled_adaptation) go into the design."""
    omega = 3.0 if kind == "step" else 5.0
    traj = ReferenceTrajectory(ReferenceModel(1.0, omega, 1e-3, 3), paper_command(kind))
    design = design or AmfcDesign()
    if q_weight is not None:
        changes["q_matrix"] = q_weight
    return amfc_controller(traj, D_NOMINAL, dataclasses.replace(design, **changes))


def test_p_solves_lyapunov_and_h_is_bm_transpose_p() -> None:
    ref = ReferenceModel(1.0, 3.0, 1e-3, 3)
    q = AmfcDesign().q(3)
    np.testing.assert_array_equal(np.diag(q), [10, 10, 10, 1, 1, 1])  # Section III item (2)
    p, h = lyapunov_gain(ref.a_m, ref.b_m, q)
    np.testing.assert_allclose(ref.a_m.T @ p + p @ ref.a_m, -q, atol=1e-12)  # eq. (13)
    np.testing.assert_allclose(h, ref.b_m.T @ p, atol=0)  # eq. (12)
    assert np.linalg.eigvalsh(p).min() > 0
    # Closed form per joint for ζ = 1, ω = 3, Q_i = diag(10, 1): P_12 = q_p/(2ω²), P_22 = (P_12 + q_v/2)/(2ζω).
    p12 = 10 / (2 * 9)
    p22 = (p12 + 0.5) / 6
    np.testing.assert_allclose(h[0, [0, 3]], [9 * p12, 9 * p22], rtol=1e-12)


def test_fixed_gains_are_the_model_following_criterion() -> None:
    """K_y = -B_p⁺(A_m - A_p), K_r = B_p⁺ B_m with the Moore-Penrose pseudo-inverse of B_p = [0; D⁻¹]."""
    ref = ReferenceModel(1.0, 3.0, 1e-3, 3)
    bp = np.vstack([np.zeros((3, 3)), np.linalg.inv(D_NOMINAL)])
    ap = np.block([[np.zeros((3, 3)), np.eye(3)], [np.zeros((3, 3)), np.zeros((3, 3))]])
    bp_plus = scipy.linalg.pinv(bp)
    k_y, k_r = model_following_gains(D_NOMINAL, ref.zeta, ref.omega)
    np.testing.assert_allclose(k_y, -bp_plus @ (ref.a_m - ap), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(k_r, bp_plus @ ref.b_m, rtol=1e-10, atol=1e-10)


def closed_loop(controller: AmfcBase, payload: float = 5.0, duration: float = 1.0):
    return simulate(load_puma600(payload), controller, duration, paper_command("step").start)


def test_decoupled_law_equals_full_matrix_law_with_diagonal_design() -> None:
    """With diagonal design matrices and per-joint adaptation the two implementations agree."""
    design = AmfcDesign(f=(4000, 5000, 6000), f_prime=(8, 10, 12), m=(3000, 5000, 7000), m_prime=(5, 10, 15),
                        g_position=(1.0, 0.5, 2.0), g_velocity=(0.3, 1.0, 1.5), n_command=(1.0, 2.0, 0.5))  # fmt: skip
    decoupled = closed_loop(make(design=design))
    # The full form is given the diagonal of D so that both start from the same fixed gains.
    full = make(design=design, form="full", coupled_adaptation=False)
    full.k_y, full.k_r = model_following_gains(np.diag(np.diag(D_NOMINAL)), full.trajectory.model.zeta,
                                               full.trajectory.model.omega)  # fmt: skip
    full_run = closed_loop(full)
    np.testing.assert_allclose(full_run.u, decoupled.u, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(full_run.logs["delta_k_r"], decoupled.logs["delta_k_r"], rtol=1e-9, atol=1e-9)


def test_literal_coupled_adaptation_is_a_different_law() -> None:
    """Eq. (10) as written adapts cross-joint entries too: not the per-joint law at n > 1."""
    design = AmfcDesign(f_prime=1.0, m_prime=1.0)  # the coupled law needs a smaller F' at Ts = 1 ms
    a = make(form="full", coupled_adaptation=True, design=design)
    b = make(form="full", coupled_adaptation=False, design=design)
    ra, rb = closed_loop(a, duration=0.05), closed_loop(b, duration=0.05)
    assert np.max(np.abs(ra.u - rb.u)) > 1.0  # [N·m]


@pytest.mark.parametrize("form", ["decoupled", "full"])
def test_zero_adaptation_is_the_linear_model_following_law(form: str) -> None:
    ctrl = make(form=form)
    if form == "decoupled":
        ctrl.kernel_constants[2:] = 0.0  # a = Ts F G, b = F' G: all adaptation off
    else:
        ctrl._f[:], ctrl._fp[:], ctrl._m[:], ctrl._mp[:] = 0.0, 0.0, 0.0, 0.0
    result = closed_loop(ctrl, payload=0.0, duration=0.3)
    y = np.hstack([result.q, result.qd])
    linear = -y @ ctrl.k_y.T + result.logs["r"] @ ctrl.k_r.T  # u = -K_y y + K_r r
    np.testing.assert_allclose(result.u, linear, rtol=1e-12, atol=1e-9)
    assert np.all(result.logs["delta_k_r"] == 0.0)


# Measured with the shipped design (reproduce, 5 kg step): 0.098 / 0.152 / 0.112 deg. The regression bound
# is twice that; the paper's Table II (1.407 / 0.959 / 0.793) is 6-14× looser and bounds nothing.
BOUND_5KG_STEP_DEG = (0.2, 0.3, 0.22)


def test_closed_loop_error_bound_at_5kg() -> None:
    """Step at 5 kg, payload unknown: max error within 2× of what is measured, and it settles."""
    result = run(RunSpec("amfc", "step", 5.0))
    metrics = joint_metrics(result)
    for joint, m in enumerate(metrics):
        assert m.max_error_deg <= BOUND_5KG_STEP_DEG[joint]
        assert m.max_error_deg <= TABLE_II[5.0][joint]
    error = np.degrees(np.abs(result.logs["x"][:, :3] - result.q))
    late = result.t >= 3.0
    assert np.all(error[late].max(axis=0) < 0.1 * error.max(axis=0))  # the adaptation has removed the error
    dk = result.logs["delta_k_r"][:, 2]
    assert abs(dk[-1] - dk[-500]) < 0.01 * np.max(np.abs(dk))  # ΔK_r,33 has converged in the last 0.5 s


@pytest.mark.parametrize(
    ("design", "kwargs", "match"),
    [
        ({"f": 0.0}, {}, "F must be positive definite"),
        ({"m": -1.0}, {}, "M must be positive definite"),
        ({"f_prime": -1.0}, {}, "F' must be positive semidefinite"),
        ({"g_velocity": 0.0}, {}, "G"),
        ({"n_command": float("nan")}, {}, "N must be finite"),
        ({"f": "abc"}, {}, "F must be a number"),
        ({}, {"q_weight": np.diag([10, 10, 10, 1, 1, -1.0])}, "Q must be positive definite"),
        ({}, {"q_weight": np.eye(3)}, "Q must be 6×6"),
        ({"form": "other"}, {}, "unknown AMFC form"),
        ({"q_weights": (1, 2, 3)}, {}, "q_weights take two numbers"),
        ({"q_weights": (10, 0)}, {}, "Q velocity weight must be > 0"),
    ],
)
def test_bad_design_is_refused(design: dict, kwargs: dict, match: str) -> None:
    with pytest.raises(AmfcPinError, match=match):
        make(design=AmfcDesign(**design), **kwargs)


FULL_F = np.array([[5000.0, 1000.0, 0.0], [1000.0, 5000.0, 500.0], [0.0, 500.0, 5000.0]])  # SPD, coupled


def test_full_form_takes_full_design_matrices_and_runs() -> None:
    design = AmfcDesign(f=FULL_F, m=FULL_F, f_prime=1.0, m_prime=1.0, g_matrix=np.eye(6) + 0.1 * np.ones((6, 6)))
    result = closed_loop(make(design=design, form="full"), duration=1.0)
    # Measured 0.086 deg (worst joint, 1 s at 5 kg); 2× is the regression bound.
    assert max(m.max_error_deg for m in joint_metrics(result)) < 0.17


@pytest.mark.parametrize(
    ("design", "form", "match"),
    [
        (AmfcDesign(f=FULL_F), "decoupled", "per-joint F; use --form full"),
        (AmfcDesign(g_matrix=np.eye(6) + 0.1 * np.ones((6, 6))), "decoupled", "per-joint G"),
        (AmfcDesign(f=FULL_F - 6000 * np.eye(3)), "full", "F must be positive definite; its smallest eigenvalue"),
        (AmfcDesign(m_prime=np.diag([1.0, -1.0, 1.0])), "full", "M' must be positive semidefinite"),
        (AmfcDesign(f=np.triu(FULL_F)), "full", "F must be symmetric"),
        (AmfcDesign(n_command=np.ones(4)), "full", "N needs 1 value, 3 values or 3×3"),
        (AmfcDesign(g_matrix=-np.eye(6)), "full", "G must be positive definite"),
    ],
)
def test_design_matrices_are_checked(design: AmfcDesign, form: str, match: str) -> None:
    with pytest.raises(AmfcPinError, match=match.replace("(", r"\(")):
        make(design=design, form=form)
