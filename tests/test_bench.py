"""The benchmark report (JSON → CSV, ratios) and the timed steps (the controllers' own arithmetic).

No benchmark runs here and nothing is timed: pytest-benchmark's JSON is a small fixture.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from amfc_pin.bench import runner as bench
from amfc_pin.bench.cases import BENCH_ROBOTS, step_case
from amfc_pin.bench.runner import COLUMNS, rows_from_json
from amfc_pin.control import registry
from amfc_pin.errors import AmfcPinError
from amfc_pin.opcount.count import build_controllers, count_step, sample_inputs
from amfc_pin.opcount.dynamics import chain_from_model
from amfc_pin.plant.arms import load_robot

ROBOT_N = {"puma600": 3, "ur5": 6}
REFERENCE_MODEL = "amfc-reference-model"
STEP_CONTROLLERS = registry.step_names()


def entry(kind: str, robot: str, controller: str, median_s: float, **extra: object) -> dict:
    """One benchmark as pytest-benchmark 5 writes it (only the fields the report reads, plus a few)."""
    return {
        "group": f"{kind}-{robot}",
        "name": f"test_{kind}[{robot}-{controller}]",
        "extra_info": {"benchmark": kind, "robot": robot, "n": ROBOT_N[robot], "controller": controller, **extra},
        "stats": {"median": median_s, "iqr": median_s / 10, "rounds": 500, "iterations": 200, "mean": median_s},
    }


# Deliberately out of order: the report sorts by benchmark, n, controller.
FIXTURE = {
    "machine_info": {"cpu": {"brand_raw": "Test CPU"}, "python_version": "3.11.0"},
    "benchmarks": [
        entry("simulator", "puma600", "newton-euler", 0.0125, simulated_s=1.0, ts_s=1e-3),
        entry("step", "ur5", "newton-euler", 1.5e-6),
        entry("step", "puma600", "computed-torque", 2.0e-6),
        entry("step", "puma600", "amfc", 0.5e-6, multiplications=42, additions=33),
        entry("step", "ur5", "amfc", 0.6e-6),
        entry("step", "puma600", "newton-euler", 1.2e-6),
        entry("step", "puma600", REFERENCE_MODEL, 0.4e-6),
        entry("controller-step", "puma600", "amfc", 2.0e-6),
        entry("controller-step", "puma600", "newton-euler", 3.0e-6),
        entry("simulator", "puma600", "amfc", 0.0150, simulated_s=1.0),
    ],
}
# (benchmark, robot, controller, ratio to amfc, real-time factor), in report order (registry's step order).
EXPECTED = [
    ("step", "puma600", "amfc", 1.0, None),
    ("step", "puma600", REFERENCE_MODEL, 0.8, None),
    ("step", "puma600", "computed-torque", 4.0, None),
    ("step", "puma600", "newton-euler", 2.4, None),
    ("step", "ur5", "amfc", 1.0, None),
    ("step", "ur5", "newton-euler", 2.5, None),
    ("controller-step", "puma600", "amfc", 1.0, None),
    ("controller-step", "puma600", "newton-euler", 1.5, None),
    ("simulator", "puma600", "amfc", 1.0, 1 / 0.015),
    ("simulator", "puma600", "newton-euler", 0.0125 / 0.015, 80.0),
]


def test_rows_sorted_with_ratios_to_the_amfc_of_the_same_benchmark_and_robot() -> None:
    rows = rows_from_json(FIXTURE)
    assert [(r.benchmark, r.robot, r.controller) for r in rows] == [e[:3] for e in EXPECTED]
    for row, (*_, ratio, rtf) in zip(rows, EXPECTED, strict=True):
        assert row.ratio_to_amfc == pytest.approx(ratio, rel=1e-12)
        assert row.real_time_factor == (None if rtf is None else pytest.approx(rtf, rel=1e-12))
    first = rows[0]
    assert (first.n, first.rounds, first.iterations) == (3, 500, 200)
    assert (first.median_us, first.iqr_us) == (pytest.approx(0.5, rel=1e-12), pytest.approx(0.05, rel=1e-12))


def test_ratio_is_empty_without_an_amfc_row() -> None:
    rows = rows_from_json({"benchmarks": [entry("step", "ur5", "newton-euler", 1.5e-6)]})
    assert rows[0].ratio_to_amfc is None
    assert rows[0].fields()[COLUMNS.index("ratio_to_amfc")] is None


@pytest.mark.parametrize(
    ("report", "message"),
    [
        ({"benchmarks": []}, "no benchmarks"),
        ({}, "no benchmarks"),
        ({"benchmarks": [{"name": "test_x", "extra_info": {"robot": "ur5"}, "stats": {}}]}, "lacks extra_info"),
    ],
)
def test_bad_report_is_refused(report: dict, message: str) -> None:
    with pytest.raises(AmfcPinError, match=message):
        rows_from_json(report)


def fake_run(report: dict, returncode: int = 0, output: str = "", commands: bool = False):
    def run_pytest(benchmarks: Path, json_path: Path, progress, long_commands: bool = False) -> tuple[int, str]:
        assert (benchmarks / "test_steps.py").is_file()
        assert long_commands is commands
        if returncode == 0:
            json_path.write_text(json.dumps(report), encoding="utf-8")
        return returncode, output

    return run_pytest


def test_command_writes_the_csv_and_prints_the_table(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.setattr(bench, "run_pytest", fake_run(FIXTURE))
    out = tmp_path / "results" / "bench.csv"
    assert bench.command(out, quiet=False) == 0
    with out.open(newline="", encoding="utf-8") as handle:
        table = list(csv.reader(handle))
    assert tuple(table[0]) == COLUMNS
    assert table[0][:8] == [
        "benchmark",
        "robot",
        "n",
        "controller",
        "median_us",
        "iqr_us",
        "rounds",
        "ratio_to_amfc",
    ]
    # workers, runs_per_s, real_time_per_core: sweep rows only; step_us: simulating rows; case, runs, wall_s,
    # command_line: sweep and command rows
    none = [""] * 8
    assert table[1] == ["step", "puma600", "3", "amfc", "0.5", "0.05", "500", "1", "200", "", "42", "33", *none]
    assert table[4] == ["step", "puma600", "3", "newton-euler", "1.2", "0.12", "500", "2.4", "200", "", "", "", *none]
    assert table[-1] == [
        "simulator",
        "puma600",
        "3",
        "newton-euler",
        "12500",
        "1250",
        "500",
        "0.833333",
        "200",
        "80",
        "",
        "",
        "",
        "",
        "",
        "12.5",  # [µs] per sampling period: 12.5 ms for 1 s at Ts = 1 ms
        "",
        "",
        "",
        "",
    ]
    assert len(table) == 1 + len(EXPECTED)
    printed = capsys.readouterr()
    assert printed.err == ""  # not a terminal: no progress
    lines = printed.out.splitlines()
    assert lines[0] == "machine: Test CPU, Python 3.11.0"
    assert any(line.split()[:4] == ["step", "puma600", "3", "newton-euler"] and "2.40" in line for line in lines)
    (simulated,) = [line for line in lines if line.startswith("simulator") and "newton-euler" in line]
    assert simulated.split()[-2:] == ["12.50", "80.0×"]  # µs per step beside the real-time factor
    assert "median [µs/call]" in lines[1] and "µs/step" in lines[1]
    assert lines[-1] == f"wrote {out}"


def test_sweep_rows_report_runs_per_second_and_real_time_per_core() -> None:
    entry = {"name": "test_sweep[2]", "stats": {"median": 0.5, "iqr": 0.01, "rounds": 3},
             "extra_info": {"benchmark": "sweep", "robot": "puma600", "n": 3, "controller": "amfc", "workers": 2,
                            "runs": 100, "simulated_s": 400.0}}  # fmt: skip
    (row,) = rows_from_json({"benchmarks": [entry]})
    assert row.runs_per_s == pytest.approx(200.0)
    assert row.real_time_factor == pytest.approx(800.0)
    assert row.real_time_per_core == pytest.approx(400.0)
    assert row.fields()[COLUMNS.index("workers")] == 2


def test_the_two_sweep_rows_are_told_apart_by_their_workers_and_give_time_per_step() -> None:
    def sweep(workers: int, median: float) -> dict:
        return {"name": f"test_sweep[{workers}]", "stats": {"median": median, "iqr": 0.01, "rounds": 3},
                "extra_info": {"benchmark": "sweep", "robot": "puma600", "n": 3, "controller": "amfc",
                               "workers": workers, "runs": 100, "simulated_s": 400.0, "ts_s": 1e-3}}  # fmt: skip

    rows = rows_from_json({"benchmarks": [sweep(2, 0.5), sweep(1, 0.8)]})
    assert [row.workers for row in rows] == [1, 2]
    assert rows[0].step_us == pytest.approx(0.8e6 / 400_000)  # 400 s at 1 ms: 400 000 periods
    header, _, one, two = bench.format_table(rows).splitlines()
    workers = header.index("workers") + len("workers")
    assert one[:workers].split()[-1] == "1" and two[:workers].split()[-1] == "2"
    assert one.split()[-5:-3] == ["2.00", "500.0×"] and two.split()[-5:-3] == ["1.25", "800.0×"]
    assert one.split()[-1] == "0.800" and two.split()[-1] == "0.500"  # wall [s] of one batch
    assert (rows[0].wall_s, rows[0].runs) == (pytest.approx(0.8), 100)


def command_entry(case: str, median_s: float, line: str, workers: int = 1, controller: str = "all") -> dict:
    """A ``command`` benchmark as benchmarks/test_commands.py records it."""
    return {"name": f"test_{case}", "stats": {"median": median_s, "iqr": 0.01, "rounds": 5},
            "extra_info": {"benchmark": "command", "robot": "puma600", "n": 3, "controller": controller, "case": case,
                           "command_line": line, "workers": workers}}  # fmt: skip


def sweep_entry(case: str, workers: int, median_s: float, runs: int, controller: str = "all") -> dict:
    """A ``sweep`` benchmark of ``runs`` four-second runs, as benchmarks/test_sweep.py records it."""
    return {"name": f"test_sweep[{case}-{workers}]", "stats": {"median": median_s, "iqr": 0.01, "rounds": 2},
            "extra_info": {"benchmark": "sweep", "robot": "puma600", "n": 3, "controller": controller, "case": case,
                           "workers": workers, "runs": runs, "simulated_s": 4.0 * runs, "ts_s": 1e-3}}  # fmt: skip


def test_command_rows_give_their_command_line_wall_time_and_workers() -> None:
    floor = 'python -c "import numpy, pinocchio, numba"'
    simulate = "amfc-pin simulate --duration 4 --quiet"
    report = {"benchmarks": [command_entry("simulate", 1.25, simulate, controller="amfc"),
                             command_entry("tune", 61.5, "amfc-pin tune --budget 120 --workers 2", workers=2),
                             command_entry("import-floor", 0.95, floor)]}  # fmt: skip
    rows = rows_from_json(report)
    assert [r.case for r in rows] == ["import-floor", "simulate", "tune"]  # sorted by case after the kind
    assert [r.ratio_to_amfc for r in rows] == [None] * 3  # each command is its own case
    first, run, tune = rows
    assert (run.benchmark, run.wall_s, run.workers) == ("command", pytest.approx(1.25), 1)
    assert run.command_line == "amfc-pin simulate --duration 4 --quiet"
    assert (tune.wall_s, tune.workers, tune.real_time_factor, tune.runs) == (pytest.approx(61.5), 2, None, None)
    fields = dict(zip(COLUMNS, first.fields(), strict=True))
    assert fields["command_line"] == floor
    assert fields["case"] == "import-floor" and fields["wall_s"] == pytest.approx(0.95)
    lines = bench.format_table(rows).splitlines()
    assert lines[3].endswith("1.250  amfc-pin simulate --duration 4 --quiet")
    assert "command" in lines[0] and "wall [s]" in lines[0]


def test_sweeps_of_different_cases_keep_their_own_amfc_ratio() -> None:
    rows = rows_from_json({"benchmarks": [sweep_entry("robustness", 1, 10.0, 1620),
                                          sweep_entry("amfc-100", 1, 0.5, 100, controller="amfc"),
                                          sweep_entry("robustness", 2, 6.0, 1620)]})  # fmt: skip
    assert [(r.case, r.workers) for r in rows] == [("amfc-100", 1), ("robustness", 1), ("robustness", 2)]
    assert rows[0].ratio_to_amfc == 1.0
    assert rows[1].ratio_to_amfc is None  # the AMFC-only batch is another case: no ratio to it
    assert rows[2].real_time_per_core == pytest.approx(4.0 * 1620 / 6.0 / 2)


def test_command_without_out_only_prints(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.setattr(bench, "run_pytest", fake_run(FIXTURE))
    monkeypatch.chdir(tmp_path)
    assert bench.command(None, quiet=True) == 0
    assert list(tmp_path.iterdir()) == []
    assert "wrote" not in capsys.readouterr().out


def test_failed_benchmark_is_one_line_and_its_exit_code(monkeypatch, tmp_path, capsys) -> None:
    output = (
        "benchmarks/test_steps.py::test_step[ur5-amfc] FAILED\n"
        "=========================== short test summary info ============================\n"
        "FAILED benchmarks/test_steps.py::test_step[ur5-amfc] - AssertionError: amfc on ur5 after 110201 calls\n"
        "1 failed, 23 passed in 20.0s\n"
    )
    monkeypatch.setattr(bench, "run_pytest", fake_run(FIXTURE, returncode=1, output=output))
    out = tmp_path / "bench.csv"
    assert bench.command(out, quiet=True) == 1
    printed = capsys.readouterr()
    assert printed.out == ""
    assert printed.err.count("\n") == 1
    assert "exit code 1" in printed.err
    assert "FAILED benchmarks/test_steps.py::test_step[ur5-amfc] - AssertionError" in printed.err
    assert not out.exists()


def test_commands_flag_reaches_the_benchmarks(monkeypatch, tmp_path, capsys) -> None:
    from amfc_pin.cli.main import build_parser

    real_run = bench.run_pytest
    assert build_parser().parse_args(["bench", "--commands"]).commands is True
    assert build_parser().parse_args(["bench"]).commands is False
    monkeypatch.setattr(bench, "run_pytest", fake_run(FIXTURE, commands=True))
    assert bench.command(None, quiet=True, commands=True) == 0
    monkeypatch.setattr(bench, "run_pytest", fake_run(FIXTURE, commands=False))
    assert bench.command(None, quiet=True) == 0

    seen = []

    class Popen:  # pytest itself, replaced: the command line is what is checked
        def __init__(self, cmd, **kwargs) -> None:
            seen.append(cmd)
            self.stdout, self.returncode = iter(["collected 0 items\n"]), 0

        def __enter__(self):
            return self

        def __exit__(self, *exc) -> None:
            pass

    from amfc_pin.report.progress import Progress

    monkeypatch.setattr(bench.subprocess, "Popen", Popen)
    for flag in (False, True):
        real_run(tmp_path, tmp_path / "b.json", Progress("bench", quiet=True), flag)
    assert "--commands" not in seen[0] and seen[1][-1] == "--commands"
    assert seen[0] == seen[1][:-1]


def test_unwritable_out_is_refused_before_running(monkeypatch, tmp_path) -> None:
    def run_pytest(*args):
        raise AssertionError("the benchmarks ran")

    monkeypatch.setattr(bench, "run_pytest", run_pytest)
    (tmp_path / "bench.csv").mkdir()
    with pytest.raises(AmfcPinError, match="is a folder"):
        bench.command(tmp_path / "bench.csv", quiet=True)


def test_benchmarks_are_found_in_the_checkout_or_the_package(monkeypatch, tmp_path) -> None:
    from amfc_pin.plant import puma600

    assert (bench.benchmarks_path() / "test_steps.py").is_file()
    monkeypatch.setattr(puma600, "PACKAGE_DATA", tmp_path / "package")
    monkeypatch.setattr(puma600, "CHECKOUT", tmp_path / "checkout")
    with pytest.raises(AmfcPinError, match="no benchmarks folder"):
        bench.command(tmp_path / "bench.csv", quiet=True)
    assert not (tmp_path / "bench.csv").exists()
    (tmp_path / "checkout" / "benchmarks").mkdir(parents=True)
    (tmp_path / "checkout" / "benchmarks" / "conftest.py").write_text("", encoding="utf-8")
    assert bench.benchmarks_path() == tmp_path / "checkout" / "benchmarks"
    (tmp_path / "package" / "benchmarks").mkdir(parents=True)
    (tmp_path / "package" / "benchmarks" / "conftest.py").write_text("", encoding="utf-8")
    assert bench.benchmarks_path() == tmp_path / "package" / "benchmarks"  # the wheel's copy first


def test_the_model_and_the_benchmarks_are_at_the_top_of_a_checkout() -> None:
    root = Path(__file__).resolve().parents[1]
    if not (root / "pyproject.toml").is_file():
        pytest.skip("needs the source tree")
    from amfc_pin import puma600_urdf_path

    # From an editable install the package reads the checkout's copies; from a wheel (CI's install) its
    # own, which must be the same bytes.
    urdf, folder = puma600_urdf_path().resolve(), bench.benchmarks_path().resolve()
    assert urdf.read_bytes() == (root / "models" / "puma600.urdf").read_bytes()
    assert sorted(p.name for p in folder.glob("*.py")) == sorted(p.name for p in (root / "benchmarks").glob("*.py"))
    for path in folder.glob("*.py"):
        assert path.read_bytes() == (root / "benchmarks" / path.name).read_bytes(), path.name
    package = root / "amfc_pin"
    assert not list(package.rglob("*.urdf")) and not (package / "bench" / "benchmarks").exists()


# --- The timed steps are the controllers' steps ------------------------------------------------


@pytest.fixture(scope="module", params=BENCH_ROBOTS)
def arm(request):
    return load_robot(request.param)


@pytest.mark.parametrize("controller", STEP_CONTROLLERS)
def test_timed_step_computes_the_controllers_torque(arm, controller: str) -> None:
    case = step_case(arm, controller)
    assert (case.robot, case.n, case.controller) == (arm.name, arm.n, controller)
    # The controller itself, built and stepped apart from the case.
    ctrl = build_controllers(arm)["amfc" if controller == REFERENCE_MODEL else controller]
    inputs = sample_inputs(ctrl.trajectory)
    if controller == REFERENCE_MODEL:
        ctrl.trajectory.advance()
        expected = ctrl.trajectory.x
        # And the per-joint kernel against the matrix form of eq. (4); 1e-12 is rounding at |x| ≈ 3.
        model = ctrl.trajectory.model
        matrix_form = model.a_d @ inputs.x + model.b_d0 @ inputs.r + model.b_d1 @ inputs.r_next
        np.testing.assert_allclose(case.step(), matrix_form, rtol=0, atol=1e-12)
    else:
        expected = ctrl.step(0.0, inputs.q, inputs.qd)
    case.reset()
    result = case.step()
    np.testing.assert_array_equal(result, expected)
    np.testing.assert_array_equal(result, case.reference)
    assert np.all(np.isfinite(result)) and np.any(result != 0.0)
    case.check(result, 1)


@pytest.mark.parametrize("controller", STEP_CONTROLLERS)
def test_timed_step_computes_what_the_counted_step_computes(arm, controller: str) -> None:
    # The operation counts run the same step on counting scalars (the baselines' dynamics as
    # amfc_pin.dynamics' scalar loops, not Pinocchio); its float output must be the timed step's.
    controllers = build_controllers(arm)
    inputs = sample_inputs(controllers["amfc"].trajectory)
    _, counted = count_step(controller, controllers, chain_from_model(arm.model), inputs)
    case = step_case(arm, controller)
    case.reset()
    if controller in ("amfc", REFERENCE_MODEL):  # the same lines, compiled and not: bitwise
        np.testing.assert_array_equal(case.step(), counted)
    else:  # a second implementation of RNEA / CRBA: 1e-9 N·m, relative 1e-10, is rounding
        np.testing.assert_allclose(case.step(), counted, rtol=1e-10, atol=1e-9)


def test_amfc_step_integrates_at_every_call(arm) -> None:
    case = step_case(arm, "amfc")
    case.reset()
    results = [case.step().copy() for _ in range(50)]
    case.check(results[-1], 50)
    assert not np.array_equal(results[0], results[1])  # the integral gains moved
    with pytest.raises(AssertionError, match="after 49 calls"):
        case.check(results[-1], 49)  # one call missing would be caught
    case.reset()
    np.testing.assert_array_equal(case.step(), case.reference)


@pytest.mark.parametrize("controller", ["computed-torque", "newton-euler", REFERENCE_MODEL])
def test_stateless_steps_repeat(arm, controller: str) -> None:
    case = step_case(arm, controller)
    for _ in range(3):
        result = case.step()
    case.check(result, 3)
    np.testing.assert_array_equal(result, case.reference)


def test_computed_torque_and_newton_euler_agree(arm) -> None:
    # Two algorithms for the same inverse dynamics (CRBA + NLE vs RNEA); 1e-9 N·m is rounding.
    ct = step_case(arm, "computed-torque").step()
    ne = step_case(arm, "newton-euler").step()
    np.testing.assert_allclose(ct, ne, rtol=1e-10, atol=1e-9)


def test_unknown_step_is_refused(arm) -> None:
    with pytest.raises(AmfcPinError, match="accepted: amfc"):
        step_case(arm, "pid")


def test_pytest_benchmarks_times_them_from_a_checkout(tmp_path) -> None:
    """``pytest benchmarks/`` takes pytest-benchmark's options and times (the tests' --benchmark-disable stays out)."""
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    if not (root / "benchmarks" / "pytest.ini").is_file():
        pytest.skip("needs the source tree")
    report = tmp_path / "b.json"
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "benchmarks/test_simulator.py", "-k", "test_simulator and amfc and not arms",
         "-p", "no:cacheprovider", "-q", f"--benchmark-json={report}"],
        cwd=root, capture_output=True, text=True, timeout=600, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (entry,) = json.loads(report.read_text(encoding="utf-8"))["benchmarks"]
    assert entry["name"] == "test_simulator[amfc]"
    assert entry["stats"]["rounds"] > 1  # timed, not the single smoke call of --benchmark-disable


# --- The README's speed table, from one bench.csv -------------------------------------------------


def readme_tables():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "tools" / "readme_tables.py"
    if not path.is_file():
        pytest.skip("needs the source tree")
    spec = importlib.util.spec_from_file_location("readme_tables", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def speed_table(monkeypatch, tmp_path, benchmarks: list[dict]) -> list[list[str]]:
    """The speed table's rows (cells) made from the bench.csv that ``bench.command`` writes for ``benchmarks``."""
    tables = readme_tables()
    monkeypatch.setattr(bench, "run_pytest", fake_run({"benchmarks": benchmarks}))
    assert bench.command(tmp_path / "results" / "bench.csv", quiet=True) == 0
    monkeypatch.setattr(tables, "DOCS", tmp_path)
    lines = tables.speed().splitlines()
    assert lines[:2] == ["| target | measured | |", "|---|---|---|"]
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in lines[2:]]
    assert [row[0] for row in rows] == list(tables.SPEED_TARGETS)  # one row per target, always
    return rows


