"""A JSON Schema for every message type, derived from the field specifications that also validate it.

Tools that read JSON (Foxglove's ``jsonschema`` message encoding) learn each field's type, range, length and
allowed values from it; ``quadteam export`` writes it beside every channel.
"""

from __future__ import annotations

import math
from typing import Any

from protocol.schema import Bool, Choice, Float, Floats, Int, Ints, Items, Record, Spec, Str, Strs

DIALECT = "https://json-schema.org/draft/2020-12/schema"


def _field(spec: Spec) -> dict[str, Any]:
    if isinstance(spec, Float):
        out: dict[str, Any] = {"type": "number"}
        if math.isfinite(spec.lo):
            out["minimum"] = spec.lo
        if math.isfinite(spec.hi):
            out["maximum"] = spec.hi
        return out
    if isinstance(spec, Int):
        return {"type": "integer", "minimum": spec.lo, "maximum": spec.hi}
    if isinstance(spec, Bool):
        return {"type": "boolean"}
    if isinstance(spec, Choice):
        return {"type": "string", "enum": [m.value for m in spec.kind]}
    if isinstance(spec, Str):
        out = {"type": "string", "maxLength": spec.max_len}
        if spec.choices is not None:
            out["enum"] = list(spec.choices)
        if spec.pattern is not None:
            out["pattern"] = f"^(?:{spec.pattern})$"
        return out
    if isinstance(spec, Floats):
        low, high = (spec.n, spec.n) if spec.n is not None else (spec.min_n, spec.max_n)
        return {"type": "array", "items": {"type": "number"}, "minItems": low, "maxItems": high}
    if isinstance(spec, Strs | Ints):
        return {"type": "array", "items": _field(spec.item), "maxItems": spec.max_n}
    if isinstance(spec, Items):
        return {"type": "array", "items": _object(spec.record), "maxItems": spec.max_n}
    raise TypeError(f"no JSON Schema for {type(spec).__name__}")


def _object(cls: type[Record]) -> dict[str, Any]:
    specs = cls.specs()
    return {
        "type": "object",
        "properties": {name: _field(spec) for name, spec in specs.items()},
        "required": list(specs),
        "additionalProperties": False,
    }


def json_schema(cls: type[Record]) -> dict[str, Any]:
    """The JSON Schema of ``cls``'s wire body (``Record.to_wire``), titled by its kind."""
    return {
        "$schema": DIALECT,
        "title": cls.label(),
        "description": (cls.__doc__ or "").strip(),
        **_object(cls),
    }
