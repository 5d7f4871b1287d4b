"""Sets: trajectory simulation, reachable sets, return times and level-set solvers."""
