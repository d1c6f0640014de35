"""The paper's study as a batch of runs, and its results: tracking.csv rows, Tables II and III, Figs 2-3's runs."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from ..control import registry
from ..paper import LOADS_KG, paper_max_error
from .batch import any_diverged, run_many
from .executor import Executor
from .result import RunResult
from .rows import TRACKING_COLUMNS, TrackingRow, design_text, design_values, value_text
from .spec import RunSpec

AMFC = "amfc"  # the paper's method: Tables II-III and Figs 2-3 report it


def paper_study(base: RunSpec | None = None, designs: dict[str, object] | None = None) -> list[RunSpec]:
    """The reproduction: every registered controller × step, ramp × 0, 2.5, 5 kg.

    The AMFC (the paper's method) believes the unloaded model; every other controller runs twice,
    with the unloaded and with the true model.

    Args:
        base: The settings every run shares (Ts, duration, ω, ζ, URDF).
        designs: A design per controller name; the others run with their defaults.
    """
    base = base or RunSpec(AMFC, "step")
    designs = designs or {}
    specs = []
    for command in ("step", "ramp"):
        for controller in registry.names():
            design = designs.get(controller)
            for belief in ("unloaded",) if controller == AMFC else ("unloaded", "true"):
                for payload in LOADS_KG:
                    specs.append(base.replace(controller=controller, command=command, payload=payload, belief=belief,
                                              design=design))  # fmt: skip
    return specs


TABLE_COLUMNS = (
    "load_kg",
    "joint1_deg",
    "joint1_paper_deg",
    "joint2_deg",
    "joint2_paper_deg",
    "joint3_deg",
    "joint3_paper_deg",
)


def paper_table_rows(results: Iterable[RunResult], command: str) -> list[tuple[object, ...]]:
    """Table II (step) or III (ramp) in the paper's layout: AMFC max error [deg] beside the paper's."""
    rows = []
    for result in results:
        spec = result.spec
        if spec.controller != AMFC or spec.command != command:
            continue
        metrics = result.per_joint_metrics()
        row: list[object] = [float(spec.payload)]
        for joint in (1, 2, 3):
            row += [None if metrics is None else metrics[joint - 1].max_error_deg,
                    paper_max_error(command, spec.payload, joint)]  # fmt: skip
        rows.append(tuple(row))
    return rows


def format_paper_table(title: str, rows: list[tuple[object, ...]]) -> str:
    """A printable table: load rows, per joint ``ours (paper)`` and our share of the paper's value."""
    lines = [title, f"{'load [kg]':>9} | " + " | ".join(f"{'joint ' + str(j) + ' [deg]':>24}" for j in (1, 2, 3))]
    lines.append("-" * len(lines[1]))
    for row in rows:
        cells = []
        for j in range(3):
            ours, paper = row[1 + 2 * j], row[2 + 2 * j]
            text = "diverged" if ours is None else f"{ours:.3f}"
            if paper is not None and ours is not None:
                text += f" (paper {paper:.3f}, {100 * ours / paper:3.0f}%)"
            elif paper is None:
                text += " (paper —)"
            cells.append(f"{text:>24}")
        lines.append(f"{row[0]:>9g} | " + " | ".join(cells))
    return "\n".join(lines)


def format_tracking(rows: list[TrackingRow]) -> str:
    """tracking.csv rows as an aligned text table (the command column as wide as its longest, a trajectory's name)."""
    cw = max([8] + [len(r.command) + 2 for r in rows])
    header = f"{'controller':<16}{'command':<{cw}}{'model':<10}{'load':>6}{'joint':>6}{'max err':>10}{'rms err':>10}"
    header += f"{'max |u|':>10}{'paper':>8}  status"
    units = f"{'':<16}{'':<{cw}}{'':<10}{'[kg]':>6}{'':>6}{'[deg]':>10}{'[deg]':>10}{'[N·m]':>10}{'[deg]':>8}"
    lines = [header, units]

    def num(v: object, width: int, digits: int) -> str:
        return f"{'—':>{width}}" if v is None else f"{v:>{width}.{digits}f}"

    for r in rows:
        lines.append(
            f"{r.controller:<16}{r.command:<{cw}}{r.believed_model:<10}{r.payload_kg:>6g}{r.joint:>6}"
            f"{num(r.max_error_deg, 10, 4)}{num(r.rms_error_deg, 10, 4)}{num(r.max_abs_torque_nm, 10, 1)}"
            f"{num(r.paper_max_error_deg, 8, 3)}  {r.status}"
        )
    return "\n".join(lines)


def amfc_results(results: Iterable[RunResult], command: str) -> dict[float, RunResult]:
    """The AMFC runs of ``command`` that completed with their time series, by payload [kg] (Figs 2-3)."""
    return {
        float(r.spec.payload): r
        for r in results
        if r.spec.controller == AMFC and r.spec.command == command and r.has_arrays and not r.diverged
    }


def keeps_arrays(spec: RunSpec) -> bool:
    """The reproduction keeps the AMFC's time series (Figs 2-3)."""
    return spec.controller == AMFC


@dataclass(frozen=True)
class Reproduction:
    """The paper's study, run: every spec and its result, in order.

    Attributes:
        specs: The runs (:func:`paper_study`).
        results: One result per spec; the AMFC's keep their time series (Figs 2-3).
    """

    specs: list[RunSpec]
    results: list[RunResult]

    @property
    def diverged(self) -> bool:
        """Whether a run diverged."""
        return any_diverged(self.results)

    def tracking(self) -> list[TrackingRow]:
        """tracking.csv: every run's rows, in order."""
        return [row for result in self.results for row in result.metrics()]

    def table(self, command: str) -> list[tuple[object, ...]]:
        """Table II (``step``) or III (``ramp``): :func:`paper_table_rows`."""
        return paper_table_rows(self.results, command)

    def figure_runs(self, command: str) -> dict[float, RunResult]:
        """Fig. 2 (``step``) or 3 (``ramp``): the AMFC's runs by payload [kg]."""
        return amfc_results(self.results, command)

    def amfc_peaks(self) -> list[tuple[str, float, float]]:
        """(command, payload [kg], max over joints of max |u| [N·m]) of each AMFC run that finished."""
        return [(r.spec.command, float(r.spec.payload), max(m.max_abs_torque_nm for m in r.per_joint_metrics()))
                for r in self.results if r.spec.controller == AMFC and not r.diverged]  # fmt: skip


def reproduce(
    specs: Sequence[RunSpec], executor: Executor | int = 1, progress: Callable[[int, int, RunSpec], None] | None = None
) -> Reproduction:
    """Run the paper's study (:func:`paper_study`'s specs) on Pinocchio, the reference engine, as one batch.

    Args:
        specs: The runs.
        executor: An :class:`~amfc_pin.study.executor.Executor`, or a worker count.
        progress: ``progress(i, total, spec)`` (:func:`~amfc_pin.study.batch.run_many`).
    """
    specs = list(specs)
    results = run_many(specs, executor, engine="pinocchio", keep_arrays=keeps_arrays, progress=progress)
    return Reproduction(specs, results)


__all__ = [
    "AMFC",
    "TABLE_COLUMNS",
    "TRACKING_COLUMNS",
    "Reproduction",
    "TrackingRow",
    "amfc_results",
    "design_text",
    "design_values",
    "format_paper_table",
    "format_tracking",
    "paper_study",
    "paper_table_rows",
    "reproduce",
    "value_text",
]
