"""amfc-pin: Kim & Shin's adaptive model following control (1983) of the PUMA 600, on Pinocchio.

The Python API (docs/api.md): :func:`run` a :class:`RunSpec` to get a :class:`RunResult`. The names
below are imported on first use, so ``import amfc_pin`` stays light; the rooms: docs/architecture.md.
"""

from __future__ import annotations

TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing: the console script starts light

__all__ = [
    "AmfcDesign",
    "AmfcPinError",
    "ComputedTorqueController",
    "Controller",
    "ControllerInfo",
    "DecoupledAmfc",
    "Evaluation",
    "FullAmfc",
    "NewtonEulerController",
    "PassivityController",
    "PdGravityController",
    "RunResult",
    "RunSpec",
    "SimulationDiverged",
    "SimulationResult",
    "SlotineLiController",
    "SweepResult",
    "TrackingGains",
    "Trajectory",
    "compare",
    "controllers",
    "evaluate",
    "load_puma600",
    "load_tuned",
    "puma600_urdf_path",
    "robots",
    "run",
    "simulate",
    "sweep",
    "tuned_robots",
]

_WHERE = {
    "AmfcPinError": "errors",
    "SimulationDiverged": "errors",
    "Controller": "control.base",
    "AmfcDesign": "control.amfc",
    "DecoupledAmfc": "control.amfc",
    "FullAmfc": "control.amfc",
    "ComputedTorqueController": "control.computed_torque",
    "NewtonEulerController": "control.newton_euler",
    "TrackingGains": "control.model_based",
    "SlotineLiController": "control.slotine_li",
    "PassivityController": "control.passivity",
    "PdGravityController": "control.pd_gravity",
    "SimulationResult": "plant.simulator",
    "simulate": "plant.simulator",
    "load_puma600": "plant.puma600",
    "puma600_urdf_path": "plant.puma600",
    "RunSpec": "study.spec",
    "RunResult": "study.result",
    "Trajectory": "study.trajectory",
    "run": "study.result",
    "ControllerInfo": "study.api",
    "Evaluation": "study.api",
    "SweepResult": "study.api",
    "compare": "study.api",
    "controllers": "study.api",
    "evaluate": "study.api",
    "load_tuned": "study.api",
    "robots": "study.api",
    "sweep": "study.api",
    "tuned_robots": "study.api",
}

if TYPE_CHECKING:
    from .control.amfc import AmfcDesign, DecoupledAmfc, FullAmfc
    from .control.base import Controller
    from .control.computed_torque import ComputedTorqueController
    from .control.model_based import TrackingGains
    from .control.newton_euler import NewtonEulerController
    from .control.passivity import PassivityController
    from .control.pd_gravity import PdGravityController
    from .control.slotine_li import SlotineLiController
    from .errors import AmfcPinError, SimulationDiverged
    from .plant.puma600 import load_puma600, puma600_urdf_path
    from .plant.simulator import SimulationResult, simulate
    from .study.api import (
        ControllerInfo,
        Evaluation,
        SweepResult,
        compare,
        controllers,
        evaluate,
        load_tuned,
        robots,
        sweep,
        tuned_robots,
    )
    from .study.result import RunResult, run
    from .study.spec import RunSpec
    from .study.trajectory import Trajectory


def __dir__() -> list[str]:
    """The public names (:data:`__all__`) and ``__version__``: what ``dir()`` and tab completion offer."""
    return sorted({*__all__, "__version__"})


def __getattr__(name: str) -> object:
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("amfc-pin")
        except PackageNotFoundError:
            return "unknown"
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
