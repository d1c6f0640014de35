"""Table IV by execution: the counting scalar, the counted dynamics, the counted steps of every controller."""
