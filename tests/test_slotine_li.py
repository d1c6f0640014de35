"""Slotine-Li, passivity and PD + gravity: the maths, the counted forms, the laws, the closed loop.

Seeded states throughout. Tolerances: the dynamics comparisons are relative to max(1, ‖·‖∞) at 1e-10
(a few thousand roundings of 1.1e-16 in another order than Pinocchio's leave ~1e-14, seen ≤ 3e-14;
a wrong sign or a missing term shows at ≥ 1e-4). Closed-loop bounds sit within 2× of what is measured
(values in the comments), not at loose published values.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from amfc_pin.control import registry
from amfc_pin.control.base import Controller
from amfc_pin.control.kernels import (
    damped,
    damped_call,
    damped_difference,
    damped_difference_call,
    pd_gravity,
    pd_gravity_call,
    sliding_reference,
    sliding_reference_call,
    sliding_reference_halves,
    sliding_reference_halves_call,
    slotine_li_law,
    slotine_li_law_call,
)
from amfc_pin.control.motion import paper_command
from amfc_pin.control.passivity import PassivityController, PassivityGains, PassivityLaw
from amfc_pin.control.pd_gravity import PdGravityController, PdGravityGains, PdGravityLaw
from amfc_pin.control.reference import ReferenceModel, ReferenceTrajectory
from amfc_pin.control.regressor import (
    dynamic_parameters,
    slotine_li_regressor,
    slotine_li_regressor_direct,
    without_gravity,
)
from amfc_pin.control.slotine_li import SlotineLiController, SlotineLiGains, SlotineLiLaw, counted_step, gamma_diagonal
from amfc_pin.errors import AmfcPinError
from amfc_pin.opcount import adaptive
from amfc_pin.opcount.count import CountedChain, build_controllers, count_step, sample_inputs, trajectory
from amfc_pin.opcount.counting import Counted, counting, unwrap, wrap
from amfc_pin.opcount.dynamics import ZERO, chain_from_model
from amfc_pin.plant.arms import build_chain, cached_robot, load_robot, with_payload
from amfc_pin.plant.puma600 import load_puma600
from amfc_pin.plant.simulator import simulate
from amfc_pin.study.payload import format_estimates, link_parameters, payload_estimate, payload_runs, wrist_centre
from amfc_pin.study.spec import RunSpec, joint_metrics, run

TOLERANCE = 1e-10
NAMED = ("puma600", "ur5", "xarm7")
ROBOTS = (*NAMED, "chain-2", "chain-5", "chain-9")  # chain-5's 4th joint is RevoluteUnaligned: T is no permutation
TS = 1e-3  # [s]
NEW = ("slotine-li", "passivity", "pd-gravity")


def assert_close(ours, theirs, tolerance: float = TOLERANCE) -> None:
    ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
    scale = max(1.0, float(np.abs(theirs).max()))
    error = float(np.abs(ours - theirs).max())
    assert error <= tolerance * scale, f"off by {error:.3g} on a scale of {scale:.3g}"


def states(n: int, seed: int, count: int = 3):
    """Seeded (q, q̇, q̇_r, q̈_r): q in a turn [rad], velocities up to 2 rad/s, accelerations up to 5 rad/s²."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)


def pinocchio_passivity(model, q, qd, qd_r, qdd_r):
    data = model.createData()
    m = pin.crba(model, data, q)
    c = pin.computeCoriolisMatrix(model, data, q, qd)
    return m @ qdd_r + c @ qd_r + pin.computeGeneralizedGravity(model, data, q)


# --- The regressor (acceptance: Y_SL θ = M q̈_r + C q̇_r + g to 1e-10) --------------------------------


@pytest.mark.parametrize("name", (*NAMED, "chain-5"))
def test_regressor_times_parameters_is_m_qdd_r_plus_c_qd_r_plus_g(name):
    model = load_robot(name).model
    model0 = without_gravity(model)
    theta = dynamic_parameters(model)
    for q, qd, qd_r, qdd_r in states(model.nv, seed=model.nv):
        y = slotine_li_regressor(model, model.createData(), model0, model0.createData(), q, qd, qd_r, qdd_r)
        assert_close(y @ theta, pinocchio_passivity(model, q, qd, qd_r, qdd_r))


@pytest.mark.parametrize("name", (*NAMED, "chain-5"))
def test_two_regressor_calls_equal_the_five_call_form_as_matrices(name):
    model = load_robot(name).model
    model0 = without_gravity(model)
    for q, qd, qd_r, qdd_r in states(model.nv, seed=10 + model.nv):
        two = slotine_li_regressor(model, model.createData(), model0, model0.createData(), q, qd, qd_r, qdd_r)
        assert_close(two, slotine_li_regressor_direct(model, model.createData(), q, qd, qd_r, qdd_r))


