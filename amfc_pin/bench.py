"""What the benchmarks time, and their CSV performance report.

Two halves:

* **Step cases** (:func:`step_case`): each controller's per-step computation on one robot, as a
  no-argument function over preallocated arrays, running exactly the code the operation counts
  (:mod:`amfc_pin.opcount`) describe. ``benchmarks/`` times them; ``tests/test_bench.py`` checks
  that they compute the same torque as the controllers' own :meth:`step`.
* **The report** (:func:`command`): runs every benchmark of ``benchmarks/`` in one pytest-benchmark
  run, then writes one CSV row per benchmark, with each median's ratio to the AMFC's, and prints
  the same as a table.

The step cases, by controller name (as in Table IV):

* ``amfc``: :func:`~amfc_pin.kernels.amfc_law` (eqs. 5-11, decoupled);
* ``amfc-reference-model``: :func:`~amfc_pin.kernels.reference_update` (eq. 4, discretized);
* ``newton-euler``: :func:`~amfc_pin.kernels.tracking_acceleration` + ``pinocchio.rnea``;
* ``computed-torque``: ``tracking_acceleration`` + ``pinocchio.crba`` + ``pinocchio.nonLinearEffects``
  + :func:`~amfc_pin.kernels.mass_times_plus`.

Each one calls the same compiled kernel entry points the controllers call (``kernels.*_call``), on
arrays allocated once; only Pinocchio's own return values are new objects per call.
"""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio

from .controllers import CONTROLLER_NAMES
from .controllers.amfc import AmfcController
from .errors import AmfcPinError
from .kernels import amfc_law_call, mass_times_plus_call, reference_update_call, tracking_acceleration_call
from .opcount import StepInputs, build_controllers, sample_inputs
from .progress import Progress
from .report import prepare_folder, write_csv
from .robots import Robot

BENCH_ROBOTS = ("puma600", "ur5", "xarm7")  # n = 3, 6, 7
REFERENCE_MODEL = "amfc-reference-model"
STEP_CONTROLLERS = (*CONTROLLER_NAMES, REFERENCE_MODEL)
BENCHMARK_KINDS = ("step", "controller-step", "simulator")  # the ``benchmark`` column, in table order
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
)


# --- Step cases -------------------------------------------------------------------------------


@dataclass(frozen=True)
class StepCase:
    """One controller's per-step computation on one robot, ready to time.

    Attributes:
        robot: Robot name.
        n: Number of joints.
        controller: Controller name (:data:`STEP_CONTROLLERS`).
        step: The timed call: the counted code on preallocated inputs and outputs; returns the
            torque [N·m] (the next reference state [rad, rad/s] for ``amfc-reference-model``).
        reset: Restores the state ``step`` updates in place (the AMFC's integral gains); no-op otherwise.
        reference: What the first ``step`` after ``reset`` must return: the controller's own
            :meth:`step` torque (or its trajectory's next state) for the same inputs.
        expected: ``expected(calls)`` is what the ``calls``-th ``step`` after ``reset`` returns.
        tolerance: ``tolerance(calls)``, the absolute tolerance on ``expected(calls)`` (zero while
            the result does not depend on the call count).
    """

    robot: str
    n: int
    controller: str
    step: Callable[[], np.ndarray]
    reset: Callable[[], None]
    reference: np.ndarray
    expected: Callable[[int], np.ndarray]
    tolerance: Callable[[int], np.ndarray | float]

    def check(self, result: np.ndarray, calls: int) -> None:
        """Raise AssertionError unless ``result`` is finite and what the ``calls``-th step returns."""
        where = f"{self.controller} on {self.robot} after {calls} calls"
        if not np.all(np.isfinite(result)):
            raise AssertionError(f"{where}: non-finite result {result}")
        error = np.abs(np.asarray(result) - self.expected(calls))
        if not np.all(error <= self.tolerance(calls)):
            raise AssertionError(f"{where}: {result} is off the expected by {error}")


