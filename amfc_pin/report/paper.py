"""The paper's study on disk: tracking.csv, Tables II-IV as CSVs, Figs 2-3 as PNGs (written atomically)."""

from __future__ import annotations

from pathlib import Path

from ..opcount.count import count_table
from ..opcount.table import COLUMNS as COUNT_COLUMNS
from ..opcount.table import csv_rows
from ..plant.arms import NAMED_ROBOTS
from ..study.paper_study import TABLE_COLUMNS, TRACKING_COLUMNS, Reproduction, format_paper_table
from .figures import paper_figure
from .files import write_csv

OUTPUTS = ("tracking.csv", "table2.csv", "table3.csv", "table4.csv", "fig2.png", "fig3.png")
TABLES = (
    ("step", "table2", "Table II: max position tracking error, step command"),
    ("ramp", "table3", "Table III: max position tracking error, ramp command"),
)
FIGURES = (
    ("step", "fig2", "Fig. 2: AMFC, step command, joint 2 (and ΔK_r of joint 3)"),
    ("ramp", "fig3", "Fig. 3: AMFC, saturated ramp command, joint 2 (and ΔK_r of joint 3)"),
)


def write_reproduction(reproduction: Reproduction, out: str | Path) -> dict[str, str]:
    """Write :data:`OUTPUTS` into ``out`` (prepared: :func:`~amfc_pin.outputs.prepare_outputs`).

    Table IV is counted here, by execution, on the named robots (:func:`amfc_pin.opcount.count.count_table`).

    Returns:
        The printable Tables II and III, by name (``table2``, ``table3``).
    """
    out = Path(out)
    write_csv(out / "tracking.csv", TRACKING_COLUMNS, [row.fields() for row in reproduction.tracking()])
    printed = {}
    for command, name, title in TABLES:
        rows = reproduction.table(command)
        write_csv(out / f"{name}.csv", TABLE_COLUMNS, rows)
        printed[name] = format_paper_table(f"{title} (AMFC, ours vs paper)", rows)
    write_csv(out / "table4.csv", COUNT_COLUMNS, csv_rows(count_table(NAMED_ROBOTS)))
    for command, name, title in FIGURES:
        paper_figure(reproduction.figure_runs(command), title, out / f"{name}.png")
    return printed
