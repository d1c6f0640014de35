"""The results page: collected from a folder, one self-contained HTML file, sorted and shown in a real browser."""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import pytest

from amfc_pin.cli.main import run_cli
from amfc_pin.report.files import save_figure
from amfc_pin.report.page import build_page, collect, commands, versions

INSTALL_BROWSER = (
    "no headless Chromium for the results-page test; install one: apt-get install chromium chromium-driver"
    ' (Debian) and pip install -e ".[test]" (selenium)'
)
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run")  # fmt: skip
# The errors, per joint, of the small folder's summary: sorted as numbers 0.5 < 9.75 < 10 < 120, as text not.
ERRORS = ("10", "0.5", "120", "9.75")


def small_figure(path: Path) -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 1.5))
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set(xlabel="time [s]", ylabel="angle [deg]")
    return save_figure(fig, path, dpi=60)


@pytest.fixture
def results(tmp_path: Path) -> Path:
    """A small folder as reproduce, evaluate and tune would leave it: two subfolders of reports."""
    root = tmp_path / "results"
    (root / "evaluate").mkdir(parents=True)
    (root / "tune").mkdir()
    lines = ["controller,drive,worst_max_error_deg"] + [f"c{i},ideal,{e}" for i, e in enumerate(ERRORS)]
    (root / "evaluate" / "summary.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (root / "evaluate" / "evaluate.txt").write_text("designs: amfc-pin tune --controller amfc --budget 10\n",
                                                    encoding="utf-8")  # fmt: skip
    small_figure(root / "evaluate" / "evaluation.png")
    small_figure(root / "tune" / "pareto.png")
    tuned = {"command": "amfc-pin tune --controller amfc --budget 10", "designs": {"amfc": {"f": 17.6812, "m": 11.2}},
             "status": {"amfc": "saturated"}, "worst_max_error_deg": {"amfc": 5.856}}  # fmt: skip
    (root / "tune" / "tuned.json").write_text(json.dumps(tuned), encoding="utf-8")
    (root / "tune" / ".tuned.json.tmp").write_text("{", encoding="utf-8")  # a hidden file: skipped
    return root


def test_collect_finds_each_folder_s_reports(results: Path) -> None:
    folders = {f.name: f for f in collect(results)}
    assert set(folders) == {"evaluate", "tune"}
    assert [name for name, _, _ in folders["evaluate"].tables] == ["summary.csv"]
    assert [name for name, _ in folders["evaluate"].figures] == ["evaluation.png"]
    assert [name for name, _ in folders["tune"].designs] == ["tuned.json"]
    assert commands(folders["tune"]) == ["amfc-pin tune --controller amfc --budget 10"]
    assert commands(folders["evaluate"]) == ["designs: amfc-pin tune --controller amfc --budget 10"]


def test_page_is_self_contained(results: Path) -> None:
    built = versions()
    assert set(built) == {"amfc-pin", "Python", "Pinocchio", "numpy"}
    page = build_page(collect(results), "results", built)
    assert page.count("data:image/png;base64,") == 2
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)  # nothing fetched from the network
    assert "f=17.68 m=11.2" in page and "saturated" in page and "5.856" in page
    for name, version in built.items():
        assert f"{name} {version}" in page


def test_report_command_writes_the_page(results: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "page" / "results.html"
    assert run_cli(["report", str(results), "--out", str(out)]) == 0
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert capsys.readouterr().out == f"wrote {out}\n"


@pytest.mark.parametrize("case", ["missing", "empty", "a file"])
def test_nothing_to_report_is_one_line_and_writes_nothing(case: str, tmp_path: Path, capsys) -> None:
    folder = tmp_path / "in"
    if case == "empty":
        (folder / "sub").mkdir(parents=True)
        (folder / "sub" / "notes.md").write_text("no reports here\n", encoding="utf-8")
    elif case == "a file":
        folder.write_text("x\n", encoding="utf-8")
    out = tmp_path / "new" / "page.html"
    assert run_cli(["report", str(folder), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("amfc-pin: error: report: ") and err.count("\n") == 1
    assert not (tmp_path / "new").exists()


def test_the_page_never_overwrites_a_report_it_reads(results: Path, capsys) -> None:
    summary = results / "evaluate" / "summary.csv"
    before = summary.read_bytes()
    assert run_cli(["report", str(results), "--out", str(summary)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("amfc-pin: error: --out ") and "never writes over its inputs" in err
    assert summary.read_bytes() == before


# --- In a real browser -----------------------------------------------------------------------------


def _unavailable(reason: str) -> None:
    """Skip where no browser is installed; in CI (CI=true) the test must run, so fail instead."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason} (CI must run this test)")
    pytest.skip(reason)


@pytest.fixture
def browser():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        _unavailable(INSTALL_BROWSER)
    binary = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if binary is None or driver_path is None:
        _unavailable(INSTALL_BROWSER)
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    profile = tempfile.mkdtemp(prefix="amfc-pin-chromium-")
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=driver_path), options=options)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def column(driver, table, index: int) -> list[str]:
    return [row.find_elements("tag name", "td")[index].text for row in table.find_elements("css selector", "tbody tr")]


def test_page_sorts_and_shows_every_figure_in_a_browser(browser, results: Path, tmp_path: Path) -> None:
    out = tmp_path / "page.html"
    assert run_cli(["report", str(results), "--out", str(out)]) == 0
    browser.get(out.resolve().as_uri())
    assert browser.title == "amfc-pin results: results"
    tables = browser.find_elements("css selector", "table.sortable")
    summary = next(t for t in tables if "worst_max_error_deg" in t.find_element("tag name", "thead").text)
    assert column(browser, summary, 2) == list(ERRORS)  # the file's order first
    header = summary.find_elements("tag name", "th")[2]
    header.click()
    assert column(browser, summary, 2) == ["0.5", "9.75", "10", "120"]  # as numbers, not as text
    assert column(browser, summary, 0) == ["c1", "c3", "c0", "c2"]  # whole rows move
    assert header.get_attribute("aria-sort") == "ascending"
    header.click()
    assert column(browser, summary, 2) == ["120", "10", "9.75", "0.5"]
    assert header.get_attribute("aria-sort") == "descending"
    images = browser.find_elements("tag name", "img")
    assert len(images) == 2
    for image in images:
        assert browser.execute_script("return arguments[0].complete && arguments[0].naturalWidth", image) > 0
