"""Every check runs before any output exists: a refused command leaves its --out folder absent.

Each case runs ``amfc-pin`` in this process (:mod:`inprocess`) with outputs under a folder ``o`` that
does not exist, and is refused by a check the command makes after parsing its arguments (a spec, a
design, a robot, a scheduler, a URDF); ``o`` must still not exist, and nothing else may appear. An
``o`` that exists and is empty stays empty.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

from inprocess import refused, run

GOOD_SWEEP = 'name = "good"\n[fixed]\nduration = 0.05\n[axes]\ndelay = [0, 10]\n'
BAD_SWEEP = GOOD_SWEEP.replace("10]", "100]")  # a delay of 100 samples in a run of 50
NO_SCHEDULER = "tcp://127.0.0.1:9"  # the discard port: nobody listens on loopback

REFUSED = {
    "reproduce: no scheduler": (["reproduce", "--out", "o", "--scheduler", NO_SCHEDULER], "cannot reach"),
    "reproduce: a design that cannot be built": (
        ["reproduce", "--out", "o", "--workers", "1", "--omega", "2000", "--ts", "0.01"],
        "too coarse",
    ),
    "simulate: a pose of the wrong length": (
        ["simulate", "--csv", "o/r.csv", "--plot", "o/r.png", "--robot", "ur5", "--start", "1,2,3"],
        "6 for ur5",
    ),
    "simulate: rated limits on an arm without any": (
        ["simulate", "--csv", "o/r.csv", "--robot", "chain-3", "--torque-limit", "rated"],
        "no effort limits",
    ),
    "compare: another arm given a PUMA URDF": (
        ["compare", "--out", "o/c.csv", "--robot", "ur5", "--urdf", "x.urdf"],
        "--urdf gives another PUMA 600 URDF",
    ),
    "compare: an option no controller takes": (
        ["compare", "--out", "o/c.csv", "--controllers", "amfc", "--kp", "5"],
        "--kp is an option of",
    ),
    "compare: no scheduler": (["compare", "--out", "o/c.csv", "--scheduler", NO_SCHEDULER], "cannot reach"),
    "sweep: a run the spec cannot make": (["sweep", "bad.toml", "--out", "o", "--workers", "1"], "run 1 (delay = 100)"),
    "sweep: no scheduler": (["sweep", "good.toml", "--out", "o", "--scheduler", NO_SCHEDULER], "cannot reach"),
    "payload-estimate: a missing URDF": (
        ["payload-estimate", "--out", "o/p.png", "--csv", "o/p.csv", "--urdf", "missing.urdf"],
        "does not exist",
    ),
    "opcount: one file named twice": (["opcount", "--out", "o/x.csv", "--plot", "o/x.csv"], "the same file"),
    "report: a missing folder": (["report", "missing", "--out", "o/page.html"], "'missing' does not exist"),
}


@pytest.mark.parametrize(("args", "needle"), REFUSED.values(), ids=list(REFUSED))
def test_a_refused_command_leaves_its_out_folder_absent(args: list[str], needle: str, tmp_path: Path) -> None:
    (tmp_path / "good.toml").write_text(GOOD_SWEEP, encoding="utf-8")
    (tmp_path / "bad.toml").write_text(BAD_SWEEP, encoding="utf-8")
    before = sorted(p.name for p in tmp_path.iterdir())
    refused(run(*args, cwd=tmp_path), needle)
    assert not (tmp_path / "o").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before


# --- An existing, empty --out folder stays empty ----------------------------------------------------


@pytest.fixture
def refusing_port() -> Iterator[int]:
    """A loopback port this process holds without listening: a connection to it is refused."""
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        yield held.getsockname()[1]


FOLDER_COMMANDS = {
    "sweep": ["sweep", "good.toml"],
    "tune": ["tune", "--controller", "amfc", "--budget", "10"],
    "evaluate": ["evaluate", "--controllers", "amfc"],
    "reproduce": ["reproduce", "--duration", "0.01"],
}


@pytest.mark.parametrize("command", list(FOLDER_COMMANDS))
def test_a_scheduler_that_refuses_the_connection_leaves_an_empty_out_folder_empty(
    command: str, refusing_port: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from amfc_pin.study import tune

    monkeypatch.setattr(tune, "plan", lambda *args, **kwargs: None)  # tune's plan (~2 s) makes nothing either way
    (tmp_path / "good.toml").write_text(GOOD_SWEEP, encoding="utf-8")
    (tmp_path / "o").mkdir()
    args = [*FOLDER_COMMANDS[command], "--out", "o", "--scheduler", f"tcp://127.0.0.1:{refusing_port}"]
    refused(run(*args, cwd=tmp_path), f"cannot reach the Dask scheduler at tcp://127.0.0.1:{refusing_port}")
    assert list((tmp_path / "o").iterdir()) == []  # no spec.toml, sweep.json, parts/ or any report


@pytest.fixture
def slow_plugin() -> Iterator[None]:
    """A controller without a compiled step, registered in this process only (PD + gravity without its kernel)."""
    import dataclasses

    from amfc_pin.control import registry

    saved = dict(registry._REGISTRY)
    registry.register(dataclasses.replace(registry.get("pd-gravity"), name="slow", compiled=None))
    try:
        yield
    finally:
        registry._REGISTRY.clear()
        registry._REGISTRY.update(saved)


def test_a_refused_engine_leaves_an_empty_out_folder_empty(slow_plugin: None, tmp_path: Path) -> None:
    slow = 'engine = "compiled"\n' + GOOD_SWEEP.replace("delay = [0, 10]", 'controller = ["slow"]')
    (tmp_path / "slow.toml").write_text(slow, encoding="utf-8")
    (tmp_path / "o").mkdir()
    refused(run("sweep", "slow.toml", "--out", "o", "--workers", "1", cwd=tmp_path), "no compiled step", "engine")
    assert list((tmp_path / "o").iterdir()) == []


def test_a_first_run_that_raises_leaves_an_empty_out_folder_empty(tmp_path: Path) -> None:
    (tmp_path / "bad.toml").write_text(BAD_SWEEP.replace("[0, 100]", "[100, 0]"), encoding="utf-8")
    (tmp_path / "o").mkdir()
    with pytest.MonkeyPatch.context() as patch:
        from amfc_pin.study import sweep

        patch.setattr(sweep, "checked_run_ids", lambda spec: [])  # the spec's checks skipped: the run itself refuses
        result = run("sweep", "bad.toml", "--out", "o", "--workers", "1", cwd=tmp_path)
    refused(result, "run 0 (delay = 100) cannot run")
    assert list((tmp_path / "o").iterdir()) == []
