"""Operation counts by execution, and that the counted code computes what the timed code does."""

import csv

import numpy as np
import pytest

from amfc_pin.cli.main import opcount_command as command
from amfc_pin.control.kernels import amfc_law, reference_update, tracking_acceleration
from amfc_pin.control.registry import step_names
from amfc_pin.errors import AmfcPinError
from amfc_pin.opcount.count import build_controllers, count_step, count_table, sample_inputs
from amfc_pin.opcount.counting import counting, wrap
from amfc_pin.opcount.dynamics import chain_from_model, crba, nonlinear_effects, rnea
from amfc_pin.opcount.table import COLUMNS, REFERENCES, format_table
from amfc_pin.paper import TABLE_IV as PAPER
from amfc_pin.plant.arms import NAMED_ROBOTS, ROBOTS, load_robot

CONTROLLERS = step_names()
REQUIRED = (
    "robot",
    "n",
    "controller",
    "multiplications",
    "additions",
    "other_ops",
    "paper_multiplications",
    "paper_additions",
)
# Counted and compiled code run the same lines in the same order; Pinocchio's order differs, which
# leaves ~1e-14 of the torque (see test_dynamics). 1e-12 of ‖u‖∞ is the bound asked of them.
RTOL = 1e-12


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The real command once: its CSV rows, stdout and the files it wrote."""
    folder = tmp_path_factory.mktemp("opcount")
    out, plot = folder / "counts.csv", folder / "counts.png"
    import contextlib
    import io

    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = command(out, plot, quiet=False, every_row=True)
    with out.open(newline="") as handle:
        reader = csv.DictReader(handle)
        header, rows = reader.fieldnames, list(reader)
    return {
        "status": status,
        "header": header,
        "rows": rows,
        "stdout": stdout.getvalue(),
        "stderr": stderr.getvalue(),
        "plot": plot,
    }


def _row(run, robot, controller):
    (row,) = [r for r in run["rows"] if r["robot"] == robot and r["controller"] == controller]
    return row


def test_command_writes_one_row_per_robot_and_controller_and_a_plot(run):
    assert run["status"] == 0
    assert tuple(run["header"][: len(REQUIRED)]) == REQUIRED
    assert tuple(run["header"]) == COLUMNS
    assert [(r["robot"], r["controller"]) for r in run["rows"]] == [
        (b, c) for b in ROBOTS for c in (*CONTROLLERS, *REFERENCES)
    ]
    assert run["plot"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert run["stderr"] == ""  # progress only on a terminal
    assert "Newton-Euler" in run["stdout"] and "150n-48 / 131n-48" in run["stdout"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_amfc_law_is_14n_mults_and_11n_adds_within_table_iv(run, robot):
    row = _row(run, robot, "amfc")
    n, mults, adds = int(row["n"]), int(row["multiplications"]), int(row["additions"])
    assert mults <= 14 * n and adds <= 13 * n  # Table IV, Kim-Shin
    assert (mults, adds, int(row["other_ops"])) == (14 * n, 11 * n, 0)
    assert (int(row["paper_multiplications"]), int(row["paper_additions"])) == (14 * n, 13 * n)
    ref = _row(run, robot, "amfc-reference-model")
    assert (int(ref["multiplications"]), int(ref["additions"]), ref["paper_multiplications"]) == (8 * n, 6 * n, "")


@pytest.mark.parametrize("robot", ROBOTS)
def test_newton_euler_and_computed_torque_counts_are_reported(run, robot):
    ne, ct = _row(run, robot, "newton-euler"), _row(run, robot, "computed-torque")
    n = int(ne["n"])
    # Newton-Euler: tracking (4n, 6n) + RNEA (139n - 158, 114n - 146): below Table IV's 150n-48, 131n-48.
    assert (int(ne["multiplications"]), int(ne["additions"])) == (143 * n - 158, 120 * n - 146)
    assert (int(ne["paper_multiplications"]), int(ne["paper_additions"])) == (150 * n - 48, 131 * n - 48)
    assert int(ne["multiplications"]) < int(ne["paper_multiplications"])
    assert int(ne["sqrt_trig"]) == 2 * n and int(ne["divisions"]) == 0
    # Computed torque: CRBA's n² force transforms and M a make it quadratic, 13n² + 202n - 299 (n ≥ 3).
    if n >= 3:
        assert (int(ct["multiplications"]), int(ct["additions"])) == (
            13 * n**2 + 202 * n - 299,
            10 * n**2 + 171 * n - 271,
        )
    assert int(ct["multiplications"]) > int(ne["multiplications"])
    assert ct["paper_multiplications"] == "" and ct["paper_method"] == ""
    rl, dd = PAPER["recursive-lagrangian"].at(n), PAPER["dubowsky-desforges"].at(n)
    assert (int(ct["paper_recursive_lagrangian_multiplications"]), int(ct["paper_dubowsky_desforges_additions"])) == (
        rl[0],
        dd[1],
    )


def test_counts_depend_on_n_only(run):
    fields = ("multiplications", "additions", "other_ops")
    for robot, chain in (("puma600", "chain-3"), ("ur5", "chain-6"), ("xarm7", "chain-7")):
        for controller in CONTROLLERS:
            a, b = _row(run, robot, controller), _row(run, chain, controller)
            assert [a[f] for f in fields] == [b[f] for f in fields]


def test_newton_euler_is_tracking_plus_rnea_and_computed_torque_adds_up():
    robot = load_robot("xarm7")
    controllers = build_controllers(robot)
    chain = chain_from_model(robot.model)
    inputs = sample_inputs(controllers["amfc"].trajectory)
    counted = chain.map(lambda v: wrap(v)[()])
    q, qd, x, r = (wrap(v) for v in (inputs.q, inputs.qd, inputs.x, inputs.r))
    c, a = wrap(controllers["newton-euler"].kernel_constants), np.empty(7, dtype=object)
    with counting() as track:
        tracking_acceleration.py_func(q, qd, x, r, c, a)
    with counting() as inverse:
        rnea(counted, q, qd, a)
    with counting() as inertia:
        crba(counted, q)
    with counting() as bias:
        nonlinear_effects(counted, q, qd)
    assert (track.multiplications, track.additions) == (4 * 7, 6 * 7)
    assert count_step("newton-euler", controllers, chain, inputs)[0] == track + inverse
    product = (7 * 7, 7 * 7)  # M a + b: n² mults, n² adds
    total = track + inertia + bias
    ct = count_step("computed-torque", controllers, chain, inputs)[0]
    assert (ct.multiplications, ct.additions) == (total.multiplications + product[0], total.additions + product[1])


def _relative(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1e-300))


@pytest.mark.parametrize("name", [*NAMED_ROBOTS, "chain-2", "chain-13", "chain-30"])
def test_counted_code_computes_what_the_compiled_kernels_and_the_controllers_do(name):
    robot = load_robot(name)
    controllers = build_controllers(robot)
    chain = chain_from_model(robot.model)
    amfc = controllers["amfc"]
    inputs = sample_inputs(amfc.trajectory, seed=5)
    q, qd = inputs.q, inputs.qd
    assert np.abs(inputs.x[: robot.n] - q).max() > 0  # a tracking error: the adaptation terms are not zero
    counted = {key: count_step(key, controllers, chain, inputs)[1] for key in CONTROLLERS}
    # The compiled kernels on the same floats.
    u = np.empty(robot.n)
    amfc_law(q, qd, inputs.x, inputs.r, amfc.kernel_constants, amfc.initial_kernel_state(), u)
    assert _relative(counted["amfc"], u) <= RTOL
    x_next = np.empty(2 * robot.n)
    reference_update(inputs.x, inputs.r, inputs.r_next, amfc.trajectory.model.per_joint_coefficients(), x_next)
    assert _relative(counted["amfc-reference-model"], x_next) <= RTOL
    # The controllers' own steps (Pinocchio for the model-based ones).
    for key in ("amfc", "computed-torque", "newton-euler"):
        assert _relative(counted[key], controllers[key].step(0.0, q, qd)) <= RTOL, key
    assert _relative(counted["amfc-reference-model"], amfc.trajectory.x) <= RTOL  # step advanced the model


def test_table4_has_the_named_robots():
    rows = [dict(zip(COLUMNS, (str(v) for v in row.csv_row()), strict=True)) for row in count_table(NAMED_ROBOTS)]
    assert [(r["robot"], r["controller"]) for r in rows] == [(b, c) for b in NAMED_ROBOTS for c in CONTROLLERS]
    assert _row({"rows": rows}, "puma600", "newton-euler")["paper_multiplications"] == str(150 * 3 - 48)


def test_table_text_puts_the_paper_formula_beside_ours(run):
    lines = run["stdout"].splitlines()
    (line,) = [s for s in lines if s.startswith("puma600") and " newton-euler " in s]
    assert line.split()[3:5] == ["271", "214"] and line.split()[-2:] == ["402", "345"]
    assert sum("(paper only)" in s for s in lines) == 2 * len(ROBOTS)
    assert format_table([]).startswith("Operations per control step")


def test_an_unknown_controller_or_robot_raises():
    robot = load_robot("chain-2")
    controllers = build_controllers(robot)
    with pytest.raises(AmfcPinError, match="accepted"):
        count_step("pid", controllers, chain_from_model(robot.model), sample_inputs(controllers["amfc"].trajectory))
    with pytest.raises(AmfcPinError, match="accepted"):
        load_robot("puma560")


def test_command_counts_only_the_robots_asked_for(tmp_path, capsys):
    out, plot = tmp_path / "few.csv", tmp_path / "few.png"
    assert command(out, plot, quiet=True, robots=["puma600", "chain-4"]) == 0
    with out.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["robot"], r["controller"]) for r in rows] == [
        (b, c) for b in ("puma600", "chain-4") for c in (*CONTROLLERS, *REFERENCES)
    ]
    assert plot.stat().st_size > 0
    assert capsys.readouterr().err == ""
    with pytest.raises(AmfcPinError, match="accepted"):
        command(tmp_path / "never.csv", None, quiet=True, robots=["r2d2"])
    assert not (tmp_path / "never.csv").exists()


@pytest.mark.parametrize("robot", ROBOTS)
def test_balafoutis_patel_reference_row_beside_the_counts(run, robot):
    # 93n - 108 mult., 81n - 100 add.: Balafoutis & Patel 1991, as in Featherstone's RBDA, Table 10.1.
    row = _row(run, robot, "balafoutis-patel-rnea")
    n = int(row["n"])
    assert (int(row["paper_multiplications"]), int(row["paper_additions"])) == (93 * n - 108, 81 * n - 100)
    assert row["multiplications"] == row["additions"] == row["other_ops"] == ""  # a published formula, not counted
    assert row["paper_method"] == "Balafoutis-Patel RNEA"
    # Our counted RNEA alone (Newton-Euler less its 4n, 6n tracking) is above the published best from n = 3.
    ne = _row(run, robot, "newton-euler")
    assert int(ne["multiplications"]) - 4 * n > int(row["paper_multiplications"])


def test_reference_line_and_its_citation_in_the_text(run):
    lines = run["stdout"].splitlines()
    (line,) = [s for s in lines if s.startswith("puma600") and "(reference)" in s]
    assert line.split()[-5:] == ["93n-108", "/", "81n-100", "171", "143"]
    assert sum("(reference)" in s for s in lines) == len(ROBOTS)
    assert any("Balafoutis & Patel 1991" in s and "Table 10.1" in s for s in lines)


@pytest.mark.parametrize(
    ("controller", "mult", "add"),
    [  # counted at n = 3, 6, 7 (puma600, ur5, xarm7); the fits hold on chain-4 … chain-12 (test_slotine_li)
        ("slotine-li", (614, 1592, 1918), (453, 1215, 1469)),
        ("passivity", (395, 1016, 1223), (301, 808, 977)),
        ("pd-gravity", (109, 277, 333), (78, 207, 250)),
    ],
)
def test_new_controllers_have_rows_at_n_3_6_7(run, controller, mult, add):
    for robot, m, a in zip(NAMED_ROBOTS, mult, add, strict=True):
        row = _row(run, robot, controller)
        assert (int(row["multiplications"]), int(row["additions"])) == (m, a), robot
        assert int(row["sqrt_trig"]) == 2 * int(row["n"]) and int(row["divisions"]) == 0
        assert row["paper_method"] == ""  # Table IV has no such method
