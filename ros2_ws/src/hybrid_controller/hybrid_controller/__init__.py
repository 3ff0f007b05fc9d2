"""500 Hz hybrid position/force controller, compliant for human correction."""
