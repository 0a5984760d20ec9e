"""protocol.process: what a process does on a stop signal."""

from __future__ import annotations

import os
import signal
import time

import pytest

from protocol.process import interrupt_on_stop_signal


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_stop_signal_raises_keyboard_interrupt_so_a_launcher_stops_its_team(signum: int) -> None:
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a process started in the background inherits it
        interrupt_on_stop_signal()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signum)
            time.sleep(5.0)  # not reached: the handler raises first
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
