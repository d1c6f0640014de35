"""The Python API: ``amfc_pin.run`` gives one RunResult from either engine, with its metrics, table and figure."""

from __future__ import annotations

import csv
import dataclasses
import os
import pickle
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import amfc_pin
from amfc_pin import AmfcPinError, RunResult, RunSpec, SimulationDiverged
from amfc_pin.report.files import fmt
from amfc_pin.study import spec as spec_module

ROOT = Path(__file__).resolve().parents[1]
DIVERGING = RunSpec("amfc", ts=0.004, payload=5.0)  # the AMFC at Ts = 4 ms with 5 kg: diverges at 0.028 s, joint 1
LIMITED = RunSpec("amfc", duration=0.6, payload=5.0, torque_limit=(60.0, 150.0, 60.0))  # saturates, stays bounded
ENGINE_ATOL = 1e-9  # [rad] the engines' agreement (the compiled loop's own test bound)


@pytest.fixture(scope="module")
def both() -> tuple[RunResult, RunResult]:
    return amfc_pin.run(LIMITED, engine="compiled"), amfc_pin.run(LIMITED, engine="pinocchio")


@pytest.fixture(scope="module")
def diverged() -> tuple[RunResult, RunResult]:
    return amfc_pin.run(DIVERGING, engine="compiled"), amfc_pin.run(DIVERGING, engine="pinocchio")


def test_both_engines_give_the_same_result(both: tuple[RunResult, RunResult]) -> None:
    compiled, pinocchio = both
    assert (compiled.engine, pinocchio.engine) == ("compiled", "pinocchio")
    assert compiled.status == pinocchio.status == "ok"
    assert compiled.q.shape == pinocchio.q.shape == (601, 3)
    np.testing.assert_array_equal(compiled.t, pinocchio.t)
    for name in ("q", "x"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(pinocchio, name), rtol=0, atol=ENGINE_ATOL)
    for name in ("qd", "xd"):  # [rad/s]
        np.testing.assert_allclose(getattr(compiled, name), getattr(pinocchio, name), rtol=0, atol=ENGINE_ATOL)
    for name in ("u", "u_applied"):  # [N·m]: the same rounding, through gains of ~1e4 N·m/rad
        np.testing.assert_allclose(getattr(compiled, name), getattr(pinocchio, name), rtol=1e-9, atol=1e-6)
    np.testing.assert_array_equal(compiled.saturated, pinocchio.saturated)
    assert 0.0 < pinocchio.saturated_fraction < 1.0  # the limit acts, so applied and commanded differ
    assert np.max(np.abs(pinocchio.u_applied)) <= 150.0 < np.max(np.abs(pinocchio.u))
    assert compiled.saturated_fraction == pinocchio.saturated_fraction
    assert compiled.plant_check.startswith("aba 1000 states") and pinocchio.plant_check == ""


def test_a_result_carries_its_spec_design_and_joints(both: tuple[RunResult, RunResult]) -> None:
    compiled, pinocchio = both
    for result in both:
        assert result.spec.replace(design=None) == LIMITED
        assert result.design == amfc_pin.controllers()["amfc"].default_design()
        assert result.joint_names == ("joint1", "joint2", "joint3")
        assert result.diverged_time is None and result.diverged_joint is None
        assert result.raise_if_diverged() is result
    # the reference: logs["x"] split into positions and velocities
    np.testing.assert_array_equal(pinocchio.x, pinocchio.logs["x"][:, :3])
    np.testing.assert_array_equal(pinocchio.xd, pinocchio.logs["x"][:, 3:])
    assert "delta_k_r" in pinocchio.logs  # the controller's own logs, on both engines
    assert set(compiled.logs) == set(pinocchio.logs) == {"x", "r", "delta_k_position", "delta_k_velocity", "delta_k_r"}


def test_a_diverged_run_returns_its_partial_trajectory(diverged: tuple[RunResult, RunResult]) -> None:
    for result in diverged:
        assert result.status == "diverged" and result.diverged
        assert result.diverged_time == pytest.approx(0.028, abs=1e-12)
        assert result.diverged_joint == 1
        rows = round(result.diverged_time / DIVERGING.ts)  # samples 0 … 6; the state at 0.028 s is past the bound
        assert result.t.shape == (rows,) and result.q.shape == result.u.shape == result.x.shape == (rows, 3)
        assert np.all(np.isfinite(result.q)) and np.all(result.t < result.diverged_time)
        assert result.saturated_fraction is None and result.per_joint_metrics() is None
        assert result.message.startswith("simulation diverged at t = 0.0280 s: joint 1")
        assert all(len(v) == rows for v in result.logs.values())
    compiled, pinocchio = diverged
    np.testing.assert_allclose(compiled.q, pinocchio.q, rtol=0, atol=ENGINE_ATOL)


