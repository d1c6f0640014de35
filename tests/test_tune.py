"""The tuning protocol: disjoint scenario splits, a robust objective, sampled-loop boxes, the validation choice."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio
import pytest

from amfc_pin.control import registry
from amfc_pin.errors import AmfcPinError
from amfc_pin.plant.drive import RATED_TORQUE_NM
from amfc_pin.study import evaluate, tune
from amfc_pin.study.batch import run_many
from amfc_pin.study.feasibility import FAILURE_ERROR_DEG
from amfc_pin.study.result import RunResult
from amfc_pin.study.spec import JointMetrics, RunSpec, build_controller

from cli_helpers import cli, run_cli

if TYPE_CHECKING:
    from conftest import Study


def keys(robot: str, split: str) -> set[tuple[tuple[float, ...], tuple[float, ...], float]]:
    """(start [rad], goal [rad], payload [kg]) of every scenario of ``split``."""
    return {(m.start, m.goal, p) for m in evaluate.motions(robot, split) for p in evaluate.held_out_payloads(robot)}


@pytest.mark.parametrize("robot", ["puma600", "ur5"])
def test_train_validation_and_test_splits_share_no_scenario(robot: str) -> None:
    found = {split: keys(robot, split) for split in evaluate.SPLITS}
    for a, b in (("train", "validation"), ("train", "test"), ("validation", "test")):
        assert not found[a] & found[b], (a, b)
    poses = {split: {pose for m in evaluate.motions(robot, split) for pose in (m.start, m.goal)} for split in found}
    assert not poses["train"] & poses["test"] and not poses["validation"] & poses["test"]
    sizes = {split: len(evaluate.motions(robot, split)) for split in found}
    assert sizes["train"] == 5 and sizes["validation"] == 8
    assert sizes["test"] == (24 if robot == "puma600" else 12)  # the stated choices: 24 on the PUMA, 12 elsewhere


def test_the_test_split_is_the_held_out_set_and_one_seed_would_overlap(monkeypatch: pytest.MonkeyPatch) -> None:
    test = evaluate.motions()
    assert [m.name for m in test] == [f"m{i:02d}" for i in range(1, 25)]
    assert evaluate.SPLIT_SEEDS["test"] == evaluate.MOTION_SEED == 1986
    evaluate.motions("puma600", "validation")  # (drawn with their true torques, before the stand-in below)
    with monkeypatch.context() as patched:  # the scenarios, not their torques (each an inverse-dynamics sweep)
        patched.setattr(evaluate, "nominal_peak_torque", lambda spec: np.zeros(3))
        assert evaluate.scenarios() == evaluate.scenarios(split="test") != evaluate.scenarios(split="validation")
    # The disjointness check can fail: the training split drawn from the test's seed shares its scenarios.
    # (Drawn as motions() draws a split, past its cache, which stays as it was for the other tests.)
    monkeypatch.setitem(evaluate.SPLIT_SEEDS, "train", evaluate.MOTION_SEED)
    drawn = evaluate._draw_motions("puma600", "train")
    monkeypatch.undo()
    assert len(drawn) == len(evaluate.motions("puma600", "train"))
    payloads = evaluate.held_out_payloads("puma600")
    assert {(m.start, m.goal, p) for m in drawn for p in payloads} <= keys("puma600", "test")
    assert not keys("puma600", "train") & keys("puma600", "test")


def test_a_split_that_is_not_one_is_refused_and_tune_never_draws_the_test_split() -> None:
    with pytest.raises(AmfcPinError, match="unknown scenario split 'holdout'; accepted: train, validation, test"):
        evaluate.motions(split="holdout")
    with pytest.raises(AmfcPinError, match="test split is held out"):
        tune.cases(RunSpec("amfc"), "test")


def test_tune_runs_no_test_scenario(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Spy on the batch runner: every run tune asks for is a training or validation scenario.

    The study writes its tuned.json itself, and ``--designs FILE`` reads back the designs it chose.
    """
    seen = []
    real = tune.run_many

    def spy(specs, *args, **kwargs):  # type: ignore[no-untyped-def]
        specs = list(specs)
        seen.extend(specs)
        return real(specs, *args, **kwargs)

    monkeypatch.setattr(tune, "run_many", spy)
    base = RunSpec("amfc", torque_limit=RATED_TORQUE_NM, duration=0.5)  # the protocol is under test: short runs
    study = tune.plan(["pd-gravity", "computed-torque"], base, budget=10).run(workers=1)
    assert len(seen) == 2 * 10 * len(study.plan.training) + 2 * 2 * len(study.plan.validation)
    ran = {(tuple(s.start), tuple(s.goal), s.payload) for s in seen}
    assert ran == keys("puma600", "train") | keys("puma600", "validation")
    assert not ran & keys("puma600", "test")
    command = "amfc-pin tune --controller pd-gravity,computed-torque --budget 10"
    written = study.write_tuned_json(tmp_path / "new" / "tuned.json", command)
    assert written.read_bytes() == study.tuned_json(command)
    assert evaluate.read_design_values(str(written)) == {name: c.values for name, c in study.chosen.items()}
    assert [p.name for p in written.parent.iterdir()] == ["tuned.json"]  # no temporary left beside it