def _stateless_case(robot: Robot, controller: str, step: Callable[[], np.ndarray], reference: np.ndarray) -> StepCase:
    return StepCase(
        robot.name,
        robot.n,
        controller,
        step,
        reset=lambda: None,
        reference=reference,
        expected=lambda calls: reference,
        tolerance=lambda calls: 0.0,
    )


def step_case(robot: Robot, controller: str) -> StepCase:
    """The timed step of ``controller`` on ``robot``, with the reference its result must match.

    Controllers, constants and signals are the operation counts' own
    (:func:`amfc_pin.opcount.build_controllers`, :func:`~amfc_pin.opcount.sample_inputs`): the
    controllers as the experiment builds them, reset to the typical pose at rest, given a seeded
    measured state off the reference. The reference is the controller's own first :meth:`step`
    (for ``amfc-reference-model``, its trajectory's next state).

    Raises:
        AmfcPinError: for an unknown controller name.
    """
    if controller not in STEP_CONTROLLERS:
        raise AmfcPinError(f"unknown step {controller!r}; accepted: {', '.join(STEP_CONTROLLERS)}")
    n = robot.n
    controllers = build_controllers(robot)
    inputs = sample_inputs(controllers["amfc"].trajectory)
    q, qd, x, r = inputs.q, inputs.qd, inputs.x, inputs.r
    if controller == REFERENCE_MODEL:
        trajectory = controllers["amfc"].trajectory
        coefficients = trajectory.model.per_joint_coefficients()
        r_next = inputs.r_next
        x_out = np.zeros(2 * n)

        def reference_step() -> np.ndarray:
            reference_update_call(x, r, r_next, coefficients, x_out)
            return x_out

        trajectory.advance()
        return _stateless_case(robot, controller, reference_step, trajectory.x.copy())
    ctrl = controllers[controller]
    reference = np.array(ctrl.step(0.0, q.copy(), qd.copy()), dtype=float)
    if controller == "amfc":
        return _amfc_case(robot, ctrl, inputs, reference)
    model, data = robot.model, robot.model.createData()
    c = ctrl.kernel_constants
    a = np.zeros(n)
    if controller == "newton-euler":

        def newton_euler_step() -> np.ndarray:
            tracking_acceleration_call(q, qd, x, r, c, a)
            return pinocchio.rnea(model, data, q, qd, a)

        return _stateless_case(robot, controller, newton_euler_step, reference)
    u = np.zeros(n)

    def computed_torque_step() -> np.ndarray:
        tracking_acceleration_call(q, qd, x, r, c, a)
        m = pinocchio.crba(model, data, q)
        b = pinocchio.nonLinearEffects(model, data, q, qd)
        mass_times_plus_call(m, a, b, u)
        return u

    return _stateless_case(robot, controller, computed_torque_step, reference)


def _amfc_case(robot: Robot, ctrl: AmfcController, inputs: StepInputs, reference: np.ndarray) -> StepCase:
    """The AMFC step: its integral gains move on at every call, by the same amount for fixed inputs."""
    n = robot.n
    q, qd, x, r = inputs.q, inputs.qd, inputs.x, inputs.r
    c = ctrl.kernel_constants
    state0 = ctrl.initial_kernel_state()
    k0 = state0[:3]  # its integral rows
    state = state0.copy()
    u = np.zeros(n)

    def amfc_step() -> np.ndarray:
        amfc_law_call(q, qd, x, r, c, state, u)
        return u

    def reset() -> None:
        state[:] = state0

    # Closed form of the m-th call: v = H e (eq. 7), w = v·s, k_m = k0 + m·a·w, u = Σ (k_m + b·w)·s.
    s = np.vstack([q, qd, r])
    v = c[0] * (x[:n] - q) + c[1] * (x[n:] - qd)
    w = v * s
    step_gain = c[2:5] * w

    def expected(calls: int) -> np.ndarray:
        return np.sum((k0 + calls * step_gain + c[5:8] * w) * s, axis=0)

    def tolerance(calls: int) -> np.ndarray:
        # `calls` roundings of the running sum k, each ≤ ½ ulp of its magnitude, times |s|.
        bound = calls * np.finfo(float).eps * (np.abs(k0) + calls * np.abs(step_gain))
        return np.sum(bound * np.abs(s), axis=0)

    return StepCase(robot.name, n, "amfc", amfc_step, reset, reference, expected, tolerance)


