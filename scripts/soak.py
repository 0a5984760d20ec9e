#!/usr/bin/env python3
"""Soak benchmark: a 10-minute (simulated) lockstep run with robots joining and leaving every 30 s.

    scripts/soak.py --out runs/soak [--robot a1|pusher] [--duration 600] [--period 30]

Writes soak.json and soak.txt (memory of every process, counters, loss checks) to --out; exits 1 if memory
did not stay flat or a message was lost. The logic is in quadteam/bench/soak.py.
"""

from __future__ import annotations

import sys

from quadteam.bench.soak import main

if __name__ == "__main__":
    sys.exit(main())
