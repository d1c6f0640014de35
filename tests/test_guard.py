"""One output guard for every command: no output replaces an input, a spec is copied byte for byte,
a write-protected file is refused, a trailing ``/`` is a folder (refused as a file, output or input),
an empty path is refused, and a refusal makes nothing.

Each case runs ``amfc-pin`` in this process (:mod:`inprocess`) and checks the exit code, the one
stderr line, and that every file that existed before is byte-identical afterwards.
"""

from __future__ import annotations

import os
import pwd
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from amfc_pin import puma600_urdf_path
from amfc_pin.errors import AmfcPinError
from amfc_pin.study import sweep

from cli_helpers import assert_kept, snapshot
from inprocess import refused, run

TINY = """name = "tiny"
mode = "grid"

[fixed]
duration = 0.05

[axes]
payload = [0.0]
"""
CRLF = TINY.replace("\n", "\r\n").encode("utf-8")


@pytest.fixture
def work(tmp_path: Path) -> Path:
    """A folder with a user's files: a URDF, a CRLF sweep spec, an output folder holding copies of them, a report."""
    urdf = puma600_urdf_path().read_bytes()
    (tmp_path / "r3.urdf").write_bytes(urdf)
    (tmp_path / "spec.toml").write_bytes(CRLF)
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "tune.csv").write_bytes(urdf)  # a URDF under an output's name
    (tmp_path / "o" / "robots.csv").write_bytes(urdf)
    (tmp_path / "o" / "runs.csv").write_bytes(CRLF)  # a spec under an output's name
    (tmp_path / "here").symlink_to(".")
    (tmp_path / "res").mkdir()
    (tmp_path / "res" / "summary.csv").write_text("a,b\n1,2\n")  # a table for report to report
    return tmp_path


# --- An output never replaces an input, whatever its name -----------------------------------------

INPUT_AS_OUTPUT = [
    (["tune", "--controller", "amfc", "--budget", "10", "--torque-limit", "none", "--robot", "o/tune.csv",
      "--out", "o"], ["--out tune.csv", "is the input --robot 'o/tune.csv'"]),
    (["tune", "--controller", "amfc", "--budget", "10", "--torque-limit", "none", "--robot", "here/o/tune.csv",
      "--out", "o"], ["is the input --robot"]),  # through a link
    (["evaluate", "--robots", "o/robots.csv", "--controllers", "amfc", "--out", "o"],
     ["--out robots.csv", "is the input --robots 'o/robots.csv'"]),
    (["sweep", "o/runs.csv", "--out", "o", "--workers", "1"], ["--out runs.csv", "is the input SPEC.toml"]),
    (["sweep", "o/runs.csv", "--out", "here/o", "--workers", "1"], ["is the input SPEC.toml"]),
    (["simulate", "--robot", "r3.urdf", "--duration", "0.01", "--csv", "here/r3.urdf"], ["is the input --robot"]),
    (["compare", "--robot", "r3.urdf", "--duration", "0.01", "--controllers", "amfc", "--out", "./r3.urdf"],
     ["is the input --robot"]),
]  # fmt: skip


@pytest.mark.parametrize(("args", "needles"), INPUT_AS_OUTPUT, ids=[" ".join(a)[:70] for a, _ in INPUT_AS_OUTPUT])
def test_an_output_that_would_replace_an_input_is_refused(args: list[str], needles: list[str], work: Path) -> None:
    before = snapshot(work)
    refused(run(*args, "--quiet", cwd=work), *needles)
    assert snapshot(work) == before


def test_a_hard_link_of_an_input_is_the_input(work: Path) -> None:
    os.link(work / "r3.urdf", work / "o" / "copy.csv")
    before = snapshot(work)
    refused(run("simulate", "--robot", "r3.urdf", "--duration", "0.01", "--csv", "o/copy.csv", cwd=work),
            "is the input --robot")  # fmt: skip
    assert snapshot(work) == before


