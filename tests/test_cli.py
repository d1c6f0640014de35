"""The CLI as users run it: reproduce, simulate, compare.

reproduce runs once per session (conftest.py); every command runs in this process, through the CLI's
entry function (:func:`cli_helpers.run_cli`).
"""

from __future__ import annotations

import csv
from pathlib import Path

from amfc_pin.control import registry
from amfc_pin.paper import TABLE_II, TABLE_III
from amfc_pin.study.paper_study import TRACKING_COLUMNS

from cli_helpers import run_cli

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_reproduce_writes_every_report(reproduced: tuple[Path, str]) -> None:
    out, stdout = reproduced
    for name in ("tracking.csv", "table2.csv", "table3.csv", "table4.csv", "fig2.png", "fig3.png"):
        assert (out / name).stat().st_size > 0, name
    assert "Table II" in stdout and "Table III" in stdout


def test_tracking_columns_and_amfc_beats_the_paper(reproduced: tuple[Path, str]) -> None:
    out, _ = reproduced
    with (out / "tracking.csv").open() as handle:
        header = handle.readline().strip().split(",")
    assert tuple(header[:8]) == TRACKING_COLUMNS[:8]
    rows = read_csv(out / "tracking.csv")
    assert {r["controller"] for r in rows} == set(registry.names())
    assert {"slotine-li", "passivity", "pd-gravity"} <= set(registry.names())
    checked = 0
    for r in rows:
        if r["controller"] != "amfc":
            assert r["paper_max_error_deg"] == ""
            continue
        paper = (TABLE_II if r["command"] == "step" else TABLE_III).get(float(r["payload_kg"]))
        if paper is None:
            assert r["paper_max_error_deg"] == ""
            continue
        assert float(r["paper_max_error_deg"]) == paper[int(r["joint"]) - 1]
        assert float(r["max_error_deg"]) <= float(r["paper_max_error_deg"])  # the acceptance: ≤ paper
        checked += 1
    assert checked == 15  # Table II's 6 cells and Table III's 9


def test_paper_tables_layout(reproduced: tuple[Path, str]) -> None:
    out, _ = reproduced
    for name, table in (("table2.csv", TABLE_II), ("table3.csv", TABLE_III)):
        rows = read_csv(out / name)
        assert [float(r["load_kg"]) for r in rows] == [0.0, 2.5, 5.0]
        for r in rows:
            for j in (1, 2, 3):
                paper = table.get(float(r["load_kg"]))
                assert r[f"joint{j}_paper_deg"] == ("" if paper is None else f"{paper[j - 1]:g}")
                assert float(r[f"joint{j}_deg"]) > 0


def test_figures_are_readable_pngs(reproduced: tuple[Path, str]) -> None:
    out, _ = reproduced
    import matplotlib.image

    for name in ("fig2.png", "fig3.png"):
        data = (out / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE) and data.endswith(b"IEND\xaeB`\x82")
        image = matplotlib.image.imread(out / name)
        assert image.shape[0] > 600 and image.shape[1] > 900  # four panels at a readable size
        assert image.std() > 0.05  # not blank


def test_figure_panels_have_units_and_load_legends() -> None:
    from amfc_pin.report.figures import build_paper_figure
    from amfc_pin.study.spec import RunSpec, run

    results = {p: run(RunSpec("amfc", "step", p, duration=0.2)) for p in (0.0, 2.5, 5.0)}
    fig = build_paper_figure(results, "Fig. 2")
    axes = fig.axes
    assert len(axes) == 4
    for ax, unit in zip(axes, ("[deg]", "[deg]", "[N·m]", "[N·m/rad]"), strict=True):
        assert unit in ax.get_ylabel()
        legend = ax.get_legend()
        assert legend is not None
        texts = [t.get_text() for t in legend.get_texts()]
        assert all(any(load in t for t in texts) for load in ("0 kg", "2.5 kg", "5 kg")), texts
    assert all(ax.get_xlabel() == "time [s]" for ax in axes[2:])
    assert build_paper_figure({}, "empty").texts  # every load diverged: a note instead of empty axes