# --- The report -------------------------------------------------------------------------------


@dataclass(frozen=True)
class BenchRow:
    """One benchmark's result: a row of ``bench.csv``.

    Attributes:
        benchmark: ``step`` (the counted per-step computation), ``controller-step`` (a whole
            :meth:`Controller.step`) or ``simulator`` (a closed-loop run).
        robot: Robot name.
        n: Number of joints.
        controller: Controller name.
        median_us: Median time of one call [µs].
        iqr_us: Interquartile range of the time of one call [µs].
        rounds: Timed rounds (each the mean of ``iterations`` calls).
        iterations: Calls per round.
        ratio_to_amfc: median / the median of the ``amfc`` row of the same benchmark and robot;
            None without such a row.
        real_time_factor: Simulated time / wall time (simulator rows only), None otherwise.
        multiplications: The step's counted multiplications (:mod:`amfc_pin.opcount`; ``step``
            rows only), None otherwise.
        additions: The step's counted additions and subtractions, likewise.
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

    def fields(self) -> tuple[object, ...]:
        """The CSV fields in :data:`COLUMNS` order."""
        return tuple(getattr(self, name) for name in COLUMNS)


def rows_from_json(report: dict) -> list[BenchRow]:
    """Rows from a pytest-benchmark JSON report, sorted and with their ratios to the AMFC.

    Each benchmark must carry ``benchmark``, ``robot``, ``n`` and ``controller`` in its
    ``extra_info``; a simulator benchmark also ``simulated_s`` [s], the simulated time of one call,
    and a step benchmark ``multiplications`` and ``additions``, its operation counts.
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
                real_time_factor=None if simulated is None else float(simulated) / median,
                multiplications=info.get("multiplications"),
                additions=info.get("additions"),
            )
        )
    return with_ratios(rows)


def _order(row: BenchRow) -> tuple:
    kind = BENCHMARK_KINDS.index(row.benchmark) if row.benchmark in BENCHMARK_KINDS else len(BENCHMARK_KINDS)
    ctrl = STEP_CONTROLLERS.index(row.controller) if row.controller in STEP_CONTROLLERS else len(STEP_CONTROLLERS)
    return (kind, row.benchmark, row.n, row.robot, ctrl, row.controller)


def with_ratios(rows: Sequence[BenchRow]) -> list[BenchRow]:
    """``rows`` sorted (benchmark, n, robot, controller), each with its ratio to the AMFC's median."""
    amfc = {(row.benchmark, row.robot): row.median_us for row in rows if row.controller == "amfc"}
    out = []
    for row in sorted(rows, key=_order):
        base = amfc.get((row.benchmark, row.robot))
        ratio = row.median_us / base if base else None
        out.append(dataclasses.replace(row, ratio_to_amfc=ratio))
    return out


def format_table(rows: Sequence[BenchRow]) -> str:
    """A fixed-width text table of ``rows``: one line per benchmark, a blank line between kinds."""
    header = f"{'benchmark':<16} {'robot':<8} {'n':>2}  {'controller':<21} {'median [µs]':>12} {'IQR [µs]':>10}"
    header += f" {'× amfc':>8} {'real time':>10}"
    lines = [header, "-" * len(header)]
    previous = None
    for row in rows:
        if previous is not None and row.benchmark != previous:
            lines.append("")
        previous = row.benchmark
        ratio = "" if row.ratio_to_amfc is None else f"{row.ratio_to_amfc:.2f}"
        rtf = "" if row.real_time_factor is None else f"{row.real_time_factor:.1f}×"
        lines.append(
            f"{row.benchmark:<16} {row.robot:<8} {row.n:>2}  {row.controller:<21} {row.median_us:>12.3f}"
            f" {row.iqr_us:>10.3f} {ratio:>8} {rtf:>10}"
        )
    return "\n".join(lines)