def test_without_gravity_leaves_the_model_alone():
    model = load_puma600()
    model0 = without_gravity(model)
    assert np.allclose(model.gravity.linear, [0, 0, -9.81]) and np.all(model0.gravity.vector == 0)


# --- Frames of the parameters ------------------------------------------------------------------------


@pytest.mark.parametrize("name", (*NAMED, "chain-5"))
def test_frame_maps_give_the_chain_parameters(name):
    """T θ is the turned-frame (m, h, Ī) the Chain holds."""
    model = load_robot(name).model
    chain = chain_from_model(model)
    theta = dynamic_parameters(model)
    for k, (t, link) in enumerate(zip(adaptive.frame_maps(chain), chain.links, strict=True)):
        i = np.asarray(link.inertia_origin)
        expected = [link.mass, *link.first_moment, i[0, 0], i[0, 1], i[1, 1], i[0, 2], i[1, 2], i[2, 2]]
        assert_close(t @ theta[10 * k : 10 * k + 10], expected)


def test_default_gamma_is_the_same_in_every_link_frame():
    """T Γ Tᵀ = Γ for the 3-value Γ (Frobenius-isotropic inertia block), on an unaligned joint too;
    a Γ without the ½ on the products of inertia is not (so the check can fail)."""
    chain = chain_from_model(load_robot("chain-5").model)
    g = gamma_diagonal(SlotineLiGains(), 5)[:10]
    naive = np.repeat([20.0, 2.0, 0.2], (1, 3, 6))
    for t in adaptive.frame_maps(chain):
        np.testing.assert_allclose(t @ np.diag(g) @ t.T, np.diag(g), rtol=0, atol=1e-14)  # rounding of T
    assert (
        np.abs(adaptive.frame_maps(chain)[3] @ np.diag(naive) @ adaptive.frame_maps(chain)[3].T - np.diag(naive)).max()
        > 1e-3
    )


# --- The counted algorithms against Pinocchio ---------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_one_pass_passivity_is_m_qdd_r_plus_christoffel_c_qd_r_plus_g(name):
    model = load_robot(name).model
    chain = chain_from_model(model)
    for q, qd, qd_r, qdd_r in states(model.nv, seed=model.nv):
        assert_close(
            adaptive.passivity_torque(chain, q, qd, qd_r, qdd_r), pinocchio_passivity(model, q, qd, qd_r, qdd_r)
        )


def test_one_pass_passivity_with_armature():
    model = build_chain(5)
    model.armature[:] = np.linspace(0.1, 0.5, 5)  # [kg·m²]
    chain = chain_from_model(model)
    for q, qd, qd_r, qdd_r in states(5, seed=11):
        assert_close(
            adaptive.passivity_torque(chain, q, qd, qd_r, qdd_r), pinocchio_passivity(model, q, qd, qd_r, qdd_r)
        )


def test_one_pass_passivity_on_q_dot_is_rnea():
    """With q̇_r = q̇ the pass is RNEA itself (the polarization of a quadratic form on its diagonal)."""
    model = load_robot("ur5").model
    q, qd, _, qdd = next(states(6, seed=1))
    assert_close(
        adaptive.passivity_torque(chain_from_model(model), q, qd, qd, qdd),
        pin.rnea(model, model.createData(), q, qd, qdd),
    )


@pytest.mark.parametrize("name", ROBOTS)
def test_gravity_is_pinocchio_gravity(name):
    model = load_robot(name).model
    chain = chain_from_model(model)
    for q, *_ in states(model.nv, seed=2):
        assert_close(adaptive.gravity(chain, q), pin.computeGeneralizedGravity(model, model.createData(), q))


def _dense(y, n):
    out = np.zeros((n, 10 * n))
    for i in range(n):
        for k in range(i, n):
            out[i, 10 * k : 10 * k + 10] = [0.0 if v is ZERO else float(v) for v in y[i][k]]
        assert all(y[i][k] is None for k in range(i))  # structurally zero blocks are left out
    return out


