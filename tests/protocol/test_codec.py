"""Every message round-trips; every malformed variant is refused with the offending field named."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import re

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.codec import decode, encode
from protocol.errors import DecodeError, FieldError
from protocol.messages import (
    MAX_MJCF_CHARS,
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    Allocation,
    RobotCommand,
    RobotState,
    SpawnRequest,
    StepDone,
)

from helpers.messages_examples import EXAMPLES


def _raw(kind: str) -> dict:
    return msgpack.unpackb(encode(EXAMPLES[kind]))


def _pack(raw: dict) -> bytes:
    return msgpack.packb(raw, use_bin_type=True)


def test_every_message_type_has_an_example() -> None:
    assert sorted(t.KIND for t in MESSAGE_TYPES) == sorted(EXAMPLES)


@pytest.mark.parametrize("kind", sorted(EXAMPLES))
def test_message_round_trips_unchanged(kind: str) -> None:
    message = EXAMPLES[kind]
    assert decode(encode(message), type(message)) == message


@pytest.mark.parametrize("kind", sorted(EXAMPLES))
def test_missing_field_is_named(kind: str) -> None:
    raw = _raw(kind)
    field = next(iter(raw["body"]))
    del raw["body"][field]
    with pytest.raises(DecodeError, match=f"{kind}.{field}: missing field"):
        decode(_pack(raw))


@pytest.mark.parametrize("kind", sorted(EXAMPLES))
def test_extra_field_is_named(kind: str) -> None:
    raw = _raw(kind)
    raw["body"]["colour"] = "red"
    with pytest.raises(DecodeError, match=f"{kind}.colour: unknown field"):
        decode(_pack(raw))


@pytest.mark.parametrize("version", [SCHEMA_VERSION - 1, SCHEMA_VERSION + 1])  # an older log, a newer peer
def test_wrong_schema_version_is_refused(version: int) -> None:
    raw = _raw("world_tick")
    raw["v"] = version
    expected = rf"^v: schema version {version} is not supported \(expected {SCHEMA_VERSION}\)"
    with pytest.raises(DecodeError, match=expected):
        decode(_pack(raw))


def test_a_world_tick_without_its_reporting_robots_is_refused() -> None:
    raw = _raw("world_tick")
    del raw["body"]["reporting"]
    with pytest.raises(DecodeError, match=r"world_tick\.reporting: missing field"):
        decode(_pack(raw))


def test_a_command_naming_a_next_step_not_after_its_own_is_refused() -> None:
    with pytest.raises(FieldError, match=r"robot_command\.next_step: must be after step 12, got 12"):
        dataclasses.replace(EXAMPLES["robot_command"], next_step=12)


def test_a_plan_tick_whose_report_steps_do_not_match_its_reported_robots_is_refused() -> None:
    with pytest.raises(FieldError, match=r"plan_tick\.report_steps: expected 1 steps like reported, got 2"):
        dataclasses.replace(EXAMPLES["plan_tick"], report_steps=(13, 14))
    with pytest.raises(FieldError, match=r"plan_tick\.report_steps\[0\]: must be before step 15, got 15"):
        dataclasses.replace(EXAMPLES["plan_tick"], report_steps=(15,))


def test_unknown_kind_is_refused() -> None:
    raw = _raw("world_tick")
    raw["kind"] = "teleport"
    with pytest.raises(DecodeError, match="kind: unknown message kind 'teleport'"):
        decode(_pack(raw))


def test_kind_other_than_expected_is_refused() -> None:
    with pytest.raises(DecodeError, match="kind: expected 'robot_command', got 'world_tick'"):
        decode(encode(EXAMPLES["world_tick"]), RobotCommand)


def test_wrong_array_length_is_named() -> None:
    raw = _raw("object_state")
    raw["body"]["pose"] = [1.0, 2.0]
    with pytest.raises(DecodeError, match=r"object_state.pose: expected 3 numbers, got 2"):
        decode(_pack(raw))


def test_joint_vectors_of_unequal_length_are_refused() -> None:
    raw = _raw("robot_command")
    raw["body"]["kd"] = [0.5, 0.5]
    with pytest.raises(DecodeError, match=r"robot_command.kd: expected 3 numbers like q, got 2"):
        decode(_pack(raw))


def test_world_info_obstacles_come_five_numbers_each_and_of_a_known_shape() -> None:
    raw = _raw("world_info")
    raw["body"]["obstacle_geometry"] = raw["body"]["obstacle_geometry"][:-1]
    with pytest.raises(DecodeError, match=r"world_info.obstacle_geometry: expected 5 numbers per obstacle"):
        decode(_pack(raw))
    raw = _raw("world_info")
    raw["body"]["obstacle_shapes"] = ["box", "cone"]
    with pytest.raises(DecodeError, match=r"world_info.obstacle_shapes\[1\]"):
        decode(_pack(raw))
    described = [o.describe() for o in EXAMPLES["world_info"].obstacles()]
    assert described == ["box 0.6 x 1.2 m at (2, 0.8)", "cylinder of radius 0.4 m at (4, -1)"]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_number_is_named_with_its_index(bad: float) -> None:
    raw = _raw("robot_state")
    raw["body"]["joint_q"][1] = bad
    with pytest.raises(DecodeError, match=r"robot_state.joint_q\[1\]: must be finite"):
        decode(_pack(raw))


def test_finite_numbers_whose_sum_overflows_are_accepted_as_they_are() -> None:
    raw = _raw("robot_state")
    raw["body"]["joint_q"] = [1.5e308, 1.5e308, -1.5e308]
    assert decode(_pack(raw), RobotState).joint_q == (1.5e308, 1.5e308, -1.5e308)


def test_an_infinite_scalar_is_refused_like_a_nan() -> None:
    raw = _raw("object_state")
    raw["body"]["sim_time_s"] = math.inf
    with pytest.raises(DecodeError, match=re.escape("object_state.sim_time_s: must be finite")):
        decode(_pack(raw))


def test_non_finite_scalar_is_named() -> None:
    raw = _raw("object_state")
    raw["body"]["sim_time_s"] = math.nan
    with pytest.raises(DecodeError, match=re.escape("object_state.sim_time_s: must be finite")):
        decode(_pack(raw))


def test_wrong_type_is_named() -> None:
    raw = _raw("world_tick")
    raw["body"]["step"] = "twelve"
    with pytest.raises(DecodeError, match=re.escape("world_tick.step: expected an integer, got str")):
        decode(_pack(raw))


def test_bool_is_not_accepted_as_a_number() -> None:
    raw = _raw("world_tick")
    raw["body"]["sim_time_s"] = True
    with pytest.raises(DecodeError, match=re.escape("world_tick.sim_time_s: expected a number, got bool")):
        decode(_pack(raw))


def test_nested_field_error_names_the_path() -> None:
    raw = _raw("allocation")
    raw["body"]["robots"][1]["force_n"] = -3.0
    with pytest.raises(DecodeError, match=r"allocation.robots\[1\].force_n: must be in \[0.0, 10000.0\]"):
        decode(_pack(raw))


def test_a_push_direction_too_large_to_square_is_refused_naming_it() -> None:
    raw = _raw("allocation")  # found by the fuzz test: squaring 1.3e154 overflowed instead of being refused
    raw["body"]["robots"][1]["direction_body"] = [1.3407807929942597e154, -1.0]
    with pytest.raises(DecodeError, match=r"allocation.robots\[1\].direction_body: must be a unit vector"):
        decode(_pack(raw))


def test_oversized_payload_is_refused_before_parsing() -> None:
    big = b"\x00" * (RobotState.MAX_BYTES + 1)
    with pytest.raises(DecodeError, match=r"payload: \d+ bytes exceeds the limit"):
        decode(big, RobotState)


def test_oversized_message_of_a_small_kind_is_refused() -> None:
    raw = _raw("world_event")
    raw["body"]["detail"] = "x" * 70_000
    with pytest.raises(DecodeError, match="exceeds the world_event limit"):
        decode(_pack(raw))


def test_spawn_request_may_carry_a_large_mjcf() -> None:
    request = SpawnRequest(
        robot_id="r1",
        kind="pusher",
        mjcf="<mujoco>" + " " * 500_000 + "</mujoco>",
        initial_pose=(0.0, 0.0, 0.0),
        at_step=0,
    )
    assert decode(encode(request), SpawnRequest) == request


def test_garbage_is_not_msgpack() -> None:
    with pytest.raises(DecodeError, match="payload: not valid msgpack"):
        decode(b"\xc1\xc1\xc1")


def test_robot_id_pattern_is_enforced() -> None:
    raw = _raw("agent_status")
    raw["body"]["robot_id"] = "R2!"
    with pytest.raises(DecodeError, match=r"agent_status.robot_id: must match"):
        decode(_pack(raw))


def test_duplicate_robot_in_allocation_is_refused() -> None:
    one = EXAMPLES["allocation"].robots[0]
    with pytest.raises(FieldError, match=r"allocation.robots\[1\].robot_id: duplicate robot id 'r1'"):
        Allocation(step=0, sim_time_s=0.0, robots=(one, one))


def test_construction_validates_like_decoding() -> None:
    with pytest.raises(FieldError, match=re.escape("robot_command.kp[0]: gain must be >= 0")):
        RobotCommand(
            robot_id="r1", step=0, next_step=1, mac="0" * 64, q=(0.0,), dq=(0.0,), kp=(-1.0,), kd=(0.0,),
            tau=(0.0,),
        )


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=512))
def test_random_bytes_never_raise_anything_but_decode_error(payload: bytes) -> None:
    with contextlib.suppress(DecodeError):
        decode(payload)


@settings(max_examples=300, deadline=None)
@given(kind=st.sampled_from(sorted(EXAMPLES)), data=st.data())
def test_mutated_valid_messages_decode_or_raise_decode_error(kind: str, data: st.DataObject) -> None:
    raw = _raw(kind)
    field = data.draw(st.sampled_from(sorted(raw["body"])))
    raw["body"][field] = data.draw(
        st.one_of(
            st.none(),
            st.booleans(),
            st.integers(-(2**63), 2**64 - 1),
            st.floats(),
            st.text(max_size=8),
            st.lists(st.floats(), max_size=6),
            st.dictionaries(st.text(max_size=3), st.integers(0, 9), max_size=2),
        )
    )
    try:
        message = decode(_pack(raw))
    except DecodeError as exc:
        assert exc.field.startswith(f"{kind}.")  # a cross-field check may name the other field
    else:
        assert decode(encode(message)) == message


@pytest.mark.parametrize(
    ("field", "bad"), [("kp", math.nan), ("kd", math.inf), ("tau", -math.inf), ("q", math.nan)]
)
def test_a_command_with_a_non_finite_gain_or_torque_is_refused_naming_it(field: str, bad: float) -> None:
    raw = _raw("robot_command")
    raw["body"][field][2] = bad
    with pytest.raises(DecodeError, match=re.escape(f"robot_command.{field}[2]: must be finite")):
        decode(_pack(raw))


def test_a_command_with_more_joints_than_any_robot_has_is_refused() -> None:
    raw = _raw("robot_command")
    for field in ("q", "dq", "kp", "kd", "tau"):
        raw["body"][field] = [0.0] * 33
    with pytest.raises(DecodeError, match=r"robot_command.q: expected 1 to 32 numbers, got 33"):
        decode(_pack(raw))


def test_a_spawn_request_with_an_mjcf_over_the_limit_is_refused() -> None:
    raw = _raw("spawn_request")
    raw["body"]["mjcf"] = "<mujoco>" + " " * MAX_MJCF_CHARS + "</mujoco>"
    with pytest.raises(DecodeError, match=r"spawn_request.mjcf: .*2000000"):
        decode(_pack(raw), SpawnRequest)


def test_step_done_refuses_a_next_step_that_is_not_after_its_step() -> None:
    with pytest.raises(FieldError, match=r"step_done\.next_step"):
        StepDone(participant_id="coordinator", step=10, allocation_step=10, next_step=10)