def test_every_write_is_checked_against_the_declared_inputs(tmp_path: Path) -> None:
    from amfc_pin.outputs import protected
    from amfc_pin.report.files import write_csv

    (tmp_path / "in.urdf").write_text("kept\n")
    with protected([("--robot", str(tmp_path / "in.urdf"))]):
        with pytest.raises(AmfcPinError, match="is the input --robot"):
            write_csv(tmp_path / "sub" / ".." / "in.urdf", ["a"], [[1]])
        write_csv(tmp_path / "other.csv", ["a"], [[1]])
    assert (tmp_path / "in.urdf").read_text() == "kept\n"
    write_csv(tmp_path / "in.urdf", ["a"], [[1]])  # outside the block: an ordinary file again
    assert (tmp_path / "in.urdf").read_text() == "a\n1\n"


# --- A sweep spec is copied byte for byte, and never rewritten --------------------------------------


def test_a_crlf_spec_is_copied_byte_for_byte(work: Path) -> None:
    result = run("sweep", "spec.toml", "--out", "new", "--workers", "1", "--quiet", cwd=work)
    assert result.returncode == 0, result.stderr
    assert (work / "new" / "spec.toml").read_bytes() == CRLF


@pytest.mark.parametrize(("spec", "out"), [("o2/spec.toml", "o2"), ("./spec.toml", "."), ("spec.toml", "here"),
                                           ("here/o2/spec.toml", "o2")])  # fmt: skip
def test_a_spec_that_is_the_outputs_spec_toml_is_left_as_it_is(spec: str, out: str, work: Path) -> None:
    (work / "o2").mkdir()
    (work / "o2" / "spec.toml").write_bytes(CRLF)
    os.chmod(work / spec, 0o640)  # not the mode a new file gets: a replaced spec would show
    inode = os.stat(work / spec).st_ino
    before = snapshot(work)
    result = run("sweep", spec, "--out", out, "--workers", "1", "--quiet", cwd=work)
    assert result.returncode == 0, result.stderr
    assert (work / spec).read_bytes() == CRLF
    assert os.stat(work / spec).st_ino == inode  # not replaced through a rename either
    assert os.stat(work / spec).st_mode & 0o7777 == 0o640  # nor its mode changed
    assert_kept(before, work)
    assert (work / out / "runs.csv").is_file()


# --- A file the user could not open for writing is refused ------------------------------------------


