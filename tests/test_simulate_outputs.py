"""What ``simulate`` writes: saturation named in the summary and the plot, and a diverged run kept up to its end."""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np
import pytest

from amfc_pin import load_puma600
from amfc_pin.cli.main import run_cli
from amfc_pin.errors import SimulationDiverged
from amfc_pin.plant.simulator import simulate
from amfc_pin.report.figures import build_run_figure
from amfc_pin.study.result import RunResult
from amfc_pin.study.spec import RunSpec, run

RATED = (97.6, 186.4, 89.4)  # [N·m] the PUMA 560's rated torques (Armstrong, Khatib & Burdick 1986, Table 7)
# The documented diverging run: the AMFC's paper gains at Ts = 4 ms and 5 kg leave the bounds at t = 28 ms.
DIVERGING = ["simulate", "--ts", "0.004", "--payload", "5"]


def read(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def summary_rows(out: str) -> list[list[str]]:
    """The per-joint lines of simulate's summary, split into fields."""
    return [line.split() for line in out.splitlines() if re.match(r"^\s+\d+\s", line)]


# --- A diverged run is kept ------------------------------------------------------------------------


class Blowup:
    """A controller whose torque on joint 2 becomes infinite at its fourth call."""

    name = "blowup"

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        self.calls, self.x = 0, []

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        self.calls += 1
        self.x.append(np.concatenate([q, qd]))
        return np.array([0.0, math.inf if self.calls == 4 else 0.0, 0.0])

    def logs(self) -> dict[str, np.ndarray]:
        return {"x": np.array(self.x)}


def test_a_non_finite_torque_keeps_the_samples_up_to_it() -> None:
    with pytest.raises(SimulationDiverged) as caught:
        simulate(load_puma600(), Blowup(), 0.1, np.radians([-60.0, -180.0, 90.0]), ts=1e-3)
    partial = caught.value.partial
    assert caught.value.joint == 2 and caught.value.time == pytest.approx(3e-3)
    # the three good samples, then the one whose measured state was finite and whose command was not
    assert partial.t.tolist() == pytest.approx([0.0, 1e-3, 2e-3, 3e-3])
    assert partial.q.shape == partial.u.shape == (4, 3) and len(partial.logs["x"]) == 4
    assert np.all(np.isfinite(partial.u[:3])) and np.all(np.isfinite(partial.q))
    assert partial.u[3, 1] == math.inf


def test_a_state_past_the_bound_keeps_the_run_up_to_the_last_finite_sample() -> None:
    spec = RunSpec("amfc", "step", 5.0, ts=4e-3)
    with pytest.raises(SimulationDiverged) as caught:
        run(spec)
    partial = caught.value.partial
    assert len(partial.t) == round(caught.value.time / spec.ts)  # every sample before the bad state
    assert partial.t[-1] < caught.value.time
    assert all(v.shape[0] == len(partial.t) for v in (partial.q, partial.qd, partial.u, partial.applied))
    assert all(v.shape[0] == len(partial.t) for v in partial.logs.values())
    assert np.all(np.isfinite(partial.q)) and np.all(np.abs(partial.q) < 4 * math.pi)


def test_simulate_writes_the_diverged_run_marked_and_exits_3(tmp_path: Path, capsys) -> None:
    csv_path, png = tmp_path / "a.csv", tmp_path / "a.png"
    code = run_cli([*DIVERGING, "--csv", str(csv_path), "--plot", str(png)])
    printed = capsys.readouterr()
    assert code == 3
    (line,) = printed.err.splitlines()
    assert line.startswith("amfc-pin: amfc at payload 5 kg: simulation diverged at t = 0.0280 s: joint 1")
    rows = read(csv_path)
    assert [r["status"] for r in rows] == ["ok"] * (len(rows) - 1) + ["diverged"]
    assert float(rows[-1]["t_s"]) == pytest.approx(0.024) and len(rows) == 7
    assert all(math.isfinite(float(v)) for r in rows for k, v in r.items() if k != "status")
    assert png.read_bytes().startswith(b"\x89PNG")
    assert "diverged at t = 0.0280 s (joint 1)" in printed.out and f"wrote {csv_path}" in printed.out


def test_the_figure_marks_the_divergence() -> None:
    spec = RunSpec("amfc", "step", 5.0, ts=4e-3)
    with pytest.raises(SimulationDiverged) as caught:
        run(spec)
    exc = caught.value
    fig = build_run_figure(RunResult.from_diverged(spec, exc), "diverged", diverged=(exc.time, exc.joint))
    for ax in fig.axes[:3]:
        assert any(list(line.get_xdata()) == [exc.time, exc.time] for line in ax.lines), "no vertical line"
    assert any("diverged at t = 0.028 s (joint 1)" in text.get_text() for text in fig.axes[0].texts)


def test_a_finished_run_is_ok_on_every_row(tmp_path: Path, capsys) -> None:
    assert run_cli(["simulate", "--duration", "0.05", "--csv", str(tmp_path / "r.csv")]) == 0
    rows = read(tmp_path / "r.csv")
    assert len(rows) == 51 and {r["status"] for r in rows} == {"ok"}


# --- Saturation is visible -----------------------------------------------------------------------


def test_summary_names_the_drive_the_limit_and_each_joint_s_saturated_share(tmp_path: Path, capsys) -> None:
    args = ["simulate", "--torque-limit", "rated", "--payload", "5", "--drive", "puma560", "--duration", "0.5"]
    assert run_cli([*args, "--csv", str(tmp_path / "r.csv")]) == 0
    out = capsys.readouterr().out
    assert "drive puma560" in out and "torque limit rated (97.6, 186.4, 89.4 N·m)" in out
    rows = read(tmp_path / "r.csv")
    u = np.array([[float(r[f"u{i}_nm"]) for i in (1, 2, 3)] for r in rows])
    applied = np.array([[float(r[f"u_applied{i}_nm"]) for i in (1, 2, 3)] for r in rows])
    any_share = 100 * np.mean(np.any(np.abs(u) > RATED, axis=1))
    assert f"saturated in {any_share:.1f} % of the samples (any joint)" in out
    table = summary_rows(out)
    assert len(table) == 3
    for j, fields in enumerate(table):
        commanded, peak, limit, share = (float(v) for v in fields[3:7])
        assert commanded == pytest.approx(np.max(np.abs(u[:, j])), abs=0.05)
        assert peak == pytest.approx(np.max(np.abs(applied[:, j])), abs=0.05) and peak <= RATED[j]
        assert limit == RATED[j]
        assert share == pytest.approx(100 * np.mean(np.abs(u[:, j]) > RATED[j]), abs=0.05)
    assert any(float(fields[6]) > 0 for fields in table)  # this run does saturate: the check above is not vacuous


def test_summary_without_a_limit_says_so(capsys) -> None:
    assert run_cli(["simulate", "--duration", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "drive ideal" in out and "torque limit none (applied = commanded)" in out
    assert all(fields[5] == "none" for fields in summary_rows(out))


def test_plot_draws_applied_torque_limits_and_distinct_line_styles() -> None:
    spec = RunSpec("amfc", "step", 5.0, duration=0.3, torque_limit=RATED, drive="puma560")
    result = RunResult.from_simulation(spec, run(spec))
    fig = build_run_figure(result, "amfc; drive puma560, torque limit rated", torque_limit=np.array(RATED))
    angle, _, commanded, applied = fig.axes[:4]
    styles = {line.get_linestyle() for line in angle.lines}
    assert styles == {"--", "-"}  # the reference dashed, the response solid
    labels = [t.get_text() for t in angle.get_legend().get_texts()]
    assert "reference model x" in labels and "response q" in labels
    for ax in (commanded, applied):
        levels = {round(line.get_ydata()[0], 6) for line in ax.lines if line.get_linestyle() == "-."}
        assert levels == {s * v for v in RATED for s in (1, -1)}
    top = max(np.max(np.abs(line.get_ydata())) for line in applied.lines if line.get_linestyle() == "-")
    assert top <= max(RATED)  # the applied panel draws the saturated torque
    assert "drive puma560" in fig._suptitle.get_text() and "torque limit rated" in fig._suptitle.get_text()
