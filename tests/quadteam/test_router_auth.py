"""The router with authentication and access control: outsiders are refused, observers only look, members
publish only in their namespace, and a whole team runs through it."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from protocol.auth import PASSWORD_FILE_ENV, USER_ENV, Credentials, RouterSecurity
from protocol.errors import FieldError
from protocol.messages import WorldEvent
from protocol.session import SessionOptions, open_session
from quadteam.team.launcher import ProcessSpec, Team, free_tcp_port

from helpers.routed import run_pusher_through, team_logs, wait_for_log

NAMESPACE = "qt_auth"
PASSWORDS = {"team": "correct-horse", "viewer": "battery-staple", "agent_r1": "staple-horse"}


@pytest.fixture
def secured(tmp_path: Path) -> Iterator[tuple[Team, str]]:
    """A router that authenticates against a dictionary of ``team`` (a member), ``viewer`` (an observer) and
    ``agent_r1`` (r1's agent)."""
    dictionary = tmp_path / "credentials.txt"
    dictionary.write_text("".join(f"{u}:{p}\n" for u, p in PASSWORDS.items()))
    for user, password in PASSWORDS.items():
        (tmp_path / f"{user}.password").write_text(password + "\n")
    team = Team(tmp_path / "logs")
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    args = (
        "--listen",
        endpoint,
        "--credentials",
        str(dictionary),
        "--member",
        "team",
        "--agent",
        "agent_r1=r1",
        "--namespace",
        NAMESPACE,
    )
    router = team.start(ProcessSpec("router", "quadteam.router", args))
    wait_for_log(router, "authentication on")
    yield team, endpoint
    team.stop(grace_s=3.0)
    assert all(p.popen.poll() is not None for p in team.processes)


def _session(endpoint: str, user: str | None, password: str | None = None) -> zenoh.Session:
    credentials = Credentials(user, password or PASSWORDS[user]) if user else None
    options = SessionOptions(mode="client", connect=(endpoint,), namespace=NAMESPACE, credentials=credentials)
    return open_session(options)


class Inbox:
    """What one session's subscriber on a key expression received."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.payloads: list[bytes] = []
        self._lock = threading.Lock()
        self.sub = session.declare_subscriber(key, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.payloads.append(sample.payload.to_bytes())


@pytest.mark.system
def test_outsiders_are_refused_observers_cannot_publish_members_only_in_their_namespace(
    secured: tuple[Team, str],
) -> None:
    _, endpoint = secured
    for user, password in ((None, None), ("team", "wrong"), ("mallory", "x")):
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            _session(endpoint, user, password).close()
    # each message is published by a session other than the receivers': a session delivers its own locally
    member, other, viewer, intruder = (_session(endpoint, u) for u in ("team", "team", "viewer", "viewer"))
    try:
        seen_by_member = Inbox(member, f"{NAMESPACE}/**")
        seen_by_viewer = Inbox(viewer, f"{NAMESPACE}/**")
        outside = Inbox(other, "other/**")
        time.sleep(0.5)  # the declarations reach the router
        member.put(f"{NAMESPACE}/robot/r1/cmd", b"from the team")
        intruder.put(f"{NAMESPACE}/robot/r1/cmd", b"from a viewer")
        member.put("other/x", b"outside the namespace")
        time.sleep(0.5)
        assert seen_by_member.payloads == [b"from the team"]
        assert seen_by_viewer.payloads == [b"from the team"]  # observers see the team's traffic
        assert outside.payloads == []
    finally:
        for session in (member, other, viewer, intruder):
            session.close()


@pytest.mark.system
def test_an_agent_user_publishes_only_as_its_own_robot(secured: tuple[Team, str]) -> None:
    _, endpoint = secured
    # each message is published by a session other than the receivers': a session delivers its own locally
    member, other_member, agent = (_session(endpoint, u) for u in ("team", "team", "agent_r1"))
    tokens: list[str] = []
    try:
        seen = Inbox(member, f"{NAMESPACE}/**")
        heard = Inbox(agent, f"{NAMESPACE}/**")
        watcher = member.liveliness().declare_subscriber(
            f"{NAMESPACE}/alive/**", lambda sample: tokens.append(str(sample.key_expr))
        )
        time.sleep(0.5)
        for key in ("robot/r1/cmd", "robot/r1/status", "stats/r1", "robot/r2/cmd", "team/allocation",
                    "world/tick", "robot/r1/state"):  # fmt: skip
            agent.put(f"{NAMESPACE}/{key}", key.encode())
        own = agent.liveliness().declare_token(f"{NAMESPACE}/alive/robot/r1")
        other = agent.liveliness().declare_token(f"{NAMESPACE}/alive/robot/r2")
        other_member.put(f"{NAMESPACE}/world/tick", b"from the team")
        time.sleep(0.5)
        # what crosses the router from two sessions has no order between them
        assert sorted(seen.payloads) == [b"from the team", b"robot/r1/cmd", b"robot/r1/status", b"stats/r1"]
        assert b"from the team" in heard.payloads  # it hears the team (and itself, locally)
        assert tokens == [f"{NAMESPACE}/alive/robot/r1"]
        own.undeclare()
        other.undeclare()
        watcher.undeclare()
    finally:
        for session in (member, other_member, agent):
            session.close()


@pytest.mark.system
def test_a_team_with_credentials_runs_through_the_secured_router(
    secured: tuple[Team, str], tmp_path: Path
) -> None:
    team, endpoint = secured
    env = {USER_ENV: "team", PASSWORD_FILE_ENV: str(tmp_path / "team.password")}
    credentials = Credentials("team", PASSWORDS["team"])
    options = SessionOptions(mode="client", connect=(endpoint,), namespace=NAMESPACE, credentials=credentials)
    agent_env = {USER_ENV: "agent_r1", PASSWORD_FILE_ENV: str(tmp_path / "agent_r1.password")}
    driver = run_pusher_through(team, tmp_path, options, duration_s=1.0, env=env, agent_env=agent_env)
    assert len(driver.object_poses()) == 500
    assert [e.subject for e in driver.of_type(WorldEvent) if e.kind == "robot_joined"] == ["r1"]


@pytest.mark.system
def test_an_agent_without_credentials_exits_saying_it_cannot_connect(
    secured: tuple[Team, str], tmp_path: Path
) -> None:
    team, endpoint = secured
    flags = ("--mode", "client", "--connect", endpoint, "--namespace", NAMESPACE)
    agent = team.start(
        ProcessSpec(
            "agent-r1", "robot_agent", ("--id", "r1", "--robot", "pusher", *flags, "--wait-timeout", "5")
        )
    )
    assert team.wait(agent, 30.0) not in (None, 0), team_logs(team)


def test_security_settings_are_checked(tmp_path: Path) -> None:
    dictionary = tmp_path / "credentials.txt"
    dictionary.write_text("team:pw\n")
    with pytest.raises(FieldError, match=r"\['admin'\] not in"):
        RouterSecurity(dictionary, ("admin",), NAMESPACE)
    with pytest.raises(FieldError, match=r"agents: \['team'\] are members already"):
        RouterSecurity(dictionary, ("team",), NAMESPACE, (("team", "r1"),))
    dictionary.write_text("team:pw\nbot:pw\n")
    with pytest.raises(FieldError, match="a user is bound to two robots"):
        RouterSecurity(dictionary, ("team",), NAMESPACE, (("bot", "r1"), ("bot", "r2")))
    with pytest.raises(FieldError, match="robot ids must match"):
        RouterSecurity(dictionary, ("team",), NAMESPACE, (("bot", "R1"),))
    dictionary.write_text("team\n")
    with pytest.raises(FieldError, match="credentials:1: expected user:password"):
        RouterSecurity(dictionary, ("team",), NAMESPACE)