@pytest.fixture
def read_only(work: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``work/base.toml``, mode 0444; as root (who may write anything) ``os.access`` answers as for a user."""
    target = work / "base.toml"
    target.write_text("a user's read-only file\n")
    target.chmod(0o444)
    if os.geteuid() == 0:
        real = os.access

        def access(path: object, mode: int, *args: object, **kwargs: object) -> bool:
            if mode & os.W_OK and os.path.isfile(path) and not os.stat(path).st_mode & 0o222:  # type: ignore[arg-type]
                return False
            return real(path, mode, *args, **kwargs)  # type: ignore[arg-type]

        monkeypatch.setattr(os, "access", access)
    return target


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "--duration", "0.01", "--csv", "base.toml"],
        ["simulate", "--duration", "0.01", "--plot", "here/base.toml"],
        ["opcount", "--robots", "puma600", "--out", "base.toml"],
    ],
    ids=["simulate --csv", "simulate --plot through a link", "opcount --out"],
)
def test_a_write_protected_file_is_refused_not_replaced(args: list[str], work: Path, read_only: Path) -> None:
    before = snapshot(work)
    refused(run(*args, cwd=work), "cannot be opened for writing")
    assert snapshot(work) == before
    assert read_only.stat().st_mode & 0o777 == 0o444


def test_a_write_protected_sweep_output_is_refused_before_anything_is_made(work: Path, read_only: Path) -> None:
    (work / "s").mkdir()
    os.rename(read_only, work / "s" / "summary.csv")
    before = snapshot(work)
    refused(run("sweep", "spec.toml", "--out", "s", "--workers", "1", cwd=work), "--out summary.csv",
            "cannot be opened for writing")  # fmt: skip
    assert snapshot(work) == before


# --- A trailing slash is a folder; an empty path is refused -----------------------------------------


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["payload-estimate", "--duration", "0.05", "--out", "pe/"], ["--out 'pe/'", "names a folder"]),
        (["payload-estimate", "--duration", "0.05", "--csv", "pe/"], ["--csv 'pe/'", "names a folder"]),
        (["payload-estimate", "--duration", "0.05", "--out", "new/"], ["--out 'new/'", "names a folder"]),
        (["simulate", "--duration", "0.01", "--plot", "new/"], ["--plot 'new/'", "names a folder"]),
        (["simulate", "--duration", "0.01", "--csv", "pe/"], ["--csv 'pe/'", "names a folder"]),
        (["opcount", "--robots", "puma600", "--plot", "pe/"], ["--plot 'pe/'", "names a folder"]),
        (["opcount", "--robots", "puma600", "--out", "new/"], ["--out 'new/'", "names a folder"]),
        (["bench", "--out", "new/"], ["--out 'new/'", "names a folder"]),
        (["report", "res", "--out", "new/"], ["--out 'new/'", "names a folder"]),
        (["compare", "--duration", "0.01", "--controllers", "amfc", "--out", "pe/"], ["--out 'pe/'", "names a folder"]),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) and v and not v[0].startswith("-") else None,
)
def test_a_trailing_slash_names_a_folder_in_every_file_option(args: list[str], needles: list[str], work: Path) -> None:
    (work / "pe").mkdir()
    before = snapshot(work)
    refused(run(*args, cwd=work), *needles)
    assert snapshot(work) == before  # no file named pe or new, no folder new/


FOLDER_OPTIONS = {
    "tune": (["tune", "--controller", "amfc", "--budget", "10", "--out", "new/"], "amfc_pin.cli.main",
             ["tune.csv", "pareto.png", "tuned.json", "validation.csv"]),
    "evaluate": (["evaluate", "--controllers", "amfc", "--out", "new/"], "amfc_pin.cli.main",
                 ["evaluation.csv", "evaluation.png", "summary.csv", "paired.csv"]),
    "reproduce": (["reproduce", "--duration", "0.01", "--out", "new/"], "amfc_pin.cli.reproduce",
                  ["tracking.csv", "table2.csv", "table3.csv", "table4.csv", "fig2.png", "fig3.png"]),
}  # fmt: skip


@pytest.mark.parametrize("command", list(FOLDER_OPTIONS))
def test_a_trailing_slash_on_a_folder_option_passes_the_path_check(
    command: str, work: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib

    from amfc_pin.outputs import prepare_outputs

    args, module, names = FOLDER_OPTIONS[command]
    checked: list[Path | None] = []

    def check_only(outputs: list, inputs: list = (), create: bool = True) -> list:  # type: ignore[assignment]
        checked.extend(prepare_outputs(outputs, inputs, create=False))  # every check, nothing made
        raise AmfcPinError("stopped after the path check")

    monkeypatch.setattr(importlib.import_module(module), "prepare_outputs", check_only)
    if command == "tune":  # its plan (the training scenarios' feasibility, ~2 s) is not what is checked here
        monkeypatch.setattr(importlib.import_module("amfc_pin.study.tune"), "plan", lambda *args, **kwargs: None)
    before = snapshot(work)
    refused(run(*args, "--workers", "1", "--quiet", cwd=work), "stopped after the path check")
    assert checked == [Path("new", name) for name in names]  # files in the folder new, none named 'new/'
    assert snapshot(work) == before


def test_a_sweep_into_a_folder_given_with_a_trailing_slash_writes_into_it(work: Path) -> None:
    result = run("sweep", "spec.toml", "--out", "new/", "--workers", "1", "--quiet", cwd=work)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    assert (work / "new" / "runs.csv").is_file() and (work / "new" / "spec.toml").read_bytes() == CRLF


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["simulate", "--duration", "0.01", "--urdf", "r3.urdf/"], ["--urdf 'r3.urdf/'", "names a folder"]),
        (["simulate", "--duration", "0.01", "--robot", "r3.urdf/"], ["--robot 'r3.urdf/'", "names a folder"]),
        (["tune", "--controller", "amfc", "--budget", "10", "--robot", "r3.urdf/", "--out", "t"], ["--robot 'r3"]),
        (["evaluate", "--controllers", "amfc", "--robots", "r3.urdf/", "--out", "e"], ["--robots 'r3.urdf/'"]),
        (["simulate", "--duration", "0.01", "--trajectory", "o/runs.csv/"], ["--trajectory 'o/runs.csv/'"]),
        (["compare", "--duration", "0.01", "--controllers", "amfc", "--designs", "d.json/"], ["--designs 'd.json/'"]),
        (["evaluate", "--controllers", "amfc", "--designs", "d.json/", "--out", "e"], ["--designs 'd.json/'"]),
        (["sweep", "spec.toml", "--designs", "d.json/", "--out", "s"], ["--designs 'd.json/'"]),
        (["sweep", "spec.toml/", "--out", "s"], ["SPEC.toml 'spec.toml/'", "names a folder"]),
        (["sweep", "robustness/", "--out", "s"], ["SPEC.toml 'robustness/'", "names a folder"]),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) and v and v[0][0].isalpha() else None,
)
def test_an_input_given_with_a_trailing_slash_is_refused(
    args: list[str], needles: list[str], work: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # pathlib reads 'r3.urdf/' as 'r3.urdf': without the check the file would be read as if the '/' were not there
    from amfc_pin.study.executor import Executor

    def ran(*args: object, **kwargs: object) -> list:
        raise AssertionError("the command ran its runs: the input was accepted")

    monkeypatch.setattr(Executor, "map", ran)  # a regression fails at once instead of running a whole study
    (work / "d.json").write_text('{"designs": {}}\n')
    before = snapshot(work)
    refused(run(*args, cwd=work), *needles)
    assert snapshot(work) == before


EMPTY = [
    ["simulate", "--duration", "0.01", "--csv", ""],
    ["compare", "--duration", "0.01", "--controllers", "amfc", "--out", ""],
    ["payload-estimate", "--duration", "0.05", "--out", ""],
    ["opcount", "--robots", "puma600", "--out", ""],
    ["reproduce", "--duration", "0.01", "--out", ""],
    ["tune", "--controller", "amfc", "--budget", "10", "--out", ""],
    ["evaluate", "--controllers", "amfc", "--out", ""],
    ["sweep", "spec.toml", "--out", ""],
    ["simulate", "--duration", "0.01", "--plot", ""],
    ["payload-estimate", "--duration", "0.05", "--csv", ""],
    ["opcount", "--robots", "puma600", "--plot", ""],
    ["bench", "--out", ""],
    ["report", "res", "--out", ""],
]


@pytest.mark.parametrize("args", EMPTY, ids=[f"{a[0]} {a[-2]}" for a in EMPTY])
def test_an_empty_output_path_is_refused(args: list[str], work: Path) -> None:
    before = snapshot(work)
    refused(run(*args, cwd=work), f"{args[-2]} is empty")
    assert snapshot(work) == before


EMPTY_INPUTS = [
    (["simulate", "--duration", "0.01", "--urdf", ""], "--urdf is empty; give a URDF file"),
    (["simulate", "--duration", "0.01", "--trajectory", ""], "--trajectory is empty; give a CSV file"),
    (["compare", "--duration", "0.01", "--controllers", "amfc", "--designs", ""], "--designs is empty"),
    (["sweep", "", "--out", "s"], "SPEC.toml is empty"),
    (["report", "", "--out", "page.html"], "DIR is empty"),  # not the current folder, unasked
    (["simulate", "--duration", "0.01", "--robot", ""], "--robot: unknown robot ''"),
    (["evaluate", "--robots", "", "--out", "e"], "--robots takes a comma-separated list with no empty item"),
]


@pytest.mark.parametrize(("args", "needle"), EMPTY_INPUTS, ids=[n.split(" is")[0] for _, n in EMPTY_INPUTS])
def test_an_empty_input_path_is_refused(args: list[str], needle: str, work: Path) -> None:
    before = snapshot(work)
    refused(run(*args, cwd=work), needle)
    assert snapshot(work) == before


# --- Nothing is made before a refusal ---------------------------------------------------------------


def test_a_budget_below_one_generation_is_refused_before_the_folder_exists(work: Path) -> None:
    from amfc_pin.cli.main import MIN_BUDGET
    from amfc_pin.study.tune import POPULATION

    assert MIN_BUDGET == POPULATION
    before = snapshot(work)
    refused(
        run("tune", "--controller", "amfc", "--budget", "9", "--out", "tuneout", cwd=work), "--budget", "from 10 to"
    )
    assert snapshot(work) == before
    help_text = run("tune", "--help", cwd=work).stdout
    assert "at least 10" in " ".join(help_text.split())


def test_a_sweep_that_fails_before_its_first_run_ends_makes_no_folder(
    work: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import amfc_pin.report.sweeps as sweeps

    def failing(*args: object, **kwargs: object) -> list:
        raise AmfcPinError("the first run could not start")

    monkeypatch.setattr(sweeps, "run_many", failing)
    before = snapshot(work)
    refused(run("sweep", "spec.toml", "--out", "s", "--workers", "1", cwd=work), "could not start")
    assert snapshot(work) == before  # no s/, no spec.toml, sweep.json or parts/


def test_a_sweep_refused_for_its_folder_makes_nothing_in_it(work: Path) -> None:
    (work / "s").mkdir()
    (work / "s" / "sweep.json").write_text("{}\n")
    before = snapshot(work)
    refused(run("sweep", "spec.toml", "--out", "s", "--workers", "1", cwd=work), "already holds a sweep")
    assert snapshot(work) == before


@pytest.mark.timeout(30, method="signal")  # ~0.2 s; listing and checking every run would take many minutes
def test_a_million_run_grid_is_sized_from_its_axes_not_by_listing_its_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    values = ", ".join(f"{i * 1e-4:g}" for i in range(100))
    axes = "".join(f"{name} = [{values}]\n" for name in ("noise_q", "noise_qd", "model_error"))
    text = f"[fixed]\nduration = 0.05\n[axes]\n{axes}"

    def listed(self: object) -> list[int]:
        raise AssertionError("parse listed every run id")

    with monkeypatch.context() as patch:  # parse must size and check the grid without listing its runs
        patch.setattr(sweep.SweepSpec, "run_ids", listed)
        spec = sweep.parse(text)
        with pytest.raises(AmfcPinError, match="2,000,000 runs; at most 1,000,000"):
            sweep.parse(text + "payload = [0.0, 1.0]\n")
    assert spec.total == 1_000_000
    assert len(sweep.checked_run_ids(spec)) == 1 + 3 * 99  # every value of each axis, not every run


@pytest.mark.timeout(30, method="signal")  # ~0.2 s each; checking the runs one by one would take many minutes
@pytest.mark.parametrize(
    ("axis", "bad", "good", "needle"),
    [("payload", "-1.0", "0.99", "payload [kg] must be ≥ 0"), ("delay", "500", "99", "delay must be below")],
    ids=["payload", "delay"],
)
@pytest.mark.parametrize("where", ["last axis", "first axis"])
def test_a_million_run_grid_with_a_bad_last_value_is_refused_through_the_cli_without_listing_its_runs(
    axis: str, bad: str, good: str, needle: str, where: str, work: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    noise = ", ".join(f"{i * 1e-4:g}" for i in range(100))
    noise_axes = f"noise_q = [{noise}]\nnoise_qd = [{noise}]\n"
    values = f"{axis} = [{', '.join(str(i) for i in range(99))}, {{}}]\n"  # 100 values, the last one {}
    # The last axis varies fastest: its last value first comes in run 99; the first axis's in run 990,000.
    axes = noise_axes + values if where == "last axis" else values + noise_axes
    first = "run 99 (noise_q = 0.0, noise_qd = 0.0, " + f"{axis} = {bad})" if where == "last axis" else (
        f"run 990000 ({axis} = {bad}, noise_q = 0.0, noise_qd = 0.0)")  # fmt: skip
    text = "[fixed]\nduration = 0.5\n[axes]\n" + axes
    assert sweep.parse(text.format(good)).total == 1_000_000
    (work / "million.toml").write_text(text.format(bad))

    def listed(self: object) -> list[int]:
        raise AssertionError("the sweep listed every run id")

    monkeypatch.setattr(sweep.SweepSpec, "run_ids", listed)
    before = snapshot(work)
    refused(run("sweep", "million.toml", "--out", "m", "--workers", "1", cwd=work), first, needle)
    assert snapshot(work) == before


def test_a_refused_engine_makes_nothing(work: Path) -> None:
    import dataclasses

    from amfc_pin.control import registry

    saved = dict(registry._REGISTRY)
    # A plug-in without a compiled step: PD + gravity's entry without its kernel, in this process only.
    registry.register(dataclasses.replace(registry.get("pd-gravity"), name="slow", compiled=None))
    try:
        (work / "slow.toml").write_text(
            'engine = "compiled"\n[fixed]\nduration = 0.05\n[axes]\ncontroller = ["slow"]\n'
        )
        before = snapshot(work)
        refused(run("sweep", "slow.toml", "--out", "s", "--workers", "1", cwd=work), "no compiled step", "engine")
        assert snapshot(work) == before
    finally:
        registry._REGISTRY.clear()
        registry._REGISTRY.update(saved)


def _as_nobody(command: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    nobody = pwd.getpwnam("nobody")

    def demote() -> None:
        os.setgroups([])  # not root's supplementary groups either
        os.setgid(nobody.pw_gid)
        os.setuid(nobody.pw_uid)

    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=120, env=env, preexec_fn=demote)


# This environment's packages run by another interpreter of the same Python: without ``site`` (-S), so
# that none of the system's own packages come first, then with this environment's site-packages added
# as a site folder (its .pth files included: an editable install's checkout, Pinocchio's prefix).
NOBODY_LAUNCH = ("import runpy, site, sys; site.addsitedir(sys.argv.pop(1)); "
                 "runpy.run_module('amfc_pin', run_name='__main__', alter_sys=True)")  # fmt: skip


def _amfc_pin_for_nobody(cwd: Path, env: dict[str, str]) -> list[str] | None:
    """``amfc-pin`` as nobody can run it, or None.

    The console script next to this interpreter if nobody may run it; else, as ``.ci/run`` falls back
    to ``/usr/bin/python3`` where the interpreter lives in a folder only root may enter (pyenv's under
    /root), the system's python3 of the same major.minor version on this environment's packages.
    """
    from cli_helpers import amfc_pin_executable

    system = Path("/usr/bin/python3")
    candidates = [amfc_pin_executable()]
    if system.exists():
        found = subprocess.run([str(system), "-c", "import sys; print(sys.version_info[:2])"], capture_output=True,
                               text=True, timeout=60)  # fmt: skip
        if found.stdout.strip() == str(sys.version_info[:2]):
            candidates.append([str(system), "-S", "-c", NOBODY_LAUNCH, sysconfig.get_paths()["purelib"]])
    for command in candidates:
        try:
            if _as_nobody([*command, "--version"], cwd, env).returncode == 0:
                return command
        except PermissionError:
            continue
    return None


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root, to make a root-owned file and run as nobody")
def test_as_another_user_a_root_owned_read_only_file_is_refused_not_replaced() -> None:
    import shutil
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="amfc-pin-guard-"))  # outside pytest's 0700 tmp folders
    try:
        work, home = folder / "work", folder / "home"
        for made in (folder, work, home):
            made.mkdir(exist_ok=True)
            made.chmod(0o777)  # nobody may write the folder, so the rename would succeed
        (work / "base.toml").write_text("root's read-only file\n")
        (work / "base.toml").chmod(0o444)
        before = snapshot(work)
        # NUMBA_DISABLE_JIT: nobody cannot write numba's cache, so each start would compile every kernel in
        # memory (~2-20 s); the refusal comes before any kernel runs (.ci/run runs the compiled read-only case).
        env = dict(os.environ, HOME=str(home), PYTHONWARNINGS="error", NUMBA_DISABLE_JIT="1")
        command = _amfc_pin_for_nobody(work, env)
        if command is None:
            pytest.skip("nobody can run this interpreter (in a folder only root may enter) or the system's"
                        f" python3 {sys.version_info[0]}.{sys.version_info[1]} on these packages")  # fmt: skip
        proc = _as_nobody([*command, "simulate", "--duration", "0.01", "--csv", "base.toml"], work, env)
        assert proc.returncode == 2, (proc.returncode, proc.stderr, command)
        assert proc.stderr.startswith("amfc-pin: error: --csv 'base.toml' exists and cannot be opened for writing")
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert snapshot(work) == before
        assert (work / "base.toml").stat().st_uid == 0
        assert (work / "base.toml").stat().st_mode & 0o7777 == 0o444
    finally:
        shutil.rmtree(folder)


def test_a_scheduler_that_cannot_be_reached_makes_nothing(work: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import dask.distributed

    def unreachable(address: str, **kwargs: object) -> None:
        raise OSError(f"Timed out trying to connect to {address}")

    monkeypatch.setattr(dask.distributed, "Client", unreachable)
    before = snapshot(work)
    refused(run("sweep", "spec.toml", "--out", "s", "--scheduler", "tcp://127.0.0.1:1", cwd=work),
            "cannot reach the Dask scheduler")  # fmt: skip
    assert snapshot(work) == before  # no s/: the folder waits for the cluster to hold the runs