@pytest.mark.parametrize("name", ROBOTS)
def test_recursive_regressor_equals_pinocchio_y_sl(name):
    """Y' T = Y_SL: the counted regressor has the turned-frame parameters; T maps Pinocchio's to them."""
    model = load_robot(name).model
    model0, chain = without_gravity(model), chain_from_model(model)
    t = scipy.linalg.block_diag(*adaptive.frame_maps(chain))
    for q, qd, qd_r, qdd_r in states(model.nv, seed=20 + model.nv):
        ours = _dense(adaptive.slotine_li_regressor(chain, q, qd, qd_r, qdd_r), model.nv) @ t
        assert_close(
            ours, slotine_li_regressor(model, model.createData(), model0, model0.createData(), q, qd, qd_r, qdd_r)
        )


# --- Counted and timed steps give the same torques and θ̂ update (acceptance) ------------------------


def _counted_slotine_li(robot, ctrl, inputs, explicit=False):
    """The registry's counted Slotine-Li step (or its O(n²) twin) from θ̂(0): ops, u, θ̂ after."""
    dyn = CountedChain(chain_from_model(robot.model))
    theta = ctrl.law.theta0.copy()
    if explicit:
        dyn.slotine_li_torque = dyn.slotine_li_torque_explicit
    with counting() as ops:
        u = counted_step(ctrl, inputs, dyn, theta)
    return ops, unwrap(u), theta


@pytest.mark.parametrize("gamma", [None, tuple(np.random.default_rng(4).uniform(0.1, 30.0, 10))])
@pytest.mark.parametrize("name", (*NAMED, "chain-4"))  # chain-4: an unaligned joint
def test_counted_slotine_li_equals_the_timed_step_torque_and_update(name, gamma):
    """A random 10-value Γ is not frame-invariant: on chain-4 its Γ' is dense, the other counted path."""
    robot = load_robot(name)
    ctrl = build_controllers(robot)["slotine-li"]
    if gamma is not None:
        ctrl = SlotineLiController(ctrl.trajectory, robot.model, SlotineLiGains(gamma=gamma), record=False)
    inputs = sample_inputs(trajectory(robot))
    timed = registry.get("slotine-li").timed(ctrl, inputs, robot.model)
    timed.reset()
    u_timed = timed.step().copy()
    # The timed step keeps its θ̂ inside; a law built as the timed one is gives it after the same call.
    law = SlotineLiLaw(robot.model, ctrl.trajectory.model, ctrl.gains)
    np.testing.assert_array_equal(law.torque(inputs.q, inputs.qd, inputs.x, inputs.r), u_timed)
    theta_timed = law.theta
    for explicit in (False, True):
        _, u, theta = _counted_slotine_li(robot, ctrl, inputs, explicit)
        assert_close(u, u_timed)
        assert_close(theta, theta_timed)
    assert np.max(np.abs(theta_timed - ctrl.law.theta0)) > 1e-5  # the update is not vacuous


@pytest.mark.parametrize("name", (*NAMED, "chain-4"))
@pytest.mark.parametrize("controller", NEW)
def test_counted_step_equals_the_timed_step(name, controller):
    robot = load_robot(name)
    controllers = build_controllers(robot)
    inputs = sample_inputs(trajectory(robot))
    _, counted = count_step(controller, controllers, chain_from_model(robot.model), inputs)
    timed = registry.get(controller).timed(controllers[controller], inputs, robot.model)
    timed.reset()
    assert_close(counted, timed.step())


# Counts at n = 3, 6, 7 (puma600, ur5, xarm7) and the formulas they follow, fitted exactly on chain-4 … chain-12.
FORMULAS = {
    "slotine-li": ((326, -364), (254, -309)),
    "passivity": ((207, -226), (169, -206)),
    "pd-gravity": ((56, -59), (43, -51)),
}
EXPLICIT = ((85, 9, -92), (64, 7, -80))  # slotine-li with Y formed (O(n²)), for comparison only


def fit(ns, values):
    """The exact integer fit a·n + b, or a·n² + b·n + c, of the lowest degree."""
    for degree in (1, 2):
        coeffs = np.round(np.polyfit(ns, values, degree))
        if np.all(np.polyval(coeffs, ns) == values):
            return tuple(int(v) for v in coeffs)
    raise AssertionError(f"no linear or quadratic fit of {values}")


@pytest.mark.parametrize("controller", sorted(FORMULAS))
def test_counts_follow_their_formulas(controller):
    sizes = [3, 4, 5, 6, 7, 8, 11]
    counts = []
    for n in sizes:
        robot = load_robot(f"chain-{n}")
        counts.append(count_step(controller, build_controllers(robot), chain_from_model(robot.model),
                                 sample_inputs(trajectory(robot)))[0])  # fmt: skip
    assert fit(sizes, [o.multiplications for o in counts]) == FORMULAS[controller][0]
    assert fit(sizes, [o.additions for o in counts]) == FORMULAS[controller][1]
    assert all(o.divisions == 0 and o.sqrt_trig == 2 * n for o, n in zip(counts, sizes, strict=True))


