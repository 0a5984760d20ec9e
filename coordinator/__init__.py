"""The coordinator process: levels 1 and 2 of the paper (adaptive object control, QP force distribution)."""