def test_simulate_summary_csv_and_plot(tmp_path: Path) -> None:
    proc = run_cli("simulate", "--controller", "amfc", "--command", "ramp", "--payload", "2.5", "--duration", "1",
                   "--csv", "run.csv", "--plot", "run.png", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "max |x-q| [deg]" in proc.stdout
    rows = read_csv(tmp_path / "run.csv")
    assert len(rows) == 1001 and float(rows[-1]["t_s"]) == 1.0
    assert (tmp_path / "run.png").read_bytes().startswith(PNG_SIGNATURE)


def test_simulate_runs_with_no_flags(tmp_path: Path) -> None:
    proc = run_cli("simulate", "--duration", "0.5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "amfc, step command, payload 0 kg" in proc.stdout


def test_compare_writes_tracking_columns(tmp_path: Path) -> None:
    proc = run_cli("compare", "--controllers", "amfc,newton-euler", "--command", "step", "--payloads", "0,5",
                   "--duration", "1", "--out", "cmp.csv", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = read_csv(tmp_path / "cmp.csv")
    assert list(rows[0].keys()) == list(TRACKING_COLUMNS)
    assert len(rows) == 2 * 2 * 3
    assert {r["status"] for r in rows} == {"ok"}


SIX_CONTROLLERS = "amfc,slotine-li,pd-gravity,passivity,computed-torque,newton-euler"


def test_compare_runs_the_six_controllers(tmp_path: Path) -> None:
    # The six shipped controllers on one command line, as users type it (1 s runs to keep the test short).
    proc = run_cli("compare", "--controllers", SIX_CONTROLLERS, "--payloads", "0,5", "--duration", "1",
                   "--workers", "1", "--out", "six.csv", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = read_csv(tmp_path / "six.csv")
    assert [r["controller"] for r in rows[::6]] == SIX_CONTROLLERS.split(",")
    assert all(r["status"] == "ok" for r in rows)
    loaded = {r["controller"]: float(r["max_error_deg"]) for r in rows if r["payload_kg"] == "5" and r["joint"] == "2"}
    # With the unloaded belief the adaptive law beats its fixed twin, which beats plain PD + gravity.
    assert loaded["slotine-li"] < loaded["passivity"] < loaded["pd-gravity"] < loaded["newton-euler"]


def test_shared_and_own_flags_of_the_new_controllers(tmp_path: Path) -> None:
    # --kd is Slotine-Li's and passivity's K_D (same law, same unit); PD + gravity's gains are torques
    # per error and have flags of their own; a flag no selected controller takes is refused.
    proc = run_cli("compare", "--controllers", "slotine-li,passivity", "--kd", "150", "--lambda", "15", "--gamma",
                   "2", "--payloads", "5", "--duration", "0.5", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    proc = run_cli("simulate", "--controller", "passivity", "--gamma", "2", "--duration", "0.1", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "amfc-pin: error: --gamma is an option of slotine-li only; passivity does not take it"
    proc = run_cli("simulate", "--controller", "pd-gravity", "--kp", "9", "--duration", "0.1", cwd=tmp_path)
    assert proc.returncode == 2 and "--kp is an option of computed-torque, newton-euler only" in proc.stderr
    proc = run_cli("simulate", "--controller", "pd-gravity", "--pd-kp", "2000", "--pd-kd", "100", "--duration",
                   "0.5", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr


def test_payload_estimate_command(tmp_path: Path) -> None:
    proc = run_cli("payload-estimate", "--duration", "1", "--out", "payload.png", "--csv", "payload.csv",
                   cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "payload.png").read_bytes().startswith(PNG_SIGNATURE)
    rows = read_csv(tmp_path / "payload.csv")
    assert {r["payload_kg"] for r in rows} == {"0", "2.5", "5"} and len(rows) == 3 * 1001
    last = [r for r in rows if r["payload_kg"] == "5"][-1]
    assert 0.5 < float(last["delta_mass_kg"]) / 5.0 < 1.0  # seen 0.75 after 1 s (the estimate settles by 0.5 s)
    table = [line.split() for line in proc.stdout.splitlines() if line.split()[:1] == ["5"]]
    assert table and table[0][2] == "5"


def test_the_light_parser_prints_the_full_parsers_help_without_the_heavy_imports() -> None:
    import subprocess
    import sys

    from amfc_pin.cli.commands import light_parser
    from amfc_pin.cli.main import build_parser

    assert light_parser().format_help() == build_parser().format_help()
    code = "import sys\nfrom amfc_pin.cli.dispatch import run_cli\n"
    code += "try:\n    run_cli(['--help'])\nexcept SystemExit:\n    pass\n"
    code += "heavy = [m for m in ('numpy', 'pinocchio', 'numba', 'matplotlib') if m in sys.modules]; print(heavy)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.stdout.strip().splitlines()[-1] == "[]", proc.stdout + proc.stderr
