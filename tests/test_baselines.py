"""Computed torque and Newton-Euler: the same torque, and only the zero-order hold left as error."""

from __future__ import annotations

import numpy as np
import pytest

from amfc_pin import load_puma600
from amfc_pin.control.computed_torque import ComputedTorqueController
from amfc_pin.control.motion import paper_command
from amfc_pin.control.newton_euler import NewtonEulerController
from amfc_pin.control.reference import ReferenceModel, ReferenceTrajectory
from amfc_pin.study.spec import RunSpec, joint_metrics, run


def test_computed_torque_equals_newton_euler(rng: np.random.Generator) -> None:
    model = load_puma600(5.0)
    make = lambda cls: cls(ReferenceTrajectory(ReferenceModel(1.0, 3.0, 1e-3, 3), paper_command("step")), model)  # noqa: E731
    ct, ne = make(ComputedTorqueController), make(NewtonEulerController)
    for _ in range(200):
        q, qd = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        x = np.r_[rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)]
        for c in (ct, ne):
            c.trajectory.reset(x[:3], x[3:])
        a = ct.desired_acceleration(q, qd).copy()
        np.testing.assert_array_equal(ne.desired_acceleration(q, qd), a)
        # 1e-9 relative to the torque scale: two algorithms (CRBA + NLE vs RNEA), round-off apart.
        tau_ct, tau_ne = ct.torque(q, qd, a), ne.torque(q, qd, a)
        assert np.max(np.abs(tau_ct - tau_ne)) <= 1e-9 * max(1.0, np.max(np.abs(tau_ne)))


@pytest.mark.parametrize("controller", ["computed-torque", "newton-euler"])
@pytest.mark.parametrize("command", ["step", "ramp"])
def test_true_model_error_is_the_zero_order_hold(controller: str, command: str) -> None:
    for payload in (0.0, 2.5, 5.0):
        coarse = max(m.max_error_deg for m in joint_metrics(run(RunSpec(controller, command, payload, belief="true"))))
        assert coarse <= 0.2, (payload, coarse)  # [deg] at Ts = 1 ms
        fine = max(
            m.max_error_deg for m in joint_metrics(run(RunSpec(controller, command, payload, belief="true", ts=2.5e-4)))
        )
        assert fine <= 0.3 * coarse, (payload, fine, coarse)  # falls in proportion to Ts (ratio 0.25)


def test_unloaded_model_cannot_carry_the_payload() -> None:
    """Told the unloaded model, the baselines sag under 5 kg: the error the AMFC is meant to remove."""
    unloaded = max(m.max_error_deg for m in joint_metrics(run(RunSpec("newton-euler", "step", 5.0))))
    amfc = max(m.max_error_deg for m in joint_metrics(run(RunSpec("amfc", "step", 5.0))))
    assert unloaded > 10 * amfc
