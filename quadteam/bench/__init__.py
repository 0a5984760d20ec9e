"""``quadteam bench``: the speed figures (``suite.py`` runs them all, the other modules one each)."""
