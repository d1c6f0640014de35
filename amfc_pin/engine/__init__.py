"""The compiled closed loop: any controller's compiled step on the compiled plant, checked against Pinocchio."""
