"""amfc-pin: Kim & Shin's adaptive model following control (1983) of the PUMA 600, on Pinocchio.

The names below are imported on first use, so that ``import amfc_pin`` (and the ``amfc-pin`` console
script's start-up) stays light. The package's rooms, from the bottom up: ``errors``, ``validate``,
``paper`` and ``jit`` (shared by all), :mod:`~amfc_pin.control`, :mod:`~amfc_pin.plant`,
:mod:`~amfc_pin.opcount`, :mod:`~amfc_pin.study`, :mod:`~amfc_pin.report`, :mod:`~amfc_pin.bench`,
:mod:`~amfc_pin.cli`; each imports only from the rooms below it.
"""

from __future__ import annotations

TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing: the console script starts light

__all__ = [
    "AmfcDesign",
    "AmfcPinError",
    "ComputedTorqueController",
    "Controller",
    "DecoupledAmfc",
    "FullAmfc",
    "NewtonEulerController",
    "PassivityController",
    "PdGravityController",
    "RunSpec",
    "SimulationDiverged",
    "SimulationResult",
    "SlotineLiController",
    "TrackingGains",
    "load_puma600",
    "puma600_urdf_path",
    "run",
    "simulate",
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
    "run": "study.spec",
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
    from .study.spec import RunSpec, run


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