def run(error_deg: float | None, saturated: float = 0.0, torque_nm: float = 50.0) -> RunResult:
    """A made-up run: three joints, the first with ``error_deg`` (None: diverged)."""
    spec = RunSpec("amfc")
    if error_deg is None:
        return RunResult.from_metrics(spec, None, message="planted")
    metrics = [JointMetrics(error_deg, 0.0, torque_nm), JointMetrics(0.01, 0.0, 1.0), JointMetrics(0.01, 0.0, 1.0)]
    return RunResult.from_metrics(spec, metrics, saturated_fraction=saturated)


def case(label: str, need: float = 0.0) -> tune.Case:
    return tune.Case(evaluate.Motion("t01", (0.0,) * 3, (1.0,) * 3, 3.0), 1.0, label, need)


def test_objective_is_the_mean_over_feasible_scenarios_with_graded_penalties() -> None:
    limit = RATED_TORQUE_NM
    cases = [case("feasible"), case("feasible"), case("marginal"), case("infeasible", need=0.03)]
    # Saturation beyond the reference's own need only: the infeasible one needs 3 % and saturates 5 %.
    got = tune.score([run(1.0), run(3.0, 0.01), run(40.0), run(50.0, 0.05)], cases, limit)
    assert got.mean_max_error_deg == pytest.approx(2.0)  # the feasible two; the others are not tracking questions
    assert got.excess_saturation == pytest.approx((0.01 + 0.02) / 4)
    assert got.objective == pytest.approx(2.0 + tune.SATURATION_WEIGHT * 0.03 / 4)
    assert (got.failed_runs, got.diverged_runs, got.runs, got.status) == (0, 0, 4, "ok")
    # Saturating less than the reference needs earns nothing.
    assert tune.score([run(1.0), run(3.0), run(40.0), run(50.0, 0.01)], cases, limit).excess_saturation == 0.0
    # One scenario cannot dominate: a 500° run counts at the failure bound, plus its share of the failure weight.
    wild = tune.score([run(1.0), run(500.0), run(40.0), run(50.0)], cases, limit)
    assert wild.mean_max_error_deg == pytest.approx((1.0 + FAILURE_ERROR_DEG) / 2)
    assert wild.objective == pytest.approx((1.0 + FAILURE_ERROR_DEG) / 2 + tune.FAILED_WEIGHT / 4)
    assert wild.status == "failed" and wild.worst_max_error_deg == FAILURE_ERROR_DEG
    # A commanded torque past 10× rated fails the run, even on an infeasible scenario.
    windup = tune.score([run(1.0), run(3.0), run(40.0), run(5.0, torque_nm=11 * limit[0])], cases, limit)
    assert windup.failed_runs == 1 and windup.mean_max_error_deg == pytest.approx(2.0)
    # Divergence: large and finite, and ranked by how many runs diverged.
    one = tune.score([run(1.0), run(None), run(40.0), run(50.0)], cases, limit)
    two = tune.score([run(None), run(None), run(40.0), run(50.0)], cases, limit)
    assert math.isfinite(two.objective) and one.objective > 1e5 > wild.objective and two.objective > one.objective
    assert one.status == "diverged" and one.peak_torque_nm == 50.0


