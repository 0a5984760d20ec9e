"""Authenticated robot commands: a MAC over each command, keyed by a secret only the spawner holds.

The simulator hands the session that spawned a robot a fresh 32-byte key in the spawn reply (a query reply,
which goes to the requester alone: subscribers, and so the recorder, never see it). From then on the key never
crosses the wire: every ``RobotCommand`` carries

    mac = HMAC-SHA256(key, signed_bytes(command))

as 64 lower-case hex digits, where ``signed_bytes`` is the command's canonical encoding without its MAC:

    msgpack([DOMAIN, robot_id, step, q, dq, kp, kd, tau])

with ``use_bin_type=True``, every vector a list of float64 (msgpack packs Python floats as float64, and the
message's construction has already made every element a Python float). The robot id and the step are inside
it, so a MAC is valid for one robot's command of one step only; ``DOMAIN`` ties it to this message kind and
schema version. The simulator checks it with ``hmac.compare_digest`` and refuses a command whose step is at or
before the last one it accepted for that robot (a replay). Anyone who sees every command (an observer, the
recorder, a log) can therefore neither forge one nor replay one.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass

import msgpack

from protocol.errors import FieldError
from protocol.messages import SCHEMA_VERSION, RobotCommand

DOMAIN = f"quadteam/robot_command/v{SCHEMA_VERSION}"
KEY_BYTES = 32


@dataclass(frozen=True, slots=True)
class CommandKey:
    """The secret that authenticates one robot's commands; its ``repr`` never shows it, so no log does."""

    secret: bytes

    def __post_init__(self) -> None:
        if not isinstance(self.secret, bytes) or len(self.secret) != KEY_BYTES:
            raise FieldError("command_key", f"must be {KEY_BYTES} bytes")

    def __repr__(self) -> str:
        return "CommandKey(<secret>)"

    __str__ = __repr__

    @classmethod
    def generate(cls) -> CommandKey:
        return cls(secrets.token_bytes(KEY_BYTES))

    @classmethod
    def from_hex(cls, text: str) -> CommandKey:
        """The key of a spawn reply's ``command_key`` (64 hex digits)."""
        try:
            secret = bytes.fromhex(text)
        except ValueError:
            raise FieldError("spawn_reply.command_key", "must be hex digits") from None
        if len(secret) != KEY_BYTES:
            raise FieldError(
                "spawn_reply.command_key", f"must be {2 * KEY_BYTES} hex digits, got {len(text)}"
            )
        return cls(secret)

    def hex(self) -> str:
        """For the spawn reply only."""
        return self.secret.hex()

    def mac(self, command: RobotCommand) -> str:
        """HMAC-SHA256 of ``command``'s signed bytes, 64 hex digits (its own ``mac`` field is ignored)."""
        return hmac.new(self.secret, signed_bytes(command), hashlib.sha256).hexdigest()

    def sign(
        self,
        robot_id: str,
        step: int,
        next_step: int,
        q: tuple[float, ...],
        dq: tuple[float, ...],
        kp: tuple[float, ...],
        kd: tuple[float, ...],
        tau: tuple[float, ...],
    ) -> RobotCommand:
        """A command carrying its MAC under this key (validated like any message)."""
        unsigned = RobotCommand(robot_id=robot_id, step=step, next_step=next_step, mac=UNSIGNED, q=q, dq=dq,
                                kp=kp, kd=kd, tau=tau)  # fmt: skip
        return unsigned.evolve(mac=self.mac(unsigned))  # the vectors are checked once

    def verifies(self, command: RobotCommand) -> bool:
        """Whether ``command``'s MAC is this key's, compared in constant time."""
        return hmac.compare_digest(command.mac, self.mac(command))


UNSIGNED = "0" * 64
"""the placeholder MAC of a command being signed; ``signed_bytes`` leaves the field out anyway"""


def signed_bytes(command: RobotCommand) -> bytes:
    """The canonical encoding the MAC covers: every field of the command but ``mac``, in a fixed order."""
    return msgpack.packb(
        [DOMAIN, command.robot_id, command.step, command.next_step, list(command.q), list(command.dq),
         list(command.kp), list(command.kd), list(command.tau)],
        use_bin_type=True,
    )  # fmt: skip
