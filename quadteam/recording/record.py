"""``quadteam record SCENARIO --out DIR``: record a team's namespace and write its report when the run ends.

The recorder that ``quadteam run`` embeds, as a process of its own, for teams started some other way
(processes one by one, docker compose). It joins as an observer (give the simulator ``--expect recorder`` so
that it waits for it), keeps the scenario it was given in ``DIR/scenario.toml`` (which ``quadteam report
DIR`` reads), writes every message to ``DIR/run.mcap`` as it comes, and when the simulator ends the run writes
``DIR/metrics.json`` and exits 0. If the simulator goes away without ending the run, or a stop
signal comes first, it still writes the metrics of what it recorded, and exits 1 or 0 respectively.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh

from protocol.errors import FieldError
from protocol.keys import RECORDER_ID
from protocol.messages import EventKind, Message, WorldEvent
from protocol.process import Parser, add_logging_args, number, on_stop_signal, setup_logging
from protocol.scenario import Scenario, load_scenario, scenario_toml
from protocol.session import SessionOptions, add_session_args, open_session, options_from_args
from quadteam.recording.recorder import LogError, Recorder, read_records
from quadteam.report.metrics import compute_metrics, write_json
from scenarios import resolve

log = logging.getLogger("record")

# after run_end, the agents publish their final counters as they close: wait for them
SETTLE_S = 1.0


@dataclass(frozen=True, slots=True)
class RecordOptions:
    """Where the recording goes and under which observer id it announces itself."""

    out_dir: Path
    observer_id: str = RECORDER_ID

    def __post_init__(self) -> None:
        if not self.observer_id or "/" in self.observer_id or "*" in self.observer_id:
            raise FieldError("--id", f"must be one key chunk without '/' or '*', got {self.observer_id!r}")
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise FieldError("--out", f"{self.out_dir} exists and is not a folder")


class RunWatch:
    """Set when the run is over: ended by the simulator, the simulator gone, or asked to stop."""

    def __init__(self) -> None:
        self.done = threading.Event()
        self.ended: str | None = None
        self.simulator_seen = False
        self.simulator_gone = False

    def on_message(self, _key: str, message: Message) -> None:
        if isinstance(message, WorldEvent) and message.kind == EventKind.RUN_END:
            self.ended = message.detail
            self.done.set()

    def on_simulator(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self.simulator_seen = True
        elif self.simulator_seen:
            self.simulator_gone = True
            self.done.set()


def record(scenario: Scenario, source: str, session_options: SessionOptions, options: RecordOptions) -> int:
    """Record until the run is over, write the report; the exit code (0, or 1 if the simulator vanished)."""
    out = options.out_dir
    out.mkdir(parents=True, exist_ok=True)
    # the scenario as recorded, with the --seed and --duration it was given: `quadteam report DIR` reads it
    (out / "scenario.toml").write_text(scenario_toml(scenario, f"# {source}, as this run used it"))
    watch = RunWatch()
    on_stop_signal(watch.done.set)
    keys = session_options.keys
    session = open_session(session_options)
    wall0 = time.monotonic()
    try:
        recorder = Recorder(session, keys, out / "run.mcap", watch.on_message, watched=("world/events",))
        simulator = session.liveliness().declare_subscriber(
            keys.simulator_alive, watch.on_simulator, history=True
        )
        token = session.liveliness().declare_token(keys.observer_alive(options.observer_id))
        log.info("recording %s/** to %s", keys.namespace, out / "run.mcap")
        while not watch.done.wait(0.5):  # a timed wait, so the main thread runs the signal handlers
            pass
        if watch.ended is not None:
            time.sleep(SETTLE_S)
        token.undeclare()
        simulator.undeclare()
        recorder.close()
    finally:
        session.close()
    try:
        metrics = compute_metrics(scenario, read_records(out / "run.mcap"), time.monotonic() - wall0)
    except LogError as exc:  # nothing of the run came: a report would be all n/a
        log.error("%s; no report written", exc)
        return 1
    write_json(out / "metrics.json", metrics.to_json())
    log.info("%d messages recorded; report: %s", recorder.count, out / "metrics.json")
    if watch.ended is not None:
        log.info("run ended: %s", watch.ended)
        return 0
    if watch.simulator_gone:
        log.error("the simulator went away without ending the run; the report covers what was recorded")
        return 1
    log.info("stopped before the run ended; the report covers what was recorded")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="quadteam record", description=__doc__)
    parser.add_argument(
        "scenario", help="the scenario the team runs (file or built-in name), for the metrics"
    )
    parser.add_argument("--out", type=Path, required=True, help="folder for run.mcap and metrics.json")
    parser.add_argument(
        "--seed", type=number(int, 0), help="the seed the simulator was given, if it overrides the file's"
    )
    parser.add_argument(
        "--duration",
        type=number(float, 0, above=True),
        help="the duration the simulator was given, if overridden",
    )
    parser.add_argument(
        "--id",
        default=RECORDER_ID,
        help=f"observer id, as in the simulator's --expect (default: {RECORDER_ID})",
    )
    add_session_args(parser)
    add_logging_args(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    setup_logging(args.log_level, "record")
    try:
        written = load_scenario(resolve(args.scenario))
        scenario = written.with_overrides(seed=args.seed, duration_s=args.duration)
        options = RecordOptions(out_dir=args.out, observer_id=args.id)
        session_options = options_from_args(args)
    except FieldError as exc:
        log.error("%s", exc)
        return 2
    return record(scenario, args.scenario, session_options, options)


if __name__ == "__main__":
    sys.exit(main())
