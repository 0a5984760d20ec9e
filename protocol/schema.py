"""Field specifications: the schema of a message is its type annotations.

A message field is declared as ``Annotated[python_type, Spec]``; the same spec validates a value built in code
(``__post_init__``) and a value decoded from the wire, so both paths give the same error naming the field.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from enum import StrEnum
from typing import Any, Self, get_type_hints

import numpy as np

from protocol.errors import FieldError


class Spec:
    """Validates and normalises one field value; raises FieldError naming ``path``."""

    def check(self, value: Any, path: str) -> Any:
        raise NotImplementedError

    def to_wire(self, value: Any) -> Any:
        return value


_PLAIN_FLOAT = frozenset({float})


def _finite(value: Any, path: str) -> float:
    # bool is an int subclass: reject it explicitly so True never passes as 1.0
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise FieldError(path, f"expected a number, got {type(value).__name__}")
    number = float(value)
    if not math.isfinite(number):
        raise FieldError(path, f"must be finite, got {number}")
    return number


@dataclass(frozen=True, slots=True)
class Float(Spec):
    """A finite float in ``[lo, hi]``."""

    lo: float = -math.inf
    hi: float = math.inf

    def check(self, value: Any, path: str) -> float:
        # the common case first, without the isinstance checks: a plain float (NaN fails the comparison)
        if type(value) is float and self.lo <= value <= self.hi and value - value == 0.0:
            return value
        number = _finite(value, path)
        if not self.lo <= number <= self.hi:
            raise FieldError(path, f"must be in [{self.lo}, {self.hi}], got {number}")
        return number


@dataclass(frozen=True, slots=True)
class Int(Spec):
    """An integer in ``[lo, hi]`` (64-bit range by default)."""

    lo: int = -(2**63)
    hi: int = 2**63 - 1

    def check(self, value: Any, path: str) -> int:
        if type(value) is int and self.lo <= value <= self.hi:  # the common case (bool is not int's type)
            return value
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise FieldError(path, f"expected an integer, got {type(value).__name__}")
        number = int(value)
        if not self.lo <= number <= self.hi:
            raise FieldError(path, f"must be in [{self.lo}, {self.hi}], got {number}")
        return number


@dataclass(frozen=True, slots=True)
class Bool(Spec):
    def check(self, value: Any, path: str) -> bool:
        if not isinstance(value, bool | np.bool_):
            raise FieldError(path, f"expected a boolean, got {type(value).__name__}")
        return bool(value)


@dataclass(frozen=True, slots=True)
class Str(Spec):
    """A string of at most ``max_len`` characters, optionally matching ``pattern`` or one of ``choices``."""

    max_len: int = 256
    pattern: str | None = None
    choices: tuple[str, ...] | None = None
    _match: Any = field(default=None, init=False, repr=False, compare=False)
    """``pattern`` compiled once: the module-level cache of ``re`` costs a lookup per check"""

    def __post_init__(self) -> None:
        if self.pattern is not None:
            object.__setattr__(self, "_match", re.compile(self.pattern).fullmatch)

    def check(self, value: Any, path: str) -> str:
        if type(value) is not str and not isinstance(value, str):
            raise FieldError(path, f"expected a string, got {type(value).__name__}")
        if len(value) > self.max_len:
            raise FieldError(path, f"longer than {self.max_len} characters ({len(value)})")
        if self.choices is not None and value not in self.choices:
            raise FieldError(path, f"must be one of {list(self.choices)}, got {value!r}")
        if self._match is not None and self._match(value) is None:
            raise FieldError(path, f"must match {self.pattern}, got {value!r}")
        return value


@dataclass(frozen=True, slots=True)
class Choice(Spec):
    """One member of a string enum (``StrEnum``): the member in the value, its string on the wire."""

    kind: type[StrEnum]

    def check(self, value: Any, path: str) -> StrEnum:
        if isinstance(value, str):
            try:
                return self.kind(value)
            except ValueError:
                pass
        raise FieldError(path, f"must be one of {[m.value for m in self.kind]}, got {value!r}")

    def to_wire(self, value: StrEnum) -> str:
        return str(value.value)


@dataclass(frozen=True, slots=True)
class Floats(Spec):
    """A vector of finite floats, stored as a tuple; length exactly ``n`` or within ``[min_n, max_n]``."""

    n: int | None = None
    min_n: int = 0
    max_n: int = 64

    def check(self, value: Any, path: str) -> tuple[float, ...]:
        if type(value) is not tuple and type(value) is not list:  # the usual two, without the ABC checks
            if isinstance(value, np.ndarray):
                if value.ndim != 1:
                    raise FieldError(path, f"expected a 1-D array, got shape {value.shape}")
                value = value.tolist()
            elif isinstance(value, str | bytes) or not isinstance(value, Sequence):
                raise FieldError(path, f"expected a list of numbers, got {type(value).__name__}")
        if self.n is not None and len(value) != self.n:
            raise FieldError(path, f"expected {self.n} numbers, got {len(value)}")
        if not self.min_n <= len(value) <= self.max_n:
            raise FieldError(path, f"expected {self.min_n} to {self.max_n} numbers, got {len(value)}")
        items = tuple(value)
        # the common case, checked in C: plain finite floats (what msgpack decodes and numpy's tolist gives);
        # a sum of finite floats can overflow to inf, but one of non-finite floats is never finite
        if set(map(type, items)) <= _PLAIN_FLOAT and math.isfinite(sum(items)):
            return items
        return tuple(_finite(v, f"{path}[{i}]") for i, v in enumerate(items))

    def to_wire(self, value: tuple[float, ...]) -> list[float]:
        return list(value)


def _list_of(item: Spec, max_n: int, what: str, value: Any, path: str) -> tuple[Any, ...]:
    """``value`` as a tuple of at most ``max_n`` items, each checked by ``item`` (``what`` names them)."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence):
        raise FieldError(path, f"expected a list of {what}, got {type(value).__name__}")
    if len(value) > max_n:
        raise FieldError(path, f"more than {max_n} items ({len(value)})")
    return tuple(item.check(v, f"{path}[{i}]") for i, v in enumerate(value))


