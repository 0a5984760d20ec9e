"""Detection times the fault tests measure, for docs/reliability.md.

``record_detection`` prints the figure (shown by ``pytest -s``, and with a failing test's output) and, when
``QUADTEAM_DETECTION_LOG`` names a file, appends it there as a JSON line. Tests assert their fault's
outcome, and at most a very generous wall-clock bound: these figures are what a run measured, not limits.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

DETECTION_LOG_ENV = "QUADTEAM_DETECTION_LOG"


def record_detection(what: str, value: float, unit: str) -> None:
    """Report that the running test measured ``what`` = ``value`` ``unit`` (e.g. "s simulated", "s wall")."""
    test = os.environ.get("PYTEST_CURRENT_TEST", "?").rsplit(" ", 1)[0]
    print(f"DETECTION {test}: {what} = {value:.4g} {unit}")
    path = os.environ.get(DETECTION_LOG_ENV)
    if path:
        entry = {"test": test, "what": what, "value": value, "unit": unit, "at": time.time()}
        with Path(path).open("a") as out:
            out.write(json.dumps(entry) + "\n")