def test_a_tuning_without_a_feasible_training_scenario_is_refused() -> None:
    base = RunSpec("amfc", torque_limit=(5.0, 5.0, 5.0))
    with pytest.raises(AmfcPinError, match=r"none of the 15 training scenarios is feasible under torque limit 5 5 5"):
        tune.plan(["pd-gravity"], base, budget=10)
    with pytest.raises(AmfcPinError, match="unknown controller 'nope'; accepted: amfc"):
        tune.plan(["amfc", "nope"], RunSpec("amfc"), budget=10)
    with pytest.raises(AmfcPinError, match="budget must be an integer ≥ 10 designs, got 9"):
        tune.plan(["amfc"], RunSpec("amfc"), budget=9)


def worst_sampled_rate(spec: RunSpec, paths: list[evaluate.Motion]) -> float:
    """max Ts·|λ(M(q)⁻¹ K_D)| along ``paths``, K_D as the built controller holds it (non-symmetric eigvals)."""
    gains = np.asarray(build_controller(spec).law.constants)[1]  # [N·m·s/rad] per joint, after the gain rule
    plant = spec.replace(payload=0.0).plant()[0]
    data = plant.createData()
    worst = 0.0
    for m in paths:
        for share in np.linspace(0.0, 1.0, tune.PATH_POINTS):
            q = np.asarray(m.start) + share * (np.asarray(m.goal) - np.asarray(m.start))
            mass = pinocchio.crba(plant, data, q)
            mass = np.triu(mass) + np.triu(mass, 1).T
            worst = max(worst, float(np.max(np.abs(np.linalg.eigvals(np.linalg.solve(mass, np.diag(gains)))))))
    return spec.ts * worst


@pytest.mark.parametrize("robot", ["puma600", "ur5", "panda"])
def test_the_box_top_puts_the_sampled_loop_at_the_stated_bound(robot: str) -> None:
    base = RunSpec("pd-gravity", robot=robot)
    paths = tune.paths(base)
    box = tune.search_box("pd-gravity", base, paths)
    top = box["k_d"][1]
    assert top < registry.get("pd-gravity").tunables()["k_d"][1]  # the cut binds on every arm
    # The PD+gravity law holds (K_p, K_d) per joint, scaled by the gain rule: an independent path to the same b.
    design = dataclasses.replace(registry.get("pd-gravity").default_design(), k_d=top)
    assert worst_sampled_rate(base.replace(design=design), paths) == pytest.approx(tune.SAMPLING_BOUND, rel=1e-9)
    assert tune.search_box("computed-torque", base, paths)["k_v"][1] == pytest.approx(tune.SAMPLING_BOUND / base.ts)


