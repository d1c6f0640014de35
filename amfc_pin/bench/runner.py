"""The ``amfc-pin bench`` report: every benchmark of ``benchmarks/`` in one pytest-benchmark run, as a CSV.

One CSV row per benchmark, with each median's ratio to the AMFC's, and the same printed as a table.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import re
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..control import registry
from ..errors import AmfcPinError, ExitCode
from ..outputs import prepare_folder
from ..report.files import write_csv
from ..report.progress import Progress

BENCHMARK_KINDS = (
    "step",
    "controller-step",
    "simulator",
    "simulator-floor",
    "compiled-loop",
    "sweep",
    "command",
)  # the ``benchmark`` column, in table order
COLUMNS = (
    "benchmark",
    "robot",
    "n",
    "controller",
    "median_us",
    "iqr_us",
    "rounds",
    "ratio_to_amfc",
    "iterations",
    "real_time_factor",
    "multiplications",
    "additions",
    "workers",
    "runs_per_s",
    "real_time_per_core",
    "step_us",
    "case",
    "runs",
    "wall_s",
    "command_line",
)


@dataclass(frozen=True)
class BenchRow:
    """One benchmark's result: a row of ``bench.csv``.

    Attributes:
        benchmark: ``step`` (the counted per-step computation), ``controller-step`` (a whole
            :meth:`Controller.step`), ``simulator`` (a closed-loop run on Pinocchio),
            ``simulator-floor`` (what that run costs without a control law, controller ``none``: the
            run with a held torque, or its ABA calls alone),
            ``compiled-loop`` (the same run on :mod:`amfc_pin.engine.loop`), ``sweep`` (a batch
            of runs through the executor, in-process or on a LocalCluster) or ``command`` (a whole
            ``amfc-pin`` command, or the import floor, as a subprocess).
        robot: Robot name.
        n: Number of joints.
        controller: Controller name.
        median_us: Median time of one call [µs].
        iqr_us: Interquartile range of the time of one call [µs].
        rounds: Timed rounds (each the mean of ``iterations`` calls).
        iterations: Calls per round.
        ratio_to_amfc: median / the median of the ``amfc`` row of the same benchmark and robot;
            None without such a row.
        real_time_factor: Simulated time / wall time (the rows that simulate), None otherwise.
        multiplications: The step's counted multiplications (:mod:`amfc_pin.opcount`; ``step``
            rows only), None otherwise.
        additions: The step's counted additions and subtractions, likewise.
        workers: Worker processes (``sweep`` and ``command`` rows), None otherwise.
        runs_per_s: Runs completed per second of wall time (``sweep`` rows).
        real_time_per_core: real_time_factor / workers (``sweep`` and ``compiled-loop`` rows).
        step_us: Wall time per simulated sampling period [µs]: the median over the call's
            simulated_s / ts_s periods (``simulator``, ``simulator-floor``, ``compiled-loop`` and
            ``sweep`` rows whose benchmark gives its Ts), None otherwise.
        case: What tells rows of one kind apart beyond robot, controller and workers: the sweep
            (``amfc-100``, ``robustness``, ``mixed-90 in-process``, ``mixed-90 default``), the
            command (``import-floor``, ``simulate``, ``tune``, ``evaluate``) or the simulator's floor
            (``held torque``: the loop with a controller returning one fixed torque; ``aba only``: the
            four ``pinocchio.aba`` calls of each period alone) or the compiled loop in a process
            pool (``pool``: the same run repeated in one process, or in two at once); None for the others.
        runs: Runs in the batch (``sweep`` rows), None otherwise.
        wall_s: Median wall time of one call [s] (``sweep`` and ``command`` rows), None otherwise.
        command_line: The timed command as a user types it (``command`` rows), None otherwise.
    """

    benchmark: str
    robot: str
    n: int
    controller: str
    median_us: float
    iqr_us: float
    rounds: int
    iterations: int
    ratio_to_amfc: float | None = None
    real_time_factor: float | None = None
    multiplications: int | None = None
    additions: int | None = None
    workers: int | None = None
    runs_per_s: float | None = None
    real_time_per_core: float | None = None
    step_us: float | None = None
    case: str | None = None
    runs: int | None = None
    wall_s: float | None = None
    command_line: str | None = None

    def fields(self) -> tuple[object, ...]:
        """The CSV fields in :data:`COLUMNS` order."""
        return tuple(getattr(self, name) for name in COLUMNS)


def rows_from_json(report: dict) -> list[BenchRow]:
    """Rows from a pytest-benchmark JSON report, sorted and with their ratios to the AMFC.

    Each benchmark must carry ``benchmark``, ``robot``, ``n`` and ``controller`` in its
    ``extra_info``; a simulator benchmark also ``simulated_s`` [s], the simulated time of one call
    (and ``ts_s`` [s], its sampling period, for the time per step), and a step benchmark
    ``multiplications`` and ``additions``, its operation counts; a sweep ``runs``; a sweep, a
    command or a simulator floor may give ``case``, and a sweep or a command ``workers`` and (a
    command) ``command_line``.
    The ratio of a row is its median over the ``amfc`` median of the same benchmark and robot (for
    ``step`` rows, the AMFC law's step), so every ratio compares like with like in the same run.

    Raises:
        AmfcPinError: if the report has no benchmarks, or one lacks those ``extra_info`` keys.
    """
    entries = report.get("benchmarks") or []
    if not entries:
        raise AmfcPinError("the benchmark report has no benchmarks; did pytest collect benchmarks/?")
    rows = []
    for entry in entries:
        info = entry.get("extra_info", {})
        missing = [key for key in ("benchmark", "robot", "n", "controller") if key not in info]
        if missing:
            raise AmfcPinError(f"benchmark {entry.get('name')!r} lacks extra_info {missing}; every benchmark sets them")
        stats = entry["stats"]
        median = float(stats["median"])
        simulated = info.get("simulated_s")
        rtf = None if simulated is None else float(simulated) / median
        workers = info.get("workers")
        runs = info.get("runs")
        ts = info.get("ts_s")
        periods = None if simulated is None or not ts else float(simulated) / float(ts)
        rows.append(
            BenchRow(
                benchmark=str(info["benchmark"]),
                robot=str(info["robot"]),
                n=int(info["n"]),
                controller=str(info["controller"]),
                median_us=median * 1e6,
                iqr_us=float(stats["iqr"]) * 1e6,
                rounds=int(stats["rounds"]),
                iterations=int(stats.get("iterations", 1)),
                real_time_factor=rtf,
                multiplications=info.get("multiplications"),
                additions=info.get("additions"),
                workers=None if workers is None else int(workers),
                runs_per_s=None if runs is None else float(runs) / median,
                real_time_per_core=None if rtf is None or workers is None else rtf / int(workers),
                step_us=None if not periods else median * 1e6 / periods,
                case=None if info.get("case") is None else str(info["case"]),
                runs=None if runs is None else int(runs),
                wall_s=median if info["benchmark"] in ("sweep", "command") else None,
                command_line=None if info.get("command_line") is None else str(info["command_line"]),
            )
        )
    return with_ratios(rows)


def _order(row: BenchRow) -> tuple:
    kind = BENCHMARK_KINDS.index(row.benchmark) if row.benchmark in BENCHMARK_KINDS else len(BENCHMARK_KINDS)
    steps = registry.step_names()
    ctrl = steps.index(row.controller) if row.controller in steps else len(steps)
    return (kind, row.benchmark, row.n, row.robot, row.case or "", ctrl, row.controller, row.workers or 0)


def with_ratios(rows: Sequence[BenchRow]) -> list[BenchRow]:
    """``rows`` sorted (benchmark, n, robot, case, controller), each with its ratio to the AMFC's median.

    The AMFC row compared with has the same benchmark, robot, case and workers; a ``command`` row
    has no ratio (each command is its own case).
    """
    amfc = {(row.benchmark, row.robot, row.case, row.workers): row.median_us for row in rows
            if row.controller == "amfc"}  # fmt: skip
    out = []
    for row in sorted(rows, key=_order):
        base = amfc.get((row.benchmark, row.robot, row.case, row.workers))
        ratio = row.median_us / base if base and row.benchmark != "command" else None
        out.append(dataclasses.replace(row, ratio_to_amfc=ratio))
    return out


def format_table(rows: Sequence[BenchRow]) -> str:
    """A fixed-width text table of ``rows``: one line per benchmark, a blank line between kinds.

    ``median`` is per call of the benchmark (one step, one closed-loop run, one batch of runs, one
    command); ``µs/step`` is the wall time per simulated sampling period of the rows that simulate;
    ``case`` and ``workers`` tell the sweep and command rows apart, and a command row ends with its
    wall time [s] and its command line.
    """
    header = f"{'benchmark':<16} {'robot':<8} {'n':>2}  {'controller':<21} {'case':<20} {'workers':>7}"
    header += f" {'median [µs/call]':>17} {'IQR [µs]':>10} {'× amfc':>8} {'µs/step':>8} {'real time':>10}"
    header += f" {'runs/s':>8} {'per core':>9} {'wall [s]':>9}  command"
    lines = [header, "-" * len(header)]
    previous = None
    for row in rows:
        if previous is not None and row.benchmark != previous:
            lines.append("")
        previous = row.benchmark
        workers = "" if row.workers is None else str(row.workers)
        ratio = "" if row.ratio_to_amfc is None else f"{row.ratio_to_amfc:.2f}"
        step = "" if row.step_us is None else f"{row.step_us:.2f}"
        rtf = "" if row.real_time_factor is None else f"{row.real_time_factor:.1f}×"
        rate = "" if row.runs_per_s is None else f"{row.runs_per_s:.1f}"
        core = "" if row.real_time_per_core is None else f"{row.real_time_per_core:.0f}×"
        wall = "" if row.wall_s is None else f"{row.wall_s:.3f}"
        lines.append(
            f"{row.benchmark:<16} {row.robot:<8} {row.n:>2}  {row.controller:<21} {row.case or '':<20} {workers:>7}"
            f" {row.median_us:>17.3f} {row.iqr_us:>10.3f} {ratio:>8} {step:>8} {rtf:>10} {rate:>8} {core:>9}"
            f" {wall:>9}  {row.command_line or ''}".rstrip()
        )
    return "\n".join(lines)


TEST_EXTRA = 'pip install "amfc-pin[test]"'  # what installs pytest and pytest-benchmark


def require_pytest() -> None:
    """Refuse ``bench`` when pytest or pytest-benchmark is missing, naming the extra that installs them.

    Raises:
        AmfcPinError: in one line, e.g. "bench needs pytest, which is not installed; install it with ...".
    """
    missing = []
    for module, package in (("pytest", "pytest"), ("pytest_benchmark", "pytest-benchmark")):
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            missing.append(package)
    if missing:
        them = " and ".join(missing)
        raise AmfcPinError(
            f"bench runs the benchmarks with {them}, not installed here; install the test extra: {TEST_EXTRA}"
        )


def benchmarks_path() -> Path:
    """The ``benchmarks/`` folder: the repository's top in a checkout, package data in a wheel.

    Raises:
        AmfcPinError: if it is missing from both (:func:`amfc_pin.plant.puma600.shipped_path`).
    """
    from ..plant.puma600 import shipped_path

    try:
        path = shipped_path("benchmarks")
    except AmfcPinError as exc:
        raise AmfcPinError(f"no benchmarks folder: {exc}") from None
    if not (path / "conftest.py").is_file():
        raise AmfcPinError(f"no benchmarks folder at {path} (it has no conftest.py); reinstall amfc-pin")
    return path


_RESULT_LINE = re.compile(r"^\S+::(\S+) (PASSED|FAILED|ERROR|SKIPPED|XFAIL|XPASS)")
_COLLECTED_LINE = re.compile(r"\bcollected (\d+) items?")


def run_pytest(benchmarks: Path, json_path: Path, progress: Progress, commands: bool = False) -> tuple[int, str]:
    """Run every benchmark under ``benchmarks`` in one pytest-benchmark run, its JSON to ``json_path``.

    Args:
        benchmarks: The benchmarks folder.
        json_path: Where pytest-benchmark writes its JSON report.
        progress: Told about each benchmark as it finishes.
        commands: Also time the long whole commands, ``tune`` and ``evaluate`` (the benchmarks'
            ``--commands`` option).

    Returns:
        pytest's exit code and its whole output (stdout and stderr).
    """
    cmd = [
        sys.executable,
        "-m",
        "pytest",
        str(benchmarks),
        "-v",
        "-p",
        "no:cacheprovider",
        "--benchmark-enable",
        f"--benchmark-json={json_path}",
        "--benchmark-quiet",
        *(["--commands"] if commands else []),
    ]
    output = []
    total = 0
    done = 0
    with subprocess.Popen(
        cmd, cwd=benchmarks.parent, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    ) as proc:
        assert proc.stdout is not None
        try:
            for line in proc.stdout:
                output.append(line)
                if match := _COLLECTED_LINE.search(line):
                    total = int(match.group(1))
                elif match := _RESULT_LINE.match(line):
                    progress.update(done, max(total, done + 1), f"{match.group(1)} {match.group(2)}")
                    done += 1
        except BaseException:  # a signal: the benchmarks stop with us
            proc.kill()
            raise
    progress.done()
    return proc.returncode, "".join(output)


def _failure_line(returncode: int, output: str) -> str:
    summary = [line for line in output.splitlines() if line.startswith(("FAILED ", "ERROR "))]
    last = next((line for line in reversed(output.splitlines()) if line.strip()), "")
    reason = summary[0] if summary else last
    return f"benchmarks failed (pytest exit code {returncode}): {reason.strip()}"


def command(out: Path | None = None, quiet: bool = False, commands: bool = False) -> int:
    """Run all the benchmarks once and write ``bench.csv``: the ``amfc-pin bench`` command.

    The benchmarks run in one pytest-benchmark subprocess on the ``benchmarks/`` folder (the
    checkout's, or the wheel's copy: :func:`benchmarks_path`; a few minutes here, most of them the
    sweep rows; ``commands`` adds about two more). The CSV has one row per benchmark, columns
    :data:`COLUMNS`: ``benchmark, robot, n, controller, median_us, iqr_us, rounds, ratio_to_amfc``,
    then ``iterations``, ``real_time_factor`` (the rows that simulate), ``multiplications`` and
    ``additions`` (the operation counts of the ``step`` rows), the sweep rows' ``workers``,
    ``runs_per_s`` and ``real_time_per_core``, ``step_us``, ``case`` (sweep, command and
    simulator-floor rows), and the sweep and command rows' ``runs``, ``wall_s`` and ``command_line``.
    A table of the same always goes to stdout; progress goes to stderr, only when stderr is a
    terminal and not ``quiet``.

    Args:
        out: CSV path, written atomically; None prints the table only (as ``compare`` and the
            other commands do without ``--out``).
        quiet: No progress on stderr.
        commands: Also time ``tune`` and ``evaluate`` as whole commands (``--commands``).

    Returns:
        0, or :data:`ExitCode.BENCHMARK_FAILED` (1) after a one-line message on stderr naming pytest's
        exit code, if a benchmark failed (a wrong result fails its benchmark).

    Raises:
        AmfcPinError: if no ``benchmarks/`` folder is found (neither in the package nor beside it),
            or the output folder cannot be written.
    """
    require_pytest()
    benchmarks = benchmarks_path()
    if out is not None:
        prepare_folder(out)  # refuse an unwritable path before the benchmarks run, not after
    progress = Progress("bench", quiet=quiet)
    with tempfile.TemporaryDirectory(prefix="amfc-pin-bench-") as tmp:
        json_path = Path(tmp) / "bench.json"
        returncode, output = run_pytest(benchmarks, json_path, progress, commands)
        if returncode != 0:
            print(f"amfc-pin bench: {_failure_line(returncode, output)}", file=sys.stderr)
            return ExitCode.BENCHMARK_FAILED
        if not json_path.is_file():
            raise AmfcPinError("pytest-benchmark wrote no JSON report; is pytest-benchmark installed?")
        report = json.loads(json_path.read_text(encoding="utf-8"))
    rows = rows_from_json(report)
    cpu = report.get("machine_info", {}).get("cpu", {}).get("brand_raw")
    if cpu:
        print(f"machine: {cpu}, Python {report['machine_info'].get('python_version', '?')}")
    print(format_table(rows))
    if out is not None:
        print(f"wrote {write_csv(out, COLUMNS, (row.fields() for row in rows))}")
    return 0
