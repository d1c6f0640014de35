"""The notebook's entry points, thin over the studies: the registry, the robots, the tuned designs, and batches.

``amfc_pin`` exports these names (with :func:`~amfc_pin.study.result.run` and the result types);
``docs/api.md`` walks through them.
"""

from __future__ import annotations

import functools
import importlib.resources
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..control import registry
from ..errors import AmfcPinError
from ..plant.arms import CHAIN_SIZES, NAMED_ROBOTS
from .batch import run_many
from .engine import ENGINES
from .evaluate import EvaluationRow, Paired, Scenario, Summary, paired, summarize, tuned_designs
from .evaluate import evaluate as evaluate_study
from .result import RunResult, run
from .spec import DEFAULT_ROBOT, RunSpec
from .sweep import SummaryRow, SweepSpec, estimated_samples, parse, records, result_rows, run_spec_of
from .sweep import summarize as summarize_sweep

DESIGN_SETS = ("default", "tuned")


@dataclass(frozen=True)
class ControllerInfo:
    """One registered controller, as a user sees it.

    Attributes:
        name: Its name (``RunSpec(controller=...)``, the CSVs, the CLI).
        summary: One line saying what it computes.
        knows: What it is told of the plant.
        design_type: The frozen dataclass of its design (gains with units); ``design_type()`` is the default.
        tunables: The design fields ``tune`` searches: name → (low, high).
    """

    name: str
    summary: str
    knows: str
    design_type: type
    tunables: dict[str, tuple[float, float]]

    def default_design(self) -> Any:
        """The shipped design."""
        return self.design_type()


def controllers() -> dict[str, ControllerInfo]:
    """The registered controllers (shipped ones, then plug-ins), by name, in registration order."""
    out = {}
    for name in registry.names():
        entry = registry.get(name)
        out[name] = ControllerInfo(name, entry.summary, entry.knows, entry.design_type, entry.tunables())
    return out


def robots(example_robot_data: bool = False) -> tuple[str, ...]:
    """The robot names ``RunSpec(robot=...)`` accepts by name.

    ``puma600`` (the paper's arm, the default), ``ur5``, ``xarm7`` and the generated chains
    ``chain-2`` … ``chain-30``; besides these, any example-robot-data arm by its name (e.g. ``panda``)
    and the path of any URDF of revolute joints.

    Args:
        example_robot_data: Also list every model example-robot-data ships (imports it; not all of
            them are serial arms, and those are refused when loaded).
    """
    names = NAMED_ROBOTS + tuple(f"chain-{n}" for n in CHAIN_SIZES)
    if not example_robot_data:
        return names
    from example_robot_data.robots_loader import ROBOTS as LOADERS

    return names + tuple(sorted(set(LOADERS) - set(names)))


def tuned_robots() -> tuple[str, ...]:
    """The robots with shipped tuned designs (``study/tuned.json`` for the PUMA, ``tuned-ROBOT.json``)."""
    folder = importlib.resources.files(__package__)
    found = [p.name.removeprefix("tuned-").removesuffix(".json") for p in folder.iterdir()
             if p.name.startswith("tuned-") and p.name.endswith(".json")]  # fmt: skip
    return (DEFAULT_ROBOT, *sorted(found))


def load_tuned(robot: str = DEFAULT_ROBOT) -> dict[str, Any]:
    """The shipped tuned designs of ``robot``, by controller name: ready for ``RunSpec(design=...)``.

    ``amfc-pin tune`` shipped them under rated torque limits: each controller's default or tuned design,
    whichever scored better on the validation set (tuned.json's ``chosen``). A controller (or an arm, see
    :func:`tuned_robots`) without one is absent: it runs with its default design.

    Args:
        robot: ``puma600`` (default) or another arm of :func:`tuned_robots`.
    """
    return tuned_designs(robot)[0]


def _designs(designs: str | Mapping[str, Any], robot: str) -> Mapping[str, Any]:
    if isinstance(designs, str):
        if designs not in DESIGN_SETS:
            raise AmfcPinError(f"designs must be one of {', '.join(DESIGN_SETS)} or a dict by controller,"
                               f" got {designs!r}")  # fmt: skip
        return load_tuned(robot) if designs == "tuned" else {}
    if not isinstance(designs, Mapping):
        raise AmfcPinError(f"designs must be 'default', 'tuned' or a dict by controller, got {type(designs).__name__}")
    return designs


def compare(
    spec: RunSpec,
    controllers: Sequence[str] | None = None,
    designs: str | Mapping[str, Any] = "default",
    engine: str = "auto",
) -> dict[str, RunResult]:
    """Run several controllers on the same run: ``spec`` with each controller in turn.

    Args:
        spec: The run every controller gets (its motion, payload, robot, limit, drive, sensor...).
        controllers: Registered names (a list, or one comma-separated text); None for every
            registered controller.
        designs: ``default`` (each controller's shipped default; the spec's own design stays with
            the spec's controller), ``tuned`` (:func:`load_tuned` for the spec's robot), or a dict
            controller → design (the others default).
        engine: As :func:`~amfc_pin.study.result.run`: ``auto``, ``compiled`` or ``pinocchio``.

    Returns:
        The results by controller name, in the order given; a diverged run is a result with
        ``status`` ``diverged``.

    Raises:
        AmfcPinError: for a spec that is not a RunSpec, an unknown controller, engine or design set.
    """
    if not isinstance(spec, RunSpec):
        raise AmfcPinError(f"compare takes a RunSpec, got {type(spec).__name__}")
    if engine not in ENGINES:
        raise AmfcPinError(f"unknown engine {engine!r}; accepted: {', '.join(ENGINES)}")
    if isinstance(controllers, str):
        controllers = [name.strip() for name in controllers.split(",")]
    names = list(registry.names() if controllers is None else controllers)
    for name in names:
        registry.get(name)
    chosen = _designs(designs, spec.robot)
    out = {}
    for name in names:
        design = chosen.get(name)
        if design is None and designs == "default" and name == spec.controller:
            design = spec.design
        out[name] = run(spec.replace(controller=name, design=design), engine)
    return out


