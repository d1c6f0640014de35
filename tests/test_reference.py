"""Reference model (eqs. 3-4) and the commands (footnote 1)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from amfc_pin import AmfcPinError
from amfc_pin.control.motion import Command, paper_command
from amfc_pin.control.reference import ReferenceModel, ReferenceTrajectory

START, GOAL = np.radians([-60.0, -180.0, 90.0]), np.radians([-120.0, -135.0, 135.0])


def test_step_matches_footnote() -> None:
    step = paper_command("step")
    for t in (0.0, 0.3, 2.0, 10.0):
        np.testing.assert_array_equal(step(t), GOAL)


def test_ramp_matches_footnote_1() -> None:
    """r(t) = start + c t/T for 0 ≤ t < T and start + c for t ≥ T, c = goal - start, T = 2 s."""
    ramp = paper_command("ramp")
    c = GOAL - START
    for t in (0.0, 0.5, 1.0, 1.999):
        np.testing.assert_allclose(ramp(t), START + c * t / 2.0, rtol=0, atol=1e-15)
    for t in (2.0, 2.5, 100.0):
        np.testing.assert_allclose(ramp(t), GOAL, rtol=0, atol=1e-15)


def test_unknown_command_is_refused() -> None:
    with pytest.raises(AmfcPinError, match="unknown command 'sine'; accepted: step, ramp"):
        Command("sine", START, GOAL)


@pytest.mark.parametrize(("kind", "omega"), [("step", 3.0), ("ramp", 5.0)])
def test_exact_discretization_matches_solve_ivp(kind: str, omega: float) -> None:
    ts = 1e-3
    ref = ReferenceModel(1.0, omega, ts, 3)
    command = paper_command(kind)
    traj = ReferenceTrajectory(ref, command)
    traj.reset(START, np.zeros(3))
    xs = [traj.x.copy()]
    for _ in range(4000):
        traj.advance()
        xs.append(traj.x.copy())
    t = np.arange(4001) * ts

    def rhs(tt: float, x: np.ndarray) -> np.ndarray:
        return ref.a_m @ x + ref.b_m @ command(tt)

    sol = solve_ivp(rhs, (0, 4.0), np.r_[START, np.zeros(3)], method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=t, max_step=0.01)  # fmt: skip
    # Exact up to round-off: the first-order hold is exact for a piecewise-linear r whose corner (T = 2 s)
    # is a sample; 1e-9 rad leaves room for solve_ivp's own 1e-12 tolerances over 4000 samples.
    np.testing.assert_allclose(np.array(xs), sol.y.T, rtol=0, atol=1e-9)


def test_reference_model_is_critically_damped_second_order() -> None:
    ref = ReferenceModel(1.0, 3.0, 1e-3, 3)
    eig = np.linalg.eigvals(ref.a_m)
    np.testing.assert_allclose(eig, -3.0, atol=1e-6)  # double pole at -ω (ζ = 1), eq. (3)
    x = np.r_[START, 0.1, 0.2, 0.3]
    # Eq. (3) row by row: ẍ = ω²(r - x) - 2ζω ẋ.
    np.testing.assert_allclose((ref.a_m @ x + ref.b_m @ GOAL)[3:], 9.0 * (GOAL - START) - 6.0 * x[3:], rtol=1e-14)


@pytest.mark.parametrize(
    ("zeta", "omega", "ts", "match"),
    [
        (0.0, 3.0, 1e-3, "ζ"),
        (1.0, -3.0, 1e-3, "ω"),
        (1.0, 3.0, 0.0, "Ts"),
        (1.0, 600.0, 1e-3, "too coarse"),
        (float("nan"), 3.0, 1e-3, "ζ"),
    ],
)
def test_bad_reference_parameters(zeta: float, omega: float, ts: float, match: str) -> None:
    with pytest.raises(AmfcPinError, match=match):
        ReferenceModel(zeta, omega, ts, 3)
