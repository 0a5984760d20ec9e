"""protocol.process: what a process does on a stop signal."""

from __future__ import annotations

import os
import signal
import time

import pytest

from protocol.process import interrupt_on_sigterm


def test_sigterm_raises_keyboard_interrupt_so_a_launcher_stops_its_team_as_on_ctrl_c() -> None:
    previous = signal.getsignal(signal.SIGTERM)
    try:
        interrupt_on_sigterm()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5.0)  # not reached: the handler raises first
    finally:
        signal.signal(signal.SIGTERM, previous)
