"""Several hosts: the router, the simulator and an agent each in a network namespace of its own.

The test makes three namespaces and two veth links, router-simulator and router-agent, on subnets it assigns.
Nothing routes between the two links, so the simulator and the agent can only talk through the router, as on
three machines. The recorder runs beside the router. Everything is removed at the end, even on failure.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import pytest

from helpers.detection import record_detection
from helpers.worlds import write_scenario

pytestmark = pytest.mark.system

# subnets inside the test's own namespaces only; nothing outside them is reachable from there
SIM_LINK = ("10.231.1.1", "10.231.1.2")  # router side, simulator side
AGENT_LINK = ("10.231.2.1", "10.231.2.2")  # router side, agent side


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)


@dataclass
class Hosts:
    """The test's namespaces and the processes started in them; ``close`` removes them all."""

    tag: str
    log_dir: Path
    namespaces: list[str] = field(default_factory=list)
    processes: list[tuple[str, subprocess.Popen[bytes]]] = field(default_factory=list)
    links: int = 0

    def add(self, name: str) -> str:
        ns = f"{self.tag}{name}"
        result = _ip("netns", "add", ns)
        if result.returncode != 0:
            raise OSError(f"ip netns add {ns}: {result.stderr.strip()}")
        self.namespaces.append(ns)
        _check(_ip("-n", ns, "link", "set", "lo", "up"))
        return ns

    def link(self, a: str, a_addr: str, b: str, b_addr: str) -> None:
        """A veth pair from namespace ``a`` to ``b`` on a /24."""
        self.links += 1
        va, vb = f"{a}v{self.links}", f"{b}v{self.links}"
        _check(_ip("link", "add", va, "netns", a, "type", "veth", "peer", "name", vb, "netns", b))
        for ns, dev, addr in ((a, va, a_addr), (b, vb, b_addr)):
            _check(_ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev))
            _check(_ip("-n", ns, "link", "set", dev, "up"))

    def start(self, ns: str, name: str, module: str, *args: str) -> subprocess.Popen[bytes]:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        with (self.log_dir / f"{name}.log").open("wb") as out:
            # `ip netns exec` execs the command: the pid is Python's, signals reach it
            popen = subprocess.Popen(
                ["ip", "netns", "exec", ns, sys.executable, "-m", module, *args],
                stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=os.getcwd(),
            )  # fmt: skip
        self.processes.append((name, popen))
        return popen

    def logs(self) -> str:
        return "\n".join(
            f"--- {name}\n{(self.log_dir / f'{name}.log').read_text(errors='replace')[-1500:]}"
            for name, _ in self.processes
        )

    def close(self) -> None:
        for _, popen in self.processes:
            if popen.poll() is None:
                popen.send_signal(signal.SIGTERM)
        for _, popen in self.processes:
            try:
                popen.wait(timeout=5)
            except subprocess.TimeoutExpired:
                popen.kill()
                popen.wait()
        for ns in self.namespaces:
            pids = _ip("netns", "pids", ns).stdout.split()
            for pid in pids:  # anything a process left behind in the namespace
                os.kill(int(pid), signal.SIGKILL)
            _ip("netns", "del", ns)  # takes its veth ends with it


def _check(result: subprocess.CompletedProcess[str]) -> None:
    if result.returncode != 0:
        raise OSError(f"{' '.join(result.args)}: {result.stderr.strip()}")


@pytest.fixture
def hosts(tmp_path: Path) -> Iterator[Hosts]:
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    if shutil.which("ip") is None:
        pytest.skip("no `ip` command (Debian: apt-get install iproute2)")
    hosts = Hosts(tag=f"qt{os.getpid() % 100000}", log_dir=tmp_path / "logs")
    try:
        try:
            hosts.add("r")
        except OSError as exc:
            pytest.skip(f"cannot make a network namespace here: {exc}")
        yield hosts
    finally:
        hosts.close()
        left = [ns for ns in hosts.namespaces if ns in _ip("netns", "list").stdout]
        assert not left, f"namespaces left behind: {left}"
        assert all(p.poll() is not None for _, p in hosts.processes)


