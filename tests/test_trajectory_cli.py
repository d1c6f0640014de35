"""``simulate`` and ``compare`` with ``--trajectory FILE.csv``: what they write, and every refusal (in-process)."""

from __future__ import annotations

import contextlib
import csv
from pathlib import Path

import numpy as np
import pytest

import amfc_pin.report.figures
from amfc_pin.study.trajectory import MAX_TRAJECTORY_SAMPLES

from inprocess import refused, run

TS = 1e-3  # [s]
START = np.radians([-30.0, -120.0, 30.0])  # [rad] the paper's start pose


def rows_of(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def wave(samples: int = 501) -> tuple[np.ndarray, np.ndarray]:
    """t [s] and x [rad]: a half-hertz wave about the start pose, starting at rest."""
    t = np.arange(samples) * TS
    x = START + np.array([0.2, 0.1, -0.15]) * (1.0 - np.cos(np.pi * t))[:, None]
    return t, x


def write(path: Path, header: list[str], rows: list[list[object]]) -> Path:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def good_rows(samples: int = 501) -> list[list[object]]:
    t, x = wave(samples)
    return [[repr(float(t[k])), *(repr(float(v)) for v in x[k])] for k in range(samples)]


HEADER = ["t", "q1", "q2", "q3"]


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    write(tmp_path / "walk.csv", HEADER, good_rows())
    return tmp_path


def test_simulate_writes_the_run_and_a_figure_naming_the_trajectory(folder: Path, monkeypatch) -> None:
    drawn = {}
    real = amfc_pin.report.figures.run_figure

    def spy(result, title, path, **kwargs):
        drawn.update(title=title, **kwargs)
        return real(result, title, path, **kwargs)

    monkeypatch.setattr(amfc_pin.report.figures, "run_figure", spy)
    done = run(
        "simulate", "--trajectory", "walk.csv", "--payload", "2.5", "--csv", "out.csv", "--plot", "out.png", cwd=folder
    )
    assert done.returncode == 0, done.stderr
    assert "amfc, trajectory walk.csv (501 samples; q̇ and q̈ derived by second-order differences)" in done.stdout
    assert "Ts = 1 ms, 0.5 s" in done.stdout
    assert drawn["title"].startswith("amfc, trajectory walk.csv, payload 2.5 kg")
    assert drawn["reference"] == "trajectory x (walk.csv)"
    assert (folder / "out.png").stat().st_size > 10_000
    rows = rows_of(folder / "out.csv")
    t, x = wave()
    assert len(rows) == 501
    for k in (0, 250, 500):  # the run's reference is the file's samples (to the CSV's 10 digits)
        assert float(rows[k]["t_s"]) == pytest.approx(t[k], abs=1e-12)
        for i in range(3):
            assert float(rows[k][f"x{i + 1}_rad"]) == pytest.approx(x[k, i], rel=1e-9)
    assert [rows[0][f"q{i + 1}_rad"] for i in range(3)] == [rows[0][f"x{i + 1}_rad"] for i in range(3)]


def test_simulates_output_converted_as_csv_md_says_runs_the_same_motion(tmp_path: Path) -> None:
    # simulate --csv's columns are not a trajectory's (t_s, x{i}_rad among u, r, status); docs/csv.md's snippet
    # converts them, and is run here exactly as written.
    first = run("simulate", "--duration", "1", "--payload", "2.5", "--csv", "run.csv", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    text = (Path(__file__).parents[1] / "docs" / "csv.md").read_text(encoding="utf-8")
    snippet = text.split("makes one, which runs the same motion again")[1].split("```python\n")[1].split("```")[0]
    with contextlib.chdir(tmp_path):
        exec(compile(snippet, "docs/csv.md", "exec"), {})
    second = run("simulate", "--trajectory", "again.csv", "--payload", "2.5", "--csv", "b.csv", cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    original, again = rows_of(tmp_path / "run.csv"), rows_of(tmp_path / "b.csv")
    columns = ["t_s", "x1_rad", "x2_rad", "x3_rad"]
    assert [[r[c] for c in columns] for r in again] == [[r[c] for c in columns] for r in original]  # same text
    q = np.array([[float(r[f"q{i}_rad"]) for i in (1, 2, 3)] for r in original])
    q_again = np.array([[float(r[f"q{i}_rad"]) for i in (1, 2, 3)] for r in again])
    # Not bit for bit: ẋ and ẍ are now derived (O(Ts²)) from x's 10 printed digits instead of the model's own;
    # measured 1e-6 rad apart, a tenth of this bound.
    assert np.max(np.abs(q - q_again)) <= 1e-5


def test_compare_runs_every_controller_on_the_trajectory(folder: Path) -> None:
    done = run(
        "compare",
        "--trajectory",
        "walk.csv",
        "--controllers",
        "amfc,pd-gravity",
        "--payloads",
        "0,2.5",
        "--out",
        "table.csv",
        "--quiet",
        cwd=folder,
    )
    assert done.returncode == 0, done.stderr
    rows = rows_of(folder / "table.csv")
    assert len(rows) == 2 * 2 * 3
    assert {r["command"] for r in rows} == {"trajectory:walk.csv"}
    assert {r["duration_s"] for r in rows} == {"0.5"} and {r["omega_rad_s"] for r in rows} == {"3"}
    assert all(r["status"] == "ok" and r["paper_max_error_deg"] == "" for r in rows)
    assert "trajectory:walk.csv  unloaded" in done.stdout  # the table's command column is as wide as the name


def test_the_help_states_the_format() -> None:
    for command in ("simulate", "compare"):
        text = run(command, "--help", cwd=Path.cwd()).stdout
        flat = " ".join(text.split())
        assert "--trajectory FILE.csv" in flat and "t,q1,…,qn [s, rad]" in flat, command
        assert f"4 to {MAX_TRAJECTORY_SAMPLES:,} rows" in flat and "derived by second- order differences" in flat


# --- refusals: one line, exit 2, no output ---------------------------------------------------------


def _lines() -> list[str]:
    return [",".join(map(str, row)) for row in good_rows()]


REFUSALS = {
    "empty": ([], "the file is empty"),
    "header only": (["t,q1,q2,q3"], "0 samples; at least 4 rows"),
    "too short": (["t,q1,q2,q3", *_lines()[:3]], "3 samples; at least 4 rows"),
    "missing t": (["time,q1,q2,q3", *_lines()], "no column 't'"),
    "missing column": (["t,q1,q3,q4", *_lines()], "column q2 is missing"),
    "duplicate column": (["t,q1,q2,q2", *_lines()], "column 'q2' appears twice"),
    "unknown column": (["t,q1,q2,q3,speed", *(line + ",0" for line in _lines())], "unknown column 'speed'"),
    "partial velocities": (["t,q1,q2,q3,qd1", *(line + ",0" for line in _lines())], "qd2 is missing"),
    "wrong joint count": (
        ["t,q1,q2", *(",".join(line.split(",")[:3]) for line in _lines())],
        "2 joints; robot 'puma600' has 3",
    ),
    "ragged row": (["t,q1,q2,q3", *_lines()[:9], "0.009,1,2", *_lines()[10:]], "line 11 has 3 fields"),
    "not a number": (["t,q1,q2,q3", *_lines()[:9], "0.009,abc,0,0", *_lines()[10:]], "line 11, column q1: 'abc'"),
    "nan": (["t,q1,q2,q3", *_lines()[:9], "0.009,nan,0,0", *_lines()[10:]], "line 11, column q1: nan is not finite"),
    "inf": (["t,q1,q2,q3", *_lines()[:9], "0.009,0,-inf,0", *_lines()[10:]], "line 11, column q2: -inf is not finite"),
    "dropped sample": (["t,q1,q2,q3", *_lines()[:50], *_lines()[51:]], "timestamps must be uniform at Ts = 1 ms"),
    "another period": (
        ["t,q1,q2,q3", *(",".join([repr(2 * float(line.split(",")[0])), *line.split(",")[1:]]) for line in _lines())],
        "sampled every 2 ms; this run's Ts is 1 ms",
    ),
    "late start": (
        ["t,q1,q2,q3", *(",".join([repr(0.5 + float(line.split(",")[0])), *line.split(",")[1:]]) for line in _lines())],
        "t starts at 0.5 s; it must start at 0",
    ),
    "time backwards": (["t,q1,q2,q3", *_lines()[:5], _lines()[3], *_lines()[6:]], "t must increase"),
    "outside the limits": (
        ["t,q1,q2,q3", *_lines()[:9], "0.009,0,12,0", *_lines()[10:]],
        "joint 2 at t = 0.009 s is 687.549°, outside puma600's limits [-540, 540]°",
    ),
}


@pytest.mark.parametrize("case", list(REFUSALS))
def test_a_bad_trajectory_file_is_refused_in_one_line_with_no_output(tmp_path: Path, case: str) -> None:
    lines, needle = REFUSALS[case]
    (tmp_path / "bad.csv").write_text("\n".join(lines) + ("\n" if lines else ""), encoding="utf-8")
    for command, output in (("simulate", "--csv"), ("compare", "--out")):
        done = run(command, "--trajectory", "bad.csv", output, "out.csv", cwd=tmp_path)
        line = refused(done, f"--trajectory bad.csv: {needle}")
        assert "accepted" in line or "must" in line or "is not" in line or "set the run's Ts" in line, line
        assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_too_long_a_file_is_refused_at_the_projects_bound(tmp_path: Path, monkeypatch) -> None:
    import amfc_pin.study.trajectory as trajectory

    monkeypatch.setattr(trajectory, "MAX_TRAJECTORY_SAMPLES", 100)  # the bound's check, without 200,002 rows
    write(tmp_path / "long.csv", HEADER, good_rows(101))
    refused(run("simulate", "--trajectory", "long.csv", cwd=tmp_path), "more than 100 samples; at most that many")
    write(tmp_path / "fits.csv", HEADER, good_rows(100))
    assert run("simulate", "--trajectory", "fits.csv", cwd=tmp_path).returncode == 0


@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_a_missing_or_unreadable_file_is_refused(tmp_path: Path, command: str) -> None:
    refused(run(command, "--trajectory", "nowhere.csv", cwd=tmp_path), "--trajectory nowhere.csv: cannot read the file")
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00t,q1\n")
    refused(run(command, "--trajectory", "binary.csv", cwd=tmp_path), "not UTF-8 text")


@pytest.mark.parametrize(
    "flags",
    [
        ["--command", "ramp"],
        ["--command", "step"],
        ["--omega", "4"],
        ["--zeta", "0.9"],
        ["--duration", "0.5"],
        ["--start=-30,-120,30"],
        ["--goal", "0,0,0"],
        ["--omega", "4", "--duration", "1"],
    ],
)
@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_flags_a_trajectory_replaces_are_refused_beside_it(folder: Path, command: str, flags: list[str]) -> None:
    given = [flag.split("=")[0] for flag in flags if flag.startswith("--")]
    line = refused(run(command, "--trajectory", "walk.csv", *flags, cwd=folder), f"drop {', '.join(given)}")
    assert "--trajectory is the motion and sets the run's length" in line


def test_another_robot_and_another_ts_are_checked_against_the_file(folder: Path) -> None:
    refused(run("simulate", "--trajectory", "walk.csv", "--robot", "ur5", cwd=folder), "3 joints; robot 'ur5' has 6")
    refused(
        run("simulate", "--trajectory", "walk.csv", "--ts", "0.002", cwd=folder),
        "sampled every 1 ms; this run's Ts is 2 ms",
    )


@pytest.mark.parametrize(("command", "output"), [("simulate", "--csv"), ("simulate", "--plot"), ("compare", "--out")])
def test_no_output_may_replace_the_trajectory_file(folder: Path, command: str, output: str) -> None:
    before = (folder / "walk.csv").read_bytes()
    refused(run(command, "--trajectory", "walk.csv", output, "./walk.csv", cwd=folder), "is the input --trajectory")
    assert (folder / "walk.csv").read_bytes() == before
