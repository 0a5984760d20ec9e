"""A spawn request's MJCF that would make the simulator read a file, or allocate per a number it holds, is
refused before MuJoCo parses it, with the reason; the robots the project describes pass."""

from __future__ import annotations

from pathlib import Path

import pytest

from protocol.messages import SpawnRequest
from robot_agent.kinds import KINDS
from simulator.mjcf_guard import MjcfRefused, check_untrusted_mjcf
from simulator.robots import SpawnError
from simulator.simulation import Simulation

from helpers.worlds import scenario

BODY = "<worldbody><body><freejoint/><geom size='0.1'/></body></worldbody>"


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_the_project_robots_pass(kind: str) -> None:
    check_untrusted_mjcf(KINDS[kind].mjcf())


@pytest.mark.parametrize(
    ("mjcf", "field", "problem"),
    [
        ("<mujoco><include file='{secret}'/></mujoco>", "<include>", "reads files"),
        ("<mujoco><asset><mesh file='{secret}'/></asset></mujoco>", "<mesh>", "not allowed"),
        ("<mujoco><asset><hfield file='{secret}'/></asset></mujoco>", "<hfield>", "not allowed"),
        ("<mujoco><asset><texture type='cube' fileright='{secret}'/></asset></mujoco>",
         "<texture>", "not allowed"),
        ("<mujoco><asset><material name='m' file='{secret}'/></asset></mujoco>",
         "<material>.file", "names a file"),
        ("<mujoco><compiler meshdir='/etc'/></mujoco>", "<compiler>.meshdir", "names a file or directory"),
        ("<mujoco><size memory='100G'/></mujoco>", "<size>", "not allowed"),
        (f"<mujoco><worldbody><replicate count='1000000'>{BODY[11:-12]}</replicate></worldbody></mujoco>",
         "<replicate>", "not allowed"),
        ("<!DOCTYPE m [<!ENTITY e SYSTEM '{secret}'>]><mujoco>&e;</mujoco>", "mjcf", "DTD"),
        ("<mujoco><worldbody>", "mjcf", "not a valid MJCF: not well-formed XML"),
    ],
)  # fmt: skip
def test_file_references_and_unbounded_elements_are_refused(
    tmp_path: Path, mjcf: str, field: str, problem: str
) -> None:
    secret = tmp_path / "secret.xml"
    secret.write_text(f"<mujoco>{BODY}</mujoco>")
    text = mjcf.replace("{secret}", str(secret))
    with pytest.raises(MjcfRefused, match=problem) as refused:
        check_untrusted_mjcf(text)
    assert refused.value.field.endswith(field)


def test_a_spawn_request_with_an_include_is_refused_before_mujoco_parses_it(tmp_path: Path) -> None:
    secret = tmp_path / "secret.xml"
    secret.write_text(f"<mujoco>{BODY}</mujoco>")
    sim = Simulation(scenario())
    request = SpawnRequest(robot_id="r1", kind="pusher", mjcf=f"<mujoco><include file='{secret}'/></mujoco>",
                           initial_pose=(-2.0, 0.0, 0.0), at_step=0)  # fmt: skip
    with pytest.raises(SpawnError, match="<include> reads files"):
        sim.add_robot(request)
    assert sim.robots == {}  # MuJoCo would have read the file and spawned its body
