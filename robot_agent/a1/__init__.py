"""The A1: a Unitree A1-class quadruped that stands, trots, approaches and pushes with the 15-state MPC."""