def test_explicit_regressor_form_costs_more_and_is_quadratic():
    for name in NAMED:
        robot = load_robot(name)
        ctrl = build_controllers(robot)["slotine-li"]
        inputs = sample_inputs(trajectory(robot))
        fast, _, _ = _counted_slotine_li(robot, ctrl, inputs)
        slow, _, _ = _counted_slotine_li(robot, ctrl, inputs, explicit=True)
        n = robot.n
        assert (slow.multiplications, slow.additions) == (np.polyval(EXPLICIT[0], n), np.polyval(EXPLICIT[1], n))
        assert slow.multiplications > fast.multiplications


def test_counted_inputs_are_all_wrapped():
    """Every chain constant is Counted, so none of the passivity pass's work is uncounted."""
    chain = chain_from_model(load_puma600()).map(Counted)
    q, qd, qd_r, qdd_r = (wrap(v) for v in next(states(3, seed=5)))
    with counting() as ops:
        tau = adaptive.passivity_torque(chain, q, qd, qd_r, qdd_r)
    assert ops.multiplications > 0 and all(isinstance(t, Counted) for t in tau)


# --- The kernels ---------------------------------------------------------------------------------------

N = 4
# Compiled and uncompiled run the same IEEE operations in the same order; numba may fuse a*b + c,
# ≤ 1 ulp per operation: 1e-13 relative.
KERNEL_TOLERANCE = 1e-13


@pytest.fixture
def signals():
    rng = np.random.default_rng(7)
    q, qd, r = rng.normal(size=N), rng.normal(size=N), rng.normal(size=N)
    x = rng.normal(size=2 * N)
    c = np.ascontiguousarray(np.vstack([np.full(N, 9.0), np.full(N, 6.0), rng.uniform(5, 20, N)]))
    return q, qd, x, r, c


