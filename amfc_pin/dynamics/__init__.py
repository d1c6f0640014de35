"""Rigid-body dynamics of serial chains as compiled kernels, checked against Pinocchio."""
