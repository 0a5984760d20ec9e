"""msgpack encoding of messages, and decoding that validates everything before a process acts on it.

Wire form: a msgpack map ``{"kind": str, "v": SCHEMA_VERSION, "body": {field: value}}``.
"""

from __future__ import annotations

from typing import Any, TypeVar

import msgpack

from protocol.errors import DecodeError, FieldError
from protocol.messages import MESSAGE_TYPES, SCHEMA_VERSION, Message

M = TypeVar("M", bound=Message)

_BY_KIND: dict[str, type[Message]] = {t.KIND: t for t in MESSAGE_TYPES}
_MAX_ANY_BYTES = max(t.MAX_BYTES for t in MESSAGE_TYPES)
_ENVELOPE = frozenset(("kind", "v", "body"))


def encode(message: Message) -> bytes:
    """Serialise a (valid by construction) message to msgpack bytes."""
    return msgpack.packb(
        {"kind": message.KIND, "v": SCHEMA_VERSION, "body": message.to_wire()}, use_bin_type=True
    )


def decode(payload: bytes | bytearray | memoryview, expected: type[M] | None = None) -> M:
    """Parse and validate ``payload``; raise DecodeError naming the offending field.

    ``expected`` restricts the accepted kind (a subscriber on a key knows what should arrive there).
    """
    size = len(payload)
    limit = expected.MAX_BYTES if expected is not None else _MAX_ANY_BYTES
    if size > limit:
        raise DecodeError("payload", f"{size} bytes exceeds the limit of {limit} bytes")
    try:
        raw: Any = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types for malformed input
        raise DecodeError("payload", f"not valid msgpack ({type(exc).__name__}: {exc})") from None
    if not isinstance(raw, dict):
        raise DecodeError("payload", f"expected a map, got {type(raw).__name__}")
    if raw.keys() != _ENVELOPE:  # one comparison in the common case; the loops name what is wrong
        for key in ("kind", "v", "body"):
            if key not in raw:
                raise DecodeError(key, "missing field")
        extra = [k for k in raw if k not in _ENVELOPE]
        raise DecodeError("payload", f"unknown field {extra[0]!r} (a message holds kind, v and body)")
    kind = raw["kind"]
    cls = _BY_KIND.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise DecodeError("kind", f"unknown message kind {kind!r}")
    if expected is not None and cls is not expected:
        raise DecodeError("kind", f"expected {expected.KIND!r}, got {kind!r}")
    if size > cls.MAX_BYTES:
        raise DecodeError("payload", f"{size} bytes exceeds the {cls.KIND} limit of {cls.MAX_BYTES} bytes")
    if raw["v"] != SCHEMA_VERSION or isinstance(raw["v"], bool):
        raise DecodeError("v", f"schema version {raw['v']!r} is not supported (expected {SCHEMA_VERSION})")
    body = raw["body"]
    if not isinstance(body, dict):
        raise DecodeError(cls.KIND, f"expected a map of fields, got {type(body).__name__}")
    try:
        return cls.from_wire(body)
    except DecodeError:
        raise
    except FieldError as exc:
        raise DecodeError(exc.field, exc.problem) from None
