"""The compiled closed loop: its plant against pinocchio.aba, its runs against the Pinocchio path, any controller."""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
import pinocchio
import pytest
from test_layout import graph

from amfc_pin.control import registry
from amfc_pin.control.amfc import AmfcDesign
from amfc_pin.control.reference import ReferenceTrajectory
from amfc_pin.dynamics.chain import P_WIDTH, extract, pack
from amfc_pin.engine import check, loop
from amfc_pin.errors import AmfcPinError, SimulationDiverged
from amfc_pin.plant.arms import load_robot
from amfc_pin.plant.conditions import Sensor
from amfc_pin.plant.drive import puma560
from amfc_pin.plant.puma600 import load_puma600
from amfc_pin.plant.simulator import SimulationResult, simulate
from amfc_pin.study.engine import compiled_problem
from amfc_pin.study.result import run as run_result
from amfc_pin.study.spec import RunSpec, build_controller, joint_metrics, run

from cli_helpers import run_cli

# Whole-trajectory agreement with the Pinocchio path: the two plants differ only in rounding (RNEA + CRBA
# + Cholesky against ABA, ~1e-15 relative per step), and the model-based steps' CRBA/RNEA against
# Pinocchio's; a few hundred steps grow that to ~1e-15 rad.
TRAJECTORY_ATOL = 1e-9  # [rad]
# Every sensor condition at once, with a model error; the PUMA adds its drive (rotor inertia, friction).
SENSOR = dict(noise_q=2e-4, noise_qd=2e-3, encoder_counts=4096, delay=2, model_error=0.2, seed=7)
ROBOTS = {"puma600": dict(payload=5.0, drive="puma560"), "ur5": dict(payload=2.0), "panda": dict(payload=1.0),
          "chain-7": dict(payload=0.5)}  # fmt: skip
DURATION = 0.3  # [s]: long enough for the limit to bind and the adaptation to move, short for a fast test
LIMIT_SHARE = 0.6  # the torque limit is this share of each joint's unlimited peak: it binds on every joint


SHIPPED = ("amfc", "computed-torque", "newton-euler", "passivity", "pd-gravity", "slotine-li")  # each has a step


def compiled_cases() -> list[tuple[str, object]]:
    """Every registered controller with a compiled step (its default design), and the AMFC's full form."""
    names = [name for name in registry.names() if registry.get(name).compiled is not None]
    return [(name, None) for name in names] + [("amfc", AmfcDesign(form="full"))]


def test_every_shipped_controller_brings_a_compiled_step() -> None:
    # the engine-equality cases below are the controllers with a step: none of the shipped ones may drop out
    assert set(SHIPPED) <= set(registry.names())
    assert [name for name in SHIPPED if registry.get(name).compiled is None] == []


@pytest.fixture
def restored_registry() -> Iterator[None]:
    """The registry as it was, after a test that registers controllers of its own."""
    saved = dict(registry._REGISTRY)
    yield
    registry._REGISTRY.clear()
    registry._REGISTRY.update(saved)


def test_check_covers_1000_seeded_states_to_1e_10() -> None:
    model = puma560().apply(load_puma600(5.0))  # with the drive's armature
    _, result = check.checked_chain(model)
    assert (result.states, result.rtol) == (1000, 1e-10)
    assert result.worst_rel_error < 1e-12  # rounding, of the order of pinocchio's own distance from the exact q̈
    assert "1000 states" in result.summary() and "rtol 1e-10" in result.summary()


def test_check_holds_on_a_chain_with_unaligned_axes() -> None:
    model = load_robot("chain-7").model  # RZ, RY, RX and RevoluteUnaligned joints
    model.armature = np.linspace(0.1, 0.7, model.nv)
    assert check.check_against_pinocchio(model, pack(extract(model))).worst_rel_error < 1e-12
    # a chain in Fortran order is the same chain (the batched kernel's entry point reads C order only)
    assert check.check_against_pinocchio(model, np.asfortranarray(pack(extract(model)))).worst_rel_error < 1e-12


