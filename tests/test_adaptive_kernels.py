"""The compiled O(n) passivity and Slotine-Li dynamics, and their compiled steps, against Pinocchio.

Seeded states throughout. Tolerances are relative, 1e-10 of max(1, ‖reference‖∞) for torques and of ‖Δθ̂‖∞
for θ̂'s update: a few hundred roundings of 1.1e-16 in another order than Pinocchio's leave ≤ 5e-15 (measured);
a wrong sign, frame or missing term shows at ≥ 1e-4.
"""

from __future__ import annotations

import numba
import numpy as np
import pinocchio as pin
import pytest

from amfc_pin.control import registry
from amfc_pin.control.kernels import sliding_reference_halves
from amfc_pin.control.regressor import dynamic_parameters, slotine_li_regressor, without_gravity
from amfc_pin.control.sliding import SIGNALS, step_constants, step_signals
from amfc_pin.control.slotine_li import SlotineLiGains
from amfc_pin.dynamics import adaptive
from amfc_pin.dynamics.chain import P_H, P_IO, extract, pack
from amfc_pin.opcount.count import trajectory
from amfc_pin.plant.arms import build_chain, load_robot, with_payload
from amfc_pin.plant.puma600 import load_puma600
from amfc_pin.study.spec import inertia_ratios

TOLERANCE = 1e-10
ROBOTS = ("puma600", "ur5", "panda", "chain-5")  # chain-5's 4th joint is RevoluteUnaligned: its turn is no permutation


def model_of(name: str) -> pin.Model:
    return load_puma600() if name == "puma600" else load_robot(name).model


def assert_close(ours, theirs, scale: float | None = None, tolerance: float = TOLERANCE) -> None:
    ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
    scale = max(1.0, float(np.abs(theirs).max())) if scale is None else scale
    error = float(np.abs(ours - theirs).max())
    assert error <= tolerance * scale, f"off by {error:.3g} on a scale of {scale:.3g}"


