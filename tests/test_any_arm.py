"""Every controller in closed loop on any serial arm: loading, the gain rule, stability, bad input."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio
import pytest

from amfc_pin.control import registry
from amfc_pin.errors import AmfcPinError
from amfc_pin.plant.arms import (
    MOTION_HALF_SPAN_DEG,
    MOTION_MARGIN_DEG,
    MOTION_MIN_DISTANCE_DEG,
    cached_robot,
    load_robot,
    motion_box,
    point_to_point,
    with_payload,
)
from amfc_pin.study.evaluate import held_out_payloads, motions
from amfc_pin.study.spec import RunSpec, build_controller, inertia_ratios, joint_metrics, run
from amfc_pin.study.tune import cases

from cli_helpers import assert_stderr_lines, run_cli

# Max error [deg] over joints measured on this machine (2026-12-14) for the default (untuned, scaled)
# designs on each arm's default motion, at 0 and the rated payload; the bounds sit 25 % above (the
# runs are deterministic: the margin is for other BLAS/Pinocchio builds, not for noise).
MEASURED_DEG = {
    ("ur5", "amfc"): (9.512, 11.36),
    ("ur5", "computed-torque"): (0.06197, 85.92),
    ("ur5", "newton-euler"): (0.06197, 85.92),
    ("ur5", "passivity"): (0.002096, 2.591),
    ("ur5", "pd-gravity"): (0.7142, 2.824),
    ("ur5", "slotine-li"): (0.0015, 0.8139),
    ("panda", "amfc"): (2.512, 3.369),
    ("panda", "computed-torque"): (0.1072, 47.04),
    ("panda", "newton-euler"): (0.1072, 47.04),
    ("panda", "passivity"): (0.003135, 2.328),
    ("panda", "pd-gravity"): (2.06, 4.338),
    ("panda", "slotine-li"): (0.002835, 1.281),
}
MARGIN = 1.25

PRISMATIC_URDF = """<robot name="slider">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/><origin xyz="0 0 0.1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="1"/><origin xyz="0 0 0.1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="{effort}" velocity="2"/></joint>
  <joint name="j2" type="{kind}"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="{effort}" velocity="2"/></joint>
