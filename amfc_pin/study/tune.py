"""One tuning procedure for every controller: the same training set, objective, optimizer and budget.

The training set, the objective, the feasibility rule and the ``differential_evolution`` search, a
generation per batch: docs/architecture.md.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize

from ..control import registry
from ..errors import AmfcPinError
from ..paper import COMMANDS, LOADS_KG
from ..plant.arms import cached_robot
from .executor import Executor
from .feasibility import nominal_saturated_fraction
from .paper_study import Cell, run_grid
from .spec import PUMA, RunSpec

TRAINING_SET = tuple((command, payload) for command in COMMANDS for payload in LOADS_KG)
"""(command, payload [kg]) of the paper's six cells: the only runs the tuner sees (on the PUMA)."""
TRAINING_PAYLOAD_FRACTIONS = (
    0.0,
    0.5,
    1.0,
)  # [-] of the rated payload, on arms other than the PUMA (a choice: unloaded, half and fully loaded)
EXTRA_SATURATION = 0.02  # [-] tolerated share beyond the reference's own need (a choice): 2 % of the samples
INFEASIBLE = 1.0e3  # [deg] objective offset of an infeasible design
DIVERGED = 1.0e6  # [deg] objective of a design whose run diverged
POPULATION = 10  # designs per generation, for every controller (ceil(10 / d) × d with d gains)
DEFAULT_BUDGET = 120  # designs per controller (720 closed-loop runs)
DEFAULT_SEED = 1983  # the optimizer's seed (a choice; any fixed seed would do)
TUNE_COLUMNS = (
    "controller",
    "trial",
    "design",
    "worst_max_error_deg",
    "peak_torque_nm",
    "saturated_fraction",
    "status",
    "objective",
    "torque_limit_nm",
    "drive",
    "engine",
)


@dataclass(frozen=True)
class Trial:
    """One evaluated design: a row of ``tune.csv``.

    Attributes:
        controller: Registered controller name.
        trial: 0-based index in the order the optimizer asked for it.
        values: The tuned fields' values (every joint).
        design: The design dataclass.
        worst_max_error_deg: Worst max |x - q| over the training cells and joints [deg]; None if diverged.
        peak_torque_nm: Largest commanded |u| over the cells and joints [N·m]; None if diverged.
        saturated_fraction: Largest share of samples saturated in any cell [-]; None if diverged.
        status: ``ok``, ``saturated`` (needs the limit too often) or ``diverged``.
        objective: What the optimizer minimized [deg].
        engine: The closed loop its training runs ran on: ``compiled`` or ``pinocchio``.
    """

    controller: str
    trial: int
    values: dict[str, float]
    design: Any
    worst_max_error_deg: float | None
    peak_torque_nm: float | None
    saturated_fraction: float | None
    status: str
    objective: float
    engine: str = "pinocchio"

    @property
    def feasible(self) -> bool:
        """Stable, and within the saturation allowance in every cell."""
        return self.status == "ok"

    def design_text(self) -> str:
        """The tuned values, e.g. ``f=5000 f_prime=10 m=5000 m_prime=10``."""
        return " ".join(f"{name}={value:.6g}" for name, value in self.values.items())

    def fields(self, base: RunSpec) -> tuple[object, ...]:
        """The CSV fields (:data:`TUNE_COLUMNS`)."""
        limit = "none" if base.torque_limit is None else " ".join(f"{v:g}" for v in base.torque_limit)
        return (self.controller, self.trial, self.design_text(), self.worst_max_error_deg, self.peak_torque_nm,
                self.saturated_fraction, self.status, self.objective, limit, base.drive, self.engine)  # fmt: skip


class _BudgetSpent(Exception):
    """Raised inside the objective once the budget is spent, to stop the optimizer."""


def training_set(robot: str) -> tuple[tuple[str, float], ...]:
    """(command, payload [kg]) of the training runs on ``robot``.

    The PUMA: the paper's six cells (:data:`TRAINING_SET`). Another arm: the step and the saturated
    ramp of its default motion at 0, ½ and 1 × its rated payload (1 kg when it has none).
    """
    if robot == PUMA:
        return TRAINING_SET
    rated = cached_robot(robot).rated_payload
    scale = 1.0 if rated is None else rated
    return tuple((command, fraction * scale) for command in COMMANDS for fraction in TRAINING_PAYLOAD_FRACTIONS)


def training_specs(base: RunSpec, controller: str, design: Any) -> list[RunSpec]:
    """The six training runs of ``design`` under ``base``'s plant conditions (and on its robot)."""
    return [base.replace(controller=controller, command=c, payload=p, design=design, start=None, goal=None)
            for c, p in training_set(base.robot)]  # fmt: skip


