"""Paste the result tables of README.md and docs/verdict.md from the committed reports under ``docs/``.

Each table sits between ``<!-- generated:NAME -->`` and ``<!-- /generated -->``; which report makes which
table: docs/architecture.md. ``--check`` exits 1 if a page is out of date. Never typed by hand.
"""

from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
BLOCK = re.compile(r"(<!-- generated:(?P<name>[a-z0-9-]+) -->\n)(?P<body>.*?)(<!-- /generated -->)", re.DOTALL)


def read(path: Path) -> list[dict[str, str]]:
    """The rows of a CSV report."""
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def num(text: str | float | None, digits: int = 3) -> str:
    """A number for a table cell; an em dash for a missing one."""
    if text in (None, ""):
        return "—"
    return f"{float(text):.{digits}g}" if digits < 0 else f"{float(text):.{digits}f}"


def controllers() -> str:
    """Every registered controller: what it computes and needs, its counted cost, its step time, how it tracks."""
    from amfc_pin.control import registry

    counts = {(r["robot"], r["controller"]): r for r in read(DOCS / "results" / "table4.csv")}
    bench = {(r["robot"], r["controller"]): r for r in read(DOCS / "results" / "bench.csv") if r["benchmark"] == "step"}
    held = {r["controller"]: r for r in read(DOCS / "evaluate" / "summary.csv")
            if (r["drive"], r["delay"], r["scenario_class"]) == ("ideal", "0", "feasible")}  # fmt: skip
    robots = ("puma600", "ur5", "xarm7")
    lines = ["| controller | what it computes | model structure | inertial parameters | gravity | acceleration |"
             " mult. / add. per step, n = 3 · 6 · 7 | step time × AMFC's, n = 3 · 6 · 7 |"
             " held-out median max error, feasible, ideal drive, no delay [deg] |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name in registry.names():
        entry = registry.get(name)
        cost = " · ".join(f"{counts[(r, name)]['multiplications']} / {counts[(r, name)]['additions']}"
                          for r in robots if (r, name) in counts)  # fmt: skip
        time = " · ".join(f"{float(bench[(r, name)]['ratio_to_amfc']):.2g}" for r in robots if (r, name) in bench)
        median = num(held[name]["median_max_error_deg"]) if name in held else "—"
        needs = " | ".join(entry.needs)
        lines.append(f"| `{name}` | {entry.summary} | {needs} | {cost or '—'} | {time or '—'} | {median} |")
    return "\n".join(lines)


def paper_tables() -> str:
    """Tables II and III, ours beside the paper's."""
    lines = ["| command | load [kg] | joint 1 [deg] | joint 2 [deg] | joint 3 [deg] |", "|---|---|---|---|---|"]
    for command, name in (("step (Table II)", "table2.csv"), ("ramp (Table III)", "table3.csv")):
        for row in read(DOCS / "results" / name):
            cells = []
            for j in (1, 2, 3):
                ours, paper = row[f"joint{j}_deg"], row[f"joint{j}_paper_deg"]
                text = num(ours)
                if paper:
                    text += f" (paper {float(paper):.3f}, {100 * float(ours) / float(paper):.0f} %)"
                cells.append(text)
            lines.append(f"| {command} | {float(row['load_kg']):g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def baselines() -> str:
    """Every controller on the paper's cells: error / peak torque per load."""
    rows = read(DOCS / "results" / "tracking.csv")
    groups: dict[tuple[str, str, str], dict[float, tuple[float, float]]] = {}
    for r in rows:
        key = (r["controller"], r["believed_model"], r["command"])
        error, torque = float(r["max_error_deg"] or "nan"), float(r["max_abs_torque_nm"] or "nan")
        old = groups.setdefault(key, {}).get(float(r["payload_kg"]), (0.0, 0.0))
        groups[key][float(r["payload_kg"])] = (max(old[0], error), max(old[1], torque))
    loads = sorted({float(r["payload_kg"]) for r in rows})
    head = "| controller | believed model | command | " + " | ".join(f"{p:g} kg" for p in loads) + " |"
    lines = [head, "|---|---|---|" + "---|" * len(loads)]
    for (name, belief, command), cells in groups.items():
        values = " | ".join(f"{cells[p][0]:.3g}° / {cells[p][1]:.0f} N·m" for p in loads)
        lines.append(f"| `{name}` | {belief} | {command} | {values} |")
    return "\n".join(lines)


def tuned() -> str:
    """Each controller's default and tuned design, their validation objective, and which ships."""
    data = json.loads((DOCS / "tune" / "tuned.json").read_text(encoding="utf-8"))
    rows = {(r["controller"], r["candidate"]): r for r in read(DOCS / "tune" / "validation.csv")}
    lines = [f"`{data['command']}`:", "", "| controller | default design | tuned design | tuned at box edge |"
             " validation objective, default / tuned [deg] | failed validation runs, default / tuned | ships |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name in data["chosen"]:
        default, tuned_row = rows[(name, "default")], rows[(name, "tuned")]
        edge = " ".join(data["at_box_edge"][name]) or "—"
        lines.append(f"| `{name}` | {default['design']} | {tuned_row['design']} | {edge} |"
                     f" {num(default['objective'])} / {num(tuned_row['objective'])} |"
                     f" {default['failed_runs']} / {tuned_row['failed_runs']} of {default['runs']} |"
                     f" {data['chosen'][name]} |")  # fmt: skip
    return "\n".join(lines)


CLASSES = ("feasible", "marginal", "infeasible")  # the scenario classes, in the tables' order


def sig(value: str | float, signed: bool = False) -> str:
    """Three significant digits, trailing zeros kept: ``5.30``, ``0.843``, ``28.1``; ``+`` on request."""
    text = f"{float(value):{'+' if signed else ''}#.3g}"
    return text.rstrip(".")


def _ci(row: dict[str, str], statistic: str) -> str:
    """``4.06 [3.52, 4.72]``: a summary.csv statistic and its 95 % interval [deg]; an em dash without one."""
    value = row[f"{statistic}_max_error_deg"]
    if not value:
        return "—"
    low, high = row[f"{statistic}_ci_low"], row[f"{statistic}_ci_high"]
    return f"{sig(value)} [{sig(low)}, {sig(high)}]"


def _rank_key(row: dict[str, str]) -> tuple[int, float]:
    """Fewest failed runs first, then the smallest median over the runs that did not fail."""
    median = row["median_max_error_deg"]
    return int(row["failed"]), float(median) if median else float("inf")


def ranking(classes: tuple[str, ...] = CLASSES) -> str:
    """The held-out verdict: per scenario class, drive and delay, every controller ranked, with the paired tests.

    From docs/evaluate/summary.csv and paired.csv, the groups of ``classes``. Rank: fewest failed runs,
    then the smallest median; equal keys share a rank.
    """
    rows = [r for r in read(DOCS / "evaluate" / "summary.csv") if r["scenario_class"] in classes]
    pairs = {(r["controller"], r["drive"], r["delay"], r["scenario_class"]): r
             for r in read(DOCS / "evaluate" / "paired.csv")}  # fmt: skip
    lines = ["| class | drive, delay | rank | controller | runs | failed | median [deg] [95 % CI] |"
             " worst [deg] [95 % CI] | AMFC − it, median [deg] (AMFC closer in) | p |",
             "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    groups = list(dict.fromkeys((r["scenario_class"], r["drive"], r["delay"]) for r in rows))
    groups.sort(key=lambda g: (CLASSES.index(g[0]), g[1], int(g[2])))
    for label, drive, delay in groups:
        group = sorted((r for r in rows if (r["scenario_class"], r["drive"], r["delay"]) == (label, drive, delay)),
                       key=_rank_key)  # fmt: skip
        rank = 0
        for i, r in enumerate(group):
            if i == 0 or _rank_key(r) != _rank_key(group[i - 1]):
                rank = i + 1
            pair = pairs.get((r["controller"], drive, delay, label))
            if pair is None or not pair["median_difference_deg"]:
                difference, p = "—", "—"
            else:
                difference = f"{sig(pair['median_difference_deg'], True)} ({pair['amfc_better']} of {pair['pairs']})"
                p = f"{float(pair['p_value']):.2g}"
            lines.append(f"| {label} | {drive}, {delay} | {rank} | `{r['controller']}` | {r['runs']} | {r['failed']} |"
                         f" {_ci(r, 'median')} | {_ci(r, 'worst')} | {difference} | {p} |")  # fmt: skip
    return "\n".join(lines)


def goal() -> str:
    """The held-out goal, read off the held-out summary: the AMFC's worst error against the best baseline's.

    A controller with a failed run in the group has no worst error to compare: it counts as beaten by
    every controller without one.
    """
    rows = read(DOCS / "evaluate" / "summary.csv")
    lines = []

    def worst(r: dict[str, str]) -> float:
        return float("inf") if r["failed"] != "0" or not r["worst_max_error_deg"] else float(r["worst_max_error_deg"])

    def shown(v: float) -> str:
        return "a failed run" if v == float("inf") else f"{v:.2f}°"

    groups = list(dict.fromkeys((r["scenario_class"], r["drive"], r["delay"]) for r in rows))
    groups.sort(key=lambda g: (CLASSES.index(g[0]), g[1], int(g[2])))
    for label, drive, delay in groups:
        key = (label, drive, delay)
        group = {r["controller"]: r for r in rows if (r["scenario_class"], r["drive"], r["delay"]) == key}
        if "amfc" not in group:
            continue
        amfc = worst(group["amfc"])
        others = {n: worst(r) for n, r in group.items() if n != "amfc"}
        best = min(others, key=others.get)
        beaten = sorted(n for n, v in others.items() if v < amfc)
        verdict = ("met: no baseline's worst is smaller" if not beaten
                   else f"not met: {', '.join(f'`{n}` ({shown(others[n])})' for n in beaten)} beat it")  # fmt: skip
        lines.append(f"- {label} scenarios, {drive} drive, delay {delay}: the AMFC's worst max error is {shown(amfc)},"
                     f" the best baseline's (`{best}`) {shown(others[best])}; {verdict}.")  # fmt: skip
    return "\n".join(lines)


SPEED_TARGETS = (
    "`tune` of all six controllers at budget 120 (PUMA, 2 workers) ≤ 90 s",
    "`evaluate`, every controller, both drives (PUMA, 2 workers) ≤ 30 s",
    "a sweep of every controller ≥ 700× real time per core on 2 workers",
    "2 workers ≥ 1.7× one on a sweep of ≥ 1000 runs",
    "a 90-run sweep (AMFC, computed torque, PD + gravity, 2 s each) no slower on the default than in-process",
    "`simulate` on the Pinocchio path ≥ 150× real time",
    "a 4-s `simulate` end to end within 0.15 s of the import floor (`import numpy, pinocchio, numba`)",
)  # one row each in the speed table, in this order


SPEED_VALUES = ("{:.1f} s", "{:.1f} s", "{:.0f}×", "{:.2f}×", "{:.2f}×", "{:.0f}×", "{:+.2f} s")  # each target's
# headline number, as :func:`speed_runs` shows its range: wall time, per core, 2 against 1 worker, default against
# in-process, the AMFC's real-time factor, the time over the import floor


def _speed_measures(rows: list[dict[str, str]]) -> list[tuple[str, bool | None, float] | None]:
    """What one bench run says of each of :data:`SPEED_TARGETS`, or None without its rows.

    Each is (measured, met, value): met None when the run's rounds disagree too much to judge; value the
    target's headline number (:data:`SPEED_VALUES`).
    """
    sim = {r["controller"]: float(r["real_time_factor"]) for r in rows
           if r["benchmark"] == "simulator" and r["robot"] == "puma600"}  # fmt: skip
    bare = {r["case"]: float(r["real_time_factor"]) for r in rows
             if r["benchmark"] == "simulator-floor" and r["robot"] == "puma600"}  # fmt: skip
    # a bench.csv older than the case column has no command rows and no sweep the targets name
    case = {(r.get("case"), r["workers"]): r for r in rows if r["benchmark"] in ("sweep", "command")}
    pool = {r["workers"]: float(r["real_time_per_core"]) for r in rows
            if r["benchmark"] == "compiled-loop" and r.get("case") == "pool"}  # fmt: skip
    command = {r.get("case"): r for r in rows if r["benchmark"] == "command"}
    by_case = {name: r for (name, _), r in case.items()}
    out: list[tuple[str, bool | None, float] | None] = []
    for name, limit in (("tune", 90.0), ("evaluate", 30.0)):
        wall = float(command[name]["wall_s"]) if name in command else None
        out.append(None if wall is None else (f"{wall:.1f} s", wall <= limit, wall))
    one, two = case.get(("robustness", "1")), case.get(("robustness", "2"))
    if two is None:
        out.append(None)
    else:
        per_core = float(two["real_time_per_core"])
        alone = "" if one is None else f"; on 1 worker {float(one['real_time_per_core']):.0f}×"
        if {"1", "2"} <= pool.keys():  # the machine's own scaling, in the same run
            alone += (f"; the AMFC's compiled loop in a process pool, no Dask: {pool['1']:.0f}× in one process,"
                      f" {pool['2']:.0f}× per core in two at once")  # fmt: skip
        out.append(
            (
                f"{per_core:.0f}× per core (the robustness sweep, {two['runs']} runs, after an untimed round{alone})",
                per_core >= 700,
                per_core,
            )
        )
    if one is None or two is None:
        out.append(None)
    else:
        ratio = float(two["runs_per_s"]) / float(one["runs_per_s"])
        text = f"{float(two['runs_per_s']):.0f} runs/s on 2, {float(one['runs_per_s']):.0f} on 1: {ratio:.2f}×"
        spread = max(float(r["iqr_us"]) / float(r["median_us"]) for r in (one, two))
        if spread > 0.25:  # the rounds disagree (e.g. one paid the per-process caches): no verdict from them
            out.append(
                (f"{text}, but one setting's rounds differ by {100 * spread:.0f} % of their median", None, ratio)
            )
        else:
            out.append((f"{text} ({two['runs']} runs)", ratio >= 1.7 and int(two["runs"]) >= 1000, ratio))
    here, default = by_case.get("mixed-90 in-process"), by_case.get("mixed-90 default")
    if here is None or default is None:
        out.append(None)
    else:
        a, b = float(default["wall_s"]), float(here["wall_s"])
        where = ("in-process: its work is below the default's bound for a cluster" if int(default["workers"]) == 1
                 else f"{default['workers']} workers, the cluster's start included")  # fmt: skip
        # On one worker the default ran the very code of the in-process case: a gap inside the rounds' spread
        # (the larger IQR of the two) is noise, not a slower default. A default on a cluster gets no such allowance.
        same_code = int(default["workers"]) == 1
        noise = max(float(default["iqr_us"]), float(here["iqr_us"])) * 1e-6 if same_code else 0.0  # [s]
        within = f" (the same code; the gap within the rounds' IQR, {noise * 1e3:.1f} ms)" if b < a <= b + noise else ""
        out.append(
            (f"{a:.3f} s on the default ({where}), {b:.3f} s in-process: {a / b:.2f}×{within}", a <= b + noise, a / b)
        )
    if "amfc" not in sim:
        out.append(None)
    else:
        spread = f"{min(sim.values()):.0f}-{max(sim.values()):.0f}×"
        text = f"{sim['amfc']:.0f}× (AMFC; {spread} over the controllers)"
        if {"held torque", "aba only"} <= bare.keys():  # the path without a control law, in the same run
            text += (f"; without a control law {bare['held torque']:.0f}× (a held torque), and the path's four"
                     f" `pinocchio.aba` calls a period alone {bare['aba only']:.0f}×")  # fmt: skip
        out.append((text, sim["amfc"] >= 150, sim["amfc"]))
    run, floor = command.get("simulate"), command.get("import-floor")
    if run is None or floor is None:
        out.append(None)
    else:
        a, b = float(run["wall_s"]), float(floor["wall_s"])
        out.append((f"{a:.2f} s, the floor {b:.2f} s: {a - b:+.2f} s", a - b <= 0.15, a - b))
    return out


def speed() -> str:
    """The speed targets, one row each, beside one bench run (docs/results/bench.csv), each marked met or not met.

    A target whose rows the run lacks reads "not measured" (``tune``, ``evaluate`` and the robustness
    sweep need ``amfc-pin bench --commands``).
    """
    lines = ["| target | measured | |", "|---|---|---|"]
    for target, measure in zip(SPEED_TARGETS, _speed_measures(read(DOCS / "results" / "bench.csv")), strict=True):
        if measure is None:
            lines.append(f"| {target} | — | not measured |")
        else:
            measured, ok, _ = measure
            verdict = "not judged" if ok is None else "met" if ok else "**not met**"
            lines.append(f"| {target} | {measured} | {verdict} |")
    return "\n".join(lines)


def speed_runs() -> str:
    """Each speed target's headline number over the reported run and the code's other runs (docs/results/bench-runs/).

    A run that does not measure a target, or whose rounds disagree too much to judge it, is left out of that row.
    """
    runs = [
        read(path)
        for path in [DOCS / "results" / "bench.csv", *sorted((DOCS / "results" / "bench-runs").glob("*.csv"))]
    ]
    measures = [_speed_measures(rows) for rows in runs]
    lines = [f"| target | over {len(runs)} runs | met in |", "|---|---|---|"]
    for i, (target, shown) in enumerate(zip(SPEED_TARGETS, SPEED_VALUES, strict=True)):
        judged = [m[i] for m in measures if m[i] is not None and m[i][1] is not None]
        if not judged:
            lines.append(f"| {target} | — | not measured |")
            continue
        low, high = min(m[2] for m in judged), max(m[2] for m in judged)
        span = (
            shown.format(low)
            if shown.format(low) == shown.format(high)
            else f"{shown.format(low)} to {shown.format(high)}"
        )
        lines.append(f"| {target} | {span} | {sum(bool(m[1]) for m in judged)} of {len(judged)} |")
    return "\n".join(lines)


def robots() -> str:
    """The held-out table on each arm (docs/evaluate/robots/robots.csv), ideal drive, rated limits, each delay."""
    rows = read(DOCS / "evaluate" / "robots" / "robots.csv")
    parts = " | ".join(f"{label}: runs (failed) | median [deg] | worst [deg]" for label in CLASSES)
    lines = [f"| robot | held-out payloads [kg] | controller | delay | {parts} |", "|---|---|---|---|" + "---|" * 9]
    groups: dict[tuple[str, str, str], dict[str, dict[str, str]]] = {}
    for r in rows:
        if r["drive"] == "ideal":
            groups.setdefault((r["robot"], r["controller"], r["delay"]), {})[r["scenario_class"]] = r

    def part(r: dict[str, str] | None) -> str:
        if r is None:
            return "0 | — | —"
        failed = f" ({r['failed']})" if r["failed"] != "0" else ""
        return f"{r['runs']}{failed} | {num(r['median_max_error_deg'])} | {num(r['worst_max_error_deg'])}"

    payloads = {r["robot"]: r["payloads_kg"].replace(" ", ", ") for r in rows}
    for (robot, controller, delay), by in groups.items():
        cells = " | ".join(part(by.get(label)) for label in CLASSES)
        lines.append(f"| {robot} | {payloads[robot]} | `{controller}` | {delay} | {cells} |")
    return "\n".join(lines)


SIMULATOR_STEPS = 1000  # sampling periods of every simulator benchmark call (benchmarks/test_simulator.py)


def scaling() -> str:
    """The closed loop's cost per sampling period against n, from one bench run (docs/results/bench.csv)."""
    rows = [r for r in read(DOCS / "results" / "bench.csv") if r["benchmark"] == "simulator"]
    robots = list(dict.fromkeys((r["robot"], int(r["n"])) for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    cost = {(r["robot"], r["controller"]): float(r["median_us"]) / SIMULATOR_STEPS for r in rows}
    head = "| robot | n | " + " | ".join(f"`{c}`" for c in controllers) + " |"
    lines = [head, "|---|---|" + "---|" * len(controllers)]
    for robot, n in sorted(robots, key=lambda item: item[1]):
        cells = " | ".join(f"{cost[(robot, c)]:.0f}" if (robot, c) in cost else "—" for c in controllers)
        lines.append(f"| {robot} | {n} | {cells} |")
    return "\n".join(lines)


TABLES = {
    "robots": robots,
    "scaling": scaling,
    "controllers": controllers,
    "paper-tables": paper_tables,
    "baselines": baselines,
    "tuned": tuned,
    "ranking": ranking,
    "ranking-feasible": lambda: ranking(("feasible",)),
    "goal": goal,
    "speed": speed,
    "speed-runs": speed_runs,
}


def render(text: str) -> str:
    """``text`` with every generated block made anew."""

    def block(match: re.Match[str]) -> str:
        name = match.group("name")
        if name not in TABLES:
            raise SystemExit(f"README: unknown generated block {name!r}; known: {', '.join(TABLES)}")
        return f"{match.group(1)}{TABLES[name]()}\n{match.group(4)}"

    return BLOCK.sub(block, text)


PAGES = ("README.md", "docs/verdict.md")  # the pages with generated blocks, from the repository's root


def main(argv: list[str]) -> int:
    """Rewrite :data:`PAGES`, or with ``--check`` exit 1 when one differs from what the reports give."""
    stale = []
    for name in PAGES:
        path = ROOT / name
        old = path.read_text(encoding="utf-8")
        new = render(old)
        if new == old:
            continue
        if "--check" in argv:
            stale.append(name)
        else:
            path.write_text(new, encoding="utf-8")
    if stale:
        print(f"{', '.join(stale)} out of date: run python tools/readme_tables.py", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
