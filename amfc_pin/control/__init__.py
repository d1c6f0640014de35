"""Control: the controller interface and registry, the reference model, commands, kernels, one module per controller.

Importing this package registers the shipped controllers (:mod:`amfc_pin.control.registry`), then
any that other installed packages declare under the entry-point group ``amfc_pin.controllers``
(each entry names a module that calls :func:`~amfc_pin.control.registry.register` when imported).
"""

from . import amfc, computed_torque, newton_euler, passivity, pd_gravity, slotine_li  # noqa: F401  (each registers itself)
from .base import Controller
from .registry import ControllerType, get, load_plugins, names, register

load_plugins()

__all__ = ["Controller", "ControllerType", "get", "names", "register"]