def test_speed_table_marks_each_target_from_one_bench_run(monkeypatch, tmp_path, capsys) -> None:
    floor = 'python -c "import numpy, pinocchio, numba"'
    rows = speed_table(monkeypatch, tmp_path, [
        entry("simulator", "puma600", "amfc", 1 / 160, simulated_s=1.0),  # 160× real time
        entry("simulator", "puma600", "slotine-li", 1 / 120, simulated_s=1.0),
        entry("simulator-floor", "puma600", "none", 1 / 190, simulated_s=1.0, case="held torque"),
        entry("simulator-floor", "puma600", "none", 1 / 260, simulated_s=1.0, case="aba only"),
        sweep_entry("robustness", 1, 10.0, 1620),  # 162 runs/s, 648× per core
        entry("compiled-loop", "puma600", "amfc", 0.2, simulated_s=160.0, workers=1, case="pool"),  # 800×
        entry("compiled-loop", "puma600", "amfc", 0.25, simulated_s=320.0, workers=2, case="pool"),  # 640× per core
        sweep_entry("robustness", 2, 5.5, 1620),  # 294.5 runs/s (shown 295), 1.82×; 589× per core
        sweep_entry("mixed-90 in-process", 1, 1.2, 90),
        sweep_entry("mixed-90 default", 2, 0.7, 90),
        command_entry("tune", 95.0, "amfc-pin tune …", workers=2),
        command_entry("evaluate", 20.0, "amfc-pin evaluate …", workers=2),
        command_entry("simulate", 1.0, "amfc-pin simulate --duration 4 --quiet"),
        command_entry("import-floor", 0.9, floor),
    ])  # fmt: skip
    capsys.readouterr()
    assert [row[2] for row in rows] == ["**not met**", "met", "**not met**", "met", "met", "met", "met"]
    tune, evaluate, per_core, scaling, cold, simulate, end_to_end = (row[1] for row in rows)
    assert (tune, evaluate) == ("95.0 s", "20.0 s")
    assert per_core.startswith("589× per core") and "1620 runs" in per_core
    # the same sweep's figure per core alone, and the machine's own scaling without Dask
    assert per_core.endswith("; on 1 worker 648×; the AMFC's compiled loop in a process pool, no Dask: 800× in one"
                             " process, 640× per core in two at once)")  # fmt: skip
    assert scaling == "295 runs/s on 2, 162 on 1: 1.82× (1620 runs)"
    assert cold.startswith("0.700 s on the default (2 workers") and cold.endswith("1.200 s in-process: 0.58×")
    # the floor rows say what is left without a control law; they are no controller's range, nor in the scaling table
    assert simulate == ("160× (AMFC; 120-160× over the controllers); without a control law 190× (a held torque),"
                        " and the path's four `pinocchio.aba` calls a period alone 260×")  # fmt: skip
    tables = readme_tables()
    monkeypatch.setattr(tables, "DOCS", tmp_path)
    assert "none" not in tables.scaling() and "`slotine-li`" in tables.scaling()
    assert end_to_end == "1.00 s, the floor 0.90 s: +0.10 s"