def _wait_for_log(path: Path, text: str, popen: subprocess.Popen[bytes], timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in path.read_text(errors="replace"):
        assert popen.poll() is None and time.monotonic() < deadline, path.read_text(errors="replace")
        time.sleep(0.05)


def _when_logged(path: Path, text: str, until: float) -> float | None:
    """The monotonic time at which ``text`` is first seen in ``path`` (polled), or None by ``until``."""
    while time.monotonic() < until:
        if text in path.read_text(errors="replace"):
            return time.monotonic()
        time.sleep(0.02)
    return None


def _wait(popen: subprocess.Popen[bytes], timeout_s: float) -> int | None:
    try:
        return popen.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return None


class RoutedTeam(NamedTuple):
    router: subprocess.Popen[bytes]
    recorder: subprocess.Popen[bytes]
    simulator: subprocess.Popen[bytes]
    agent: subprocess.Popen[bytes]


def _start_routed_team(
    hosts: Hosts, hosts_ns: tuple[str, str, str], scenario: Path, out: Path, team_ns: str, *sim_extra: str
) -> RoutedTeam:
    """The router and the recorder on the router's host, the simulator and one agent on theirs (``hosts_ns``:
    the three, linked by the caller), each connecting to the router over its own link."""
    router_ns, sim_ns, agent_ns = hosts_ns
    namespace = ("--namespace", team_ns)
    router = hosts.start(router_ns, "router", "quadteam.router", "--listen", "tcp/0.0.0.0:7447")
    _wait_for_log(hosts.log_dir / "router.log", "listening on", router)  # a client gives up on no router
    local = ("--mode", "client", "--connect", "tcp/127.0.0.1:7447", *namespace)
    recorder = hosts.start(
        router_ns, "record", "quadteam.recording.record", str(scenario), "--out", str(out), *local
    )
    sim_flags = ("--mode", "client", "--connect", f"tcp/{SIM_LINK[0]}:7447", *namespace)
    simulator = hosts.start(
        sim_ns, "simulator", "simulator", str(scenario), "--expect", "recorder", *sim_extra, *sim_flags
    )
    agent_flags = ("--mode", "client", "--connect", f"tcp/{AGENT_LINK[0]}:7447", *namespace)
    agent = hosts.start(agent_ns, "agent", "robot_agent", "--id", "r1", "--robot", "pusher",
                        "--scenario", str(scenario), *agent_flags)  # fmt: skip
    return RoutedTeam(router, recorder, simulator, agent)


def test_team_in_three_namespaces_runs_through_the_router(hosts: Hosts, tmp_path: Path) -> None:
    router_ns = hosts.namespaces[0]
    sim_ns, agent_ns = hosts.add("s"), hosts.add("a")
    hosts.link(router_ns, SIM_LINK[0], sim_ns, SIM_LINK[1])
    hosts.link(router_ns, AGENT_LINK[0], agent_ns, AGENT_LINK[1])
    # the simulator's host cannot reach the agent's: only the router joins them
    unreachable = subprocess.run(
        ["ip", "netns", "exec", sim_ns, sys.executable, "-c",
         f"import socket; socket.create_connection(('{AGENT_LINK[1]}', 7447), 1)"],
        capture_output=True, text=True, timeout=20,
    )  # fmt: skip
    assert unreachable.returncode != 0 and "unreachable" in unreachable.stderr.lower()

    scenario = write_scenario(tmp_path / "wire.toml", duration=1.0)
    out = tmp_path / "results"
    router, recorder, simulator, agent = _start_routed_team(
        hosts, (router_ns, sim_ns, agent_ns), scenario, out, "qt_netns"
    )
    assert _wait(simulator, 120.0) == 0, hosts.logs()
    assert _wait(agent, 15.0) == 0, hosts.logs()
    assert _wait(recorder, 15.0) == 0, hosts.logs()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["robots"] == [{"id": "r1", "kind": "pusher", "joined_at": 0.0, "left_at": None}]
    assert metrics["sim_time_s"] == pytest.approx(1.0, abs=0.003)
    assert metrics["missed_deadlines"] == 0
    router.send_signal(signal.SIGTERM)
    assert _wait(router, 5.0) == 0, hosts.logs()


def test_a_partition_between_hosts_drops_the_agent_and_it_comes_back_when_the_link_does(
    hosts: Hosts, tmp_path: Path
) -> None:
    router_ns = hosts.namespaces[0]
    sim_ns, agent_ns = hosts.add("s"), hosts.add("a")
    hosts.link(router_ns, SIM_LINK[0], sim_ns, SIM_LINK[1])
    hosts.link(router_ns, AGENT_LINK[0], agent_ns, AGENT_LINK[1])
    # long enough (about 8 s of wall time here) that the run does not end while the link is down
    scenario = write_scenario(tmp_path / "wire.toml", duration=20.0)
    out = tmp_path / "results"
    router, recorder, simulator, agent = _start_routed_team(
        hosts, (router_ns, sim_ns, agent_ns), scenario, out, "qt_partition", "--deadline", "0.25",
        "--max-misses", "2",
    )  # fmt: skip
    _wait_for_log(hosts.log_dir / "simulator.log", " started ", simulator, timeout_s=60.0)
    time.sleep(1.0)
    # the agent's host loses its only link for 2 s: less than Zenoh's 10 s lease, so its session survives
    veth = f"{agent_ns}v2"
    sim_log = hosts.log_dir / "simulator.log"
    _check(_ip("-n", agent_ns, "link", "set", veth, "down"))
    down_at = time.monotonic()
    dropped = _when_logged(sim_log, "robot_dropped r1", until=down_at + 2.0)
    time.sleep(max(0.0, down_at + 2.0 - time.monotonic()))
    _check(_ip("-n", agent_ns, "link", "set", veth, "up"))
    up_at = time.monotonic()
    back = _when_logged(sim_log, "robot_joined r1 re-admitted", until=up_at + 30.0)
    if dropped is not None:
        record_detection("agent dropped after its link went down", dropped - down_at, "s wall")
    if back is not None:
        record_detection("agent re-admitted after its link came back", back - up_at, "s wall")
    assert _wait(simulator, 120.0) == 0, hosts.logs()
    assert _wait(agent, 15.0) == 0, hosts.logs()
    assert _wait(recorder, 15.0) == 0, hosts.logs()
    log = (hosts.log_dir / "simulator.log").read_text()
    assert "robot_dropped r1 missed 2 deadlines in a row" in log, log[-2000:]
    assert "robot_joined r1 re-admitted to the barrier" in log, log[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["robots"] == [{"id": "r1", "kind": "pusher", "joined_at": 0.0, "left_at": None}]
    assert metrics["sim_time_s"] == pytest.approx(20.0, abs=0.003)
    router.send_signal(signal.SIGTERM)
    assert _wait(router, 5.0) == 0, hosts.logs()