def states(n: int, seed: int, count: int):
    """Seeded (q, q̇, q̇_r, q̈_r): q in a turn [rad], velocities up to 2 rad/s, accelerations up to 5 rad/s²."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)


def pinocchio_passivity(model, data, q, qd, qd_r, qdd_r):
    m = pin.crba(model, data, q)
    c = pin.computeCoriolisMatrix(model, data, q, qd)
    return m @ qdd_r + c @ qd_r + pin.computeGeneralizedGravity(model, data, q)


# --- M q̈_r + C q̇_r + g in one pass -------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_passivity_torque_is_crba_coriolis_and_gravity(name):
    model = model_of(name)
    n, data = model.nv, model.createData()
    p, work, tau = pack(extract(model)), np.zeros((model.nv, adaptive.A_WIDTH)), np.zeros(model.nv)
    for q, qd, qd_r, qdd_r in states(n, seed=100 + n, count=1000):
        adaptive.passivity_torque(p, work, q, qd, qd_r, qdd_r, tau)
        assert_close(tau, pinocchio_passivity(model, data, q, qd, qd_r, qdd_r))


def test_passivity_torque_with_armature():
    model = build_chain(5)
    model.armature[:] = np.linspace(0.1, 0.5, 5)  # [kg·m²]
    p, work, tau, data = pack(extract(model)), np.zeros((5, adaptive.A_WIDTH)), np.zeros(5), model.createData()
    for q, qd, qd_r, qdd_r in states(5, seed=11, count=100):
        adaptive.passivity_torque(p, work, q, qd, qd_r, qdd_r, tau)
        assert_close(tau, pinocchio_passivity(model, data, q, qd, qd_r, qdd_r))


def test_passivity_torque_on_q_dot_is_rnea():
    """With q̇_r = q̇ the pass is RNEA itself (the polarization of a quadratic form on its diagonal)."""
    model = model_of("panda")
    p, work, tau = pack(extract(model)), np.zeros((7, adaptive.A_WIDTH)), np.zeros(7)
    for q, qd, _, qdd in states(7, seed=3, count=20):
        adaptive.passivity_torque(p, work, q, qd, qd, qdd, tau)
        assert_close(tau, pin.rnea(model, model.createData(), q, qd, qdd))


# --- Slotine-Li: Y_SL θ̂ and its update without Y ------------------------------------------------------


def test_parameter_turns_give_the_packed_parameters():
    """T θ is the packed chain's (m, h, Ī about the origin): the turn the kernels apply to θ̂ is pack's."""
    for name in ROBOTS:
        model = model_of(name)
        arrays = extract(model)
        p, turn, theta = pack(arrays), adaptive.parameter_turns(arrays), dynamic_parameters(model).reshape(-1, 10)
        for k in range(model.nv):
            q_t = turn[k, adaptive.T_H : adaptive.T_H + 9].reshape(3, 3)
            t_i = turn[k, adaptive.T_I : adaptive.T_I + 36].reshape(6, 6)
            io = p[k, P_IO : P_IO + 6]  # xx yy zz xy xz yz
            assert_close(q_t @ theta[k, 1:4], p[k, P_H : P_H + 3])
            assert_close(t_i @ theta[k, 4:], io[[0, 3, 1, 4, 5, 2]])


@pytest.mark.parametrize("name", ROBOTS)
def test_slotine_li_torque_and_update_are_pinocchio_regressor(name):
    """Y_SL θ̂ and θ̂ - Ts Γ Y_SLᵀ s from ``computeJointTorqueRegressor``, for a θ̂ away from the model's
    parameters and a random positive Ts Γ (not frame-invariant: on chain-5 its turned form would be dense)."""
    model = model_of(name)
    n, data = model.nv, model.createData()
    model0 = without_gravity(model)
    data0 = model0.createData()
    arrays = extract(model)
    p, turn, work, tau = pack(arrays), adaptive.parameter_turns(arrays), np.zeros((n, adaptive.A_WIDTH)), np.zeros(n)
    rng = np.random.default_rng(200 + n)
    for q, qd, qd_r, qdd_r in states(n, seed=300 + n, count=200):
        s = qd - qd_r
        theta = dynamic_parameters(model) * rng.uniform(0.5, 1.5, 10 * n)
        gain = rng.uniform(0.01, 10.0, 10 * n)
        y = slotine_li_regressor(model, data, model0, data0, q, qd, qd_r, qdd_r)
        estimate = theta.reshape(n, 10).copy()
        adaptive.slotine_li_torque(p, work, q, qd, qd_r, qdd_r, s, estimate, gain.reshape(n, 10), turn, tau)
        assert_close(tau, y @ theta)
        step = -gain * (y.T @ s)
        assert_close(estimate.ravel() - theta, step, scale=float(np.abs(step).max()))
        assert_close(estimate.ravel(), theta + step)


def test_slotine_li_torque_at_the_model_parameters_is_passivity_without_armature():
    model = model_of("ur5")
    arrays = extract(model)
    p, turn, work = pack(arrays), adaptive.parameter_turns(arrays), np.zeros((6, adaptive.A_WIDTH))
    tau_sl, tau_p = np.zeros(6), np.zeros(6)
    for q, qd, qd_r, qdd_r in states(6, seed=5, count=50):
        theta = dynamic_parameters(model).reshape(6, 10).copy()
        adaptive.slotine_li_torque(p, work, q, qd, qd_r, qdd_r, qd - qd_r, theta, np.zeros((6, 10)), turn, tau_sl)
        adaptive.passivity_torque(p, work, q, qd, qd_r, qdd_r, tau_p)
        assert_close(tau_sl, tau_p)
        np.testing.assert_array_equal(theta.ravel(), dynamic_parameters(model))  # Γ = 0: θ̂ stays


# --- The compiled steps against the Pinocchio-path controllers, in a closed loop ---------------------------

PAYLOAD_KG = 2.0  # on the true plant only: the controllers believe the unloaded arm, so Slotine-Li adapts
STEPS = 200  # samples of Ts = 1 ms


def recorded_run(name: str, controller: str, design=None):
    """The Pinocchio-path controller in closed loop on the loaded arm (semi-implicit Euler on ``aba`` at Ts).

    Returns the controller (reset, built again: its initial state) and per sample q, q̇, x, r, u and, for
    Slotine-Li, θ̂ after the step.
    """
    robot = load_robot(name)
    entry = registry.get(controller)
    design = entry.default_design() if design is None else design
    design = registry.scaled_design(design, inertia_ratios(robot.model, robot.typical_pose))  # as the studies do

    def build():
        ctrl = entry.build(registry.Setup(trajectory(robot), robot.model, robot.typical_pose), design)
        ctrl.reset(robot.typical_pose, np.zeros(robot.n))
        return ctrl

    ctrl, plant = build(), with_payload(robot, PAYLOAD_KG)
    data, ts = plant.createData(), ctrl.trajectory.model.ts
    q, qd = robot.typical_pose.copy(), np.zeros(robot.n)
    run = {key: [] for key in ("q", "qd", "u", "theta")}
    for k in range(STEPS):
        run["q"].append(q.copy())
        run["qd"].append(qd.copy())
        run["u"].append(ctrl.step(k * ts, q, qd))
        if controller == "slotine-li":
            run["theta"].append(ctrl.law.theta.copy())
        qd = qd + ts * pin.aba(plant, data, q, qd, run["u"][-1])
        q = q + ts * qd
    logs = ctrl.logs()
    return build(), {**{key: np.array(v) for key, v in run.items()}, "x": logs["x"], "r": logs["r"]}


def compiled_run(ctrl, run) -> tuple[np.ndarray, np.ndarray]:
    """The controller's CompiledStep fed the recorded measured states: torques and the state after each step."""
    step = registry.get(ctrl.name).compiled(ctrl)
    state, work = step.state.copy(), np.zeros(step.work_size)
    u, torques, states_after = np.zeros(run["q"].shape[1]), [], []
    for k in range(STEPS):
        step.kernel(run["q"][k], run["qd"][k], run["x"][k], run["r"][k], step.constants, state, step.chain, work, u)
        torques.append(u.copy())
        states_after.append(state.ravel().copy())
    return np.array(torques), np.array(states_after)


