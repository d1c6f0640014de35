"""Tables and figures a reader can use: opcount's short default and its legend, the stability map's legend and title."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from amfc_pin.cli.main import opcount_command
from amfc_pin.opcount.count import count_table
from amfc_pin.plant import arms
from amfc_pin.report.figures import plot_counts, stability_figure
from amfc_pin.study.sweep import RunRecord, column_name, parse

SPEC = (Path(__file__).resolve().parents[1] / "sweeps" / "stability-map.toml").read_text(encoding="utf-8")


@pytest.fixture
def few_default_robots(monkeypatch):
    """A small default robot list: one named arm and three chains (the real default counts 32 robots)."""
    monkeypatch.setattr(arms, "ROBOTS", ("puma600", "chain-2", "chain-3", "chain-12"))


def test_opcount_prints_the_chains_in_brief_by_default(few_default_robots, tmp_path, capsys) -> None:
    out = tmp_path / "o.csv"
    assert opcount_command(out, None, quiet=True) == 0
    lines = capsys.readouterr().out.splitlines()
    assert not any(line.startswith("chain-") and " amfc " in line for line in lines)  # no per-chain rows
    (title,) = [i for i, line in enumerate(lines) if line.startswith("chain-2 … chain-12 (3 generated chains)")]
    assert lines[title + 1].split() == ["controller", "n", "=", "2", "n", "=", "12"]  # smallest, 12, largest
    with out.open(newline="", encoding="utf-8") as handle:
        rows = {(r["robot"], r["controller"]): r for r in csv.DictReader(handle)}
    assert {robot for robot, _ in rows} == {"puma600", "chain-2", "chain-3", "chain-12"}  # the CSV has every row
    (amfc,) = [line for line in lines[title + 2 :] if line.split()[0] == "amfc"]
    expected = [f"{rows[(c, 'amfc')]['multiplications']} / {rows[(c, 'amfc')]['additions']}" for c in ("chain-2",
                "chain-12")]  # fmt: skip
    assert " ".join(amfc.split()[1:]) == " ".join(expected)
    assert any(line.startswith("puma600") and " amfc " in line for line in lines)  # the named arm in full


def test_opcount_all_prints_every_row(few_default_robots, capsys) -> None:
    assert opcount_command(None, None, quiet=True, every_row=True) == 0
    lines = capsys.readouterr().out.splitlines()
    assert {line.split()[0] for line in lines if " amfc " in line} >= {"puma600", "chain-2", "chain-3", "chain-12"}
    assert not any("generated chains" in line for line in lines)


def test_opcount_figure_keeps_the_controller_legend_without_chains() -> None:
    rows = count_table(["puma600", "ur5"])
    figure = plot_counts(rows)
    (legend,) = figure.legends
    labels = [text.get_text() for text in legend.get_texts()]
    for controller in dict.fromkeys(row.controller for row in rows):
        assert f"{controller} (counted)" in labels
    assert "puma600" in labels and "ur5" in labels
    FigureCanvasAgg(figure).draw()
    assert legend.get_window_extent().x0 >= 0 and legend.get_window_extent().x1 <= figure.bbox.x1  # not cut off
    for axis in figure.axes:
        low, high = axis.get_xlim()
        assert low < 3 and high > 6  # the markers at n = 3 and 6 are inside the axes, not on their edge
        assert {3, 6} <= {round(t) for t in axis.get_xticks()}


def stability_records() -> tuple[object, list[RunRecord]]:
    """The shipped stability-map spec with a made-up outcome: diverged where Ts·F' > 0.05 s."""
    spec = parse(SPEC)
    cx, cy = column_name(spec.figure["x"]), column_name(spec.figure["y"])
    recs = []
    for i, (ts, fp) in enumerate((ts, fp) for ts in spec.axes["ts"] for fp in spec.axes["design.f_prime"]):
        bad = ts * fp > 0.05
        recs.append(RunRecord(i, {cx: str(ts), cy: str(fp)}, bad, None if bad else 0.1, None if bad else 100.0))
    return spec, recs


def test_stability_map_names_the_case_and_its_legend_covers_no_point() -> None:
    spec, recs = stability_records()
    figure = stability_figure(spec, recs)
    (ax,) = figure.axes
    assert ax.get_title().splitlines() == [
        "stability-map: amfc, step command, payload 5 kg, duration 4 s",
        "60 runs, stable or diverged",
    ]
    FigureCanvasAgg(figure).draw()
    box = ax.get_legend().get_window_extent()
    cx, cy = column_name(spec.figure["x"]), column_name(spec.figure["y"])
    points = ax.transData.transform([(float(r.values[cx]), float(r.values[cy])) for r in recs])
    covered = [p for p in points if box.x0 <= p[0] <= box.x1 and box.y0 <= p[1] <= box.y1]
    assert not covered
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.00025", "0.0005", "0.001", "0.002", "0.004"]
