"""The command MAC: what it covers, what it refuses, and that the key never shows."""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import logging

import msgpack
import pytest

from protocol.codec import decode, encode
from protocol.command_mac import DOMAIN, CommandKey, signed_bytes
from protocol.errors import DecodeError, FieldError
from protocol.messages import SCHEMA_VERSION, RobotCommand

from helpers.messages_examples import EXAMPLES

KEY = CommandKey(bytes(range(32)))


def _signed() -> RobotCommand:
    return KEY.sign("r1", 12, 13, q=(0.0, 0.9), dq=(0.0, 0.1), kp=(20.0, 20.0), kd=(0.5, 0.5),
                    tau=(1.0, -1.0))  # fmt: skip


def test_the_mac_is_hmac_sha256_of_the_documented_encoding() -> None:
    command = _signed()
    body = [DOMAIN, "r1", 12, 13, [0.0, 0.9], [0.0, 0.1], [20.0, 20.0], [0.5, 0.5], [1.0, -1.0]]
    expected = hmac.new(bytes(range(32)), msgpack.packb(body, use_bin_type=True), hashlib.sha256).hexdigest()
    assert signed_bytes(command) == msgpack.packb(body, use_bin_type=True)
    assert command.mac == expected and KEY.verifies(command)


def test_a_signed_command_survives_the_wire() -> None:
    assert KEY.verifies(decode(encode(_signed()), RobotCommand))


@pytest.mark.parametrize(
    "change",
    [
        {"robot_id": "r2"},
        {"step": 11},
        {"next_step": 14},
        {"q": (0.0, 0.91)},
        {"dq": (0.0, 0.0)},
        {"kp": (20.0, 21.0)},
        {"kd": (0.0, 0.5)},
        {"tau": (40.0, -1.0)},
    ],
)
def test_changing_any_field_under_the_old_mac_fails_verification(change: dict[str, object]) -> None:
    assert not KEY.verifies(dataclasses.replace(_signed(), **change))


def test_a_mac_recomputed_under_another_key_fails_verification() -> None:
    command = _signed()
    c = command
    forged = CommandKey.generate().sign("r1", 12, 13, c.q, c.dq, c.kp, c.kd, c.tau)
    assert not KEY.verifies(forged)


def test_the_key_never_appears_in_its_repr_or_a_log_line(caplog: pytest.LogCaptureFixture) -> None:
    key = CommandKey.generate()
    with caplog.at_level(logging.INFO):
        logging.getLogger("t").info("key %s %r %s", key, key, [key])
    for text in (repr(key), str(key), caplog.text):
        assert key.hex() not in text and "<secret>" in text


@pytest.mark.parametrize(
    ("text", "problem"),
    [("zz" * 32, "must be hex digits"), ("ab" * 16, "must be 64 hex digits, got 32")],
)
def test_a_malformed_key_in_a_spawn_reply_is_refused_naming_it(text: str, problem: str) -> None:
    with pytest.raises(FieldError, match=f"spawn_reply.command_key: {problem}"):
        CommandKey.from_hex(text)


@pytest.mark.parametrize("mac", ["", "ab" * 16, "AB" * 32, "g" * 64])
def test_a_command_whose_mac_is_not_64_hex_digits_is_refused_on_decoding(mac: str) -> None:
    body = EXAMPLES["robot_command"].to_wire() | {"mac": mac}
    payload = msgpack.packb({"kind": "robot_command", "v": SCHEMA_VERSION, "body": body}, use_bin_type=True)
    with pytest.raises(DecodeError, match=r"robot_command\.mac: must match"):
        decode(payload, RobotCommand)


def test_a_signed_command_is_the_command_built_with_its_mac() -> None:
    command = _signed()
    assert command == dataclasses.replace(command, mac=command.mac)  # replace checks every field again
    assert command == decode(encode(command), RobotCommand)


def test_a_copy_with_a_change_checks_the_changed_fields_and_the_cross_field_rules() -> None:
    command = _signed()
    with pytest.raises(FieldError, match=r"robot_command\.mac: must match"):
        command.evolve(mac="zz")
    with pytest.raises(FieldError, match=r"robot_command\.colour: unknown field"):
        command.evolve(colour="red")
    with pytest.raises(FieldError, match=r"robot_command\.kd: expected 2 numbers like q, got 3"):
        command.evolve(kd=(0.5, 0.5, 0.5))
    assert command.evolve(step=11).step == 11 and command.step == 12
    with pytest.raises(FieldError, match=r"robot_command\.next_step: must be after step 13, got 13"):
        command.evolve(step=13)