def test_raise_if_diverged_raises_with_time_and_joint(diverged: tuple[RunResult, RunResult]) -> None:
    for result in diverged:
        with pytest.raises(SimulationDiverged, match=r"t = 0\.0280 s: joint 1") as caught:
            result.raise_if_diverged()
        assert caught.value.time == result.diverged_time and caught.value.joint == 1
        assert caught.value.partial is result


def test_the_simulators_exception_carries_the_samples_so_far() -> None:
    with pytest.raises(SimulationDiverged) as caught:
        spec_module.run(DIVERGING)
    partial = caught.value.partial
    assert partial.q.shape == (7, 3) and partial.logs["x"].shape == (7, 6)
    copy = pickle.loads(pickle.dumps(caught.value))  # as it crosses a process boundary
    assert (str(copy), copy.time, copy.joint) == (str(caught.value), caught.value.time, caught.value.joint)
    np.testing.assert_array_equal(copy.partial.q, partial.q)


def test_a_nonfinite_torque_ends_the_partial_run_with_its_sample(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = RunSpec("amfc", duration=0.05, torque_limit=(1e3, 1e3, 1e3))
    controller = spec_module.build_controller(spec)
    step = controller.step

    def failing(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        u = np.array(step(t, q, qd))
        if t >= 0.01 - 1e-12:
            u[1] = np.inf  # clipped to the limit it would look finite: the command is what is checked
        return u

    monkeypatch.setattr(controller, "step", failing)
    monkeypatch.setattr(spec_module, "build_controller", lambda s: controller)
    result = amfc_pin.run(spec, engine="pinocchio")
    assert (result.status, result.diverged_joint) == ("diverged", 2)
    assert result.diverged_time == pytest.approx(0.01)
    assert result.q.shape == (11, 3) and np.isinf(result.u[-1, 1]) and result.u_applied[-1, 1] == 1e3


def test_a_divergence_without_samples_is_an_empty_result() -> None:
    result = RunResult.from_diverged(LIMITED, SimulationDiverged("simulation diverged at t = 0 s", 0.0, 2))
    assert (result.status, result.diverged_time, result.diverged_joint) == ("diverged", 0.0, 2)
    assert result.t.shape == (0,) and result.q.shape == result.xd.shape == (0, 3) and result.saturated.shape == (0,)


def test_a_result_survives_pickling_and_runs_on_another_arm() -> None:
    compiled = amfc_pin.run(RunSpec("amfc", robot="chain-4", duration=0.2), engine="compiled")
    pinocchio = amfc_pin.run(RunSpec("amfc", robot="chain-4", duration=0.2), engine="pinocchio")
    assert compiled.q.shape == (201, 4) and len(compiled.joint_names) == len(compiled.metrics()) == 4
    np.testing.assert_allclose(compiled.q, pinocchio.q, rtol=0, atol=ENGINE_ATOL)
    copy = pickle.loads(pickle.dumps(compiled))  # as it comes back from a worker process
    assert copy.spec == compiled.spec and copy.engine == "compiled"
    np.testing.assert_array_equal(copy.u_applied, compiled.u_applied)


class Silent:
    """A controller that holds zero torque and logs nothing."""

    name = "silent"

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        pass

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.zeros(3)

    def logs(self) -> dict[str, np.ndarray]:
        return {}


def test_a_controller_that_logs_no_reference_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(spec_module, "build_controller", lambda s: Silent())
    with pytest.raises(AmfcPinError, match=r"controller 'pd-gravity' logs no reference state x of shape \(11, 6\)"):
        amfc_pin.run(RunSpec("pd-gravity", duration=0.01), engine="pinocchio")


def committed_rows(controller: str, command: str, payload: str) -> list[list[str]]:
    with open(ROOT / "docs" / "results" / "tracking.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    return [row for row in rows[1:] if row[:3] == [controller, command, payload]]


def test_metrics_are_the_tracking_csv_row_of_a_paper_cell() -> None:
    committed = committed_rows("amfc", "step", "2.5")
    if not committed:
        pytest.skip("needs the source tree's docs/results/tracking.csv")
    spec = RunSpec("amfc", "step", 2.5)  # the paper's cell: Table II, 2.5 kg
    rows = amfc_pin.run(spec, engine="pinocchio").metrics()
    assert [[fmt(v) for v in row.fields()] for row in rows] == committed
    compiled = amfc_pin.run(spec, engine="compiled").metrics()
    for a, b in zip(compiled, rows, strict=True):  # the compiled loop's own metrics: the same to rounding
        assert a.max_error_deg == pytest.approx(b.max_error_deg, rel=1e-9)
        assert a.rms_error_deg == pytest.approx(b.rms_error_deg, rel=1e-9)
        assert a.max_abs_torque_nm == pytest.approx(b.max_abs_torque_nm, rel=1e-9)
        assert a.fields()[7:] == b.fields()[7:]


def test_a_diverged_runs_metrics_are_its_tracking_rows(diverged: tuple[RunResult, RunResult]) -> None:
    rows = diverged[1].metrics()
    assert [row.joint for row in rows] == [1, 2, 3]
    assert all(row.max_error_deg is None and row.saturated_fraction is None for row in rows)
    assert rows[0].status == f"diverged: {diverged[1].message}"


def test_a_result_made_from_metrics_gives_the_same_rows(both: tuple[RunResult, RunResult]) -> None:
    for result in (*both, amfc_pin.run(LIMITED, arrays=False)):
        made = RunResult.from_metrics(result.spec, result.per_joint_metrics(), result.saturated_fraction, result.engine)
        assert not made.has_arrays and made.metrics() == result.metrics()
    lost = RunResult.from_metrics(LIMITED, None, message="planted")
    assert lost.diverged and lost.saturated_fraction is None and lost.per_joint_metrics() is None
    assert [row.status for row in lost.metrics()] == ["diverged: planted"] * 3
    with pytest.raises(AmfcPinError, match="engine must be compiled or pinocchio"):
        RunResult.from_metrics(LIMITED, None, engine="auto")


def test_to_pandas_names_every_column_with_its_unit(both: tuple[RunResult, RunResult]) -> None:
    pytest.importorskip("pandas")
    result = both[1]
    frame = result.to_pandas()
    expected = ["t_s"]
    for name, unit in (("q", "rad"), ("qd", "rad_s"), ("x", "rad"), ("xd", "rad_s"), ("r", "rad"), ("u", "nm"),
                       ("u_applied", "nm")):  # fmt: skip
        expected += [f"{name}{i}_{unit}" for i in (1, 2, 3)]
    assert list(frame.columns) == [*expected, "saturated"]
    assert len(frame) == 601
    np.testing.assert_array_equal(frame["qd2_rad_s"].to_numpy(), result.qd[:, 1])
    np.testing.assert_array_equal(frame["u_applied3_nm"].to_numpy(), result.u_applied[:, 2])
    np.testing.assert_array_equal(frame["r1_rad"].to_numpy(), result.logs["r"][:, 0])
    assert list(both[0].to_pandas().columns) == list(frame.columns)  # the compiled loop logs r too
    assert frame.attrs["engine"] == "pinocchio" and frame.attrs["joint_names"] == ["joint1", "joint2", "joint3"]


def test_to_pandas_without_pandas_says_how_to_install_it(both, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pandas", None)  # as if pandas were not installed
    with pytest.raises(AmfcPinError, match="pip install pandas"):
        both[0].to_pandas()


def test_plot_labels_its_axes_and_marks_limits_and_divergence(both, diverged) -> None:
    fig = both[1].plot()
    axes = fig.get_axes()
    assert [ax.get_ylabel() for ax in axes] == ["angle [deg]", "error x - q [deg]", "torque [N·m]"]
    assert axes[-1].get_xlabel() == "time [s]"
    assert "limit 60, 150, 60 N·m" in fig.get_suptitle() and "drive ideal" in fig.get_suptitle()
    levels = {round(abs(line.get_ydata()[0]), 6) for line in axes[2].get_lines() if line.get_linestyle() == ":"}
    assert levels == {60.0, 150.0}
    assert len(both[1].plot([2]).get_axes()[0].get_legend().get_texts()) == 1
    diverged_fig = diverged[0].plot()
    assert "diverged at t = 0.0280 s, joint 1" in diverged_fig.get_suptitle()
    with pytest.raises(AmfcPinError, match="joints are 1 … 3"):
        both[1].plot([4])


def test_engines_are_chosen_and_refused_by_name() -> None:
    from amfc_pin.control import registry

    saved = dict(registry._REGISTRY)
    # A controller without a compiled step (a plug-in's case): PD + gravity's entry without its kernel.
    registry.register(dataclasses.replace(registry.get("pd-gravity"), name="pd-gravity-slow", compiled=None))
    try:
        _engines_are_chosen_and_refused_by_name(RunSpec("pd-gravity-slow", duration=0.05))
    finally:
        registry._REGISTRY.clear()
        registry._REGISTRY.update(saved)


def _engines_are_chosen_and_refused_by_name(spec: RunSpec) -> None:
    assert amfc_pin.run(spec).engine == "pinocchio"  # auto: no compiled step
    assert amfc_pin.run(spec.replace(controller="amfc")).engine == "compiled"
    with pytest.raises(AmfcPinError, match="no compiled step"):
        amfc_pin.run(spec, engine="compiled")
    with pytest.raises(AmfcPinError, match="unknown engine 'fast'"):
        amfc_pin.run(spec, engine="fast")
    with pytest.raises(AmfcPinError, match="RunSpec"):
        amfc_pin.run("amfc")


def test_compare_runs_each_controller_on_the_same_spec() -> None:
    spec = RunSpec("amfc", duration=0.2, payload=2.5)
    results = amfc_pin.compare(spec, ["amfc", "computed-torque"], designs="tuned")
    assert list(results) == ["amfc", "computed-torque"]
    tuned = amfc_pin.load_tuned()
    for name, result in results.items():
        assert result.spec == spec.replace(controller=name, design=tuned[name])
    with pytest.raises(AmfcPinError, match="unknown controller 'nope'"):
        amfc_pin.compare(spec, ["nope"])
    with pytest.raises(AmfcPinError, match="designs must be"):
        amfc_pin.compare(spec, ["amfc"], designs="best")


def test_the_registry_robots_and_tuned_designs_are_listed() -> None:
    from amfc_pin.control import registry

    info = amfc_pin.controllers()
    assert list(info) == list(registry.names())
    assert info["amfc"].summary and info["amfc"].knows and "f" in info["amfc"].tunables
    assert {"puma600", "ur5", "chain-2", "chain-30"} <= set(amfc_pin.robots())
    assert set(amfc_pin.tuned_robots()) >= {"puma600"}
    for robot in amfc_pin.tuned_robots():
        for name, design in amfc_pin.load_tuned(robot).items():
            assert isinstance(design, info[name].design_type), (robot, name)


def test_sweep_runs_a_toml_spec_in_process() -> None:
    text = 'name = "t"\nmode = "grid"\nseed = 1\n[fixed]\nduration = 0.1\n[axes]\npayload = [0.0, 5.0]\n'
    result = amfc_pin.sweep(text)
    assert [row["payload"] for row in result.rows] == [0.0] * 3 + [5.0] * 3
    assert {row["engine"] for row in result.rows} == {"compiled"}
    groups = [(s.axis, s.value, s.runs) for s in result.summary]
    assert groups == [("all", "", 2), ("payload", "0", 1), ("payload", "5", 1)]
    with pytest.raises(AmfcPinError, match="no sweep spec"):
        amfc_pin.sweep("no-such-spec")


def test_sweep_on_two_workers_gives_the_rows_of_one(monkeypatch: pytest.MonkeyPatch) -> None:
    from amfc_pin.study.executor import Executor, available_cores

    if available_cores() < 2:
        pytest.skip("one core: workers=2 would run in-process, and the two sweeps would be one computation twice")
    started = []
    start = Executor._local_client
    monkeypatch.setattr(Executor, "_local_client", lambda self: started.append(self) or start(self))
    text = '[fixed]\nduration = 0.2\n[axes]\ncontroller = ["amfc", "pd-gravity"]\npayload = [0.0, 2.0, 4.0, 6.0, 8.0]\n'
    one = amfc_pin.sweep(text)
    assert not started  # workers=1: in this process
    two = amfc_pin.sweep(text, workers=2)
    assert started and started[-1].used == 2  # the executor's local cluster of 2
    assert len(one.rows) == 10 * 3 and one.rows == two.rows and one.summary == two.summary


def test_evaluate_refuses_a_bad_design_set_before_running() -> None:
    with pytest.raises(AmfcPinError, match="designs must be"):
        amfc_pin.evaluate(designs="best")


def test_evaluate_runs_the_held_out_scenarios_with_the_tuned_designs(monkeypatch: pytest.MonkeyPatch) -> None:
    from amfc_pin.study import evaluate as evaluate_module

    motion = RunSpec("amfc").motion()  # two scenarios on the paper's motion, for time; one labelled infeasible
    held = evaluate_module.Motion("m01", tuple(motion.start), tuple(motion.goal), 3.0)
    needs = {1.0: (1.0, 2.0, 3.0), 4.0: (1.0, 2.0, 1.2 * evaluate_module.rated_torque("puma600")[2])}  # [N·m]
    cases = [evaluate_module.Scenario(held, payload, "ideal", needs[payload], payload < 4.0) for payload in (1.0, 4.0)]
    monkeypatch.setattr(evaluate_module, "scenarios", lambda drives, robot: cases)
    result = amfc_pin.evaluate(["amfc", "pd-gravity"])
    assert [(row.tracking.controller, row.scenario, row.tracking.joint) for row in result.rows][:4] == [
        ("amfc", "m01-1kg-ideal", 1), ("amfc", "m01-1kg-ideal", 2), ("amfc", "m01-1kg-ideal", 3),
        ("amfc", "m01-4kg-ideal", 1)]  # fmt: skip
    assert len(result.rows) == 2 * 2 * 3 and result.scenarios == cases
    assert [row.nominal_peak_torque_nm for row in result.rows[:3]] == [1.0, 2.0, 3.0]
    assert result.rows[0].tracking.torque_limit_nm == evaluate_module.rated_torque("puma600")[0]
    tuned = amfc_pin.load_tuned()["amfc"].report_fields()
    assert result.rows[0].tracking.amfc_design == tuned["amfc_design"]
    groups = {(s.controller, s.drive, s.delay, s.scenario_class): s.runs for s in result.summary}
    assert groups == {(c, "ideal", 0, k): 1 for c in ("amfc", "pd-gravity") for k in ("feasible", "infeasible")}
    assert [(p.controller, p.scenario_class, p.scenarios) for p in result.paired] == [
        ("pd-gravity", "feasible", 1), ("pd-gravity", "infeasible", 1)]  # fmt: skip
    for p in result.paired:  # each scenario is a pair or counted as failed by one or both
        assert p.pairs + p.amfc_only_failed + p.baseline_only_failed + p.both_failed == p.scenarios == 1


def test_dir_lists_the_public_names_and_each_resolves() -> None:
    names = dir(amfc_pin)
    for name in ("run", "RunSpec", "RunResult", "controllers", "robots", "load_tuned", "compare", "evaluate",
                 "sweep", "AmfcPinError"):  # fmt: skip
        assert name in names and name in amfc_pin.__all__, name
    assert "TYPE_CHECKING" not in names and "annotations" not in names
    for name in amfc_pin.__all__:
        assert getattr(amfc_pin, name) is not None, name


def test_import_and_dir_stay_light() -> None:
    code = "import sys, amfc_pin\nnames = dir(amfc_pin)\n"
    code += "print([m for m in ('numpy', 'pinocchio', 'numba', 'matplotlib', 'pandas') if m in sys.modules])"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.stdout.strip().splitlines()[-1] == "[]", proc.stdout + proc.stderr


def test_runs_their_metrics_and_plots_import_no_pandas() -> None:
    # pandas is imported inside to_pandas() alone
    code = "import sys, amfc_pin\nfrom amfc_pin import RunSpec\n"
    code += "for engine in ('compiled', 'pinocchio'):\n"
    code += "    result = amfc_pin.run(RunSpec('amfc', duration=0.2), engine=engine)\n"
    code += "    result.metrics(), result.plot()\n"
    code += "print('pandas' in sys.modules)"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert proc.stdout.strip().splitlines()[-1:] == ["False"], proc.stdout + proc.stderr


def test_the_readmes_python_example_runs_as_written(tmp_path: Path) -> None:
    readme = ROOT / "README.md"
    if not readme.exists():
        pytest.skip("needs the source tree")
    pytest.importorskip("pandas")
    section = readme.read_text(encoding="utf-8").split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.+?)\n```", section, flags=re.DOTALL)
    assert len(blocks) == 1
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-W", "error", "-c", blocks[0]], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("ok compiled AmfcDesign(")
    assert [line.split()[0] for line in lines[1:4]] == ["1", "2", "3"]
    assert any(line.startswith("computed-torque ok ") for line in lines)
    assert lines[-1] == "diverged 0.028 1 7"
    assert (tmp_path / "amfc.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
