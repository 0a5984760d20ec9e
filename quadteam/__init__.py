"""quadteam's command line: launching a team, recording its run, and reporting on it."""
