"""``amfc-pin sweep``: bad specs refused first, Dask vs in-process byte for byte, resume, shipped specs.

Runs go through the CLI in this process (:func:`cli_helpers.run_cli`), a LocalCluster of 2 too; the
interrupted runs need the console script in a process of its own.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from amfc_pin.errors import AmfcPinError
from amfc_pin.study import sweep

from cli_helpers import amfc_pin_executable, run_cli

REPO = Path(__file__).resolve().parents[1]
SMALL = """
name = "small"
mode = "grid"
seed = 5

[fixed]
command = "step"
duration = 0.5

[axes]
controller = ["amfc", "newton-euler"]
payload = [0.0, 10.0]
noise_q = [0.0, 1e-3]
delay = [0, 2]
"""


def _ids(path: Path) -> list[int]:
    with path.open(newline="") as handle:
        return [int(row["run_id"]) for row in csv.DictReader(handle) if row["joint"] == "1"]


def test_grid_runs_csv_is_byte_identical_in_process_and_on_a_local_cluster_of_2(tmp_path: Path) -> None:
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    one = run_cli("sweep", str(spec), "--out", "one", "--workers", "1", cwd=tmp_path)
    assert one.returncode == 3, one.stderr  # the AMFC diverges at a delay of 2 samples: reports written, exit 3
    two = run_cli("sweep", str(spec), "--out", "two", "--workers", "2", cwd=tmp_path)
    assert two.returncode == 3, two.stderr
    assert "on 2 worker(s)" in two.stdout
    assert (tmp_path / "one" / "runs.csv").read_bytes() == (tmp_path / "two" / "runs.csv").read_bytes()
    assert _ids(tmp_path / "one" / "runs.csv") == list(range(16))
    for name in ("summary.csv", "summary.png", "spec.toml"):
        assert (tmp_path / "two" / name).stat().st_size > 0
    assert (tmp_path / "two" / "spec.toml").read_text() == SMALL
    with (tmp_path / "one" / "runs.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 16 * 3
    assert {r["engine"] for r in rows} == {"compiled"}
    assert all("1000 states" in r["plant_check"] and "rtol 1e-10" in r["plant_check"] for r in rows)
    assert len({r["seed"] for r in rows}) == 16  # one seed per run
    # the noise and delay axes do change the result
    by = {(r["controller"], r["payload"], r["noise_q"], r["delay"], r["joint"]): r["max_error_deg"] for r in rows}
    assert by[("amfc", "10", "0.001", "2", "2")] != by[("amfc", "10", "0", "0", "2")]
    with (tmp_path / "one" / "summary.csv").open(newline="") as handle:
        summary = list(csv.DictReader(handle))
    assert {(s["controller"], s["axis"]) for s in summary} >= {("amfc", "all"), ("newton-euler", "payload")}
    assert next(s for s in summary if s["controller"] == "amfc" and s["axis"] == "all")["runs"] == "8"


def test_interrupted_sweep_resumes_to_the_uninterrupted_result(tmp_path: Path) -> None:
    spec = tmp_path / "small.toml"
    # 60-s runs (~0.14 s each here): a chunk takes ~0.4 s, so a signal sent once the first part is seen
    # lands with ~2 s of the sweep still to run, on a machine several times faster than this one too
    spec.write_text(SMALL.replace("duration = 0.5", "duration = 60.0").replace("[0, 2]", "[0, 1, 2]"))
    out = tmp_path / "cut"
    parts = out / "parts"
    # 1: Ctrl-C once some chunks are written (a thread watches for them, while this one runs the whole sweep:
    # on one core beside the two workers, which only slows the interrupted sweep, leaving it more to do)
    proc = subprocess.Popen([*amfc_pin_executable(), "sweep", str(spec), "--out", "cut", "--workers", "2"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip

    def interrupt() -> str:
        _wait_for_parts(parts, 1, proc)
        proc.send_signal(signal.SIGINT)
        return proc.communicate(timeout=120)[1]

    with ThreadPoolExecutor(1) as pool:
        interrupted = pool.submit(interrupt)
        whole = run_cli("sweep", str(spec), "--out", "whole", "--workers", "1", cwd=tmp_path)
        err = interrupted.result()
    assert whole.returncode == 3, whole.stderr  # some runs diverge (delay)
    assert proc.returncode == 130, err
    assert not (out / "runs.csv").exists() or _ids(out / "runs.csv") != _ids(tmp_path / "whole" / "runs.csv")
    first = len(list(parts.glob("part-*.csv")))
    # 2: resume, then SIGKILL the client (and, as an OS would, its worker processes) mid-way
    proc = subprocess.Popen([*amfc_pin_executable(), "sweep", str(spec), "--out", "cut", "--workers", "2",
                             "--resume"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip
    _wait_for_parts(parts, first + 1, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    # 3: without --resume the folder is refused; with it, only the missing runs run
    again = run_cli("sweep", str(spec), "--out", "cut", "--workers", "1", cwd=tmp_path)
    assert again.returncode == 2 and "--resume" in again.stderr
    done = run_cli("sweep", str(spec), "--out", "cut", "--workers", "1", "--resume", cwd=tmp_path)
    assert done.returncode == 3, done.stderr
    ran_now = int(done.stdout.split("(")[1].split(" run now")[0])
    assert 0 < ran_now < 24
    assert (out / "runs.csv").read_bytes() == (tmp_path / "whole" / "runs.csv").read_bytes()
    ids = _ids(out / "runs.csv")
    assert ids == sorted(set(ids)) == list(range(24))  # every run once
    # a resume of another spec is refused
    spec.write_text(spec.read_text().replace("seed = 5", "seed = 6"))
    other = run_cli("sweep", str(spec), "--out", "cut", "--workers", "1", "--resume", cwd=tmp_path)
    assert other.returncode == 2 and "another spec" in other.stderr


def _wait_for_parts(parts: Path, count: int, proc: subprocess.Popen, timeout: float = 180) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if parts.is_dir() and len(list(parts.glob("part-*.csv"))) >= count:
            return
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended (exit {proc.returncode}) before {count} parts: {proc.stderr.read()}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f"no {count} parts after {timeout} s")


@pytest.mark.parametrize(("name", "limit"), [("robustness", 6), ("stability-map", 5), ("delay-gains", 5)])
def test_shipped_specs_run_at_a_small_size(name: str, limit: int, tmp_path: Path) -> None:
    shipped = REPO / "sweeps" / f"{name}.toml"
    packaged = Path(sweep.__file__).parent / "sweeps" / f"{name}.toml"
    assert shipped.read_bytes() == packaged.read_bytes()  # the package data is the repository's file
    proc = run_cli("sweep", name, "--out", "out", "--workers", "1", "--limit", str(limit), cwd=tmp_path)
    assert proc.returncode == (0 if name == "robustness" else 3), proc.stderr  # the maps cross the boundary
    assert len(_ids(tmp_path / "out" / "runs.csv")) == limit
    assert (tmp_path / "out" / "summary.png").stat().st_size > 0
    if name != "robustness":
        assert (tmp_path / "out" / "stability.png").stat().st_size > 0
    spec = sweep.parse(shipped.read_text())
    if name == "robustness":
        from amfc_pin.control import registry

        assert spec.controllers() == list(registry.names())  # every registered controller
        assert max(spec.axes["payload"]) == 10.0
        assert {"noise_q", "noise_qd", "delay", "model_error"} <= set(spec.axes)


BAD_SPECS = [
    ('mode = "grid"\nfoo = 1\n[axes]\npayload = [0.0]\n', "foo"),
    ("[axes]\npayload = []\n", "axes.payload"),
    ('[axes]\npayload = ["heavy"]\n', "axes.payload"),
    ("[axes]\nwind = [1.0]\n", "axes.wind"),
    ('[axes]\ncontroller = ["amfc", "pid"]\n', "axes.controller"),
    ('[axes]\n"design.f_prime" = [1.0]\ncontroller = ["newton-euler"]\n', "axes.design.f_prime"),
    ("[fixed]\ndelay = 1.5\n[axes]\npayload = [0.0]\n", "fixed.delay"),
    ('mode = "monte-carlo"\n[axes]\npayload = {uniform = [0, 10]}\n', "samples"),
    ('mode = "monte-carlo"\nsamples = 4\n[axes]\npayload = {gamma = [0, 10]}\n', "axes.payload"),
    ('mode = "monte-carlo"\nsamples = 4\n[axes]\ndelay = {uniform = [0, 3]}\n', "axes.delay"),
    ("[axes]\npayload = [-1.0]\n", "payload"),
    ('[axes]\npayload = [0.0]\n[figure]\nkind = "stability"\nx = "ts"\ny = "payload"\n', "figure.x"),
    ("seed = -3\n[axes]\npayload = [0.0]\n", "seed"),
    ('[axes]\nrobot = ["puma600", "atlas"]\n', "unknown robot 'atlas'"),
    ('[axes]\nrobot = ["ur5"]\nts = [1e-3]\n[figure]\nkind = "stability"\nx = "robot"\ny = "ts"\n', "figure.x"),
    ('[fixed]\n"design.anti_windup" = "conditional"\n[axes]\ntorque_limit = ["rated", "none"]\n', "needs a torque"),
    ('[axes]\nrobot = ["puma600", "ur5"]\ntorque_limit = [[90.0, 180.0, 90.0]]\n', "torque_limit takes one value"),
    ('[axes]\nrobot = ["puma600", "chain-3"]\ntorque_limit = ["rated"]\n', "robot 'chain-3' gives no rated torques"),
    ('[axes]\nrobot = ["ur5", "puma600"]\ndrive = ["puma560"]\n', "drive 'puma560' is the PUMA's"),
    ('[fixed]\nrobot = "ur5"\n[axes]\ntorque_limit = ["none", [1.0]]\n', "torque_limit takes one value per joint"),
    ("[axes\n", "TOML"),
]


@pytest.mark.parametrize(("text", "needle"), BAD_SPECS)
def test_bad_specs_are_refused_in_one_line_before_any_work(text: str, needle: str, tmp_path: Path) -> None:
    with pytest.raises(AmfcPinError, match=needle.replace(".", r"\.")):
        sweep.parse(text)
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    proc = run_cli("sweep", str(spec), "--out", "out", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and needle in proc.stderr
    assert not (tmp_path / "out" / "parts").exists()


ROBOTS = """
name = "arms"
designs = "tuned"
[fixed]
command = "step"
duration = 0.2
[axes]
robot = ["puma600", "ur5", "panda"]
controller = ["amfc", "computed-torque"]
torque_limit = ["none", "rated"]
"""


def test_a_robot_axis_runs_every_arm_compiled_with_its_own_tuned_designs_and_rated_torques(tmp_path: Path) -> None:
    from amfc_pin.study.evaluate import tuned_designs
    from amfc_pin.study.paper_study import design_text

    (tmp_path / "arms.toml").write_text(ROBOTS)
    proc = run_cli("sweep", "arms.toml", "--out", "out", "--workers", "1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with (tmp_path / "out" / "runs.csv").open(newline="") as handle:
        header = next(csv.reader(handle))
        handle.seek(0)
        rows = list(csv.DictReader(handle))
    assert header.count("robot") == 1 and header.index("robot") == 2  # an axis: written once, among the axes
    for robot, n in {"puma600": 3, "ur5": 6, "panda": 7}.items():
        mine = [r for r in rows if r["robot"] == robot]
        assert len(mine) == 2 * 2 * n  # controllers × limits × joints
        assert {r["engine"] for r in mine} == {"compiled"}
    spec = sweep.parse(ROBOTS)
    for run_id in range(spec.total):
        run, values = spec.run_spec(run_id), spec.axis_values(run_id)
        assert run.robot == values["robot"]
        assert run.design == tuned_designs(run.robot)[0][run.controller]  # the arm's own tuned design
        assert {r["design"] for r in rows if r["run_id"] == str(run_id)} == {design_text(run)}
        assert run.torque_limit == (run.arm.rated_torque if values["torque_limit"] == "rated" else None)
    summary = (tmp_path / "out" / "summary.csv").read_text()
    assert all(f"amfc,robot,{robot}," in summary for robot in ("puma600", "ur5", "panda"))


def test_monte_carlo_runs_are_pure_functions_of_spec_and_run_id() -> None:
    text = 'mode = "monte-carlo"\nsamples = 50\nseed = 9\n[axes]\ncontroller = ["amfc", "computed-torque"]\n'
    text += "payload = {uniform = [0, 10]}\ndelay = {integers = [0, 3]}\nnoise_q = {loguniform = [1e-5, 1e-3]}\n"
    spec = sweep.parse(text)
    again = sweep.parse(text, samples=80)
    assert [spec.axis_values(i) for i in range(50)] == [again.axis_values(i) for i in range(50)]
    values = [spec.axis_values(i) for i in range(50)]
    assert all(0 <= v["payload"] <= 10 and v["delay"] in (0, 1, 2, 3) for v in values)
    assert {v["controller"] for v in values} == {"amfc", "computed-torque"}
    assert spec.run_seed(3) == again.run_seed(3) != spec.run_seed(4)
    assert sweep.parse(text.replace("seed = 9", "seed = 10")).axis_values(0) != values[0]


def test_grid_ids_are_the_product_in_axis_order() -> None:
    spec = sweep.parse(SMALL)
    assert spec.total == 16
    assert spec.axis_values(0) == {"controller": "amfc", "payload": 0.0, "noise_q": 0.0, "delay": 0}
    assert spec.axis_values(1)["delay"] == 2 and spec.axis_values(8)["controller"] == "newton-euler"
    assert sweep.parse(SMALL, limit=4).run_ids() == [0, 4, 8, 12]
