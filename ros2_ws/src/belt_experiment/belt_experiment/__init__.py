"""The paper's experiment end to end on the simulated cell."""
