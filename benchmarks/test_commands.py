"""Whole commands, timed as a user runs them: subprocesses of the installed ``amfc-pin`` console script.

``command`` rows, told apart by their ``case``: ``import-floor`` (``python -c "import numpy, pinocchio,
numba"``, what any run pays before its first line), ``simulate`` (a 4-s run end to end), and, with
``--commands`` (``amfc-pin bench --commands``: they take about two minutes), ``tune`` (all six
controllers at budget 120 on 2 workers) and ``evaluate`` (every controller, both drives, on 2 workers).
Each row has the command line (``command_line``), its wall time (``wall_s``, the median) and its workers.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from amfc_pin.control import registry

IMPORT_FLOOR = "import numpy, pinocchio, numba"
SHORT_ROUNDS = 5
TIMEOUT_S = 1800.0  # [s] a command that hangs fails its benchmark
TUNE_BUDGET = 120
TUNE_SEED = 1983
WORKERS = 2


def console_script() -> str:
    """The ``amfc-pin`` console script beside this interpreter (the installed one), else the one on PATH."""
    found = shutil.which("amfc-pin", path=str(Path(sys.executable).parent)) or shutil.which("amfc-pin")
    if found is None:
        pytest.fail("no amfc-pin console script beside this Python or on PATH; pip install amfc-pin")
    return found


def _env() -> dict[str, str]:
    """This environment without PYTHONDONTWRITEBYTECODE: a command is timed with its package's bytecode, as
    pip's install writes it (a warm-up round writes it for a checkout)."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _run(argv: list[str], cwd: Path) -> str:
    """Run ``argv`` in ``cwd``; its stdout, or a failed benchmark naming its exit code and stderr's last line."""
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT_S, env=_env())
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no stderr)"])[-1]
        pytest.fail(f"{' '.join(argv[:2])} exited {proc.returncode}: {last}")
    return proc.stdout


def _time(benchmark, case: str, argv: list[str], shown: str, workers: int, rounds: int, cwd: Path,
          controller: str = "all") -> str:  # fmt: skip
    """``argv`` timed ``rounds`` times (one warm-up round when rounds > 1), recorded as the ``command`` row ``case``."""
    benchmark.group = "command"
    benchmark.extra_info.update(benchmark="command", robot="puma600", n=3, controller=controller, case=case,
                                command_line=shown, workers=workers)  # fmt: skip
    warmup = 1 if rounds > 1 else 0
    return benchmark.pedantic(_run, args=(argv, cwd), rounds=rounds, warmup_rounds=warmup)


def test_import_floor(benchmark, tmp_path) -> None:
    out = _time(benchmark, "import-floor", [sys.executable, "-c", f"{IMPORT_FLOOR}; print('ok')"],
                f'python -c "{IMPORT_FLOOR}"', 1, SHORT_ROUNDS, tmp_path, controller="none")  # fmt: skip
    assert out == "ok\n"


def test_simulate(benchmark, tmp_path) -> None:
    argv = [console_script(), "simulate", "--duration", "4", "--quiet"]
    shown = "amfc-pin simulate --duration 4 --quiet"
    out = _time(benchmark, "simulate", argv, shown, 1, SHORT_ROUNDS, tmp_path, controller="amfc")
    assert "amfc" in out and "max" in out.lower(), out


def test_tune(benchmark, long_commands: bool, tmp_path) -> None:
    if not long_commands:
        pytest.skip("tune runs with --commands (amfc-pin bench --commands)")
    names = ",".join(registry.names())
    args = ["tune", "--controller", names, "--torque-limit", "rated", "--drive", "ideal", "--budget",
            str(TUNE_BUDGET), "--seed", str(TUNE_SEED), "--out", "OUT", "--workers", str(WORKERS),
            "--quiet"]  # fmt: skip
    argv = [console_script(), *(str(tmp_path / "tune") if a == "OUT" else a for a in args)]
    _time(benchmark, "tune", argv, "amfc-pin " + " ".join(args), WORKERS, 1, tmp_path)
    assert (tmp_path / "tune" / "tuned.json").is_file()


def test_evaluate(benchmark, long_commands: bool, tmp_path) -> None:
    if not long_commands:
        pytest.skip("evaluate runs with --commands (amfc-pin bench --commands)")
    args = ["evaluate", "--drives", "ideal,puma560", "--out", "OUT", "--workers", str(WORKERS), "--quiet"]
    argv = [console_script(), *(str(tmp_path / "evaluate") if a == "OUT" else a for a in args)]
    _time(benchmark, "evaluate", argv, "amfc-pin " + " ".join(args), WORKERS, 1, tmp_path)
    assert (tmp_path / "evaluate" / "evaluation.csv").is_file()
