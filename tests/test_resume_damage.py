"""Damaged sweep folders: ``--resume`` checks every part before it replaces anything.

Each damage is named in one line (exit 2) and every file is left byte-identical. A grid whose axes
all have one value draws its figure and resumes.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from cli_helpers import snapshot
from inprocess import refused, run

SPEC = """name = "damage"
mode = "grid"
seed = 3

[fixed]
duration = 0.05

[axes]
controller = ["amfc", "newton-euler"]
payload = [0.0, 5.0]
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete sweep of 4 runs, one part each."""
    folder = tmp_path_factory.mktemp("swept")
    (folder / "spec.toml").write_text(SPEC)
    result = run("sweep", "spec.toml", "--out", "s", "--workers", "1", "--limit", "4", "--quiet", cwd=folder)
    assert result.returncode == 0, result.stderr
    return folder


def _parts(folder: Path) -> list[Path]:
    return sorted((folder / "s" / "parts").glob("part-*.csv"))


def _edit_first_part(edit: Callable[[list[str]], list[str]]) -> Callable[[Path], None]:
    def damage(folder: Path) -> None:
        part = _parts(folder)[0]
        lines = part.read_text().splitlines()
        part.write_text("\n".join(edit(lines)) + "\n")

    return damage


def _bad_run_id(lines: list[str]) -> list[str]:
    return [lines[0], "x" + lines[1], *lines[2:]]


def _far_run_id(lines: list[str]) -> list[str]:
    return [lines[0], "99" + lines[1], *lines[2:]]


def _short_row(lines: list[str]) -> list[str]:
    return [lines[0], lines[1].rsplit(",", 2)[0], *lines[2:]]


def _empty_metric(lines: list[str]) -> list[str]:
    header = lines[0].split(",")
    fields = lines[1].split(",")
    assert fields[header.index("status")] == "ok"
    fields[header.index("max_error_deg")] = ""
    return [lines[0], ",".join(fields), *lines[2:]]


def _folder_part(folder: Path) -> None:
    (folder / "s" / "parts" / "part-00000009-00000009.csv").mkdir()


def _not_utf8(folder: Path) -> None:
    part = _parts(folder)[0]
    part.write_bytes(part.read_bytes().replace(b"amfc", b"\xffmfc", 1))


def _json_list(folder: Path) -> None:
    (folder / "s" / "sweep.json").write_text("[1, 2]\n")


DAMAGES = {
    "a bad run_id": (_edit_first_part(_bad_run_id), ["line 2: run_id 'x"]),
    "a run_id beyond the sweep": (_edit_first_part(_far_run_id), ["line 2: run_id '99", "0 … 3"]),
    "a short row": (_edit_first_part(_short_row), ["line 2 has", "fields, not"]),
    "an empty metric": (_edit_first_part(_empty_metric), ["line 2: max_error_deg ''"]),
    "a part that is a folder": (_folder_part, ["part-00000009-00000009.csv", "not a regular file"]),
    "a non-UTF-8 part": (_not_utf8, ["not UTF-8"]),
    "sweep.json holding [1, 2]": (_json_list, ["sweep.json", "not a sweep's record"]),
}


@pytest.mark.parametrize("name", list(DAMAGES))
def test_a_damaged_sweep_folder_is_named_and_nothing_is_replaced(name: str, swept: Path, tmp_path: Path) -> None:
    damage, needles = DAMAGES[name]
    shutil.copytree(swept, tmp_path, dirs_exist_ok=True, symlinks=True)
    _parts(tmp_path)[-1].unlink()  # a run is missing: the resume would run it, then merge
    damage(tmp_path)
    before = snapshot(tmp_path)
    line = refused(run("sweep", "spec.toml", "--out", "s", "--limit", "4", "--workers", "1", "--resume",
                       cwd=tmp_path), *needles)  # fmt: skip
    assert "sweep" in line
    assert snapshot(tmp_path) == before  # runs.csv, summary.csv and the parts untouched, no new part


def test_an_undamaged_folder_resumes_to_the_same_runs_csv(swept: Path, tmp_path: Path) -> None:
    shutil.copytree(swept, tmp_path, dirs_exist_ok=True, symlinks=True)
    runs = (tmp_path / "s" / "runs.csv").read_bytes()
    _parts(tmp_path)[-1].unlink()
    result = run("sweep", "spec.toml", "--out", "s", "--limit", "4", "--workers", "1", "--resume", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "s" / "runs.csv").read_bytes() == runs
    assert json.loads((tmp_path / "s" / "sweep.json").read_text())["runs"] == 4


@pytest.mark.parametrize(
    "spec",
    [
        "[fixed]\nduration = 0.5\n[axes]\npayload = [0.0]\n",
        '[fixed]\nduration = 0.05\ncontroller = "newton-euler"\n[axes]\ndelay = [0]\n',
        '[fixed]\nduration = 0.05\n[axes]\ncontroller = ["amfc"]\n',
    ],
    ids=["one payload", "a fixed controller, one delay", "one controller"],
)
def test_a_grid_whose_axes_all_have_one_value_draws_its_figure_and_resumes(spec: str, tmp_path: Path) -> None:
    (tmp_path / "one.toml").write_text(spec)
    first = run("sweep", "one.toml", "--out", "s", "--workers", "1", "--quiet", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert first.stderr == ""  # --quiet: no progress, and no warning or log line from the one-value figure
    assert (tmp_path / "s" / "summary.png").stat().st_size > 0
    again = run("sweep", "one.toml", "--out", "s", "--workers", "1", "--resume", "--quiet", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert again.stderr == ""
    assert "1 runs (0 run now" in again.stdout
