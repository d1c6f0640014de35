"""amfc-pin: Kim & Shin's adaptive model following control (1983) of the PUMA 600, on Pinocchio."""

from .errors import AmfcPinError, SimulationDiverged
from .robot import load_puma600, puma600_urdf_path
from .simulate import SimulationResult, simulate

__all__ = ["AmfcPinError", "SimulationDiverged", "SimulationResult", "load_puma600", "puma600_urdf_path", "simulate"]
__version__ = "0.1.0"
