"""Who may join a deployment's Zenoh network, and what they may do there.

Authentication is Zenoh's user/password (``transport/auth/usrpwd``): the router holds a dictionary file of
``user:password`` lines, and refuses at connection time a client without credentials or with wrong ones.
Access control is Zenoh's ACL on the router, denying by default:
- members (the team's processes) may do everything under the team's namespace, and nothing else;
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

USER_ENV = "QUADTEAM_ZENOH_USER"
PASSWORD_FILE_ENV = "QUADTEAM_ZENOH_PASSWORD_FILE"
_USER = re.compile(r"[A-Za-z0-9_\-.]{1,64}")
MAX_DICTIONARY_BYTES = 1_000_000

# every message kind Zenoh's ACL knows; members may send and receive them all in their namespace
ALL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query")  # fmt: skip
OBSERVER_ASKS = ("declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query")
OBSERVER_RECEIVES = ("put", "delete", "reply", "liveliness_token")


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


@dataclass(frozen=True, slots=True)
class RouterSecurity:
    """The router's side: its dictionary file, which of its users are team members, and the namespace."""

    dictionary_file: Path
    members: tuple[str, ...]
    namespace: str

    def __post_init__(self) -> None:
        users = read_dictionary(self.dictionary_file)
        if not self.members:
            raise FieldError("members", "name at least one user who may publish")
        if missing := [m for m in self.members if m not in users]:
            raise FieldError("members", f"{missing} not in {self.dictionary_file} (users: {list(users)})")
        Keys(self.namespace)

    def access_control(self) -> dict[str, object]:
        """Zenoh's ``access_control`` section: members do anything in the namespace, observers only look."""
        scope = [Keys(self.namespace).everything]
        observers = [u for u in read_dictionary(self.dictionary_file) if u not in self.members]
        rules: list[dict[str, object]] = [
            {"id": "team", "permission": "allow", "flows": ["ingress", "egress"],
             "messages": list(ALL_MESSAGES), "key_exprs": scope},
            {"id": "observe_ask", "permission": "allow", "flows": ["ingress"],
             "messages": list(OBSERVER_ASKS), "key_exprs": scope},
            {"id": "observe_receive", "permission": "allow", "flows": ["egress"],
             "messages": list(OBSERVER_RECEIVES), "key_exprs": scope},
        ]  # fmt: skip
        subjects: list[dict[str, object]] = [{"id": "members", "usernames": list(self.members)}]
        policies: list[dict[str, object]] = [{"rules": ["team"], "subjects": ["members"]}]
        if observers:
            subjects.append({"id": "observers", "usernames": observers})
            policies.append({"rules": ["observe_ask", "observe_receive"], "subjects": ["observers"]})
        else:
            rules = rules[:1]
        return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
                "policies": policies}  # fmt: skip

    def apply(self, config: zenoh.Config) -> None:
        config.insert_json5(
            "transport/auth/usrpwd", json.dumps({"dictionary_file": str(self.dictionary_file.resolve())})
        )
        config.insert_json5("access_control", json.dumps(self.access_control()))
