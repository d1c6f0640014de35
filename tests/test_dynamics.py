"""The scalar dynamics against Pinocchio, on every robot of amfc_pin.robots."""

import numpy as np
import pinocchio as pin
import pytest

from amfc_pin.errors import AmfcPinError
from amfc_pin.opcount.counting import Counted, counting, unwrap
from amfc_pin.opcount.dynamics import ZERO, chain_from_model, crba, nonlinear_effects, rnea
from amfc_pin.plant.arms import ROBOTS, build_chain, load_robot

# Rounding is relative: some 10⁴ roundings of 1.1e-16 each, in a different order from Pinocchio's,
# leave ~1e-14 of the largest torque (seen: 1.4e-14 on chain-29). 1e-10 of max(1, ‖·‖∞) has a
# hundredfold margin over that, while a wrong sign or a missing term would show at ≥ 1e-4.
TOLERANCE = 1e-10
STATES = 3  # seeded random states per robot


def _close(ours, theirs) -> None:
    ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs)
    scale = max(1.0, float(np.abs(theirs).max()))
    assert np.abs(ours - theirs).max() <= TOLERANCE * scale


def _states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(STATES):
        # q anywhere in a turn [rad], q̇ up to 2 rad/s, q̈ up to 5 rad/s²: arm-like ranges.
        yield rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)


@pytest.mark.parametrize("name", ROBOTS)
def test_rnea_crba_nle_equal_pinocchio(name):
    robot = load_robot(name)
    model, data = robot.model, robot.model.createData()
    chain = chain_from_model(model)
    for q, qd, qdd in _states(robot.n, seed=robot.n):
        _close(rnea(chain, q, qd, qdd), pin.rnea(model, data, q, qd, qdd))
        _close(crba(chain, q), pin.crba(model, data, q))
        _close(nonlinear_effects(chain, q, qd), pin.nonLinearEffects(model, data, q, qd))


def test_armature_is_included_as_pinocchio_does():
    model = build_chain(5)
    model.armature[:] = np.linspace(0.1, 0.5, 5)  # [kg·m²]
    data = model.createData()
    chain = chain_from_model(model)
    assert chain.has_armature
    for q, qd, qdd in _states(5, seed=11):
        _close(rnea(chain, q, qd, qdd), pin.rnea(model, data, q, qd, qdd))
        _close(crba(chain, q), pin.crba(model, data, q))
        _close(nonlinear_effects(chain, q, qd), pin.nonLinearEffects(model, data, q, qd))


def test_gravity_is_read_from_the_model():
    model = build_chain(4)
    model.gravity.linear = np.array([1.0, -2.0, -3.0])  # [m/s²], any direction
    data = model.createData()
    q = np.array([0.3, -0.2, 1.0, 0.5])
    _close(nonlinear_effects(chain_from_model(model), q, np.zeros(4)), pin.computeGeneralizedGravity(model, data, q))


def test_counted_run_gives_the_float_run_exactly():
    robot = load_robot("chain-7")
    chain = chain_from_model(robot.model)
    q, qd, qdd = next(_states(7, seed=3))
    counted = chain.map(Counted)
    wrap = [[Counted(float(v)) for v in a] for a in (q, qd, qdd)]
    with counting() as ops:
        tau = rnea(counted, *wrap)
        m = crba(counted, wrap[0])
    assert ops.multiplications > 0 and ops.divisions == 0
    np.testing.assert_array_equal(unwrap(tau), rnea(chain, q, qd, qdd))
    np.testing.assert_array_equal(unwrap(m), crba(chain, q))


def test_crba_fills_both_triangles_with_the_same_entry():
    chain = chain_from_model(load_robot("chain-6").model)
    m = crba(chain, np.linspace(-1, 1, 6))
    assert all(m[i][j] is m[j][i] for i in range(6) for j in range(6))


def test_structural_zero_costs_nothing():
    x = Counted(2.0)
    with counting() as ops:
        assert ZERO * x is ZERO and x * ZERO is ZERO
        assert ZERO + x is x and x + ZERO is x and x - ZERO is x
        assert (ZERO - x).value == -2.0
    assert ops.multiplications == ops.additions == 0


def test_non_revolute_or_branched_models_are_refused():
    prismatic = pin.Model()
    prismatic.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "slide")
    with pytest.raises(AmfcPinError, match="not revolute"):
        chain_from_model(prismatic)
    tree = pin.Model()
    tree.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "a")
    tree.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "b")
    with pytest.raises(AmfcPinError, match="serial chain"):
        chain_from_model(tree)
    unbounded = pin.Model()
    unbounded.addJoint(0, pin.JointModelRUBZ(), pin.SE3.Identity(), "c")
    with pytest.raises(AmfcPinError, match="nq"):
        chain_from_model(unbounded)


@pytest.mark.parametrize("n", range(3, 31))
def test_counts_follow_the_documented_formulas(n):
    chain = chain_from_model(build_chain(n)).map(Counted)
    q, qd, qdd = ([Counted(0.1 * k) for k in range(n)] for _ in range(3))
    with counting() as inverse:
        rnea(chain, q, qd, qdd)
    with counting() as bias:
        nonlinear_effects(chain, q, qd)
    with counting() as inertia:
        crba(chain, q)
    assert (inverse.multiplications, inverse.additions) == (139 * n - 158, 114 * n - 146)
    assert (bias.multiplications, bias.additions) == (139 * n - 176, 113 * n - 162)
    assert (inertia.multiplications, inertia.additions) == (12 * n**2 + 59 * n - 123, 9 * n**2 + 52 * n - 109)
    assert (inverse.divisions, inverse.sqrt_trig, inertia.sqrt_trig) == (0, 2 * n, 2 * (n - 1))
