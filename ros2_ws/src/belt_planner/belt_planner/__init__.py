"""TrajOpt-style belt-force-constrained path planner, Hunt-Crossley identification and the
plan service."""
