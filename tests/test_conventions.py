"""One convention across the commands: what produced an output is in it, flags, exit codes and progress lines."""

from __future__ import annotations

import csv
import dataclasses
import json
import re
from pathlib import Path

import pytest

from amfc_pin.cli.main import build_parser
from amfc_pin.control import registry
from amfc_pin.study.evaluate import tuned_designs
from amfc_pin.study.paper_study import TRACKING_COLUMNS, design_text
from amfc_pin.study.spec import RunSpec

from inprocess import refused, run

SHORT = ("--duration", "0.05", "--payloads", "0", "--quiet")  # a compare of one 50 ms run per controller


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def pairs(text: str) -> dict[str, str]:
    """A design column's ``name=value`` pairs."""
    return dict(item.split("=", 1) for item in text.split(" "))


def test_compare_out_carries_each_controllers_full_design_and_robot(tmp_path: Path) -> None:
    result = run("compare", *SHORT, "--out", "c.csv", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    table = rows(tmp_path / "c.csv")
    assert list(table[0])[-2:] == ["design", "robot"] and tuple(table[0]) == TRACKING_COLUMNS
    seen = {}
    for row in table:
        assert row["robot"] == "puma600"
        seen.setdefault(row["controller"], set()).add(row["design"])
    assert set(seen) == set(registry.names())
    for name, texts in seen.items():
        (text,) = texts  # one design per controller, the same on each joint's row
        fields = [f.name for f in dataclasses.fields(registry.get(name).design_type)]
        assert list(pairs(text)) == fields, (name, text)  # every field, in the dataclass's order
        assert text == design_text(RunSpec(name, "step", duration=0.05))
    # Resolved by hand: the step's reference model has ω = 3 rad/s, ζ = 1, so K_p = ω² = 9, K_v = 2ζω = 6.
    assert seen["computed-torque"] == {"k_p=9 k_v=6"}
    amfc = pairs(next(iter(seen["amfc"])))
    assert (amfc["form"], amfc["f"], amfc["f_prime"], amfc["m"], amfc["m_prime"]) == ("decoupled", "5000", "10",
                                                                                     "5000", "10")  # fmt: skip
    assert (amfc["q_weights"], amfc["anti_windup"]) == ("10,1", "off")


def test_compare_prints_the_gains_before_the_table(tmp_path: Path) -> None:
    result = run("compare", *SHORT, "--controllers", "computed-torque,amfc", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("gains")
    assert re.fullmatch(r"\s+computed-torque\s+k_p=9 k_v=6", lines[1]), lines[1]
    assert lines[2].split()[0] == "amfc" and "f_prime=10" in lines[2]
    assert lines.index(next(line for line in lines if line.startswith("controller"))) > 2  # the table follows


def _design_of(tmp_path: Path, *flags: str, controller: str = "computed-torque") -> dict[str, str]:
    result = run("compare", *SHORT, "--controllers", controller, *flags, "--out", "d.csv", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    (text,) = {row["design"] for row in rows(tmp_path / "d.csv")}
    return pairs(text)


def test_designs_default_tuned_and_a_file_in_compare(tmp_path: Path) -> None:
    assert _design_of(tmp_path) == _design_of(tmp_path, "--designs", "default") == {"k_p": "9", "k_v": "6"}
    tuned = tuned_designs()[0]["computed-torque"]
    assert _design_of(tmp_path, "--designs", "tuned") == {"k_p": f"{tuned.k_p:.6g}", "k_v": f"{tuned.k_v:.6g}"}
    (tmp_path / "mine.json").write_text(json.dumps({"designs": {"computed-torque": {"k_p": 50.0}}}))
    assert _design_of(tmp_path, "--designs", "mine.json") == {"k_p": "50", "k_v": "6"}  # K_v left: 2ζω
    # A design option given on the command line changes the chosen design.
    assert _design_of(tmp_path, "--designs", "mine.json", "--kv", "12") == {"k_p": "50", "k_v": "12"}


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ('{"designs": {"no-such": {}}}', "unknown controller 'no-such'"),
        ('{"designs": {"computed-torque": {"k_q": 1}}}', "has no design field 'k_q'"),
        ('{"designs": {"computed-torque": {"k_p": -1}}}', "k_p must be finite and > 0"),
        ("not json", "not JSON"),
        ('{"gains": {}}', '{"designs":'),
    ],
)
def test_a_bad_designs_file_is_one_line_and_nothing_is_written(tmp_path: Path, content: str, needle: str) -> None:
    (tmp_path / "bad.json").write_text(content)
    for command in (["compare", *SHORT, "--out", "o.csv"], ["evaluate", "--out", "ev", "--quiet"]):
        refused(run(*command, "--designs", "bad.json", cwd=tmp_path), "--designs bad.json", needle)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


def test_a_missing_designs_file_is_refused(tmp_path: Path) -> None:
    refused(run("compare", *SHORT, "--designs", "gone.json", cwd=tmp_path), "--designs gone.json", "cannot read")


def test_a_designs_file_is_an_input_no_output_may_name(tmp_path: Path) -> None:
    (tmp_path / "mine.json").write_text('{"designs": {}}')
    refused(run("compare", *SHORT, "--designs", "mine.json", "--out", "mine.json", cwd=tmp_path), "--designs")
    assert (tmp_path / "mine.json").read_text() == '{"designs": {}}'


@pytest.mark.parametrize("command", ["compare", "evaluate", "tune", "simulate"])
@pytest.mark.parametrize("flag", ["--controller", "--controllers"])
def test_singular_and_plural_controller_flags(command: str, flag: str) -> None:
    args = build_parser().parse_args([command, flag, "newton-euler"])
    chosen = args.controller if command in ("tune", "simulate") else args.controllers
    assert chosen in ("newton-euler", ["newton-euler"])


def test_simulate_takes_one_controller_under_either_flag(tmp_path: Path) -> None:
    ran = run("simulate", "--controllers", "newton-euler", "--duration", "0.05", cwd=tmp_path)
    assert ran.returncode == 0 and ran.stdout.startswith("newton-euler, step"), ran.stderr
    refused(run("simulate", "--controllers", "amfc,newton-euler", cwd=tmp_path), "simulate runs one controller",
            "amfc, newton-euler")  # fmt: skip
    refused(run("simulate", "--controller", "amfc,no-such", cwd=tmp_path), "no-such")


def test_every_count_option_states_its_minimum_in_the_help() -> None:
    parser = build_parser()
    subs = next(a for a in parser._actions if hasattr(a, "choices") and isinstance(a.choices, dict)).choices
    for name in ("reproduce", "compare", "tune", "evaluate", "sweep"):
        for action in subs[name]._actions:
            if action.dest in ("workers", "budget", "limit", "samples"):
                assert "at least" in (action.help or ""), (name, action.dest, action.help)


def test_a_diverged_compare_exits_3_with_its_report_written(tmp_path: Path) -> None:
    result = run("compare", "--controllers", "amfc,newton-euler", "--payloads", "0", "--duration", "1",
                 "--f-prime", "1000", "--out", "c.csv", "--quiet", cwd=tmp_path)  # fmt: skip
    assert result.returncode == 3, result.stderr
    assert result.stderr.strip().splitlines() == ["amfc-pin: some runs diverged; see the status column of c.csv"]
    status = {row["controller"]: row["status"] for row in rows(tmp_path / "c.csv")}
    assert status["amfc"].startswith("diverged: ") and status["newton-euler"] == "ok"


DIVERGING = """
name = "small"

[fixed]
command = "step"
duration = 1.0
controller = "amfc"

[axes]
"design.f_prime" = [10.0, 1000.0]
"""


def test_a_diverged_sweep_exits_3_with_its_reports_written(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text(DIVERGING)
    result = run("sweep", "s.toml", "--out", "out", "--workers", "1", "--quiet", cwd=tmp_path)
    assert result.returncode == 3, result.stderr
    assert result.stderr.strip().splitlines() == [
        f"amfc-pin: 1 of 2 runs diverged; see the status column of {Path('out') / 'runs.csv'}"
    ]
    for name in ("runs.csv", "summary.csv", "summary.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    table = rows(tmp_path / "out" / "runs.csv")
    assert {row["status"] for row in table} == {"ok", "diverged"}
    assert {pairs(row["design"])["f_prime"] for row in table} == {"10", "1000"}
    assert {row["robot"] for row in table} == {"puma600"}


GRID = """
name = "grid"

[fixed]
command = "step"
duration = 0.02
controller = "computed-torque"

[axes]
payload = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 8.5, 9.0, 9.5]
"""


def test_sweep_designs_override_the_spec_and_progress_lines_come_at_every_tenth(tmp_path: Path) -> None:
    (tmp_path / "g.toml").write_text(GRID)
    (tmp_path / "mine.json").write_text('{"designs": {"computed-torque": {"k_p": 40, "k_v": 15}}}')
    result = run("sweep", "g.toml", "--out", "out", "--workers", "1", "--designs", "mine.json", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert {row["design"] for row in rows(tmp_path / "out" / "runs.csv")} == {"k_p=40 k_v=15"}
    # Not a terminal (in-process stderr is a StringIO): a line at each tenth of the 20 runs, the last at 100 %.
    lines = result.stderr.splitlines()
    assert all(re.fullmatch(r"grid: \d+ % \(\d+/20, \d+ s\)", line) for line in lines), lines
    percents = [int(line.split()[1]) for line in lines]
    assert percents == sorted(percents) and percents[-1] == 100
    assert set(range(10, 101, 10)) <= set(percents)  # a line every 10 s may come between, never fewer
    quiet = run("sweep", "g.toml", "--out", "quiet", "--workers", "1", "--quiet", cwd=tmp_path)
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_progress_off_a_terminal_counts_each_batch_afresh_and_is_silent_when_quiet() -> None:
    import contextlib
    import io

    from amfc_pin.report.progress import Progress

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        shown = Progress("t")
        for _ in range(2):  # tune's controllers: one batch after the other
            for i in range(7):
                shown.update(i, 7, "x")
        shown.done()
        silent = Progress("q", quiet=True)
        silent.update(3, 7, "x")
        silent.done()
    percents = [int(line.split()[1]) for line in err.getvalue().splitlines()]
    # 7 items: each start passes another tenth; the second batch starts again from its first item.
    assert percents[:6] == percents[6:12] == [14, 28, 42, 57, 71, 85] and percents[12:] == [100]


def test_each_commands_designs_default_is_the_one_its_help_states() -> None:
    parser = build_parser()
    given = (("compare", []), ("evaluate", []), ("sweep", ["s.toml", "--out", "o"]))
    defaults = {command: parser.parse_args([command, *extra]).designs for command, extra in given}
    assert defaults == {"compare": "default", "evaluate": "tuned", "sweep": None}  # sweep: the spec's key
