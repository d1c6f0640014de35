"""The drive train and the torque limits: DRIVE.md's numbers, the friction law, the energy balance, saturation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from amfc_pin.errors import AmfcPinError
from amfc_pin.plant.drive import RATED_TORQUE_NM, Drive, drive, ideal, puma560
from amfc_pin.plant.kernels import friction
from amfc_pin.plant.puma600 import load_puma600
from amfc_pin.plant.simulator import simulate
from amfc_pin.study.spec import RunSpec, build_controller, joint_metrics, run

# DRIVE.md "Referred to the joint", printed to 4-5 significant digits: 5e-5 relative covers the rounding.
ARMATURE = (0.7840, 2.3248, 0.5769)  # [kg·m²]
VISCOUS = (5.802, 9.497, 3.980)  # [N·m·s/rad]
COULOMB = ((24.731, 27.236), (13.585, 7.655), (7.089, 5.639))  # [N·m] |G|·Tc for q̇ > 0 / q̇ < 0


def test_referred_parameters_are_drive_md_s() -> None:
    d = puma560()
    np.testing.assert_allclose(d.armature, ARMATURE, rtol=5e-4)
    np.testing.assert_allclose(d.viscous, VISCOUS, rtol=5e-4)
    np.testing.assert_allclose(np.c_[d.coulomb_positive, d.coulomb_negative], COULOMB, rtol=5e-4)
    assert RATED_TORQUE_NM == (97.6, 186.4, 89.4)  # Armstrong, Khatib & Burdick 1986, Table 7
    assert not ideal(3).has_friction and d.has_friction


def numpy_friction(d: Drive, qd: np.ndarray) -> np.ndarray:
    """DRIVE.md's law in numpy: -(B q̇ + Tc⁺ max(σ, 0) + |Tc⁻| min(σ, 0)), σ = tanh(q̇ / v_s) [N·m]."""
    sigma = np.tanh(qd / d.velocity_scale)
    positive, negative = np.asarray(d.coulomb_positive), np.asarray(d.coulomb_negative)
    coulomb = positive * np.maximum(sigma, 0.0) + negative * np.minimum(sigma, 0.0)
    return -(np.asarray(d.viscous) * qd + coulomb)


def test_friction_law_limits_and_kernel() -> None:
    d = puma560()
    fast = np.array([2.0, -2.0, 2.0])  # [rad/s] ≫ v_s: Coulomb at its full, direction-dependent value
    expected = -(np.array(d.viscous) * fast + np.array([COULOMB[0][0], -COULOMB[1][1], COULOMB[2][0]]))
    np.testing.assert_allclose(d.friction_torque(fast), expected, rtol=1e-4)
    assert np.all(d.friction_torque(np.zeros(3)) == 0.0)
    rng = np.random.default_rng(3)
    # 1e-14: the kernel multiplies by 1/v_s where numpy divides by v_s, and their tanh may differ in the last bit
    for _ in range(20):
        v = rng.normal(0.0, 0.05, 3)  # around v_s, where the regularization acts
        total = np.empty(3)
        power = friction.py_func(v, d.friction_parameters(), np.zeros(3), total)
        np.testing.assert_allclose(total, numpy_friction(d, v), rtol=1e-14, atol=1e-14)
        assert power == pytest.approx(float(total @ v), rel=1e-12) and power <= 0.0
    many = rng.normal(0.0, 0.5, (4, 5, 3))  # any leading shape: the compiled kernel row by row
    np.testing.assert_allclose(d.friction_torque(many), numpy_friction(d, many), rtol=1e-14, atol=1e-14)
    with pytest.raises(AmfcPinError, match="is for 3 joints; got velocities of shape \\(2,\\)"):
        d.friction_torque(np.zeros(2))


