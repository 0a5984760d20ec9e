"""Launching a team of processes, supervising it and running a scenario with it."""