def test_the_box_keeps_slotine_li_stable_on_panda() -> None:
    """Every Slotine-Li gain at its box top runs on panda at Ts = 1 ms; the declared K_D top diverges within 32 ms."""
    base = RunSpec("slotine-li", robot="panda", duration=0.3)  # no torque limit: the sampled loop alone
    plan = tune.plan(["slotine-li"], base, budget=10)
    box = plan.boxes["slotine-li"]
    default = registry.get("slotine-li").default_design()
    tops = dataclasses.replace(default, **{name: high for name, (_, high) in box.items()})
    declared = dataclasses.replace(tops, k_d=registry.get("slotine-li").tunables()["k_d"][1])
    for scenario in (plan.training[0], plan.training[-1]):
        (ran,) = run_many([scenario.spec(base, "slotine-li", tops)])
        assert not ran.diverged, ran.message
        assert max(m.max_error_deg for m in ran.per_joint_metrics()) < 1.0  # [deg] tracking, not merely bounded
        # The check can fail: with the declared top (K_D = 2000), the same run diverges at once.
        (lost,) = run_many([scenario.spec(base, "slotine-li", declared)])
        assert lost.diverged and lost.diverged_time < 0.032


def test_box_edges_name_the_gains_within_one_percent_of_a_bound() -> None:
    box = {"a": (1.0, 100.0), "b": (10.0, 1000.0), "c": (0.1, 10.0)}
    assert tune.box_edges({"a": 1.0, "b": 100.0, "c": 9.9}, box) == ("a:low", "c:high")  # 9.9: 0.2 % of the width
    assert tune.box_edges({"a": 1.1, "b": 10.0 * 1.04, "c": 1.0}, box) == ("b:low",)  # 1.1 is 2 % in, 1.04 0.85 %
    assert tune.box_edges({"a": 10.0, "b": 100.0, "c": 1.0}, box) == ()


def read(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.mark.slow
def test_tune_writes_the_same_bytes_on_one_and_two_workers_and_ships_the_validated_choice(tuned: Study) -> None:
    # The session's tune on one worker (conftest.py: in this process, no cluster) and the same on a
    # LocalCluster of 2, from the console script; each controller goes on into a second generation.
    folder, one, two = tuned.folder, tuned.run, tuned.two
    assert one.returncode == two.returncode == 0, one.stderr + two.stderr
    for name in ("tune.csv", "validation.csv", "tuned.json"):
        assert (folder / "one" / name).read_bytes() == (folder / "two" / name).read_bytes(), name
    names = tuned.args[tuned.args.index("--controller") + 1].split(",")
    budget = int(tuned.args[tuned.args.index("--budget") + 1])
    per_generation = {name: math.ceil(tune.POPULATION / len(gains)) * len(gains)
                      for name in names for gains in [registry.get(name).tunables()]}  # fmt: skip
    assert all(per_generation[name] < budget < 2 * per_generation[name] for name in names), per_generation
    rows = read(folder / "one" / "validation.csv")
    assert [(r["controller"], r["candidate"]) for r in rows] == [
        (name, candidate) for name in names for candidate in ("default", "tuned")
    ]
    assert all(r["runs"] == "24" for r in rows)
    shipped = json.loads((folder / "one" / "tuned.json").read_text())
    trials = read(folder / "one" / "tune.csv")
    assert [r["controller"] for r in trials] == [name for name in names for _ in range(budget)]
    assert {r["engine"] for r in trials} == {"compiled"}  # every design of every generation, on the compiled loop
    for r in trials:  # NAME:low or NAME:high, NAME a gain of the controller's box
        tunable = registry.get(r["controller"]).tunables()
        assert all(e.split(":")[0] in tunable and e.split(":")[1] in ("low", "high") for e in r["at_box_edge"].split())
    for name in names:
        default, tuned_row = (r for r in rows if r["controller"] == name)
        ships = "tuned" if float(tuned_row["objective"]) < float(default["objective"]) else "default"
        assert shipped["chosen"][name] == ships
        assert [r["chosen"] for r in (default, tuned_row)] == (
            ["false", "true"] if ships == "tuned" else ["true", "false"]
        )
        assert f"{name:<16}" in one.stdout and one.stdout.count(ships) >= 1
        best = min(
            (r for r in trials if r["controller"] == name), key=lambda r: (float(r["objective"]), int(r["trial"]))
        )
        assert tuned_row["design"] == best["design"]
        design = shipped["designs"][name]
        expected = (shipped["tuned_design"][name] if ships == "tuned"
                    else {k: getattr(registry.get(name).default_design(), k) for k in design})  # fmt: skip
        assert design == expected
    assert "validation" in one.stdout and "15 scenarios (5 motions, seed 1987" in one.stdout


ANTI_WINDUP = ("tune", "--controller", "slotine-li,pd-gravity", "--budget", "10", "--anti-windup", "conditional",
               "--workers", "1", "--quiet", "--out", "aw")  # fmt: skip


@pytest.fixture(scope="module", autouse=True)
def background(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Future]]:
    """The anti-windup test's tune (one core), as the console script, started with the module when that test is to
    run: it goes on beside the tests before it, which run in this process."""
    selected = {item.name for item in request.session.items if item.module is request.module}
    with ThreadPoolExecutor(1) as pool:
        runs = {}
        if "test_the_conditional_anti_windup_variant_is_tuned_validated_and_shipped_as_itself" in selected:
            folder = tmp_path_factory.mktemp("anti_windup")
            runs["anti-windup"] = pool.submit(lambda: (cli(*ANTI_WINDUP, cwd=folder, timeout=600), folder))
        yield runs


