"""Messages name what the user typed, and a hostile environment is one line, exit 2, never a traceback."""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

import pytest

from amfc_pin.cli.entry import main

from cli_helpers import cli, snapshot
from inprocess import Run, refused, run


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["--q=0,1"], ["--q: Q position weight must be > 0"]),
        (["--f", "-5"], ["--f: AMFC design matrix F must be positive definite"]),
        (["--f-prime", "-5"], ["--f-prime: AMFC design matrix F'"]),
        (["--controller", "computed-torque", "--kp", "-1"], ["--kp must be finite and > 0"]),
        (["--controller", "passivity", "--lambda", "-1"], ["--lambda"]),
    ],
    ids=["--q", "--f", "--f-prime", "--kp", "--lambda"],
)
def test_a_design_option_is_named_as_typed(args: list[str], needles: list[str], tmp_path: Path) -> None:
    line = refused(run("simulate", "--duration", "0.01", *args, cwd=tmp_path), *needles)
    assert "q_weights" not in line and "f_prime" not in line


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["--controllers", "amfc", "--q=0,1"], ["--q: Q position weight must be > 0"]),
        (["--controllers", "amfc", "--f", "-5"], ["--f: AMFC design matrix F must be positive definite"]),
        (["--controllers", "amfc", "--f-prime", "-5"], ["--f-prime: AMFC design matrix F'"]),
        (["--controllers", "amfc,computed-torque", "--kp", "-1"], ["--kp must be finite and > 0"]),
        (["--controllers", "passivity", "--lambda", "-1"], ["--lambda: Λ"]),
    ],
    ids=["--q", "--f", "--f-prime", "--kp", "--lambda"],
)
def test_a_design_option_is_named_as_typed_by_compare(args: list[str], needles: list[str], tmp_path: Path) -> None:
    line = refused(run("compare", "--duration", "0.01", "--out", "c/x.csv", *args, cwd=tmp_path), *needles)
    assert "q_weights" not in line and "f_prime" not in line and "lambda_" not in line
    assert snapshot(tmp_path) == {}


@pytest.mark.parametrize("option", [["--q=0,1"], ["--q"], ["--f", "-5"], ["--kp", "1"]], ids=lambda o: o[0])
def test_a_design_option_given_to_tune_is_named_as_typed(
    option: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # tune searches the designs itself and takes none; --q is not taken for --quiet (no abbreviations)
    from amfc_pin.study.executor import Executor

    def ran(*args: object, **kwargs: object) -> list:
        raise AssertionError("tune ran: the option was taken for another")

    monkeypatch.setattr(Executor, "map", ran)
    args = ["tune", "--controller", "amfc", "--budget", "10", "--out", "t", *option]
    line = refused(run(*args, cwd=tmp_path), f"unrecognized arguments: {' '.join(option)}", "'amfc-pin tune --help'")
    assert "--quiet" not in line
    assert snapshot(tmp_path) == {}


def test_an_option_is_never_taken_for_another_it_begins(tmp_path: Path) -> None:
    refused(run("simulate", "--dur", "0.01", "--csv", "x.csv", cwd=tmp_path), "unrecognized arguments: --dur 0.01")
    refused(run("sweep", "robustness", "--out", "s", "--lim", "1", cwd=tmp_path), "unrecognized arguments: --lim 1")
    assert snapshot(tmp_path) == {}


def test_a_setting_at_fault_beside_a_design_option_is_not_blamed_on_it(tmp_path: Path) -> None:
    line = refused(run("simulate", "--duration", "0.6", "--ts", "0.3", "--f", "4000", cwd=tmp_path), "too coarse")
    assert "--f" not in line  # ω·Ts is at fault, whatever F is


def _in_a_deleted_folder(tmp_path: Path, *args: str) -> Run:
    gone = tmp_path / "gone"
    gone.mkdir()
    here = os.getcwd()
    out, err = io.StringIO(), io.StringIO()
    os.chdir(gone)
    try:
        gone.rmdir()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        os.chdir(here)
    return Run(code, out.getvalue(), err.getvalue())


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "--duration", "0.01", "--csv", "x.csv"],
        ["compare", "--duration", "0.01", "--controllers", "amfc", "--out", "sub/x.csv"],
        ["tune", "--controller", "amfc", "--budget", "10", "--out", "rel"],
        ["reproduce", "--duration", "0.01", "--out", "results"],
    ],
    ids=["simulate --csv", "compare --out", "tune --out", "reproduce --out"],
)
def test_a_relative_output_after_the_current_folder_was_deleted_is_one_line(args: list[str], tmp_path: Path) -> None:
    before = snapshot(tmp_path)
    refused(_in_a_deleted_folder(tmp_path, *args), "the current folder no longer exists")
    assert snapshot(tmp_path) == {**before}


def test_an_absolute_output_after_the_current_folder_was_deleted_is_written(tmp_path: Path) -> None:
    result = _in_a_deleted_folder(tmp_path, "simulate", "--duration", "0.01", "--csv", str(tmp_path / "x.csv"))
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "x.csv").is_file()


@pytest.mark.parametrize("value", ["0", "-2", "two", ""])
def test_a_numba_thread_count_numba_refuses_is_one_line_before_numba_is_imported(
    value: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("NUMBA_NUM_THREADS", value)
    refused(run("simulate", "--duration", "0.01", cwd=tmp_path), f"NUMBA_NUM_THREADS={value!r}", "≥ 1")


def test_numba_num_threads_0_in_a_fresh_process_is_one_line(tmp_path: Path) -> None:
    proc = cli("simulate", "--duration", "0.01", "--csv", "x.csv", cwd=tmp_path, env={"NUMBA_NUM_THREADS": "0"})
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("amfc-pin: error: NUMBA_NUM_THREADS='0'"), proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("variable", ["NUMBA_OPT", "NUMBA_DISABLE_JIT"])
def test_a_numba_variable_numba_cannot_parse_is_one_line_not_its_warning(variable: str, tmp_path: Path) -> None:
    proc = cli("simulate", "--duration", "0.01", "--csv", "x.csv", cwd=tmp_path, env={variable: "x"})
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == f"amfc-pin: error: {variable}='x': numba cannot read this value; give one it accepts," \
                          f" or unset {variable}\n"  # fmt: skip
    assert not (tmp_path / "x.csv").exists()
