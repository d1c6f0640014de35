"""Controllers behind one interface, :class:`~amfc_pin.controllers.base.Controller`."""

from .base import Controller

CONTROLLER_NAMES = ("amfc", "computed-torque", "newton-euler")  # as written in tracking.csv

__all__ = ["CONTROLLER_NAMES", "Controller"]