def test_a_perturbed_model_is_refused() -> None:
    model = load_puma600(5.0)
    arrays = extract(model)
    mass = arrays.mass.copy()
    mass[1] *= 1.0 + 1e-6  # link 2 one part per million heavier: ~1e-7 relative in q̈, far above 1e-10
    wrong = pack(dataclasses.replace(arrays, mass=mass))
    with pytest.raises(AmfcPinError, match=r"compiled plant disagrees with pinocchio\.aba"):
        check.checked_chain(model, wrong)
    other = load_puma600(5.001)  # the arrays of 5 kg against a model of 5.001 kg
    with pytest.raises(AmfcPinError, match="disagrees"):
        check.checked_chain(other, pack(arrays))


# Runs that differ in one field the plant or the believed model is built from, in one process, one after another.
KEPT_CHECK_SPECS = [
    RunSpec("computed-torque", "step", 5.0, duration=0.01),
    RunSpec("computed-torque", "step", 2.0, duration=0.01),
    RunSpec("computed-torque", "step", 2.0, duration=0.01, drive="puma560"),
    RunSpec("computed-torque", "step", 2.0, duration=0.01, belief="true"),
    RunSpec("computed-torque", "step", 2.0, duration=0.01, model_error=0.2, seed=1),
    RunSpec("computed-torque", "step", 2.0, duration=0.01, model_error=0.2, seed=2),
    RunSpec("computed-torque", "step", 2.0, duration=0.01, model_error=0.3, seed=2),
    RunSpec("computed-torque", "step", 2.0, duration=0.01, robot="ur5"),
    RunSpec("computed-torque", "step", 2.0, duration=0.01, robot="ur5", payload_frame="wrist_2_link"),
]


def test_kept_checks_are_those_of_each_runs_own_plant_and_believed_model() -> None:
    """compiled_problem keeps each check under the fields its model is built from; a field left out would
    hand a run another run's plant. Each is compared with the chain and check of the run's own models."""
    for spec in KEPT_CHECK_SPECS:
        problem = compiled_problem(spec)
        plant, believed = spec.plant()[0], spec.believed()
        np.testing.assert_array_equal(problem.plant, pack(extract(plant)), err_msg=repr(spec))
        np.testing.assert_array_equal(problem.step.chain, pack(extract(believed)), err_msg=repr(spec))
        fresh = (check.check_against_pinocchio(plant, pack(extract(plant))),
                 check.check_against_pinocchio(believed, problem.step.chain))  # fmt: skip
        assert problem.checks == fresh, spec
    plants = {compiled_problem(spec).plant.tobytes() for spec in KEPT_CHECK_SPECS}
    assert len(plants) == 5  # 5 kg, 2 kg, the drive's armature, ur5, its other payload frame (belief, error: as 2 kg)


def test_a_robot_from_a_urdf_file_is_checked_by_its_content_at_each_run(tmp_path) -> None:
    """A file may change while a process lives: its plant is never one kept under its name."""
    from amfc_pin.plant import arms

    urdf = tmp_path / "arm.urdf"
    text = (Path(__file__).parents[1] / "models" / "puma600.urdf").read_text(encoding="utf-8")
    urdf.write_text(text, encoding="utf-8")
    spec = RunSpec("amfc", "step", 2.0, duration=0.01, robot=str(urdf))  # a law without a believed chain
    before = compiled_problem(spec).plant
    urdf.write_text(text.replace('<mass value="15.91"/>', '<mass value="17.91"/>'), encoding="utf-8")
    arms._cached.cache_clear()  # as when more robots than the cache holds have been loaded since
    after = compiled_problem(spec).plant
    np.testing.assert_array_equal(after, pack(extract(spec.plant()[0])))
    assert not np.array_equal(before, after)


def test_extract_refuses_a_tree_and_a_continuous_joint() -> None:
    tree = pinocchio.Model()
    a = tree.addJoint(0, pinocchio.JointModelRZ(), pinocchio.SE3.Identity(), "a")
    tree.addJoint(0, pinocchio.JointModelRZ(), pinocchio.SE3.Identity(), "b")
    tree.appendBodyToJoint(a, pinocchio.Inertia.Random(), pinocchio.SE3.Identity())
    with pytest.raises(AmfcPinError, match="'b' hangs from joint 0"):
        extract(tree)
    wheel = pinocchio.Model()
    wheel.addJoint(0, pinocchio.JointModelRUBZ(), pinocchio.SE3.Identity(), "wheel")
    with pytest.raises(AmfcPinError, match="'wheel'"):
        extract(wheel)


