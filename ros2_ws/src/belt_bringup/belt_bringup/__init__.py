"""The simulated cell's node graph: parameter files, the launch description and bringup."""
