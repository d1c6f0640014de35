"""The README stays true: its quick start is what CI runs, its columns are what the code writes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from amfc_pin.study.paper_study import TABLE_COLUMNS, TRACKING_COLUMNS

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def readme() -> str:
    path = ROOT / "README.md"
    if not path.exists():
        pytest.skip("needs the source tree")
    return path.read_text(encoding="utf-8")


def quick_start(readme: str) -> list[str]:
    section = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.+?)\n```", section)


def test_quick_start_is_two_commands(readme: str) -> None:
    assert quick_start(readme) == ["pip install . && amfc-pin reproduce", 'pip install ".[test]" && pytest']


def test_ci_runs_the_readme_test_command(readme: str) -> None:
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert quick_start(readme)[1] in ci


def test_docs_name_every_column(readme: str) -> None:
    from amfc_pin.study.evaluate import EVALUATION_COLUMNS, PAIRED_COLUMNS, SUMMARY_COLUMNS
    from amfc_pin.study.tune import TUNE_COLUMNS, VALIDATION_COLUMNS

    columns = (ROOT / "docs" / "csv.md").read_text(encoding="utf-8")
    assert "docs/csv.md" in readme
    tune_columns = (*TUNE_COLUMNS, *VALIDATION_COLUMNS)
    for column in (*TRACKING_COLUMNS, *TABLE_COLUMNS, *tune_columns, *EVALUATION_COLUMNS, *SUMMARY_COLUMNS,
                   *PAIRED_COLUMNS):  # fmt: skip
        assert f"`{column}`" in columns, column
    assert "PLACEHOLDER" not in readme


def test_readme_tables_are_the_committed_reports(readme: str) -> None:
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "readme_tables.py"), "--check"], capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    for block in ("controllers", "paper-tables", "baselines", "tuned", "ranking-feasible"):
        assert f"<!-- generated:{block} -->" in readme, block
    verdict = (ROOT / "docs" / "verdict.md").read_text(encoding="utf-8")
    for block in ("ranking", "goal", "robots"):  # every class, the goal and every arm: on the verdict's page
        assert f"<!-- generated:{block} -->" in verdict, block


def test_the_check_catches_a_stale_verdict_page(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("readme_tables", ROOT / "tools" / "readme_tables.py")
    tables = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tables)
    for name in tables.PAGES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text((ROOT / name).read_text(encoding="utf-8"), encoding="utf-8")
    monkeypatch.setattr(tables, "ROOT", tmp_path)
    assert tables.main(["--check"]) == 0
    page = tmp_path / "docs" / "verdict.md"
    page.write_text(page.read_text(encoding="utf-8").replace("| 1 |", "| 9 |", 1), encoding="utf-8")
    assert tables.main(["--check"]) == 1


def test_readme_lists_every_registered_controller(readme: str) -> None:
    from amfc_pin.control import registry

    for name in registry.names():
        assert f"| `{name}` |" in readme, name


@pytest.mark.parametrize("name", ["tracking.csv", "table2.csv", "table3.csv", "table4.csv"])
def test_committed_reports_are_what_reproduce_writes(reproduced, name: str) -> None:
    """The reproduction is byte-stable: tracking.csv and Tables II-IV are the committed files the README quotes."""
    committed = ROOT / "docs" / "results" / name
    assert (reproduced[0] / name).read_bytes() == committed.read_bytes()