EXIT_BENCHMARK_FAILED = 1  # a benchmark failed or pytest did not run: neither bad input (2) nor divergence (3)


def benchmarks_path() -> Path:
    """The ``benchmarks/`` folder: shipped inside the installed package, or else in the source checkout.

    Raises:
        AmfcPinError: if neither exists.
    """
    package = Path(__file__).resolve().parent
    for path in (package / "benchmarks", package.parent / "benchmarks"):
        if path.is_dir():
            return path
    raise AmfcPinError(
        f"no benchmarks folder in {package} or {package.parent}; reinstall amfc-pin or run from a source checkout"
    )


_RESULT_LINE = re.compile(r"^\S+::(\S+) (PASSED|FAILED|ERROR|SKIPPED|XFAIL|XPASS)")
_COLLECTED_LINE = re.compile(r"\bcollected (\d+) items?")


def run_pytest(benchmarks: Path, json_path: Path, progress: Progress) -> tuple[int, str]:
    """Run every benchmark under ``benchmarks`` in one pytest-benchmark run, its JSON to ``json_path``.

    Args:
        benchmarks: The benchmarks folder.
        json_path: Where pytest-benchmark writes its JSON report.
        progress: Told about each benchmark as it finishes.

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
    ]
    output = []
    total = 0
    done = 0
    with subprocess.Popen(
        cmd, cwd=benchmarks.parent, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    ) as proc:
        assert proc.stdout is not None
        for line in proc.stdout:
            output.append(line)
            if match := _COLLECTED_LINE.search(line):
                total = int(match.group(1))
            elif match := _RESULT_LINE.match(line):
                progress.update(done, max(total, done + 1), f"{match.group(1)} {match.group(2)}")
                done += 1
    progress.done()
    return proc.returncode, "".join(output)


def _failure_line(returncode: int, output: str) -> str:
    summary = [line for line in output.splitlines() if line.startswith(("FAILED ", "ERROR "))]
    last = next((line for line in reversed(output.splitlines()) if line.strip()), "")
    reason = summary[0] if summary else last
    return f"benchmarks failed (pytest exit code {returncode}): {reason.strip()}"


def command(out: Path | None = None, quiet: bool = False) -> int:
    """Run all the benchmarks once and write ``bench.csv``: the ``amfc-pin bench`` command.

    The benchmarks run in one pytest-benchmark subprocess on the ``benchmarks/`` folder of the
    wheel or the source checkout (they take about 6 s here). The CSV has one row per benchmark, columns
    :data:`COLUMNS`: ``benchmark, robot, n, controller, median_us, iqr_us, rounds, ratio_to_amfc``,
    then ``iterations``, ``real_time_factor`` (simulator rows), ``multiplications`` and ``additions``
    (the operation counts of the ``step`` rows). A table of the same always goes
    to stdout; progress goes to stderr, only when stderr is a terminal and not ``quiet``.

    Args:
        out: CSV path, written atomically; None prints the table only (as ``compare`` and the
            other commands do without ``--out``).
        quiet: No progress on stderr.

    Returns:
        0, or :data:`EXIT_BENCHMARK_FAILED` (1) after a one-line message on stderr naming pytest's
        exit code, if a benchmark failed (a wrong result fails its benchmark).

    Raises:
        AmfcPinError: if no ``benchmarks/`` folder is found (neither in the package nor beside it),
            or the output folder cannot be written.
    """
    benchmarks = benchmarks_path()
    if out is not None:
        prepare_folder(out)  # refuse an unwritable path before the benchmarks run, not after
    progress = Progress("bench", quiet=quiet)
    with tempfile.TemporaryDirectory(prefix="amfc-pin-bench-") as tmp:
        json_path = Path(tmp) / "bench.json"
        returncode, output = run_pytest(benchmarks, json_path, progress)
        if returncode != 0:
            print(f"amfc-pin bench: {_failure_line(returncode, output)}", file=sys.stderr)
            return EXIT_BENCHMARK_FAILED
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