@pytest.mark.parametrize("name", ("puma600", "ur5", "panda"))
def test_compiled_passivity_step_equals_the_pinocchio_path(name):
    ctrl, run = recorded_run(name, "passivity")
    torques, _ = compiled_run(ctrl, run)
    assert np.abs(run["u"][-1] - run["u"][0]).max() > 1.0  # the loop moved [N·m]
    for ours, theirs in zip(torques, run["u"], strict=True):
        assert_close(ours, theirs)


@pytest.mark.parametrize("name", ("puma600", "ur5", "panda"))
def test_compiled_slotine_li_step_equals_the_pinocchio_path(name):
    """Torques and θ̂ after every step; θ̂ relative to ‖θ̂ - θ̂(0)‖∞, which the adaptation moved."""
    ctrl, run = recorded_run(name, "slotine-li")
    torques, thetas = compiled_run(ctrl, run)
    moved = float(np.abs(run["theta"][-1] - ctrl.law.theta0).max())
    assert moved > 1e-4 and np.abs(run["u"][-1] - run["u"][0]).max() > 1.0  # the loop moved and adapted
    np.testing.assert_array_equal(registry.get("slotine-li").compiled(ctrl).state.ravel(), ctrl.law.theta0)
    for ours, theirs in zip(torques, run["u"], strict=True):
        assert_close(ours, theirs)
    for ours, theirs in zip(thetas, run["theta"], strict=True):
        assert_close(ours - ctrl.law.theta0, theirs - ctrl.law.theta0, scale=moved)


def test_compiled_slotine_li_with_gamma_zero_is_compiled_passivity():
    """Γ = 0 switches adaptation off: Slotine-Li is then the passivity controller on θ̂(0), compiled too."""
    ctrl, run = recorded_run("ur5", "passivity")
    passive, _ = compiled_run(ctrl, run)
    frozen, _ = recorded_run("ur5", "slotine-li", SlotineLiGains(gamma_scale=0.0))
    torques, thetas = compiled_run(frozen, run)
    np.testing.assert_array_equal(thetas, np.tile(frozen.law.theta0, (STEPS, 1)))
    for ours, theirs in zip(torques, passive, strict=True):
        assert_close(ours, theirs)


def test_step_signals_are_the_pinocchio_path_signals_bit_for_bit():
    """Q̈_r and s as :func:`sliding_reference_halves` computes them, so both steps start from the same numbers."""
    rng = np.random.default_rng(7)
    ctrl, _ = recorded_run("ur5", "passivity")
    c = step_constants(ctrl.law.constants, ctrl.law.k_d)
    ours, theirs = np.zeros((SIGNALS, 6)), np.zeros((4, 6))
    for _ in range(50):
        q, qd, x, r = rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(-3, 3, 12), rng.uniform(-3, 3, 6)
        step_signals(q, qd, x, r, c, ours)
        sliding_reference_halves(q, qd, x, r, ctrl.law.constants, theirs)
        np.testing.assert_array_equal(ours[1:3], theirs[0:2])
        assert_close(ours[0], qd - theirs[1])  # q̇_r = q̇ - s, to rounding


@pytest.mark.parametrize("controller", ("passivity", "slotine-li"))
def test_compiled_steps_have_the_documented_form(controller):
    """What the loop relies on: C-contiguous 2-D float64 arrays, the packed believed chain, enough scratch."""
    for name in ("puma600", "panda"):
        ctrl, _ = recorded_run(name, controller)
        step = registry.get(controller).compiled(ctrl)
        n = ctrl.law.model.nv
        for array in (step.constants, step.state, step.chain):
            assert array.dtype == np.float64 and array.ndim == 2 and array.flags.c_contiguous
        np.testing.assert_array_equal(step.chain, pack(extract(ctrl.law.model)))
        assert step.constants.shape[0] == n and step.work_size == n * (adaptive.A_WIDTH + SIGNALS)
        assert step.state.shape == ((n, 10) if controller == "slotine-li" else (0, 0))


@numba.njit
def _blind_loop(kernel, qs, qds, xs, rs, constants, state, chain, work, us) -> None:
    """The compiled loop's view of a controller: its kernel, passed in, called once per sample."""
    for k in range(qs.shape[0]):
        kernel(qs[k], qds[k], xs[k], rs[k], constants, state, chain, work, us[k])


@pytest.mark.parametrize("controller", ("passivity", "slotine-li"))
def test_compiled_steps_run_inside_a_compiled_loop(controller):
    """Passed as an argument to a numba loop, as the engine calls it, each kernel gives the same torques and θ̂."""
    ctrl, run = recorded_run("ur5", controller)
    step = registry.get(controller).compiled(ctrl)
    state, us = step.state.copy(), np.zeros_like(run["u"])
    args = (run["q"], run["qd"], run["x"], run["r"], step.constants, state, step.chain, np.zeros(step.work_size))
    _blind_loop(step.kernel, *args, us)
    torques, thetas = compiled_run(ctrl, run)
    np.testing.assert_array_equal(us, torques)
    np.testing.assert_array_equal(state.ravel(), thetas[-1])
