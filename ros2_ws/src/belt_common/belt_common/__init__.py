"""Shared runtime code of the belt assembly nodes: kinematics, collision, bags, node helpers."""