def test_the_runs_table_gives_each_targets_range_and_how_many_runs_met_it(monkeypatch, tmp_path, capsys) -> None:
    tables = readme_tables()
    runs = {  # where each run's bench.csv goes: the reported one, then two others of its hour
        tmp_path / "results" / "bench.csv": (95.0, 1.0, 0.9),
        tmp_path / "results" / "bench-runs" / "bench-1.csv": (60.0, 0.95, 0.9),
        tmp_path / "results" / "bench-runs" / "bench-2.csv": (70.0, 1.3, 0.9),
    }
    for path, (tune_s, simulate_s, floor_s) in runs.items():
        monkeypatch.setattr(bench, "run_pytest", fake_run({"benchmarks": [
            command_entry("tune", tune_s, "amfc-pin tune …", workers=2),
            command_entry("simulate", simulate_s, "amfc-pin simulate --duration 4 --quiet"),
            command_entry("import-floor", floor_s, "python -c …"),
        ]}))  # fmt: skip
        assert bench.command(path, quiet=True) == 0
    monkeypatch.setattr(tables, "DOCS", tmp_path)
    capsys.readouterr()
    lines = tables.speed_runs().splitlines()
    assert lines[:2] == ["| target | over 3 runs | met in |", "|---|---|---|"]
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in lines[2:]]
    assert [row[0] for row in rows] == list(tables.SPEED_TARGETS)
    assert rows[0][1:] == ["60.0 s to 95.0 s", "2 of 3"]  # 95 s is over the 90 s
    assert rows[1][1:] == ["—", "not measured"]
    assert rows[-1][1:] == ["+0.05 s to +0.40 s", "2 of 3"]  # 0.40 s over the floor is more than 0.15 s


