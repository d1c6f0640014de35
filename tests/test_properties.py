"""Property tests (hypothesis) at random states of the PUMA 600 with a random payload."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from amfc_pin import load_puma600
from amfc_pin.control.amfc import AmfcBase, AmfcDesign, amfc_controller, model_following_gains, nominal_inertia
from amfc_pin.control.motion import Command
from amfc_pin.control.reference import ReferenceModel, ReferenceTrajectory
from amfc_pin.opcount.dynamics import chain_from_model, rnea
from amfc_pin.paper import TYPICAL_POSE_DEG

MODELS = {p: load_puma600(p) for p in (0.0, 2.5, 5.0)}
CHAINS = {p: chain_from_model(m) for p, m in MODELS.items()}
D_NOMINAL = nominal_inertia(MODELS[0.0], np.radians(TYPICAL_POSE_DEG))

angles = arrays(np.float64, 3, elements=st.floats(-np.pi, np.pi))
rates = arrays(np.float64, 3, elements=st.floats(-10.0, 10.0))
payloads = st.sampled_from(sorted(MODELS))
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True)  # derandomized: same cases every run


@SETTINGS
@given(payloads, angles)
def test_mass_matrix_is_symmetric_positive_definite(payload: float, q: np.ndarray) -> None:
    model = MODELS[payload]
    m = pin.crba(model, model.createData(), q)
    np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-12)
    assert np.linalg.eigvalsh(m).min() > 1e-3  # [kg·m²]; the PUMA's smallest is ~0.01


@SETTINGS
@given(payloads, angles, rates, rates)
def test_rnea_is_mass_matrix_times_acceleration_plus_bias(payload: float, q, qd, qdd) -> None:
    model = MODELS[payload]
    data = model.createData()
    tau = pin.rnea(model, data, q, qd, qdd)
    expected = pin.crba(model, data, q) @ qdd + pin.nonLinearEffects(model, data, q, qd)
    # Two algorithms, round-off apart: 1e-9 relative to the torque scale.
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-9 * max(1.0, np.abs(tau).max()))


@SETTINGS
@given(payloads, angles, rates, rates)
def test_counted_rnea_equals_pinocchio(payload: float, q, qd, qdd) -> None:
    tau = pin.rnea(MODELS[payload], MODELS[payload].createData(), q, qd, qdd)
    ours = np.array(rnea(CHAINS[payload], list(q), list(qd), list(qdd)), dtype=float)
    np.testing.assert_allclose(ours, tau, rtol=0, atol=1e-10 * max(1.0, np.abs(tau).max()))


def _controller(form: str, start: np.ndarray, goal: np.ndarray, design: AmfcDesign) -> AmfcBase:
    traj = ReferenceTrajectory(ReferenceModel(1.0, 3.0, 1e-3, 3), Command("step", start, goal))
    ctrl = amfc_controller(traj, D_NOMINAL, dataclasses.replace(design, form=form, coupled_adaptation=False))
    if form == "full":  # the same fixed gains as the decoupled form: D's diagonal
        ctrl.k_y, ctrl.k_r = model_following_gains(np.diag(np.diag(D_NOMINAL)), traj.model.zeta, traj.model.omega)
    return ctrl


designs = st.builds(
    AmfcDesign,
    f=st.floats(1.0, 1e4),
    f_prime=st.floats(0.0, 100.0),
    m=st.floats(1.0, 1e4),
    m_prime=st.floats(0.0, 100.0),
    g_position=st.floats(0.1, 10.0),
    g_velocity=st.floats(0.1, 10.0),
    n_command=st.floats(0.1, 10.0),
)


@SETTINGS
@given(angles, angles, st.lists(st.tuples(angles, rates), min_size=1, max_size=5), designs)
def test_amfc_step_is_finite_and_decoupled_equals_full(start, goal, states, design: AmfcDesign) -> None:
    decoupled = _controller("decoupled", start, goal, design)
    full = _controller("full", start, goal, design)
    for ctrl in (decoupled, full):
        ctrl.reset(start, np.zeros(3))
    for t, (q, qd) in enumerate(states):
        u_dec = decoupled.step(t * 1e-3, q, qd)
        u_full = full.step(t * 1e-3, q, qd)
        assert np.all(np.isfinite(u_dec))
        np.testing.assert_allclose(u_dec, u_full, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(u_full).max()))