def score(cells: list[Cell], allowance: list[float]) -> tuple[float | None, float | None, float | None, str, float]:
    """(worst error, peak torque, saturated fraction, status, objective) of one design's training cells."""
    if any(cell.metrics is None for cell in cells):
        return None, None, None, "diverged", DIVERGED
    worst = max(m.max_error_deg for cell in cells for m in cell.metrics)
    peak = max(m.max_abs_torque_nm for cell in cells for m in cell.metrics)
    saturation = [cell.saturated_fraction or 0.0 for cell in cells]
    excess = max(s - a - EXTRA_SATURATION for s, a in zip(saturation, allowance, strict=True))
    if excess <= 0.0:
        return worst, peak, max(saturation), "ok", worst
    # Infeasible: ranked by how far past the allowance it saturates (1 % of the samples weighs 10°), then error.
    return worst, peak, max(saturation), "saturated", INFEASIBLE * (1.0 + excess) + worst


def tune(
    controller: str,
    base: RunSpec,
    budget: int = DEFAULT_BUDGET,
    seed: int = DEFAULT_SEED,
    workers: int | Executor = 1,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[Trial]:
    """Search ``controller``'s tunable gains on the training set; every evaluated design, in order.

    Each generation of designs is one batch: its 6 runs per design go to ``workers`` together, and
    the optimizer updates its population once per generation (``updating="deferred"``), so the
    trials are the same for any worker count.

    Args:
        controller: A registered controller with at least one tunable field.
        base: Plant conditions and settings every run shares (torque limit, drive, Ts, duration).
        budget: Designs to evaluate, ≥ :data:`POPULATION` (each costs 6 closed-loop runs).
        seed: The optimizer's seed.
        workers: An :class:`~amfc_pin.study.executor.Executor` for the runs, or a worker count for a new one.
        progress: ``progress(done, budget, text)`` after each design.

    Raises:
        AmfcPinError: for a controller without tunable fields or a budget below the population.
    """
    entry = registry.get(controller)
    bounds = entry.tunables()
    if not bounds:
        raise AmfcPinError(f"controller {controller!r} declares no tunable gains (design field metadata 'tune')")
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < POPULATION:
        raise AmfcPinError(f"the tuning budget must be an integer ≥ {POPULATION} designs, got {budget!r}")
    if not isinstance(workers, Executor):
        with Executor(workers) as executor:
            return tune(controller, base, budget, seed, executor, progress)
    names = list(bounds)
    log_bounds = [(math.log10(low), math.log10(high)) for low, high in bounds.values()]
    default = entry.default_design()
    allowance = [nominal_saturated_fraction(spec) for spec in training_specs(base, controller, default)]
    trials: list[Trial] = []

    def generation(_objective: Callable[[np.ndarray], float], population: Iterable[np.ndarray]) -> list[float]:
        """The objective of each design of a generation, its runs as one batch (scipy's ``workers`` map)."""
        asked = list(population)
        chosen = asked[: budget - len(trials)]
        designs = []
        for x in chosen:
            values = {name: float(10.0**v) for name, v in zip(names, x, strict=True)}
            designs.append((values, dataclasses.replace(default, **values)))
        specs = [spec for _, design in designs for spec in training_specs(base, controller, design)]
        cells = run_grid(specs, workers=workers, engine="auto")
        per = len(specs) // max(1, len(designs))
        out = []
        for k, (values, design) in enumerate(designs):
            worst, peak, saturation, status, value = score(cells[k * per : (k + 1) * per], allowance)
            mine = cells[k * per : (k + 1) * per]
            engine = "compiled" if all(c.engine == "compiled" for c in mine) else "pinocchio"
            trials.append(
                Trial(controller, len(trials), values, design, worst, peak, saturation, status, value, engine)
            )
            out.append(value)
            if progress is not None:
                best_so_far = min(t.objective for t in trials)
                progress(len(trials), budget, f"{controller}: best {best_so_far:.4g}")
        if len(chosen) < len(asked) or len(trials) >= budget:
            raise _BudgetSpent
        return out

    popsize = math.ceil(POPULATION / len(names))
    generations = math.ceil(budget / (popsize * len(names)))
    try:
        scipy.optimize.differential_evolution(_unused_objective, log_bounds, seed=seed, popsize=popsize,
                                              maxiter=generations, init="latinhypercube", polish=False, tol=0.0,
                                              updating="deferred", workers=generation)  # fmt: skip
    except _BudgetSpent:
        pass
    return trials


def _unused_objective(x: np.ndarray) -> float:  # pragma: no cover - the generation map computes every objective
    raise AssertionError("tune's objective is computed a generation at a time")


def best(trials: list[Trial]) -> Trial:
    """The trial with the smallest objective, earliest on ties: the best feasible one if any is feasible."""
    return min(trials, key=lambda t: (t.objective, t.trial))


def pareto_front(trials: list[Trial]) -> list[Trial]:
    """The feasible trials that no other feasible trial beats in both worst error and peak torque."""
    points = sorted((t for t in trials if t.feasible), key=lambda t: (t.peak_torque_nm, t.worst_max_error_deg))
    front: list[Trial] = []
    for t in points:
        if not front or t.worst_max_error_deg < front[-1].worst_max_error_deg:
            front.append(t)
    return front