def run_until(spec: RunSpec, steps: int) -> SimulationResult:
    """``run(spec)``'s first ``steps`` sampling periods, on the same sensor noise (drawn for the whole run)."""
    plant, drive = spec.plant()
    whole = spec.sensor(plant.nv)
    sensor = None if whole is None else Sensor(whole.noise[:, : steps + 1].copy(), whole.quantum, whole.delay)
    limit = None if spec.torque_limit is None else np.array(spec.torque_limit)
    return simulate(plant, build_controller(spec), steps * spec.ts, spec.motion().start, ts=spec.ts,
                    substeps=spec.resolved_substeps(plant, drive), torque_limit=limit, drive=drive,
                    sensor=sensor)  # fmt: skip


def assert_same_run(spec: RunSpec) -> int:
    """The compiled run of ``spec`` equals the Pinocchio path's, sample by sample; returns the samples saturated.

    A run that diverges must diverge at the same sample and joint on both; the samples before are compared.
    """
    problem = compiled_problem(spec)
    assert problem is not None, f"{spec.controller} has no compiled step"
    fast = loop.run_compiled(problem)
    rows = fast.step + 1
    try:
        ref = run(spec)
    except SimulationDiverged as exc:  # compare the samples before, from a run that stops there
        assert fast.status != loop.STATUS_OK
        assert (fast.step * spec.ts, fast.joint + 1) == (pytest.approx(exc.time), exc.joint)
        rows = fast.step
        assert rows >= 2, "diverged at once: nothing to compare"
        ref = run_until(spec, rows - 1)
    else:
        assert fast.status == loop.STATUS_OK
        assert fast.saturated_fraction == ref.saturated_fraction
        outcome = run_result(spec, arrays=False)
        assert outcome.engine == "compiled" and "1000 states" in outcome.plant_check
        for ours, theirs in zip(outcome.per_joint_metrics(), joint_metrics(ref), strict=True):
            assert ours.max_error_deg == pytest.approx(theirs.max_error_deg, rel=1e-6, abs=1e-9)
            assert ours.max_abs_torque_nm == pytest.approx(theirs.max_abs_torque_nm, rel=1e-6)
    np.testing.assert_allclose(fast.q[:rows], ref.q, rtol=0, atol=TRAJECTORY_ATOL)
    np.testing.assert_allclose(fast.qd[:rows], ref.qd, rtol=1e-7, atol=1e3 * TRAJECTORY_ATOL)  # rtol: past 1e5 rad/s
    np.testing.assert_allclose(fast.x[:rows], ref.logs["x"], rtol=0, atol=TRAJECTORY_ATOL)
    np.testing.assert_allclose(fast.u[:rows], ref.u, rtol=1e-6, atol=1e-6)  # [N·m]: high gains amplify rounding
    if spec.torque_limit is None:
        return 0
    over = np.any(np.abs(fast.u[:rows]) > np.array(spec.torque_limit), axis=1)
    np.testing.assert_array_equal(over, ref.saturated)
    return int(np.sum(over))


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize(("controller", "design"), compiled_cases(), ids=lambda v: getattr(v, "form", v))
def test_whole_trajectories_match_the_pinocchio_path(controller: str, design: object, robot: str) -> None:
    spec = RunSpec(controller, "step", design=design, duration=DURATION, robot=robot, **ROBOTS[robot], **SENSOR)
    free = loop.run_compiled(compiled_problem(spec))
    peak = np.max(np.abs(free.u[: max(free.step, 1)]), axis=0)  # before any divergence
    limited = spec.replace(torque_limit=tuple(float(LIMIT_SHARE * p) for p in peak))
    assert assert_same_run(limited) > 0  # the limit bound: the saturation path was compared too


# The adaptive controllers' own logs on the compiled engine: its ΔK (AMFC) and θ̂ (Slotine-Li), as the Pinocchio
# path records them (``s``, a signal rather than a state, only there).
ADAPTIVE_LOGS = {"amfc": {"delta_k_position", "delta_k_velocity", "delta_k_r"}, "slotine-li": {"theta"}}
LOG_RTOL = 1e-9  # the gains are integrals of the same errors the trajectories agree in, to ~1e-13 relative


