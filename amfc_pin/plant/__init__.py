"""The plant: the PUMA 600 and other arms in Pinocchio, the unknown payload, and the closed-loop simulator."""