def test_speed_table_says_what_a_run_did_not_measure(monkeypatch, tmp_path, capsys) -> None:
    rows = speed_table(monkeypatch, tmp_path, [
        entry("simulator", "puma600", "amfc", 1 / 100, simulated_s=1.0),
        sweep_entry("robustness", 1, 4.0, 1620),
        sweep_entry("robustness", 2, 3.0, 1620),  # 1.33×: not met; 1080× per core: met
        sweep_entry("mixed-90 in-process", 1, 0.5, 90),
        sweep_entry("mixed-90 default", 2, 1.5, 90),  # the cluster's start costs more than the runs
        command_entry("simulate", 1.2, "amfc-pin simulate --duration 4 --quiet"),
        command_entry("import-floor", 0.9, "python -c …"),
    ])  # fmt: skip
    capsys.readouterr()
    assert [row[1:] for row in rows[:2]] == [["—", "not measured"]] * 2  # tune and evaluate: bench --commands
    assert [row[2] for row in rows[2:]] == ["met", "**not met**", "**not met**", "**not met**", "**not met**"]
    assert rows[-1][1] == "1.20 s, the floor 0.90 s: +0.30 s"
    assert rows[-2][1] == "100× (AMFC; 100-100× over the controllers)"  # no floor rows: nothing said of them