@pytest.mark.parametrize("robot", ["puma600", "ur5"])
@pytest.mark.parametrize(
    ("controller", "anti_windup"),
    [("amfc", "off"), ("amfc", "conditional"), ("slotine-li", "off"), ("slotine-li", "conditional")],
)
def test_the_adaptive_controllers_logs_are_the_pinocchio_paths(controller: str, anti_windup: str, robot: str) -> None:
    design = dataclasses.replace(registry.get(controller).default_design(), anti_windup=anti_windup)
    spec = RunSpec(controller, "step", design=design, duration=DURATION, robot=robot,
                   torque_limit=load_robot(robot).rated_torque, **ROBOTS[robot], **SENSOR)  # fmt: skip
    fast, ref = run_result(spec, "compiled"), run_result(spec, "pinocchio")
    assert (fast.engine, ref.engine, fast.status, ref.status) == ("compiled", "pinocchio", "ok", "ok")
    assert ADAPTIVE_LOGS[controller] | {"x", "r"} == set(fast.logs) <= set(ref.logs)
    for name in ADAPTIVE_LOGS[controller]:
        ours, theirs = fast.logs[name], ref.logs[name]
        assert ours.shape == theirs.shape == (fast.t.shape[0], *theirs.shape[1:])
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=LOG_RTOL * np.max(np.abs(theirs)))
        assert np.ptp(theirs, axis=0).max() > 0  # the adaptation moved: the comparison is not of constants


def test_divergence_is_a_result_at_the_pinocchio_paths_time_and_joint() -> None:
    spec = RunSpec("amfc", "step", 5.0, duration=1.0, design=AmfcDesign(f_prime=200.0, m_prime=200.0))
    with pytest.raises(SimulationDiverged) as caught:
        run(spec)
    fast = run_result(spec, "compiled", arrays=False)
    slow = run_result(spec, "pinocchio", arrays=False)
    assert fast.status == slow.status == "diverged" and fast.per_joint_metrics() is None
    assert (fast.diverged_time, fast.diverged_joint) == pytest.approx((caught.value.time, caught.value.joint))
    assert (slow.diverged_time, slow.diverged_joint) == (caught.value.time, caught.value.joint)


# --- A controller defined only here ---------------------------------------------------------------


@dataclass(frozen=True)
class ToyGains:
    """A toy PD: k_p [N·m/rad], k_d [N·m·s/rad]."""

    k_p: float = 300.0
    k_d: float = 30.0


@numba.njit
def toy_kernel(q, qd, x, r, constants, state, chain, work, u):
    """U = k_p (x - q) + k_d (ẋ - q̇) + the last u times 0 (state, updated to show it is per run)."""
    n = q.shape[0]
    for i in range(n):
        u[i] = constants[0, 0] * (x[i] - q[i]) + constants[0, 1] * (x[n + i] - qd[i])
        state[0, i] += 1.0
        work[i] = u[i]


class ToyPd:
    """The toy on the Pinocchio path, the same law in numpy."""

    name = "toy-pd"

    def __init__(self, trajectory: ReferenceTrajectory, gains: ToyGains) -> None:
        self.trajectory, self.gains = trajectory, gains

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        self.trajectory.reset(q0, qd0)
        self.x: list[np.ndarray] = []

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        x, n = self.trajectory.x, q.shape[0]
        u = self.gains.k_p * (x[:n] - q) + self.gains.k_d * (x[n:] - qd)
        self.x.append(x.copy())
        self.trajectory.advance()
        return u

    def logs(self) -> dict[str, np.ndarray]:
        return {"x": np.array(self.x)}


def toy_step(ctrl: ToyPd) -> registry.CompiledStep:
    n = ctrl.trajectory.model.n
    constants = np.array([[ctrl.gains.k_p, ctrl.gains.k_d]])
    return registry.CompiledStep(toy_kernel, constants, np.zeros((1, n)), np.zeros((0, P_WIDTH)), work_size=n)


def register_toy(compiled: object) -> None:
    entry = registry.get("amfc")
    registry.register(registry.ControllerType(
        name="toy-pd", summary="a toy PD", knows="nothing", design_type=ToyGains,
        build=lambda setup, gains: ToyPd(setup.trajectory, gains), count=entry.count, timed=entry.timed,
        compiled=compiled,
    ))  # fmt: skip


