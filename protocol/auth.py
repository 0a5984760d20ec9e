"""Who may join a deployment's Zenoh network, and what they may do there.

Authentication is Zenoh's user/password (``transport/auth/usrpwd``): the router holds a dictionary file of
``user:password`` lines, and refuses at connection time a client without credentials or with wrong ones.
Access control is Zenoh's ACL on the router, denying by default:
- members (the team's processes) may do everything under the team's namespace, and nothing else;
- an agent user is bound to one robot: it may listen to the whole namespace and ask the simulator (spawn,
  world info), but publish only that robot's command, status and stats and hold only its liveliness token,
  so an agent taken over cannot command another robot or pose as the coordinator (commands are also signed,
  ``protocol/command_mac.py``: this keeps a stolen agent account from even putting them on the wire);
- any other user of the dictionary is an observer: it may subscribe and query the namespace, never publish,
  answer queries or declare liveliness tokens.

A process finds its credentials in the environment: ``QUADTEAM_ZENOH_USER`` names the user and
``QUADTEAM_ZENOH_PASSWORD_FILE`` a file holding the password (a secret belongs in a file, not in an
environment that ``ps`` or ``docker inspect`` show).
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import zenoh

from protocol.errors import FieldError
from protocol.keys import Keys
from protocol.schema import ROBOT_ID_PATTERN

USER_ENV = "QUADTEAM_ZENOH_USER"
PASSWORD_FILE_ENV = "QUADTEAM_ZENOH_PASSWORD_FILE"
_USER = re.compile(r"[A-Za-z0-9_\-.]{1,64}")
MAX_DICTIONARY_BYTES = 1_000_000

# every message kind Zenoh's ACL knows; members may send and receive them all in their namespace
ALL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query")  # fmt: skip
OBSERVER_ASKS = ("declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query")
OBSERVER_RECEIVES = ("put", "delete", "reply", "liveliness_token")
_ROBOT_ID = re.compile(ROBOT_ID_PATTERN)


@dataclass(frozen=True, slots=True)
class Credentials:
    """A client's user and password for the router's ``usrpwd`` authentication."""

    user: str
    password: str

    def __post_init__(self) -> None:
        if not _USER.fullmatch(self.user):
            raise FieldError(USER_ENV, f"must be 1-64 of [A-Za-z0-9_-.], got {self.user!r}")
        if not self.password or "\n" in self.password:
            raise FieldError(PASSWORD_FILE_ENV, "the password must be one non-empty line")

    @classmethod
    def from_env(cls) -> Credentials | None:
        """The credentials the environment names, or None when it names none."""
        user, password_file = os.environ.get(USER_ENV), os.environ.get(PASSWORD_FILE_ENV)
        if not user and not password_file:
            return None
        if not user or not password_file:
            raise FieldError(USER_ENV, f"{USER_ENV} and {PASSWORD_FILE_ENV} go together: set both or neither")
        try:
            password = Path(password_file).read_text().strip()
        except OSError as exc:
            raise FieldError(PASSWORD_FILE_ENV, f"cannot read {password_file}: {exc.strerror}") from None
        return cls(user, password)

    def apply(self, config: zenoh.Config) -> None:
        config.insert_json5(
            "transport/auth/usrpwd", json.dumps({"user": self.user, "password": self.password})
        )


def read_dictionary(path: Path) -> tuple[str, ...]:
    """The users of a Zenoh ``usrpwd`` dictionary file (``user:password`` lines), checked."""
    try:
        if path.stat().st_size > MAX_DICTIONARY_BYTES:
            raise FieldError("credentials", f"{path} is larger than {MAX_DICTIONARY_BYTES} bytes")
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise FieldError("credentials", f"cannot read {path}: {exc.strerror}") from None
    users = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        user, sep, password = line.partition(":")
        if not sep or not password or not _USER.fullmatch(user):
            raise FieldError(f"credentials:{number}", "expected user:password with a user of [A-Za-z0-9_-.]")
        if user in users:
            raise FieldError(f"credentials:{number}", f"user {user!r} appears twice")
        users.append(user)
    if not users:
        raise FieldError("credentials", f"{path} holds no user")
    return tuple(users)


def _rule(
    rule_id: str, flows: list[str], messages: tuple[str, ...], key_exprs: list[str]
) -> dict[str, object]:
    return {
        "id": rule_id,
        "permission": "allow",
        "flows": flows,
        "messages": list(messages),
        "key_exprs": key_exprs,
    }


@dataclass(frozen=True, slots=True)
class RouterSecurity:
    """The router's side: its dictionary file, which of its users are team members, and the namespace."""

    dictionary_file: Path
    members: tuple[str, ...]
    namespace: str
    agents: tuple[tuple[str, str], ...] = ()
    """(user, robot id): users who may act only as that robot's agent"""

    def __post_init__(self) -> None:
        users = read_dictionary(self.dictionary_file)
        if not self.members:
            raise FieldError("members", "name at least one user who may publish")
        if missing := [m for m in self.members if m not in users]:
            raise FieldError("members", f"{missing} not in {self.dictionary_file} (users: {list(users)})")
        agent_users = [user for user, _ in self.agents]
        if missing := [u for u in agent_users if u not in users]:
            raise FieldError("agents", f"{missing} not in {self.dictionary_file} (users: {list(users)})")
        if both := [u for u in agent_users if u in self.members]:
            raise FieldError("agents", f"{both} are members already: a member may publish anything")
        if len(set(agent_users)) != len(agent_users):
            raise FieldError("agents", f"a user is bound to two robots in {list(self.agents)}")
        if bad := [r for _, r in self.agents if not _ROBOT_ID.fullmatch(r)]:
            raise FieldError("agents", f"robot ids must match [a-z][a-z0-9_]{{0,31}}, got {bad}")
        Keys(self.namespace)

    def access_control(self) -> dict[str, object]:
        """Zenoh's ``access_control`` section: members do anything in the namespace, agents publish only as
        their robot, observers only look. Every rule allows; what no rule allows is denied."""
        keys = Keys(self.namespace)
        scope = [keys.everything]
        bound = {user for user, _ in self.agents}
        observers = [
            u for u in read_dictionary(self.dictionary_file) if u not in self.members and u not in bound
        ]
        rules: list[dict[str, object]] = [_rule("team", ["ingress", "egress"], ALL_MESSAGES, scope)]
        subjects: list[dict[str, object]] = [{"id": "members", "usernames": list(self.members)}]
        policies: list[dict[str, object]] = [{"rules": ["team"], "subjects": ["members"]}]
        if observers or self.agents:  # both listen and ask without publishing
            rules += [_rule("ask", ["ingress"], OBSERVER_ASKS, scope),
                      _rule("receive", ["egress"], OBSERVER_RECEIVES, scope)]  # fmt: skip
        if observers:
            subjects.append({"id": "observers", "usernames": observers})
            policies.append({"rules": ["ask", "receive"], "subjects": ["observers"]})
        for robot_id in sorted({r for _, r in self.agents}):
            own = [keys.robot_command(robot_id), keys.agent_status(robot_id), keys.stats(robot_id)]
            token = [keys.robot_alive(robot_id)]
            rules += [_rule(f"publish_{robot_id}", ["ingress"], ("put",), own),
                      _rule(f"alive_{robot_id}", ["ingress"], ("liveliness_token",), token)]  # fmt: skip
        for user, robot_id in self.agents:
            subjects.append({"id": f"agent_{user}", "usernames": [user]})
            policies.append({"rules": ["ask", "receive", f"publish_{robot_id}", f"alive_{robot_id}"],
                             "subjects": [f"agent_{user}"]})  # fmt: skip
        return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
                "policies": policies}  # fmt: skip

    def apply(self, config: zenoh.Config) -> None:
        config.insert_json5(
            "transport/auth/usrpwd", json.dumps({"dictionary_file": str(self.dictionary_file.resolve())})
        )
        config.insert_json5("access_control", json.dumps(self.access_control()))