def test_sliding_kernels(signals):
    q, qd, x, r, c = signals
    out, out_py = np.zeros((3, N)), np.zeros((3, N))
    sliding_reference_call(q, qd, x, r, c, out)
    sliding_reference.py_func(q, qd, x, r, c, out_py)
    np.testing.assert_allclose(out, out_py, rtol=KERNEL_TOLERANCE, atol=KERNEL_TOLERANCE)
    xp, xv, lam = x[:N], x[N:], c[2]
    np.testing.assert_allclose(out[0], xv + lam * (xp - q), rtol=1e-14)
    np.testing.assert_allclose(out[1], c[0] * (r - xp) - c[1] * xv + lam * (xv - qd), rtol=1e-14)
    np.testing.assert_allclose(out[2], qd - out[0], rtol=1e-14)
    halves = np.zeros((4, N))
    sliding_reference_halves_call(q, qd, x, r, c, halves)
    np.testing.assert_allclose(halves[:2], out[1:], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(halves[2], 0.5 * (qd + out[0]), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(halves[3], 0.5 * (qd - out[0]), rtol=1e-14, atol=1e-14)


def test_damping_pd_and_slotine_li_kernels(signals):
    q, qd, x, r, _ = signals
    k_d, g, u, u_py = np.full(N, 3.0), np.arange(N, dtype=float), np.zeros(N), np.zeros(N)
    damped_call(r, qd, k_d, u)
    np.testing.assert_allclose(u, r - k_d * qd, rtol=1e-15)
    damped_difference_call(r, q, qd, k_d, u)
    damped_difference.py_func(r, q, qd, k_d, u_py)
    np.testing.assert_allclose(u, u_py, rtol=1e-15)
    c = np.ascontiguousarray(np.vstack([np.full(N, 100.0), np.full(N, 20.0)]))
    pd_gravity_call(q, qd, x, c, g, u)
    np.testing.assert_allclose(u, 100 * (x[:N] - q) + 20 * (x[N:] - qd) + g, rtol=1e-14)
    rng = np.random.default_rng(3)
    blocks = [np.triu(rng.normal(size=(N, N))).repeat(10, axis=1) * rng.normal(size=(N, 10 * N)) for _ in range(2)]
    s, gain, theta = rng.normal(size=N), rng.uniform(0, 0.1, 10 * N), rng.normal(size=10 * N)
    y = blocks[0] - blocks[1]
    expected_u, expected_theta = y @ theta - k_d * s, theta - gain * (y.T @ s)
    slotine_li_law_call(blocks[0], blocks[1], s, k_d, gain, theta, u)
    np.testing.assert_allclose(u, expected_u, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(theta, expected_theta, rtol=1e-12, atol=1e-12)


def test_per_joint_kernel_counts(signals):
    q, qd, x, r, c = (wrap(v) for v in signals)
    with counting() as ops:
        sliding_reference.py_func(q, qd, x, r, c, np.empty((3, N), dtype=object))
    assert (ops.multiplications, ops.additions) == (4 * N, 7 * N)
    with counting() as ops:
        sliding_reference_halves.py_func(q, qd, x, r, c, np.empty((4, N), dtype=object))
    assert (ops.multiplications, ops.additions) == (5 * N, 8 * N)
    with counting() as ops:
        damped.py_func(q, qd, r, np.empty(N, dtype=object))
    assert (ops.multiplications, ops.additions) == (N, N)
    with counting() as ops:
        pd_gravity.py_func(q, qd, x, wrap(np.ones((2, N))), r, np.empty(N, dtype=object))
    assert (ops.multiplications, ops.additions) == (2 * N, 4 * N)
    y = wrap(np.ones((N, 10 * N)))
    with counting() as ops:
        slotine_li_law.py_func(y, y, qd, r, wrap(np.ones(10 * N)), wrap(np.ones(10 * N)), np.empty(N, dtype=object))
    pairs = 10 * N * (N + 1) // 2  # (joint, parameter) pairs a serial chain fills
    assert (ops.multiplications, ops.additions) == (N + 2 * pairs + 10 * N, 3 * pairs)


# --- The laws against their defining formulas ---------------------------------------------------------


def _random_signals(rng, n):
    return rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, 2 * n), rng.uniform(-2, 2, n)


def _sliding(ref, lam, q, qd, x, r):
    n = q.size
    xp, xv = x[:n], x[n:]
    xdd = ref.omega**2 * (r - xp) - 2 * ref.zeta * ref.omega * xv
    qd_r, qdd_r = xv + lam * (xp - q), xdd + lam * (xv - qd)
    return qd_r, qdd_r, qd - qd_r


@pytest.mark.parametrize("name", ["puma600", "xarm7"])
def test_passivity_and_pd_gravity_laws(name):
    model = load_robot(name).model
    n, data = model.nv, model.createData()
    ref = ReferenceModel(1.0, 3.0, TS, n)
    passivity = PassivityLaw(model, ref, PassivityGains(lambda_=15.0, k_d=80.0))
    pd = PdGravityLaw(model, ref, PdGravityGains(k_p=500.0, k_d=40.0))
    rng = np.random.default_rng(n)
    for _ in range(3):
        q, qd, x, r = _random_signals(rng, n)
        qd_r, qdd_r, s = _sliding(ref, 15.0, q, qd, x, r)
        g = pin.computeGeneralizedGravity(model, data, q)
        assert_close(passivity.torque(q, qd, x, r), pinocchio_passivity(model, q, qd, qd_r, qdd_r) - 80.0 * s)
        assert_close(pd.torque(q, qd, x, r), 500.0 * (x[:n] - q) + 40.0 * (x[n:] - qd) + g)


def test_slotine_li_is_explicit_euler_with_the_current_regressor():
    """u_k = Y_k θ̂_k - K_D s_k; θ̂_{k+1} = θ̂_k - Ts Γ Y_kᵀ s_k (the torque uses the estimate before the update)."""
    model = load_robot("ur5").model
    n = model.nv
    ref = ReferenceModel(1.0, 3.0, TS, n)
    gains = SlotineLiGains(lambda_=10.0, k_d=50.0, gamma_scale=0.5, gamma=(2.0, 0.3, 0.04))
    law = SlotineLiLaw(model, ref, gains)
    model0 = without_gravity(model)
    rng = np.random.default_rng(1)
    theta = law.theta0.copy()
    gamma = 0.5 * np.concatenate([[2.0], [0.3] * 3, 0.04 * np.array([1, 0.5, 1, 0.5, 0.5, 1])])
    for _ in range(3):  # three steps in a row: the state carries over
        q, qd, x, r = _random_signals(rng, n)
        qd_r, qdd_r, s = _sliding(ref, 10.0, q, qd, x, r)
        y = slotine_li_regressor(model, model.createData(), model0, model0.createData(), q, qd, qd_r, qdd_r)
        assert_close(law.torque(q, qd, x, r), y @ theta - 50.0 * s)
        theta = theta - TS * np.tile(gamma, n) * (y.T @ s)
        assert_close(law.theta, theta)
    law.reset()
    np.testing.assert_array_equal(law.theta, dynamic_parameters(model))


def test_slotine_li_without_adaptation_from_the_truth_is_passivity_on_the_truth():
    truth = load_puma600(5.0)
    ref = ReferenceModel(1.0, 3.0, TS, 3)
    off = SlotineLiGains(gamma_scale=0.0)
    law = SlotineLiLaw(load_puma600(0.0), ref, off, theta0=dynamic_parameters(truth))
    passivity = PassivityLaw(truth, ref, PassivityGains())
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, qd, x, r = _random_signals(rng, 3)
        assert_close(law.torque(q, qd, x, r), passivity.torque(q, qd, x, r))
    np.testing.assert_array_equal(law.theta, law.theta0)  # Γ = 0: θ̂ stays


def test_gains_are_checked():
    assert gamma_diagonal(SlotineLiGains(gamma=tuple(range(10))), 2).tolist() == list(range(10)) * 2
    assert gamma_diagonal(SlotineLiGains(gamma_scale=2.0, gamma=tuple(range(20))), 2).tolist() == [
        2.0 * v for v in range(20)
    ]
    for bad in ({"gamma": (1.0, -1.0, 0.0)}, {"gamma": (1.0, 1.0)}, {"lambda_": 0.0}, {"gamma_scale": -1.0},
                {"k_d": (1.0, float("nan"))}):  # fmt: skip
        with pytest.raises(AmfcPinError):
            SlotineLiGains(**bad)
    with pytest.raises(AmfcPinError, match="30 values for 3 joints"):
        gamma_diagonal(SlotineLiGains(gamma=tuple(range(20))), 3)
    with pytest.raises(AmfcPinError):
        PdGravityGains(k_p=-1.0)
    ref = ReferenceModel(1.0, 3.0, TS, 3)
    with pytest.raises(AmfcPinError):
        PdGravityLaw(load_puma600(), ref, PdGravityGains(k_p=(1.0, 2.0)))
    with pytest.raises(AmfcPinError, match="θ̂"):
        SlotineLiLaw(load_puma600(), ref, SlotineLiGains(), theta0=np.zeros(10))


def test_tune_boxes_and_flags_of_the_new_controllers():
    assert set(registry.get("slotine-li").tunables()) == {"lambda_", "k_d", "gamma_scale"}
    assert set(registry.get("passivity").tunables()) == {"lambda_", "k_d"}
    assert set(registry.get("pd-gravity").tunables()) == {"k_p", "k_d"}
    for name in NEW:
        entry = registry.get(name)
        for field, (low, high) in entry.tunables().items():
            default = np.ravel(getattr(entry.default_design(), field))[0]
            assert 0 < low < default < high, (name, field)  # log-scale box around the shipped default
    assert registry.takers("--kd") == ("passivity", "slotine-li")  # same K_D, same unit
    assert registry.takers("--pd-kp") == ("pd-gravity",) and "pd-gravity" not in registry.takers("--kp")


# --- The controllers behind the interface --------------------------------------------------------------


def _trajectory(command="step", ts=TS):
    return ReferenceTrajectory(ReferenceModel(1.0, 3.0 if command == "step" else 5.0, ts, 3), paper_command(command))


@pytest.mark.parametrize("name", NEW)
def test_controllers_implement_the_interface_and_log(name):
    spec = RunSpec(name, duration=0.05)
    result = run(spec)
    logs = result.logs
    assert logs["x"].shape == (51, 6) and logs["r"].shape == (51, 3)
    np.testing.assert_array_equal(logs["x"][0], np.r_[result.q[0], result.qd[0]])  # reset to the plant's state
    if name == "slotine-li":
        assert logs["theta"].shape == (51, 30)
        np.testing.assert_array_equal(logs["theta"][0], dynamic_parameters(load_puma600()))
        assert not np.array_equal(logs["theta"][-1], logs["theta"][0])
    assert ("s" in logs) == (name != "pd-gravity")
    classes = {"slotine-li": SlotineLiController, "passivity": PassivityController, "pd-gravity": PdGravityController}
    controller = classes[name](_trajectory(), load_puma600())
    assert isinstance(controller, Controller) and controller.name == name


def test_wrong_sizes_are_refused():
    controller = PassivityController(_trajectory(), load_puma600())
    controller.reset(np.zeros(3), np.zeros(3))
    with pytest.raises(AmfcPinError):
        controller.step(0.0, np.zeros(4), np.zeros(4))
    six = ReferenceTrajectory(ReferenceModel(1.0, 3.0, TS, 6), lambda t: np.zeros(6))
    with pytest.raises(AmfcPinError, match="6"):
        PdGravityController(six, load_puma600())


# --- The closed loop on the PUMA 600 -------------------------------------------------------------------

CELLS = [(c, p) for c in ("step", "ramp") for p in (0.0, 2.5, 5.0)]
# Max |x - q| over the joints [deg] and peak |u| over the joints [N·m] with the defaults, the unloaded
# belief, Ts = 1 ms, 4 s (measured; docs/methods.md). Bounds: 1.5× the error, 1.2× the torque.
MEASURED = {
    "slotine-li": {("step", 0.0): (0.0014, 161), ("step", 2.5): (0.288, 189), ("step", 5.0): (0.580, 231),
                   ("ramp", 0.0): (0.0003, 112), ("ramp", 2.5): (0.226, 139), ("ramp", 5.0): (0.461, 169)},
    "passivity": {("step", 0.0): (0.0016, 161), ("step", 2.5): (0.428, 185), ("step", 5.0): (0.880, 221),
                  ("ramp", 0.0): (0.0005, 112), ("ramp", 2.5): (0.333, 137), ("ramp", 5.0): (0.676, 165)},
    "pd-gravity": {("step", 0.0): (0.642, 157), ("step", 2.5): (1.101, 200), ("step", 5.0): (1.666, 243),
                   ("ramp", 0.0): (0.096, 112), ("ramp", 2.5): (0.455, 141), ("ramp", 5.0): (0.865, 172)},
}  # fmt: skip


@pytest.fixture(scope="module")
def paper_cells():
    return {(name, c, p): joint_metrics(run(RunSpec(name, c, p))) for name in NEW for c, p in CELLS}


@pytest.mark.parametrize("name", NEW)
def test_defaults_are_stable_and_track_on_the_six_paper_cells(paper_cells, name):
    for cell in CELLS:
        metrics = paper_cells[(name, *cell)]
        error = max(m.max_error_deg for m in metrics)
        torque = max(m.max_abs_torque_nm for m in metrics)
        bound_error, bound_torque = MEASURED[name][cell]
        assert error <= 1.5 * bound_error, (cell, error)
        assert torque <= 1.2 * bound_torque, (cell, torque)


def test_adaptation_beats_the_fixed_unloaded_model(paper_cells):
    for cell in CELLS[1:3] + CELLS[4:]:  # the loaded cells
        sl, pa, pd = (max(m.max_error_deg for m in paper_cells[(n, *cell)]) for n in NEW)
        assert sl < pa < pd, (cell, sl, pa, pd)


@pytest.fixture(scope="module")
def loaded_slotine_li():
    return run(RunSpec("slotine-li", "step", 5.0))


def test_link3_mass_moves_toward_the_payload(loaded_slotine_li):
    est = payload_estimate(loaded_slotine_li, 5.0, load_puma600(0.0))
    fraction = est.mass_fraction()
    # Seen 0.747 at 4 s and a peak of 0.864 at 0.34 s: one step motion does not separate m₃ from link 2's
    # first moment (both enter joint 2's gravity torque), so it stops short. > 0.5 shows the learning;
    # never past the truth.
    assert 0.5 < fraction[-1] < 1.0, fraction[-1]
    assert fraction[-1] > 0.5 * fraction.max() and np.nanmax(fraction) < 1.0
    assert np.all(est.delta_mass >= -0.01)  # [kg] a 0.2 g dip at the start (seen)


def test_link3_first_moment_moves_along_the_wrist_centre_point_mass(loaded_slotine_li):
    """Δh₃ moves toward m_p p_wc = 5 kg × (0, -0.433, 0) m, and mostly along it."""
    est = payload_estimate(loaded_slotine_li, 5.0, load_puma600(0.0))
    truth = link_parameters(dynamic_parameters(load_puma600(5.0))) - link_parameters(dynamic_parameters(load_puma600()))
    np.testing.assert_allclose(truth[0], 5.0, rtol=1e-12)  # the point mass: Δm = m_p ...
    np.testing.assert_allclose(truth[1:4], 5.0 * wrist_centre(load_puma600()), atol=1e-12)  # ... Δh = m_p p_wc
    np.testing.assert_allclose(est.true_delta_first_moment, truth[1:4], atol=1e-12)
    along = est.first_moment_along()[-1]
    assert 0.5 < along < 1.0, along  # seen 0.878
    assert est.first_moment_across()[-1] < 0.1 * np.linalg.norm(truth[1:4])  # seen 0.065 of 2.17 kg·m
    assert "0.747" in format_estimates({5.0: est})


def test_unloaded_arm_estimate_stays_put():
    est = payload_estimate(run(RunSpec("slotine-li", "step", 0.0, duration=2.0)), 0.0, load_puma600())
    assert np.all(np.isnan(est.mass_fraction()))
    assert np.abs(est.delta_mass).max() < 0.02  # [kg] seen 0.003: the believed model is the truth


def test_on_another_arm_the_carrying_link_is_the_payload_frame_s_joint():
    """ur5's payload hangs at tool0, on joint 6: link 6's Δm and Δh are Pinocchio's change of its parameters."""
    arm = cached_robot("ur5")
    (est,) = payload_runs(RunSpec("slotine-li", "step", 0.0, duration=0.5, robot="ur5"), (5.0,)).values()
    assert (est.link, est.frame) == (6, "tool0")
    loaded = dynamic_parameters(with_payload(arm, 5.0))
    truth = link_parameters(loaded, 6) - link_parameters(dynamic_parameters(arm.model), 6)
    np.testing.assert_allclose(est.true_delta_mass, truth[0], rtol=1e-12)
    np.testing.assert_allclose(est.true_delta_first_moment, truth[1:4], atol=1e-12)
    others = np.delete(loaded - dynamic_parameters(arm.model), np.s_[50:60])
    assert not np.any(others)  # no other link's parameters change
    assert 0.5 < est.delta_mass[-1] < 5.0  # [kg] it moves toward the payload, never past it (seen 1.47 at 0.5 s)
    assert "Δm̂₆ end" in format_estimates({5.0: est})


def test_payload_estimate_needs_a_frame_of_the_model(loaded_slotine_li):
    with pytest.raises(AmfcPinError, match="frame 'nowhere'"):
        payload_estimate(loaded_slotine_li, 5.0, load_puma600(), frame="nowhere")


def test_payload_estimate_needs_a_theta_log():
    with pytest.raises(AmfcPinError, match="θ̂ log"):
        payload_estimate(run(RunSpec("passivity", duration=0.01)), 5.0, load_puma600())


def _true_parameters_run(ts, duration=4.0):
    controller = SlotineLiController(_trajectory(ts=ts), load_puma600(0.0), SlotineLiGains(gamma_scale=0.0),
                                     theta0=dynamic_parameters(load_puma600(5.0)))  # fmt: skip
    return simulate(load_puma600(5.0), controller, duration, paper_command("step").start, ts=ts)


def test_error_with_true_parameters_and_no_adaptation_is_o_ts():
    coarse, fine = (max(m.max_error_deg for m in joint_metrics(_true_parameters_run(ts))) for ts in (1e-3, 5e-4))
    assert coarse < 0.005  # [deg] only the zero-order hold is left (seen 0.0024)
    assert 0.4 < fine / coarse < 0.6, fine / coarse  # O(Ts): halving Ts halves the error (seen 0.50)


def test_slotine_li_from_the_truth_without_adaptation_runs_as_passivity_on_the_truth():
    """Closed loop, 1 s: the same torques up to rounding (two algorithms; the loop is stable, so
    ~1e-13 differences per step stay ~1e-12 rad; 1e-9 rad is a wide margin)."""
    sl = _true_parameters_run(TS, duration=1.0)
    pa = run(RunSpec("passivity", "step", 5.0, duration=1.0, belief="true"))
    assert np.max(np.abs(sl.q - pa.q)) <= 1e-9
    np.testing.assert_allclose(sl.u, pa.u, rtol=0, atol=1e-6)  # [N·m] of ~200 N·m torques


def test_payload_figure_has_units_and_loads():
    from amfc_pin.report.figures import build_payload_figure

    results = {p: run(RunSpec("slotine-li", "step", p, duration=0.2)) for p in (0.0, 2.5, 5.0)}
    fig = build_payload_figure({p: payload_estimate(r, p, load_puma600()) for p, r in results.items()}, "payload")
    assert [ax.get_ylabel() for ax in fig.axes] == ["Δm̂₃ [kg]", "Δĥ₃ · u_wc [kg·m]", "|Δĥ₃,⊥| [kg·m]"]
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert all(any(load in t for t in texts) for load in ("0 kg", "2.5 kg", "5 kg"))
