"""The simulation loop (compiled kernel), its driver (`simulate`) and the result type."""
