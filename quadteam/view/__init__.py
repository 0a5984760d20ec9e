"""Watching a team: its messages drawn as Foxglove scenes, live (``quadteam view``) or from a log."""