@dataclass(frozen=True, slots=True)
class Strs(Spec):
    """A list of strings (each checked by ``item``), stored as a tuple."""

    item: Str = Str()
    max_n: int = 256

    def check(self, value: Any, path: str) -> tuple[str, ...]:
        return _list_of(self.item, self.max_n, "strings", value, path)

    def to_wire(self, value: tuple[str, ...]) -> list[str]:
        return list(value)


@dataclass(frozen=True, slots=True)
class Ints(Spec):
    """A list of integers (each checked by ``item``), stored as a tuple."""

    item: Int = Int()
    max_n: int = 256

    def check(self, value: Any, path: str) -> tuple[int, ...]:
        return _list_of(self.item, self.max_n, "integers", value, path)

    def to_wire(self, value: tuple[int, ...]) -> list[int]:
        return list(value)


@dataclass(frozen=True, slots=True)
class Items(Spec):
    """A list of nested records of type ``record`` (a Record subclass), stored as a tuple."""

    record: type
    max_n: int = 64

    def check(self, value: Any, path: str) -> tuple[Any, ...]:
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise FieldError(path, f"expected a list, got {type(value).__name__}")
        if len(value) > self.max_n:
            raise FieldError(path, f"more than {self.max_n} items ({len(value)})")
        out = []
        for i, item in enumerate(value):
            if isinstance(item, self.record):
                out.append(item)
            elif isinstance(item, dict):
                out.append(self.record.from_wire(item, f"{path}[{i}]"))
            else:
                raise FieldError(
                    f"{path}[{i}]", f"expected {self.record.__name__}, got {type(item).__name__}"
                )
        return tuple(out)

    def to_wire(self, value: tuple[Any, ...]) -> list[dict[str, Any]]:
        return [item.to_wire() for item in value]


