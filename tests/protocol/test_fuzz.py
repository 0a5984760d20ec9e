"""Property-based fuzzing (hypothesis) of every decoder of untrusted input.

Every message type's decoder gets random bytes, random bodies of its own kind, byte-level mutations of a
valid message and mutations anywhere inside its fields (nested records included); the scenario loader gets
mutated documents and random TOML text; QUADTEAM_FAULTS, the spawn MJCF guard (and the spawn behind it) and
the router's credentials dictionary get random text. Each must either accept the input (a message then
round-trips) or refuse it with its own error naming a field: never another exception.
"""

from __future__ import annotations

import contextlib
import copy
from pathlib import Path
from typing import Any

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.auth import read_dictionary
from protocol.codec import decode, encode
from protocol.errors import DecodeError, FieldError, ScenarioError
from protocol.faults import FaultSpec
from protocol.messages import MESSAGE_TYPES, SCHEMA_VERSION, Message, SpawnRequest
from protocol.scenario import load_scenario, parse_scenario
from robot_agent.kinds import KINDS
from simulator.mjcf_guard import MjcfRefused, check_untrusted_mjcf
from simulator.robots import SpawnError
from simulator.simulation import Simulation

from helpers.messages_examples import EXAMPLES
from helpers.worlds import BASE, scenario

pytestmark = pytest.mark.slow  # thousands of generated inputs: the full run's, not the quick one's

BY_KIND: dict[str, type[Message]] = {t.KIND: t for t in MESSAGE_TYPES}
KINDS_SORTED = sorted(BY_KIND)
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# anything msgpack can carry, nested a little: what a hostile or broken peer could send
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**63), 2**64 - 1),
    st.floats(),
    st.text(max_size=12),
    st.binary(max_size=12),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=6), st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=12,
)


def _raw(kind: str) -> dict[str, Any]:
    return msgpack.unpackb(encode(EXAMPLES[kind]))


def _pack(raw: Any) -> bytes:
    return msgpack.packb(raw, use_bin_type=True)


def _decodes_or_is_refused(payload: bytes, expected: type[Message] | None) -> None:
    """``payload`` decodes to a message that round-trips, or raises DecodeError naming a field."""
    try:
        message = decode(payload, expected)
    except DecodeError as exc:
        assert exc.field and exc.problem
    else:
        assert expected is None or isinstance(message, expected)
        assert decode(encode(message), type(message)) == message


def test_every_message_type_is_fuzzed() -> None:
    assert set(KINDS_SORTED) == set(EXAMPLES) == {t.KIND for t in MESSAGE_TYPES}


@pytest.mark.parametrize("kind", KINDS_SORTED)
@FUZZ
@given(payload=st.binary(max_size=300))
def test_random_bytes_to_each_decoder_are_refused(kind: str, payload: bytes) -> None:
    _decodes_or_is_refused(payload, BY_KIND[kind])


@pytest.mark.parametrize("kind", KINDS_SORTED)
@FUZZ
@given(data=st.data())
def test_random_bodies_of_each_kind_are_decoded_or_refused(kind: str, data: st.DataObject) -> None:
    fields = sorted(_raw(kind)["body"])
    names = data.draw(st.lists(st.sampled_from([*fields, "extra"]), unique=True, max_size=len(fields) + 1))
    body = {name: data.draw(VALUES) for name in names}
    _decodes_or_is_refused(_pack({"kind": kind, "v": SCHEMA_VERSION, "body": body}), BY_KIND[kind])


@pytest.mark.parametrize("kind", KINDS_SORTED)
@FUZZ
@given(data=st.data())
def test_byte_mutations_of_a_valid_message_are_decoded_or_refused(kind: str, data: st.DataObject) -> None:
    payload = bytearray(encode(EXAMPLES[kind]))
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(("flip", "insert", "delete", "truncate")))
        at = data.draw(st.integers(0, max(0, len(payload) - 1)))
        if op == "flip" and payload:
            payload[at] ^= data.draw(st.integers(1, 255))
        elif op == "insert":
            payload[at:at] = data.draw(st.binary(min_size=1, max_size=8))
        elif op == "delete" and payload:
            del payload[at : at + data.draw(st.integers(1, 8))]
        elif op == "truncate":
            del payload[at:]
    expected = data.draw(st.sampled_from((None, BY_KIND[kind])))
    _decodes_or_is_refused(bytes(payload), expected)


