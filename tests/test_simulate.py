"""The simulator: energy balance, agreement with solve_ivp, divergence."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from amfc_pin import SimulationDiverged, load_puma600, simulate
from amfc_pin.control.motion import paper_command


class FunctionController:
    """A controller from a function of (t, q, q̇), logging nothing."""

    name = "test"

    def __init__(self, law) -> None:
        self.law = law

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        pass

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.law(t, q, qd)

    def logs(self) -> dict[str, np.ndarray]:
        return {}


FLAT = paper_command("step").start  # (-60°, -180°, 90°)


def energy_balance(model: pin.Model, result) -> np.ndarray:
    """KE + PE - work done by the held torques: constant along the exact ZOH trajectory [J].

    The torque is constant over each period, so its work there is exactly u_k·(q_{k+1} - q_k).
    """
    data = model.createData()
    ke = np.array([pin.computeKineticEnergy(model, data, q, v) for q, v in zip(result.q, result.qd, strict=True)])
    pe = np.array([pin.computePotentialEnergy(model, data, q) for q in result.q])
    work = np.r_[0.0, np.cumsum(np.sum(result.u[:-1] * np.diff(result.q, axis=0), axis=1))]
    return ke + pe - work


@pytest.mark.parametrize("payload", [0.0, 5.0])
def test_gravity_compensation_conserves_energy(payload: float) -> None:
    model = load_puma600(payload)
    data = model.createData()
    ctrl = FunctionController(lambda t, q, qd: pin.computeGeneralizedGravity(model, data, q).copy())
    result = simulate(model, ctrl, 2.0, FLAT, qd0=np.array([1.0, -0.8, 1.5]), ts=1e-3)
    e = energy_balance(model, result)
    ke0 = pin.computeKineticEnergy(model, data, result.q[0], result.qd[0])
    # RK4 at 1 ms: local error ~ (ω h)^5 per step; 1e-6 of the kinetic energy leaves a wide margin.
    assert np.max(np.abs(e - e[0])) < 1e-6 * ke0
    # The check can fail: a wrong work term (velocity instead of displacement) breaks the balance.
    assert ke0 > 1.0


def test_free_swing_matches_solve_ivp() -> None:
    model = load_puma600(2.5)
    data = model.createData()
    zero = np.zeros(3)
    result = simulate(model, FunctionController(lambda t, q, qd: zero), 1.0, FLAT, ts=1e-3)

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        return np.r_[s[3:], pin.aba(model, data, s[:3], s[3:], zero)]

    ref = solve_ivp(rhs, (0.0, 1.0), np.r_[FLAT, zero], method="DOP853", rtol=1e-10, atol=1e-12, t_eval=result.t)
    assert ref.success
    assert np.max(np.abs(ref.y[:3].T - result.q)) < 1e-6  # [rad], the bound asked of the simulator
    assert np.max(np.abs(result.q[-1] - FLAT)) > 0.5  # it really swung


def test_substeps_converge() -> None:
    model = load_puma600()
    zero = np.zeros(3)
    ctrl = FunctionController(lambda t, q, qd: zero)
    coarse = simulate(model, ctrl, 0.5, FLAT, ts=5e-3, substeps=1)
    fine = simulate(model, ctrl, 0.5, FLAT, ts=5e-3, substeps=4)
    finer = simulate(model, ctrl, 0.5, FLAT, ts=5e-3, substeps=16)
    # RK4 is fourth order: four times smaller steps cut the error by about 4⁴ = 256.
    assert np.max(np.abs(fine.q - finer.q)) < np.max(np.abs(coarse.q - finer.q)) / 50


def test_zero_order_hold() -> None:
    """The controller is called once per period, at t_k = k Ts, with the state sampled then."""
    calls: list[float] = []
    model = load_puma600()
    data = model.createData()

    def law(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        calls.append(t)
        return pin.computeGeneralizedGravity(model, data, q).copy()

    result = simulate(model, FunctionController(law), 0.1, FLAT, ts=1e-3)
    np.testing.assert_allclose(calls, np.arange(101) * 1e-3, atol=1e-15)
    assert result.q.shape == result.u.shape == (101, 3)


def test_unstable_controller_raises_with_time_and_joint() -> None:
    model = load_puma600()
    ctrl = FunctionController(lambda t, q, qd: np.array([0.0, 0.0, 5e3 * (q[2] - FLAT[2]) + 5e3]))
    with pytest.raises(SimulationDiverged, match=r"at t = \d+\.\d+ s: joint 3") as info:
        simulate(model, ctrl, 5.0, FLAT)
    assert info.value.joint == 3
    assert 0.0 < info.value.time < 5.0


def test_non_finite_torque_is_a_divergence() -> None:
    model = load_puma600()
    ctrl = FunctionController(lambda t, q, qd: np.array([0.0, np.nan if t > 0.01 else 0.0, 0.0]))
    with pytest.raises(SimulationDiverged, match="joint 2 torque"):
        simulate(model, ctrl, 1.0, FLAT)
