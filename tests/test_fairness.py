"""A fair comparison: nothing of the plant reaches a controller; one tuning procedure; held-out scenarios."""

from __future__ import annotations

import csv
import dataclasses
import json
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import pytest

from amfc_pin.control import registry
from amfc_pin.control.reference import ReferenceModel, ReferenceTrajectory
from amfc_pin.paper import GOAL_POSE_DEG, LOADS_KG, START_POSE_DEG
from amfc_pin.plant.arms import PUMA_SCENARIO_PAYLOADS_KG as PAYLOADS_KG
from amfc_pin.plant.drive import RATED_TORQUE_NM
from amfc_pin.study.evaluate import motions, scenario_spec, scenarios
from amfc_pin.study.feasibility import FEASIBLE_SHARE, nominal_peak_torque
from amfc_pin.study.spec import RunSpec, build_controller
from amfc_pin.study.tune import best, pareto_front, tune

if TYPE_CHECKING:
    from conftest import Study


def torques(spec: RunSpec, seed: int = 11, steps: int = 30) -> np.ndarray:
    """The controller of ``spec`` stepped on seeded measured states (the same for every spec)."""
    controller = build_controller(spec)
    rng = np.random.default_rng(seed)
    start = spec.motion().start
    controller.reset(start, np.zeros(3))
    out = []
    for k in range(steps):
        q = start + rng.normal(0.0, 0.05, 3)
        qd = rng.normal(0.0, 0.3, 3)
        out.append(np.array(controller.step(k * spec.ts, q, qd)))
    return np.array(out)


@pytest.mark.parametrize("controller", registry.names())
def test_neither_payload_nor_drive_nor_limit_reaches_a_controller(controller: str) -> None:
    reference = torques(RunSpec(controller, payload=0.0))
    for changes in ({"payload": 5.0}, {"payload": 7.5, "drive": "puma560"}, {"torque_limit": RATED_TORQUE_NM}):
        np.testing.assert_array_equal(torques(RunSpec(controller, **changes)), reference, err_msg=str(changes))
    # The test can fail: told the true model, a controller's torques change.
    assert not np.array_equal(torques(RunSpec(controller, payload=5.0, belief="true")), reference)


def test_tune_runs_every_controller_with_one_budget() -> None:
    # The procedure, not the designs it finds, is under test: 1-s training runs (a quarter of the default).
    base = RunSpec("amfc", torque_limit=RATED_TORQUE_NM, duration=1.0)
    for name in registry.names():
        trials = tune(name, base, budget=10)
        assert len(trials) == 10, name
        assert {tuple(t.values) for t in trials} == {tuple(registry.get(name).tunables())}
        bounds = registry.get(name).tunables()
        for t in trials:
            assert all(bounds[k][0] <= v <= bounds[k][1] for k, v in t.values.items())
            assert t.score.status in ("ok", "failed", "diverged") and t.score.runs == 15
        chosen = best(trials)
        assert chosen.objective == min(t.objective for t in trials)
        front = pareto_front(trials)
        for a in front:  # no design without a failed run beats a front point in both error and torque
            error, torque = a.score.mean_max_error_deg, a.score.peak_torque_nm
            assert not any(b.score.mean_max_error_deg < error and b.score.peak_torque_nm < torque
                           for b in trials if b.feasible)  # fmt: skip