@dataclass(frozen=True)
class Evaluation:
    """What :func:`evaluate` found.

    Attributes:
        rows: evaluation.csv's rows: each joint's tracking.csv fields, its scenario, class and failure.
        summary: The held-out table (summary.csv): per controller, drive, delay and scenario class.
        scenarios: The held-out scenarios (motion, payload, drive, delay, feasibility).
        paired: The AMFC against each other controller (paired.csv); empty without the AMFC.
    """

    rows: list[EvaluationRow]
    summary: list[Summary]
    scenarios: list[Scenario]
    paired: list[Paired] = field(default_factory=list)


def evaluate(
    controllers: Sequence[str] = ("amfc",),
    designs: str | Mapping[str, Any] = "tuned",
    drives: Sequence[str] = ("ideal",),
    robot: str = DEFAULT_ROBOT,
    workers: int = 1,
    delays: Sequence[int] = (0,),
) -> Evaluation:
    """The held-out evaluation (``amfc-pin evaluate``), by default small: the AMFC on the ideal drive, no delay.

    Every controller runs on scenarios the tuner never saw (the seeded held-out motions × the held-out
    payloads × ``drives``, under rated torque limits): on the PUMA 24 motions × 3 payloads per drive.

    Args:
        controllers: Registered names (``amfc-pin evaluate`` runs all of them).
        designs: ``tuned`` (the shipped tuned designs of ``robot``; default), ``default``, or a dict
            controller → design.
        drives: ``ideal`` and/or ``puma560`` (the PUMA's drive; other arms take ``ideal``).
        robot: The arm (:func:`robots`).
        workers: Processes to run on (1: in this one).
        delays: Computation delays [samples] (``amfc-pin evaluate`` runs 0 and 1).

    Raises:
        AmfcPinError: for an unknown controller, drive, robot or design set, or a bad delay.
    """
    controllers = list(controllers)
    rows, results, cases = evaluate_study(_designs(designs, robot), controllers, drives=list(drives), workers=workers,
                                        robot=robot, delays=list(delays))  # fmt: skip
    return Evaluation(rows, summarize(results, cases, controllers), cases, paired(results, cases, controllers))


@dataclass(frozen=True)
class SweepResult:
    """What :func:`sweep` found.

    Attributes:
        spec: The parsed sweep spec.
        rows: runs.csv's rows, one per run and joint, as dicts by column (:meth:`SweepSpec.columns`);
            a missing value is None.
        summary: summary.csv's rows: per controller, all runs and each discrete axis at each value.
    """

    spec: SweepSpec
    rows: list[dict[str, object]]
    summary: list[SummaryRow]


def _sweep_text(spec: str | Path) -> str:
    """TOML text itself, a file's, or a shipped spec's (``robustness``, ``stability-map``)."""
    if isinstance(spec, Path) or "\n" not in spec:
        path = Path(spec)
        if path.is_file():
            return path.read_text(encoding="utf-8")
        folder = importlib.resources.files(__package__).joinpath("sweeps")
        shipped = sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))
        if path.name.removesuffix(".toml") in shipped and path.parent == Path("."):
            return folder.joinpath(f"{path.name.removesuffix('.toml')}.toml").read_text(encoding="utf-8")
        if isinstance(spec, Path) or "=" not in spec:
            raise AmfcPinError(f"no sweep spec {str(spec)!r}: give TOML text, a TOML file or a shipped spec"
                               f" ({', '.join(shipped)})")  # fmt: skip
    return str(spec)


def _text(value: object) -> str:
    """A value as runs.csv writes it (floats ``%.6g``, missing values empty)."""
    if value is None or (isinstance(value, float) and value != value):  # None or NaN
        return ""
    return format(value, ".6g") if isinstance(value, float) else str(value)


def sweep(spec: str | Path, limit: int | None = None, samples: int | None = None, workers: int = 1) -> SweepResult:
    """Run a sweep (``amfc-pin sweep``) and return its rows and summary; no files.

    Args:
        spec: The sweep spec: TOML text, the path of a TOML file, or a shipped spec by name
            (``robustness``, ``stability-map``); its format is in :mod:`amfc_pin.study.sweep`.
        limit: Run only this many of its runs, spread evenly over them; None for all.
        samples: A monte-carlo sweep's number of draws instead of its own.
        workers: Processes to run on (1: in this one), through the executor every command uses; the rows are
            the same for any count.

    Raises:
        AmfcPinError: one line naming what is wrong in the spec, before any run.
    """
    parsed = parse(_sweep_text(spec), limit=limit, samples=samples)
    columns = parsed.columns()
    ids = parsed.run_ids()
    results = run_many(ids, workers, parsed.engine, spec_of=functools.partial(run_spec_of, parsed),
                       samples=estimated_samples(parsed, ids))  # fmt: skip
    rows = [dict(zip(columns, row, strict=True)) for run_id, result in zip(ids, results, strict=True)
            for row in result_rows(parsed, run_id, result)]  # fmt: skip
    as_text = [{c: _text(v) for c, v in row.items()} for row in rows]
    return SweepResult(parsed, rows, summarize_sweep(parsed, records(parsed, as_text)))


__all__ = [
    "DESIGN_SETS",
    "ControllerInfo",
    "Evaluation",
    "SweepResult",
    "compare",
    "controllers",
    "evaluate",
    "load_tuned",
    "robots",
    "sweep",
    "tuned_robots",
]
