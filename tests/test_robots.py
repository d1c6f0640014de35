import numpy as np
import pinocchio as pin
import pytest

from amfc_pin.errors import AmfcPinError
from amfc_pin.paper import TYPICAL_POSE_DEG
from amfc_pin.plant.arms import CHAIN_LIMIT, CHAIN_SIZES, NAMED_ROBOTS, ROBOTS, build_chain, load_robot
from amfc_pin.plant.puma600 import check_inertias


def test_the_names_are_the_three_arms_and_chains_2_to_30():
    assert NAMED_ROBOTS == ("puma600", "ur5", "xarm7")
    assert ROBOTS == NAMED_ROBOTS + tuple(f"chain-{n}" for n in range(2, 31))
    assert CHAIN_SIZES == tuple(range(2, 31))


@pytest.mark.parametrize(("name", "n"), [("puma600", 3), ("ur5", 6), ("xarm7", 7), ("chain-2", 2), ("chain-30", 30)])
def test_each_robot_loads_with_its_joints_gravity_and_a_pose_inside_its_limits(name, n):
    robot = load_robot(name)
    assert (robot.name, robot.n, robot.model.nv, robot.model.nq) == (name, n, n, n)
    np.testing.assert_array_equal(robot.model.gravity.linear, [0.0, 0.0, -9.81])
    assert robot.typical_pose.shape == (n,)
    low, high = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    assert np.all(low <= robot.typical_pose) and np.all(robot.typical_pose <= high)


def test_typical_poses_are_the_experiments_and_the_middle_of_the_limits():
    np.testing.assert_allclose(load_robot("puma600").typical_pose, np.radians(TYPICAL_POSE_DEG), rtol=0, atol=0)
    xarm = load_robot("xarm7").model
    np.testing.assert_allclose(
        load_robot("xarm7").typical_pose, 0.5 * (xarm.lowerPositionLimit + xarm.upperPositionLimit), atol=1e-15
    )
    np.testing.assert_array_equal(load_robot("ur5").typical_pose, np.zeros(6))  # limits symmetric about 0
    np.testing.assert_array_equal(load_robot("chain-9").typical_pose, np.zeros(9))  # limits ±π


def test_chains_are_physical_nested_and_use_every_revolute_joint_type():
    model = build_chain(30)
    check_inertias(model)  # raises on a non-physical body
    kinds = [model.joints[k].shortname() for k in range(1, 9)]
    assert kinds == ["JointModelRZ", "JointModelRY", "JointModelRX", "JointModelRevoluteUnaligned"] * 2
    np.testing.assert_array_equal(model.upperPositionLimit, np.full(30, CHAIN_LIMIT))
    shorter = build_chain(12)
    for k in range(1, 13):  # chain-12 is the first 12 links of chain-30
        assert shorter.jointPlacements[k].isApprox(model.jointPlacements[k], 0.0)
        assert shorter.inertias[k].isApprox(model.inertias[k], 0.0)
    assert load_robot("chain-12").model.nv == 12


def test_chains_are_reproducible():
    a, b = build_chain(5), build_chain(5)
    q = np.linspace(-1.0, 1.0, 5)
    np.testing.assert_array_equal(pin.crba(a, a.createData(), q), pin.crba(b, b.createData(), q))


@pytest.mark.parametrize("name", ["puma", "chain-1", "chain-31", "chain-x", "UR5", ""])
def test_an_unknown_robot_raises_and_lists_the_accepted_names(name):
    with pytest.raises(AmfcPinError) as info:
        load_robot(name)
    message = str(info.value)
    assert "\n" not in message and repr(name) in message
    assert "puma600, ur5, xarm7, chain-2 … chain-30" in message