FACES = ("-x", "+x", "-y", "+y")
"""the footprint's faces, named by their outward normal"""
UNPLACED = ""
"""an agent's face when it names none: the coordinator places it (``coordinator.placement``)"""
ROBOT_ID_PATTERN = r"[a-z][a-z0-9_]{0,31}"
"""a robot id: in messages, scenarios, key expressions and the router's agent users"""
ROBOT_ID = Str(max_len=32, pattern=ROBOT_ID_PATTERN)
PARTICIPANT_ID = Str(max_len=40, pattern=r"[a-z][a-z0-9_\-]{0,39}")


class Record:
    """Base of every value that crosses the wire: a frozen dataclass whose fields are ``Annotated[T, Spec]``.

    Construction validates and normalises every field (numpy arrays become tuples of floats); subclasses add
    cross-field checks in ``_check``. ``to_wire``/``from_wire`` convert to and from plain msgpack-able dicts.
    """

    __slots__ = ()
    _specs: dict[str, Spec]
    _checks: tuple[tuple[str, Spec, str], ...]
    """(name, spec, path under the record's own label) of every field, in order: built once"""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._specs = {}  # filled lazily: annotations may reference names defined later in the module
        cls._checks = ()

    @classmethod
    def specs(cls) -> dict[str, Spec]:
        if not cls._specs:
            hints = get_type_hints(cls, include_extras=True)
            specs = {}
            for name in (f.name for f in fields(cls)):  # type: ignore[arg-type]
                meta = [m for m in getattr(hints[name], "__metadata__", ()) if isinstance(m, Spec)]
                if len(meta) != 1:
                    raise TypeError(f"{cls.__name__}.{name} needs exactly one Spec annotation")
                specs[name] = meta[0]
            cls._checks = tuple((name, spec, f"{cls.label()}.{name}") for name, spec in specs.items())
            cls._specs = specs
        return cls._specs

    @classmethod
    def label(cls) -> str:
        return getattr(cls, "KIND", cls.__name__)

    def __post_init__(self) -> None:
        if not self._checks:
            self.specs()
        for name, spec, path in self._checks:
            object.__setattr__(self, name, spec.check(getattr(self, name), path))
        self._check(self.label())

    def _check(self, path: str) -> None:
        """Cross-field validation; raise FieldError naming ``path.field``."""

    def evolve(self, **changes: Any) -> Self:
        """A copy with ``changes``: each checked by its field's spec, the rest as checked at construction,
        then the cross-field checks again (signing a command changes one field of six vectors)."""
        specs = self.specs()
        label = self.label()
        record = object.__new__(type(self))
        for name in specs:
            object.__setattr__(record, name, getattr(self, name))
        for name, value in changes.items():
            if name not in specs:
                raise FieldError(f"{label}.{name}", "unknown field")
            object.__setattr__(record, name, specs[name].check(value, f"{label}.{name}"))
        record._check(label)
        return record

    def to_wire(self) -> dict[str, Any]:
        return {name: spec.to_wire(getattr(self, name)) for name, spec in self.specs().items()}

    @classmethod
    def from_wire(cls, data: dict[str, Any], path: str | None = None) -> Any:
        if not cls._checks:
            cls.specs()
        if (
            data.keys() != cls._specs.keys()
        ):  # one comparison in the common case; the loops name what is wrong
            missing = [k for k in cls._specs if k not in data]
            if missing:
                raise FieldError(f"{path or cls.label()}.{missing[0]}", "missing field")
            extra = [k for k in data if k not in cls._specs]
            raise FieldError(f"{path or cls.label()}.{extra[0]}", "unknown field")
        record = cls.__new__(cls)
        for name, spec, own_path in cls._checks:  # a nested record's errors name the path from the message
            field_path = own_path if path is None else f"{path}.{name}"
            object.__setattr__(record, name, spec.check(data[name], field_path))
        record._check(path or cls.label())
        return record