def energy_residual(limit: tuple[float, ...] | None, command: str, velocity_scale: float = 0.02) -> tuple:
    """max |KE + PE - E_0 - Σ u_applied·Δq - W_f| [J] of a 5 kg AMFC run with the puma560 drive."""
    spec = RunSpec("amfc", command, 5.0)
    d = puma560(velocity_scale)
    plant = d.apply(load_puma600(5.0))
    result = simulate(plant, build_controller(spec), 4.0, spec.motion().start, torque_limit=limit, drive=d)
    data = plant.createData()
    # ½ q̇ᵀ M q̇ with M from CRBA, which carries the armature (computeKineticEnergy does not).
    energy = np.array([0.5 * v @ pin.crba(plant, data, q) @ v + pin.computePotentialEnergy(plant, data, q)
                       for q, v in zip(result.q, result.qd, strict=True)])  # fmt: skip
    work = np.r_[0.0, np.cumsum(np.sum(result.applied[:-1] * np.diff(result.q, axis=0), axis=1))]
    return float(np.max(np.abs(energy - energy[0] - work - result.friction_work))), result


@pytest.mark.parametrize("limit", [None, RATED_TORQUE_NM])
def test_energy_balance_with_friction_work(limit) -> None:
    residual, result = energy_residual(limit, "step")
    # RK4 at 1 ms on the augmented state (q, q̇, W_f): measured 9e-8 J (no limit) and 2.1e-7 J (rated),
    # against ~55-70 J dissipated; 1e-6 J is 5× the larger.
    assert residual < 1e-6
    assert result.friction_work[-1] < -40.0  # the friction really worked [J]
    # The check can fail: without the friction work the balance is off by tens of joules.
    work = np.r_[0.0, np.cumsum(np.sum(result.applied[:-1] * np.diff(result.q, axis=0), axis=1))]
    assert np.max(np.abs(result.friction_work)) > 1e6 * residual
    assert work.shape == result.friction_work.shape


def test_halving_the_coulomb_velocity_scale_changes_errors_little() -> None:
    """Stated bound: every max error moves by less than max(0.01°, 3 %) when v_s is halved (measured: 2.3 % worst)."""
    for limit in (None, RATED_TORQUE_NM):
        for command in ("step", "ramp"):
            errors = []
            for scale in (0.02, 0.01):
                _, result = energy_residual(limit, command, scale)
                errors.append(np.degrees(np.abs(result.logs["x"][:, :3] - result.q)).max(axis=0))
            change = np.abs(errors[1] - errors[0])
            assert np.all(change <= np.maximum(0.01, 0.03 * errors[0])), (limit, command, errors)


def test_rated_limit_is_never_exceeded_and_the_command_is_logged() -> None:
    result = run(RunSpec("amfc", "step", 5.0, torque_limit=RATED_TORQUE_NM))
    assert np.all(np.abs(result.applied) <= np.array(RATED_TORQUE_NM))
    over = np.abs(result.u) > np.array(RATED_TORQUE_NM)
    assert over.any()  # the AMFC's command exceeds the rating on this cell: the clip is exercised
    np.testing.assert_array_equal(result.saturated, over.any(axis=1))
    np.testing.assert_array_equal(result.applied[~over], result.u[~over])
    free = run(RunSpec("amfc", "step", 5.0))
    assert free.applied is free.u and free.saturated_fraction == 0.0


def test_the_paper_conditions_are_unchanged_by_the_new_plant_code() -> None:
    a = run(RunSpec("amfc", "ramp", 2.5))
    b = run(RunSpec("amfc", "ramp", 2.5, drive="ideal", torque_limit=None))
    np.testing.assert_array_equal(a.q, b.q)
    assert [m.max_error_deg for m in joint_metrics(a)] == [m.max_error_deg for m in joint_metrics(b)]


def test_bad_drive_or_limit_is_refused() -> None:
    with pytest.raises(AmfcPinError, match="unknown drive 'harmonic'; accepted: ideal, puma560"):
        drive("harmonic")
    with pytest.raises(AmfcPinError, match="torque_limit"):
        RunSpec("amfc", torque_limit=(1.0, 2.0))
    with pytest.raises(AmfcPinError, match="torque_limit entry must be > 0"):
        RunSpec("amfc", torque_limit=(1.0, 0.0, 2.0))
    plant = load_puma600()
    with pytest.raises(AmfcPinError, match="apply the drive"):
        simulate(plant, build_controller(RunSpec("amfc")), 0.01, np.zeros(3), drive=puma560())