def test_tune_cli_writes_tune_csv_pareto_and_tuned_json(tuned: Study) -> None:
    # The session's tune of two controllers on one worker (conftest.py), with their budget.
    controllers = tuned.args[tuned.args.index("--controller") + 1]
    budget = int(tuned.args[tuned.args.index("--budget") + 1])
    names = controllers.split(",")
    out = tuned.folder / "one"
    with (out / "tune.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(names) == 2 and [r["controller"] for r in rows] == [names[0]] * budget + [names[1]] * budget
    assert all(r["torque_limit_nm"] == "97.6 186.4 89.4" and r["drive"] == "ideal" for r in rows)
    assert (out / "pareto.png").read_bytes().startswith(b"\x89PNG")
    shipped = json.loads((out / "tuned.json").read_text())
    assert set(shipped["designs"]) == set(shipped["chosen"]) == set(names)
    assert shipped["command"].startswith(f"amfc-pin tune --controller {controllers} --torque-limit rated")
    with (out / "validation.csv").open(newline="") as handle:
        assert [r["candidate"] for r in csv.DictReader(handle)] == ["default", "tuned"] * 2


def test_held_out_scenarios_do_not_overlap_the_training_set() -> None:
    assert not set(PAYLOADS_KG) & set(LOADS_KG)  # the paper's cells (0, 2.5, 5 kg) are reproduce's, none held out
    paper = {tuple(np.round(START_POSE_DEG, 6)), tuple(np.round(GOAL_POSE_DEG, 6))}
    found = motions()
    assert len(found) >= 20
    for m in found:
        assert tuple(np.round(np.degrees(m.start), 6)) not in paper
        assert tuple(np.round(np.degrees(m.goal), 6)) not in paper
    assert len({m.start for m in found}) == len(found)


def independent_peak(spec: RunSpec) -> np.ndarray:
    """The nominal need by CRBA + nonLinearEffects and the drive's own friction, not by RNEA."""
    plant, drive = spec.plant()
    data = plant.createData()
    ref = ReferenceModel(spec.zeta, spec.resolved_omega, spec.ts, 3)
    traj = ReferenceTrajectory(ref, spec.motion())
    traj.reset(spec.motion().start, np.zeros(3))
    peak = np.zeros(3)
    for _ in range(round(spec.duration / spec.ts) + 1):
        q, v = traj.x[:3], traj.x[3:]
        a = ref.omega**2 * (traj.r - q) - 2 * ref.zeta * ref.omega * v
        tau = pin.crba(plant, data, q) @ a + pin.nonLinearEffects(plant, data, q, v) - drive.friction_torque(v)
        peak = np.maximum(peak, np.abs(tau))
        traj.advance()
    return peak


def test_feasibility_label_against_an_independent_inverse_dynamics() -> None:
    cases = scenarios()
    feasible = [c for c in cases if c.feasible]
    assert len({c.motion.name for c in feasible if c.drive == "puma560"}) >= 20
    assert any(not c.feasible for c in cases)  # some motions are impossible at rated torque: labelled
    for case in (cases[0], cases[-1], next(c for c in cases if not c.feasible)):
        peak = independent_peak(scenario_spec(case.motion, case.payload, case.drive))
        # Two algorithms for the same inverse dynamics: 1e-9 N·m is rounding.
        np.testing.assert_allclose(case.nominal_peak_torque_nm, peak, rtol=1e-10, atol=1e-9)
        assert case.feasible == bool(np.all(peak <= FEASIBLE_SHARE * np.array(RATED_TORQUE_NM)))
    assert nominal_peak_torque(scenario_spec(cases[0].motion, 1.0, "ideal")).shape == (3,)


def test_evaluate_writes_its_reports(evaluated: Study) -> None:
    # The session's evaluate of the AMFC on the ideal drive, on one worker (conftest.py).
    assert evaluated.args[1:5] == ("--controllers", "amfc", "--drives", "ideal")
    proc, out = evaluated.run, evaluated.folder / "one"
    with (out / "evaluation.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(motions()) * len(PAYLOADS_KG) * 3 * 2  # one controller, three joints, delays 0, 1
    assert {r["controller"] for r in rows} == {"amfc"}
    assert {r["drive"] for r in rows} == {"ideal"} and {r["delay"] for r in rows} == {"0", "1"}
    assert {r["scenario"].removesuffix("-delay1").split("-")[-1] for r in rows} == {"ideal"}
    assert {r["torque_limit_nm"] for r in rows} == {f"{v:g}" for v in RATED_TORQUE_NM}
    assert {r["feasible"] for r in rows} == {"true", "false"}
    assert all(r["believed_model"] == "unloaded" for r in rows)
    assert (out / "evaluation.png").read_bytes().startswith(b"\x89PNG")
    assert {r["scenario_class"] for r in rows} == {"feasible", "marginal", "infeasible"}
    assert all(r["scenario_class"] == "feasible" for r in rows if r["feasible"] == "true")
    assert "feasible" in proc.stdout and "infeasible" in proc.stdout
    assert (out / "paired.csv").read_text(encoding="utf-8").startswith("controller,drive,delay,")


def test_shipped_tuned_designs_cover_every_controller_with_their_command() -> None:
    from amfc_pin.study.evaluate import tuned_designs

    designs, command = tuned_designs()
    assert command.startswith("amfc-pin tune --controller ") and "--torque-limit rated" in command
    assert set(designs) == set(registry.names())
    import importlib.resources

    shipped = json.loads(importlib.resources.files("amfc_pin.study").joinpath("tuned.json").read_text("utf-8"))
    for name, design in designs.items():
        assert isinstance(design, registry.get(name).design_type)
        # The validation set's choice ships: the default design, or the tuned one (then not the default).
        tuned = dataclasses.replace(registry.get(name).default_design(), **shipped["tuned_design"][name])
        assert design == (registry.get(name).default_design() if shipped["chosen"][name] == "default" else tuned)


@pytest.mark.parametrize("controller", ["amfc", "slotine-li"])
def test_anti_windup_is_told_the_limit_and_nothing_else(controller: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Off (the default): no limit reaches the controller. Conditional: exactly the run's torque limit does."""
    entry = registry.get(controller)
    told: list[registry.Setup] = []
    spy = dataclasses.replace(entry, build=lambda setup, design: told.append(setup) or entry.build(setup, design))
    monkeypatch.setitem(registry._REGISTRY, controller, spy)
    conditional = dataclasses.replace(entry.default_design(), anti_windup="conditional")
    limit = (40.0, 90.0, 30.0)  # [N·m]: binds on the seeded states of ``torques``
    plants = ({"payload": 0.0}, {"payload": 5.0}, {"payload": 7.5, "drive": "puma560"})
    for design in (None, conditional):
        reference = torques(RunSpec(controller, design=design, torque_limit=limit))
        for changes in plants:
            np.testing.assert_array_equal(torques(RunSpec(controller, design=design, torque_limit=limit, **changes)),
                                          reference, err_msg=str(changes))  # fmt: skip
    assert [s.torque_limit for s in told[:4]] == [None] * 4
    for setup in told[4:]:
        np.testing.assert_array_equal(setup.torque_limit, limit)
    assert all(s.believed.nv == 3 and s.record for s in told)
    # The test can fail: the limit reaches the conditional design (another limit, other torques), never the off one.
    wider = (80.0, 180.0, 60.0)
    assert not np.array_equal(torques(RunSpec(controller, design=conditional, torque_limit=wider)),
                              torques(RunSpec(controller, design=conditional, torque_limit=limit)))  # fmt: skip
    np.testing.assert_array_equal(torques(RunSpec(controller, torque_limit=wider)), torques(RunSpec(controller)))