def test_a_simulate_faster_than_the_import_floor_shows_its_gap_signed(monkeypatch, tmp_path, capsys) -> None:
    # the two are timed a second apart on a shared machine: the whole run can come in under the bare import
    simulate = command_entry("simulate", 0.51, "amfc-pin simulate --duration 4 --quiet")
    rows = speed_table(monkeypatch, tmp_path, [simulate, command_entry("import-floor", 0.64, "python -c …")])
    capsys.readouterr()
    assert rows[-1][1:] == ["0.51 s, the floor 0.64 s: -0.13 s", "met"]


@pytest.mark.parametrize(("default_s", "verdict"), [(0.318, "met"), (0.322, "**not met**")])
def test_a_default_slower_only_within_the_rounds_spread_is_no_slower(
    monkeypatch, tmp_path, capsys, default_s: float, verdict: str
) -> None:
    # Both on one worker, in-process: the same code, timed with a spread (IQR) of 0.01 s each.
    rows = speed_table(monkeypatch, tmp_path, [sweep_entry("mixed-90 in-process", 1, 0.310, 90),
                                               sweep_entry("mixed-90 default", 1, default_s, 90)])  # fmt: skip
    capsys.readouterr()
    cold = rows[4]
    assert cold[2] == verdict
    assert ("the gap within the rounds' IQR, 10.0 ms" in cold[1]) == (verdict == "met"), cold[1]


def test_a_default_on_a_cluster_gets_no_allowance_for_the_spread(monkeypatch, tmp_path, capsys) -> None:
    rows = speed_table(monkeypatch, tmp_path, [sweep_entry("mixed-90 in-process", 1, 0.310, 90),
                                               sweep_entry("mixed-90 default", 2, 0.318, 90)])  # fmt: skip
    capsys.readouterr()
    assert rows[4][2] == "**not met**"