</robot>
"""


def urdf(tmp_path: Path, kind: str = "revolute", effort: str = "20") -> Path:
    path = tmp_path / f"arm-{kind}-{effort}.urdf"
    if kind in ("deep", "badinertia"):
        path.write_text(tree_urdf(kind))
    else:
        path.write_text(PRISMATIC_URDF.format(kind=kind, effort=effort))
    return path


def tree_urdf(kind: str) -> str:
    """``deep``: j1, then two chains of 4 joints (a tree, not an arm); ``badinertia``: 2 joints, izz > ixx + iyy."""
    edges = ([("base", "l1")] + [(f"a{i}" if i else "l1", f"a{i + 1}") for i in range(4)]
             + [(f"b{i}" if i else "l1", f"b{i + 1}") for i in range(4)]) if kind == "deep" else [
                 ("base", "l1"), ("l1", "l2")]  # fmt: skip
    izz = "0.5" if kind == "badinertia" else "0.01"
    links = {child for _, child in edges}
    text = ['<robot name="tree"><link name="base"/>']
    for link in sorted(links):
        text.append(f'<link name="{link}"><inertial><mass value="1"/><origin xyz="0 0 0.1"/><inertia ixx="0.01"'
                    f' iyy="0.01" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial></link>')  # fmt: skip
    for k, (parent, child) in enumerate(edges):
        text.append(f'<joint name="j{k + 1}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                    '<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="20"'
                    ' velocity="2"/></joint>')  # fmt: skip
    return "".join(text) + "</robot>"


def test_example_robot_data_arms_load_with_their_joints_locks_and_effort_limits() -> None:
    import example_robot_data

    # (The arms the tests below use too are loaded once, through the cache of load_robot's results.)
    ur5 = cached_robot("ur5")
    assert (ur5.n, ur5.locked, ur5.tool_frame, ur5.rated_payload) == (6, (), "tool0", 5.0)
    np.testing.assert_array_equal(ur5.rated_torque, example_robot_data.load("ur5").model.effortLimit)
    panda = cached_robot("panda")
    full = example_robot_data.load("panda").model
    assert full.nv == 9 and panda.n == 7
    assert panda.locked == ("panda_finger_joint1", "panda_finger_joint2")
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert panda.tool_frame == "panda_hand_tcp"  # the frame on joint 7 farthest from its origin (0.21 m)
    assert panda.rated_torque == (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
    # The fingers' mass is not lost when they are locked: it rides on joint 7's body.
    assert sum(i.mass for i in panda.model.inertias) == pytest.approx(sum(i.mass for i in full.inertias), rel=1e-12)
    assert load_robot("xarm7").n == 7
    z1 = load_robot("z1")  # its gripper joint is locked by name (it does not branch)
    assert (z1.n, z1.locked) == (6, ("jointGripper",))
    chain = load_robot("chain-12")
    assert chain.rated_torque is None and chain.tool_frame == "tool"
    assert panda.model.gravity.linear[2] == -9.81


def test_an_arm_nobody_tried_runs_without_code_changes() -> None:
    """ur3 and ur10 are in example-robot-data and were never run while writing this code."""
    for name in ("ur3", "ur10"):
        spec = RunSpec("slotine-li", robot=name, duration=1.0, payload=0.5)
        metrics = joint_metrics(run(spec))
        assert len(metrics) == cached_robot(name).n >= 6
        assert max(m.max_error_deg for m in metrics) < 5.0, name


def test_a_users_urdf_of_revolute_joints_runs(tmp_path: Path) -> None:
    path = str(urdf(tmp_path))
    arm = load_robot(path)
    assert arm.n == 2 and arm.rated_torque == (20.0, 20.0)
    metrics = joint_metrics(run(RunSpec("pd-gravity", robot=path, payload=0.2, duration=1.0)))
    assert len(metrics) == 2 and all(math.isfinite(m.max_error_deg) for m in metrics)


def test_payload_is_a_point_mass_at_the_tool_frame() -> None:
    arm = cached_robot("ur5")
    loaded = with_payload(arm, 2.0)
    frame = arm.model.frames[arm.model.getFrameId(arm.tool_frame)]
    added = loaded.inertias[frame.parentJoint] - arm.model.inertias[frame.parentJoint]  # Pinocchio's Inertia algebra
    assert added.mass == pytest.approx(2.0)
    np.testing.assert_allclose(added.lever, frame.placement.translation, atol=1e-12)
    assert np.linalg.norm(frame.placement.translation) == pytest.approx(0.0823)  # tool0: 82.3 mm past the wrist
    wrist = with_payload(arm, 2.0, "wrist_3_link")
    q = arm.typical_pose + np.array([0.3, -0.4, 0.5, -0.6, 0.7, 0.2])  # a pose where the wrist is turned
    g_tool0 = pinocchio.computeGeneralizedGravity(loaded, loaded.createData(), q)
    g_wrist = pinocchio.computeGeneralizedGravity(wrist, wrist.createData(), q)
    assert not np.allclose(g_tool0, g_wrist)  # the frame matters
    # tool0 lies on joint 6's axis (the flange), so a point mass there loads the wrist through joint 5, not 6.
    bare = pinocchio.computeGeneralizedGravity(arm.model, arm.model.createData(), q)
    assert abs(g_tool0[4] - bare[4]) > 0.05 and abs(g_tool0[5] - bare[5]) < 1e-9
    assert arm.model.inertias[frame.parentJoint].mass == pytest.approx(loaded.inertias[frame.parentJoint].mass - 2.0)


def test_motions_lie_inside_the_limits_with_the_stated_margin_and_distance() -> None:
    for name in ("ur5", "panda"):
        arm = cached_robot(name)
        low, high = arm.limits
        margin = math.radians(MOTION_MARGIN_DEG)
        lo, hi = motion_box(arm)
        assert np.all(hi - lo <= 2 * math.radians(MOTION_HALF_SPAN_DEG) + 1e-12)
        for start, goal in point_to_point(arm, 12):
            for pose in (start, goal):
                assert np.all(pose >= low + margin - 1e-12) and np.all(pose <= high - margin + 1e-12)
            assert np.degrees(np.max(np.abs(goal - start))) >= MOTION_MIN_DISTANCE_DEG
        # The default run's motion is none of the held-out motions.
        default = RunSpec("amfc", robot=name).motion()
        assert all(not np.allclose(default.start, m.start) for m in motions(name))


def test_tuner_scenarios_are_the_arm_s_own_and_none_is_held_out() -> None:
    assert held_out_payloads("ur5") == (1.25, 3.75, 7.5)  # [kg] 0.25, 0.75, 1.5 × the rated 5 kg
    base = RunSpec("amfc", robot="panda", torque_limit=cached_robot("panda").rated_torque)
    held_out = {m.start for m in motions("panda")}
    for split in ("train", "validation"):
        found = cases(base, split)
        specs = [c.spec(base, "amfc") for c in found]
        assert {s.robot for s in specs} == {"panda"} and {c.payload for c in found} == set(held_out_payloads("panda"))
        assert not {c.motion.start for c in found} & held_out


def test_gain_rule_scales_inertia_gains_per_joint_and_leaves_the_puma_alone() -> None:
    spec = RunSpec("pd-gravity", robot="ur5")
    arm = cached_robot("ur5")
    ratios = inertia_ratios(spec.believed(), arm.typical_pose)
    law = build_controller(spec).law
    np.testing.assert_allclose(law.constants, [4000.0 * ratios, 200.0 * ratios], rtol=1e-12)
    scaled = registry.scaled_design(registry.get("amfc").default_design(), ratios)
    np.testing.assert_allclose(scaled.f, 5000.0 * ratios, rtol=1e-12)
    np.testing.assert_allclose(scaled.f_prime, 10.0 * ratios, rtol=1e-12)  # F' = None resolved first
    sl = registry.scaled_design(registry.get("slotine-li").default_design(), ratios)
    assert sl.gamma_scale == pytest.approx(float(np.exp(np.mean(np.log(ratios)))))
    assert sl.lambda_ == registry.get("slotine-li").default_design().lambda_  # 1/s: not scaled
    puma = build_controller(RunSpec("pd-gravity")).law
    np.testing.assert_array_equal(puma.constants, [np.full(3, 4000.0), np.full(3, 200.0)])  # as given


def test_no_controller_on_another_arm_is_told_the_payload() -> None:
    """The same controller is built whatever the payload: nothing of it reaches the law."""
    for name in registry.names():
        a = build_controller(RunSpec(name, robot="panda", payload=0.0))
        b = build_controller(RunSpec(name, robot="panda", payload=3.0))
        state = np.linspace(-0.3, 0.3, 7)
        a.reset(state, 0 * state)
        b.reset(state, 0 * state)
        np.testing.assert_array_equal(a.step(0.0, state, 0 * state), b.step(0.0, state, 0 * state))


@pytest.mark.parametrize(("robot", "controller"), list(MEASURED_DEG))
def test_every_controller_is_stable_on_ur5_and_panda_at_zero_and_rated_payload(robot: str, controller: str) -> None:
    rated = cached_robot(robot).rated_payload
    for payload, measured in zip((0.0, rated), MEASURED_DEG[(robot, controller)], strict=True):
        result = run(RunSpec(controller, robot=robot, payload=payload))
        metrics = joint_metrics(result)
        assert len(metrics) == cached_robot(robot).n
        assert np.all(np.isfinite(result.q)) and result.t[-1] == pytest.approx(4.0)
        worst = max(m.max_error_deg for m in metrics)
        assert worst <= MARGIN * measured, (robot, controller, payload, worst)
        assert worst >= measured / MARGIN, (robot, controller, payload, worst)  # a bound near what is measured


def test_simulate_chain_12_runs_every_controller(tmp_path: Path) -> None:
    for name in registry.names():
        proc = run_cli("simulate", "--robot", "chain-12", "--controller", name, "--ts", "1e-4", "--duration", "0.2",
                       cwd=tmp_path)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        assert len([line for line in proc.stdout.splitlines() if line.split()[:1] == ["12"]]) == 1
    # At Ts = 1 ms the AMFC's paper rule (fixed gains from D_ii) is unstable on this generated chain:
    # ts·λ_max(M⁻¹ 2ζω D) ≈ 8 there (docs/methods.md); reported as a divergence, exit 3, one line.
    proc = run_cli("simulate", "--robot", "chain-12", "--controller", "amfc", "--duration", "0.2", cwd=tmp_path)
    assert proc.returncode == 3 and "diverged" in assert_stderr_lines(proc)[0]


def test_evaluate_robots_writes_a_folder_per_arm_and_robots_csv(tmp_path: Path) -> None:
    proc = run_cli("evaluate", "--robots", "ur5", "--controllers", "pd-gravity", "--out", "ev", "--workers", "1",
                   cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    for name in ("evaluation.csv", "evaluation.png", "summary.csv", "paired.csv"):
        assert (tmp_path / "ev" / "ur5" / name).stat().st_size > 0
    lines = (tmp_path / "ev" / "robots.csv").read_text().splitlines()
    assert lines[0].startswith("robot,payloads_kg,controller,drive,delay,scenario_class,runs,failed,diverged,scored,")
    assert lines[1].startswith("ur5,1.25 3.75 7.5,pd-gravity,ideal,")
    assert "ur5: payloads 1.25 3.75 7.5 kg at tool0" in proc.stdout


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--robot", "ur6"], "accepted: puma600, ur5, xarm7, chain-2"),
        (["--robot", "solo12"], "'root_joint' is floating"),
        (["--robot", "URDF:prismatic"], "'j2' is prismatic"),
        (["--robot", "URDF:floating"], "'j2' is floating"),
        (["--robot", "ur5", "--payload-frame", "hand"], "no frame 'hand'"),
        (["--robot", "panda", "--start", "0,0,0,0,0,0,0"], "start joint 4 = 0° is outside panda's limits"),
        (["--robot", "ur5", "--goal", "0,0,200,0,0,0"], "goal joint 3 = 200° is outside ur5's limits [-180, 180]°"),
        (["--robot", "ur5", "--start", "0,0"], "--start takes one angle per joint [deg], 6 for ur5; got 2"),
        (["--robot", "URDF:deep"], "branches at j1 into chains of up to"),
        (["--robot", "URDF:badinertia"], "not a physical body"),
        (["--robot", "."], "is a folder"),
        (["--robot", "URDF:revolute:0", "--torque-limit", "rated"], "gives no effort limits"),
        (["--robot", "chain-12", "--torque-limit", "rated"], "gives no effort limits"),
        (["--robot", "ur5", "--drive", "puma560"], "takes drive 'ideal'"),
        (["--robot", "ur5", "--torque-limit", "1,2,3"], "6 numbers [N·m] for ur5"),
    ],
)
def test_bad_robot_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], expected: str) -> None:
    resolved = []
    for arg in args:
        if arg.startswith("URDF:"):
            _, kind, *effort = arg.split(":")
            arg = str(urdf(tmp_path, kind, effort[0] if effort else "20"))
        resolved.append(arg)
    before = sorted(p.name for p in tmp_path.iterdir())
    proc = run_cli("simulate", *resolved, "--csv", "out.csv", cwd=tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    (line,) = assert_stderr_lines(proc)
    assert line.startswith("amfc-pin: error: ") and expected in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_payload_frame_on_a_users_urdf_is_accepted_and_an_unknown_one_lists_every_accepted_frame(
    tmp_path: Path,
) -> None:
    arm = tmp_path / "tool.urdf"  # joints j1, j2; links l1, l2; a tool 0.3 m out on l2
    tool = '<link name="tool"/><joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/>'
    tool += '<origin xyz="0.3 0 0"/></joint></robot>'
    arm.write_text(PRISMATIC_URDF.format(kind="revolute", effort="20").replace("</robot>", tool))
    common = ["simulate", "--robot", str(arm), "--payload", "2", "--duration", "0.02"]
    at_j1 = run_cli(*common, "--payload-frame", "j1", "--csv", "j1.csv", cwd=tmp_path)
    assert at_j1.returncode == 0, at_j1.stderr
    assert at_j1.stderr == ""
    refused = run_cli(*common, "--payload-frame", "hand", "--csv", "hand.csv", cwd=tmp_path)
    assert refused.returncode == 2
    (line,) = assert_stderr_lines(refused)
    assert line.startswith("amfc-pin: error: --payload-frame:") and "no frame 'hand'" in line, line
    listed = line.split("accepted: ", 1)[1].split(" (the default is ", 1)[0].split(", ")
    on_joints = [f.name for f in cached_robot(str(arm)).model.frames if f.parentJoint > 0]
    assert listed == on_joints == ["j1", "l1", "j2", "l2", "tool_joint", "tool"]  # joint frames too, none left out
    for frame in listed:  # each frame the message lists is accepted
        proc = run_cli(*common, "--payload-frame", frame, "--csv", f"{frame}.csv", cwd=tmp_path)
        assert proc.returncode == 0, (frame, proc.stderr)
    assert not (tmp_path / "hand.csv").exists()
    # The frame is used, not ignored: 2 kg at joint 1's origin (on its axis) is not 2 kg 0.3 m out on link 2.
    assert (tmp_path / "j1.csv").read_bytes() != (tmp_path / "tool.csv").read_bytes()


def test_runspec_refuses_another_arms_pose_of_the_wrong_size_or_the_pumas_drive_elsewhere() -> None:
    with pytest.raises(AmfcPinError, match="one value per joint"):
        RunSpec("amfc", robot="ur5", start=(0.0, 0.0, 0.0))
    with pytest.raises(AmfcPinError, match="PUMA 600 URDF"):
        RunSpec("amfc", robot="ur5", urdf="x.urdf")
    assert dataclasses.replace(RunSpec("amfc"), robot="ur5").arm.n == 6


def test_limits_too_narrow_for_a_motion_are_refused_before_any_folder_is_made(tmp_path: Path) -> None:
    narrow = tmp_path / "narrow.urdf"
    text = PRISMATIC_URDF.format(kind="revolute", effort="20")
    for wide in ('lower="-2" upper="2"', 'lower="-1" upper="1"'):
        text = text.replace(wide, 'lower="-0.2" upper="0.2"')
    narrow.write_text(text)
    for args in (["evaluate", "--robots", f"{narrow},ur5", "--out", "ev"], ["tune", "--robot", str(narrow),
                 "--out", "tu"]):  # fmt: skip
        proc = run_cli(*args, cwd=tmp_path)
        assert proc.returncode == 2, proc.stderr
        assert "leave no room for motions" in assert_stderr_lines(proc)[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["narrow.urdf"]