def _containers(value: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Paths to every map and list inside ``value`` (itself included)."""
    found = [path] if isinstance(value, dict | list) else []
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, inner in items:
        found += _containers(inner, (*path, key))
    return found


def _at(value: Any, path: tuple[Any, ...]) -> Any:
    for key in path:
        value = value[key]
    return value


@pytest.mark.parametrize("kind", KINDS_SORTED)
@FUZZ
@given(data=st.data())
def test_mutations_anywhere_inside_a_valid_message_are_decoded_or_refused(
    kind: str, data: st.DataObject
) -> None:
    raw = _raw(kind)
    for _ in range(data.draw(st.integers(1, 3))):
        container = _at(raw, data.draw(st.sampled_from(_containers(raw))))
        op = data.draw(st.sampled_from(("replace", "delete", "add")))
        if isinstance(container, dict):
            keys = sorted(container, key=str)
            if op == "add" or not keys:
                container[data.draw(st.text(max_size=6))] = data.draw(VALUES)
            elif op == "delete":
                del container[data.draw(st.sampled_from(keys))]
            else:
                container[data.draw(st.sampled_from(keys))] = data.draw(VALUES)
        elif op == "add" or not container:
            container.insert(data.draw(st.integers(0, len(container))), data.draw(VALUES))
        elif op == "delete":
            del container[data.draw(st.integers(0, len(container) - 1))]
        else:
            container[data.draw(st.integers(0, len(container) - 1))] = data.draw(VALUES)
    _decodes_or_is_refused(_pack(raw), data.draw(st.sampled_from((None, BY_KIND[kind]))))


# --- the scenario loader --------------------------------------------------------------------------------


@FUZZ
@given(data=st.data())
def test_mutated_scenario_documents_are_loaded_or_refused_naming_a_field(data: st.DataObject) -> None:
    document = copy.deepcopy(BASE)
    for _ in range(data.draw(st.integers(1, 3))):
        container = _at(document, data.draw(st.sampled_from(_containers(document))))
        if isinstance(container, dict):
            key = data.draw(st.sampled_from([*sorted(container), "extra"]))
            if data.draw(st.booleans()) and key in container:
                del container[key]
            else:
                container[key] = data.draw(VALUES)
        elif container:
            container[data.draw(st.integers(0, len(container) - 1))] = data.draw(VALUES)
    try:
        parse_scenario(document)
    except ScenarioError as exc:
        assert exc.problem


TOML_PIECES = st.sampled_from(
    ['name = "x"\n', "duration = 5.0\n", "seed = 0\n", "[object]\n", "[[terrain]]\n", "[trajectory]\n",
     "[[robot]]\n", 'kind = "line"\n', "points = [[0.0, 0.0, 0.0]]\n", "size = [1, 2]\n", "mass = -1\n",
     "= =\n", "[[robot]\nid = 3\n", '"\\u00e9" = 1e999\n', "\x00", "\xff", "times = [0.0, nan]\n"]
)  # fmt: skip


@FUZZ
@given(pieces=st.lists(st.one_of(TOML_PIECES, st.text(max_size=20)), max_size=12), raw=st.binary(max_size=40))
def test_random_scenario_files_are_refused_naming_the_problem(
    tmp_path_factory: pytest.TempPathFactory, pieces: list[str], raw: bytes
) -> None:
    path = tmp_path_factory.mktemp("fuzz") / "fuzz.toml"
    path.write_bytes("".join(pieces).encode("utf-8", "surrogatepass") + raw)
    try:
        load_scenario(path)
    except ScenarioError as exc:
        assert exc.field and exc.problem


# --- the other parsers of untrusted text ------------------------------------------------------------------


@FUZZ
@given(
    text=st.one_of(
        st.text(max_size=40),
        st.lists(
            st.sampled_from(
                ["drop=", "delay=", "delay_s=", "seed=", "0.5", "1e9", "nan", "-1", ",", " ", "="]
            ),
            max_size=8,
        ).map("".join),
    )
)
def test_random_fault_settings_are_parsed_or_refused(text: str) -> None:  # fmt: skip
    with contextlib.suppress(FieldError):
        FaultSpec.parse(text)


MJCF = KINDS["pusher"].mjcf()
MJCF_PIECES = (
    *("<", ">", "/>", "'", '"', "&amp;", "<!--", "", "<body>", "</body>", "<mesh/>", " type='mesh'"),
    *(" file='x.stl'", "<include file='/etc/passwd'/>", "<replicate count='9'>", " size='1e308'"),
)


def _mutated_mjcf(data: st.DataObject) -> str:
    text = MJCF
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(text)))
        piece = data.draw(st.sampled_from(MJCF_PIECES))
        cut = data.draw(st.integers(0, 6))
        text = text[:at] + piece + text[at + cut :]
    return text


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_spawn_mjcf_is_spawned_or_refused_never_crashing_the_simulator(data: st.DataObject) -> None:
    text = _mutated_mjcf(data) if data.draw(st.booleans()) else data.draw(st.text(max_size=60))
    with contextlib.suppress(MjcfRefused):
        check_untrusted_mjcf(text)
    sim = Simulation(scenario())
    request = SpawnRequest(robot_id="r1", kind="pusher", mjcf=text, initial_pose=(-2.0, 0.0, 0.0), at_step=0)
    try:
        sim.add_robot(request)
    except SpawnError as exc:
        assert exc.problem
        assert sim.robots == {}


@FUZZ
@given(
    lines=st.lists(
        st.one_of(
            st.text(max_size=20),
            st.sampled_from(["team:secret", "team:other", ":", "a:b:c", "", " ", "#x", "bad user:pw"]),
        ),
        max_size=8,
    )
)
def test_random_credentials_files_are_read_or_refused(
    tmp_path_factory: pytest.TempPathFactory, lines: list[str]
) -> None:  # fmt: skip
    path: Path = tmp_path_factory.mktemp("cred") / "credentials.txt"
    path.write_text("\n".join(lines), encoding="utf-8", errors="surrogatepass")
    with contextlib.suppress(FieldError):
        assert read_dictionary(path)
