"""The held-out verdict's labels and statistics: scenario classes, failed runs, intervals, paired tests, delays."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from amfc_pin.control import registry
from amfc_pin.errors import AmfcPinError
from amfc_pin.plant.drive import RATED_TORQUE_NM
from amfc_pin.study import evaluate as ev
from amfc_pin.study.batch import run_one
from amfc_pin.study.feasibility import FAILURE_ERROR_DEG, FAILURE_TORQUE_FACTOR, run_failed, scenario_class
from amfc_pin.study.result import RunResult
from amfc_pin.study.spec import JointMetrics, RunSpec
from amfc_pin.study.statistics import bootstrap_interval, paired_test

from inprocess import run as run_inprocess

RATED = tuple(RATED_TORQUE_NM)


def planted(error_deg: float, torque_nm: float, controller: str = "pd-gravity", delay: int = 0) -> RunResult:
    """A completed run (status ok) whose joint 3 reaches ``error_deg`` [deg] and ``torque_nm`` [N·m]."""
    spec = RunSpec(controller, torque_limit=RATED, delay=delay)
    metrics = [JointMetrics(0.1, 0.05, 10.0), JointMetrics(0.2, 0.1, 20.0), JointMetrics(error_deg, 1.0, torque_nm)]
    return RunResult.from_metrics(spec, metrics, saturated_fraction=0.0)


def held(payload: float, need: tuple[float, ...], delay: int = 0) -> ev.Scenario:
    motion = RunSpec("amfc").motion()
    step = ev.Motion("m01", tuple(motion.start), tuple(motion.goal), 3.0)
    return ev.Scenario(step, payload, "ideal", need, ev.feasible(np.array(need), RATED), delay=delay)


def test_the_failure_bound_catches_a_planted_237_degree_run() -> None:
    # A run that stays inside the simulator's |q| bound (status ok) at 237° and 2.2e5 N·m: no tracking at all.
    run = planted(237.0, 2.2e5)
    assert run.status == "ok" and run.per_joint_metrics() is not None
    assert ev.result_failed(run)
    assert ev.result_failed(planted(237.0, 50.0))  # the error bound alone
    assert ev.result_failed(planted(1.0, 2.2e5))  # the torque bound alone: 2.2e5 N·m > 10 × 89.4 N·m
    assert not ev.result_failed(planted(0.999 * FAILURE_ERROR_DEG, 0.999 * FAILURE_TORQUE_FACTOR * RATED[2]))
    assert ev.result_failed(RunResult.from_metrics(RunSpec("pd-gravity"), None, message="at t = 1 s"))
    # Without a limit only the error bound applies.
    assert not run_failed(False, 10.0, np.array([1e9, 1e9, 1e9]), None)


def test_evaluation_rows_are_the_metrics_and_a_compiled_divergence_keeps_its_status() -> None:
    ok = run_one(RunSpec("pd-gravity", duration=0.1))
    assert ev.tracking(ok) == ok.metrics()
    design = dataclasses.replace(registry.get("slotine-li").default_design(), k_d=2000.0)  # past panda's sampled bound
    lost = run_one(RunSpec("slotine-li", robot="panda", duration=0.1, design=design))
    assert lost.engine == "compiled" and lost.diverged
    rows, metrics = ev.tracking(lost), lost.metrics()
    at = f"t = {lost.diverged_time:.4f} s: joint {lost.diverged_joint}"
    assert [row.status for row in rows] == [f"diverged: simulation diverged at {at} (compiled loop)"] * lost.n
    assert metrics[0].status.startswith(f"diverged: simulation diverged at {at} state is not finite")
    assert [dataclasses.replace(r, status="") for r in rows] == [dataclasses.replace(m, status="") for m in metrics]


def test_the_failed_run_is_counted_and_not_averaged_in() -> None:
    cases = [held(p, (10.0, 20.0, 30.0)) for p in (1.0, 2.0, 3.0, 4.0)]
    runs = [planted(1.0, 50.0), planted(2.0, 50.0), planted(3.0, 50.0), planted(237.0, 2.2e5)]
    (row,) = ev.summarize(runs, cases, ["pd-gravity"])
    assert (row.runs, row.failed, row.diverged, row.scored) == (4, 1, 0, 3)
    assert row.scenario_class == "feasible" and row.delay == 0
    assert row.median_max_error_deg == 2.0 and row.worst_max_error_deg == 3.0  # over the three that did not fail
    assert row.peak_torque_nm == 50.0
    assert row.median_ci_low <= 2.0 <= row.median_ci_high and row.worst_ci_high == 3.0


def test_a_real_run_past_the_error_bound_fails_though_it_did_not_diverge() -> None:
    # PD + gravity (tuned) with a measurement delay of 3 samples, no torque limit: |q| stays under the
    # simulator's bound, so the run completes, but its error passes the 90° bound (about 208° on joint 3).
    designs, _ = ev.tuned_designs()
    result = run_one(RunSpec("pd-gravity", "step", 0.0, design=designs["pd-gravity"], delay=3))
    assert not result.diverged
    metrics = result.per_joint_metrics()
    worst = max(m.max_error_deg for m in metrics)
    assert worst > FAILURE_ERROR_DEG
    assert run_failed(False, worst, np.array([m.max_abs_torque_nm for m in metrics]), None)


@pytest.mark.parametrize(
    ("share", "label"),
    [(0.5, "feasible"), (0.8, "feasible"), (0.8001, "marginal"), (1.0, "marginal"), (1.0001, "infeasible")],
)
def test_scenario_classes_at_their_bounds(share: float, label: str) -> None:
    need = np.array([0.1, share, 0.2]) * np.array(RATED)  # joint 2 decides
    assert scenario_class(need, RATED) == label
    assert held(1.0, tuple(need)).scenario_class == label
    assert held(1.0, tuple(need)).feasible == (label == "feasible")


def test_the_paired_rows_drop_failed_pairs_and_count_them() -> None:
    cases = [held(p, (10.0, 20.0, 30.0)) for p in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)]
    amfc = [planted(e, 50.0, "amfc") for e in (1.0, 2.0, 3.0, 4.0, 237.0, 237.0)]
    other = [planted(e, 50.0) for e in (2.0, 3.0, 5.0, 7.0, 1.0, 237.0)]
    (row,) = ev.paired([*amfc, *other], cases, ["amfc", "pd-gravity"])
    counts = (row.scenarios, row.pairs, row.amfc_only_failed, row.baseline_only_failed, row.both_failed)
    assert counts == (6, 4, 1, 0, 1)
    expected = paired_test([1.0, 2.0, 3.0, 4.0], [2.0, 3.0, 5.0, 7.0])
    assert row.median_difference_deg == expected.median_difference == -1.5
    assert row.p_value == expected.p_value and row.amfc_better == 4
    assert ev.paired([*other, *other], cases, ["pd-gravity", "passivity"]) == []  # no AMFC, nothing paired


def test_summary_intervals_are_the_seeded_bootstrap_and_reproducible() -> None:
    errors = [0.5, 1.2, 0.9, 3.1, 0.7, 2.2, 1.7]
    cases = [held(float(p), (10.0, 20.0, 30.0)) for p in range(len(errors))]
    runs = [planted(e, 50.0) for e in errors]
    first, again = ev.summarize(runs, cases, ["pd-gravity"]), ev.summarize(runs, cases, ["pd-gravity"])
    assert first == again
    median, worst = bootstrap_interval(errors, "median"), bootstrap_interval(errors, "worst")
    (row,) = first
    assert (row.median_ci_low, row.median_ci_high) == (median.low, median.high)
    assert (row.worst_ci_low, row.worst_ci_high) == (worst.low, worst.high)
    assert row.median_ci_low < row.median_max_error_deg < row.median_ci_high


@pytest.mark.parametrize("bad", [[-1], [4000], [0, 0], [], [True], [1.5]])
def test_bad_delays_are_refused_in_one_line(bad: list[object]) -> None:
    with pytest.raises(AmfcPinError, match="delays takes") as info:
        ev.check_delays(bad)
    assert "\n" not in str(info.value) and "e.g. 0,1" in str(info.value)


@pytest.mark.parametrize("text", ["1,x", "0,,1", "-1", "0,0", "4000"])
def test_the_delays_flag_refuses_in_one_line(tmp_path: Path, text: str) -> None:
    run = run_inprocess("evaluate", "--delays", text, "--out", "e", cwd=tmp_path)
    assert run.returncode == 2
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert any("--delays" in line for line in lines[-1:]), run.stderr
    assert not (tmp_path / "e").exists()


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_evaluate_writes_the_same_bytes_on_one_and_two_workers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Three real runs of the paper's step, their needs planted one per class, x two delays x two
    # controllers = 12 runs: enough for the two-worker cluster (8 or more runs).
    shares = {"feasible": 0.5, "marginal": 0.9, "infeasible": 1.2}
    few = [held(p, tuple(share * np.array(RATED))) for p, share in zip((1.0, 4.0, 7.5), shares.values(), strict=True)]
    kinds = {case.scenario_class for case in few}
    assert kinds == set(shares)
    monkeypatch.setattr(ev, "scenarios", lambda drives, robot: few)
    outputs = {}
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        run = run_inprocess("evaluate", "--controllers", "amfc,pd-gravity", "--drives", "ideal", "--workers", workers,
                            "--out", str(out), "--quiet", cwd=tmp_path)  # fmt: skip
        assert run.returncode == 0, run.stderr
        outputs[workers] = {n: (out / n).read_bytes() for n in ("evaluation.csv", "summary.csv", "paired.csv")}
    assert outputs["1"] == outputs["2"]
    rows = read_rows(tmp_path / "w1" / "evaluation.csv")
    assert {r["delay"] for r in rows} == {"0", "1"}
    assert {r["scenario_class"] for r in rows} == kinds
    assert {r["failed"] for r in rows} <= {"true", "false"}
    summary = read_rows(tmp_path / "w1" / "summary.csv")
    assert list(summary[0]) == list(ev.SUMMARY_COLUMNS)
    assert all(int(r["runs"]) == int(r["failed"]) + int(r["scored"]) for r in summary)
    assert len(summary) == 2 * 2 * len(kinds)  # controllers x delays x classes present
    paired = read_rows(tmp_path / "w1" / "paired.csv")
    assert {r["controller"] for r in paired} == {"pd-gravity"} and len(paired) == 2 * len(kinds)


def test_the_delay_reaches_the_run() -> None:
    case = dataclasses.replace(held(1.0, (10.0, 20.0, 30.0)), delay=1)
    assert case.spec("amfc").delay == 1 and case.name == "m01-1kg-ideal-delay1"
    assert held(1.0, (10.0, 20.0, 30.0)).name == "m01-1kg-ideal"


def test_the_amfc_at_delay_1_diverges_or_not_by_its_gains() -> None:
    # The delay-gains map's setting (the paper's step, 5 kg, no limit, delay 1): the law with F = 100,
    # F' = 5 is stable; the same law with F = 10^4, or with F' = 40, diverges, and so does the paper's
    # F = 5000 (F' = 10). Without the delay every one of them is stable.
    stable = dataclasses.replace(registry.get("amfc").default_design(), f=100.0, f_prime=5.0)
    for changes, diverged in (({}, False), ({"f": 1e4}, True), ({"f_prime": 40.0}, True),
                              ({"f": 5000.0, "f_prime": None}, True)):  # fmt: skip
        spec = RunSpec("amfc", "step", 5.0, design=dataclasses.replace(stable, **changes), delay=1)
        assert run_one(spec).diverged == diverged, changes
        assert not run_one(spec.replace(delay=0)).diverged, changes  # stable without the delay