def test_the_conditional_anti_windup_variant_is_tuned_validated_and_shipped_as_itself(
    background: dict[str, Future],
) -> None:
    proc, folder = background["anti-windup"].result()
    assert proc.returncode == 0, proc.stderr
    shipped = json.loads((folder / "aw" / "tuned.json").read_text())
    assert shipped["command"].endswith("--anti-windup conditional")
    assert "anti-windup conditional (slotine-li)" in shipped["training"] and "anti-windup conditional" in proc.stdout
    assert shipped["designs"]["slotine-li"]["anti_windup"] == "conditional"  # the variant ships as itself
    assert "anti_windup" not in shipped["designs"]["pd-gravity"]  # a controller without the variant is as ever
    # evaluate reads the file back as the conditional variant; it runs on the compiled engine like any design
    designs = evaluate.designs_from(evaluate.read_design_values(str(folder / "aw" / "tuned.json")))
    assert designs["slotine-li"].anti_windup == "conditional"
    spec = evaluate.scenarios(("ideal",))[0].spec("slotine-li", designs["slotine-li"])
    assert run_many([spec], 1, "auto")[0].engine == "compiled"


def test_tune_refuses_a_variant_no_controller_takes_or_without_a_limit(tmp_path: Path) -> None:
    proc = run_cli("tune", "--controller", "pd-gravity", "--anti-windup", "conditional", "--out", "x", cwd=tmp_path)
    assert proc.returncode == 2 and "variant of amfc, slotine-li only" in proc.stderr, proc.stderr
    proc = run_cli("tune", "--controller", "amfc", "--anti-windup", "conditional", "--torque-limit", "none",
                   "--out", "x", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 2 and "acts on the torque limit" in proc.stderr, proc.stderr
    proc = run_cli("tune", "--controller", "amfc", "--anti-windup", "sometimes", "--out", "x", cwd=tmp_path)
    assert proc.returncode == 2 and "off" in proc.stderr and "conditional" in proc.stderr, proc.stderr
    assert not (tmp_path / "x").exists()


def test_the_results_page_shows_which_design_ships(tmp_path: Path) -> None:
    from amfc_pin.report.page import build_page, collect

    shipped = Path(__file__).resolve().parents[1] / "docs" / "tune" / "tuned.json"
    (tmp_path / "tune").mkdir()
    (tmp_path / "tune" / "tuned.json").write_bytes(shipped.read_bytes())
    page = build_page(collect(tmp_path), "results", {})
    data = json.loads(shipped.read_text(encoding="utf-8"))
    assert "validation objective [deg]" in page and "ships" in page
    for name, ships in data["chosen"].items():
        assert f"{data['validation_objective'][name][ships]:.3f}" in page, name
