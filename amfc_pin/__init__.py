"""amfc-pin: Kim & Shin's adaptive model following control (1983) of the PUMA 600, on Pinocchio.

The names below are imported on first use, so that ``import amfc_pin`` (and the ``amfc-pin`` console
script's start-up) stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"
__all__ = ["AmfcPinError", "SimulationDiverged", "SimulationResult", "load_puma600", "puma600_urdf_path", "simulate"]

_WHERE = {
    "AmfcPinError": "errors",
    "SimulationDiverged": "errors",
    "SimulationResult": "simulator",
    "simulate": "simulator",
    "load_puma600": "robot",
    "puma600_urdf_path": "robot",
}

if TYPE_CHECKING:
    from .errors import AmfcPinError, SimulationDiverged
    from .robot import load_puma600, puma600_urdf_path
    from .simulator import SimulationResult, simulate


def __getattr__(name: str) -> object:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