@pytest.mark.usefixtures("restored_registry")
def test_a_plug_in_with_a_compiled_step_runs_compiled() -> None:
    register_toy(toy_step)
    spec = RunSpec("toy-pd", "step", 5.0, duration=DURATION, torque_limit=(60.0, 120.0, 40.0), **SENSOR)
    problem = compiled_problem(spec)
    assert problem is not None and problem.step.kernel is toy_kernel
    assert assert_same_run(spec) > 0
    assert run_result(spec, arrays=False).engine == "compiled"
    state = problem.step.state
    loop.run_compiled(problem)
    assert not state.any()  # the loop ran on a copy of the initial state
    # a step's logs, from its state after each sample: the toy counts its calls
    register_toy(lambda ctrl: dataclasses.replace(toy_step(ctrl), logs=lambda states: {"calls": states[1:, 0]}))
    result = run_result(spec, "compiled")
    np.testing.assert_array_equal(result.logs["calls"], np.arange(1, result.t.shape[0] + 1)[:, None] * np.ones(3))


@pytest.mark.usefixtures("restored_registry")
def test_a_controller_without_a_compiled_step_runs_on_pinocchio(tmp_path: Path) -> None:
    register_toy(None)
    spec = RunSpec("toy-pd", "step", 0.0, duration=0.2)
    assert compiled_problem(spec) is None
    assert run_result(spec, arrays=False).engine == "pinocchio"
    with pytest.raises(AmfcPinError, match=r"'toy-pd' .*has no compiled step"):
        run_result(spec, "compiled", arrays=False)
    # and a sweep's runs.csv says so, beside a shipped controller's compiled runs
    (tmp_path / "s.toml").write_text('[fixed]\nduration = 0.2\n[axes]\ncontroller = ["toy-pd", "amfc"]\n')
    proc = run_cli("sweep", "s.toml", "--out", "out", "--workers", "1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with (tmp_path / "out" / "runs.csv").open(newline="") as handle:
        engines = {(row["controller"], row["engine"]) for row in csv.DictReader(handle)}
    assert engines == {("toy-pd", "pinocchio"), ("amfc", "compiled")}


@pytest.mark.usefixtures("restored_registry")
def test_a_malformed_compiled_step_is_refused_in_one_line() -> None:
    register_toy(lambda ctrl: dataclasses.replace(toy_step(ctrl), chain=np.zeros((2, P_WIDTH))))
    with pytest.raises(AmfcPinError, match=r"'toy-pd': its compiled step's chain has shape \(2, 35\)"):
        compiled_problem(RunSpec("toy-pd", "step", 0.0, duration=0.2))
    spec = RunSpec("toy-pd", "step", 0.0, duration=0.2)
    for logs, needle in (
        (3, "its compiled step's logs must be a function or None, got int"),
        (lambda states: {"x": states[1:, 0]}, "its compiled step's log 'x' has shape"),
        (lambda states: {"count": states[:, 0]}, r"log 'count' has shape \(202, 3\); one row"),
    ):
        register_toy(lambda ctrl, logs=logs: dataclasses.replace(toy_step(ctrl), logs=logs))
        with pytest.raises(AmfcPinError, match=needle):
            run_result(spec, "compiled")
    if numba.config.DISABLE_JIT == 0:
        register_toy(lambda ctrl: dataclasses.replace(toy_step(ctrl), kernel=toy_kernel.py_func))
        with pytest.raises(AmfcPinError, match="'toy-pd': its compiled kernel must be a numba function"):
            compiled_problem(RunSpec("toy-pd", "step", 0.0, duration=0.2))


def controller_modules() -> set[str]:
    """Every module that defines a part of a registered controller (its build, count, timed or compiled)."""
    parts = ("build", "count", "timed", "compiled")
    return {getattr(entry, part).__module__ for entry in registry._REGISTRY.values() for part in parts
            if getattr(entry, part) is not None}  # fmt: skip


def test_the_loop_imports_no_controller() -> None:
    edges = graph()
    seen, todo = set(), ["amfc_pin.engine.loop"]
    while todo:  # every module the loop's import statements reach
        module = todo.pop()
        if module not in seen:
            seen.add(module)
            todo.extend(edges.get(module, ()))
    controllers = controller_modules()
    assert {"amfc_pin.control.amfc", "amfc_pin.control.computed_torque", "amfc_pin.control.pd_gravity"} <= controllers
    assert not seen & controllers, sorted(seen & controllers)
