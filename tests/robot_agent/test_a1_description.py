"""The A1's MJCF: the table's masses and inertias, the home pose's height, the simulator's robot contract."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from protocol.messages import SpawnRequest
from robot_agent.a1.description import LEGS, A1Params, a1_mjcf, joint_names
from simulator.robots import parse_robot
from simulator.simulation import Simulation

from helpers.worlds import scenario

# Menagerie column of shared/reference/unitree_a1.md
TRUNK_KG, HIP_KG, THIGH_KG, CALF_KG = 4.713, 0.696, 1.013, 0.226
TRUNK_INERTIA = np.array(
    [[0.0158533, -3.66e-5, -6.11e-5], [-3.66e-5, 0.0377999, -2.75e-5], [-6.11e-5, -2.75e-5, 0.0456542]]
)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(a1_mjcf())


def _body(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


def test_total_mass_is_the_menagerie_tables_sum(model: mujoco.MjModel) -> None:
    assert model.body_subtreemass[_body(model, "trunk")] == pytest.approx(
        TRUNK_KG + 4 * (HIP_KG + THIGH_KG + CALF_KG)
    )
    assert model.body_subtreemass[_body(model, "trunk")] == pytest.approx(12.453)


def test_every_link_has_the_tables_mass_and_principal_inertia(model: mujoco.MjModel) -> None:
    trunk = _body(model, "trunk")
    assert model.body_mass[trunk] == pytest.approx(TRUNK_KG)
    np.testing.assert_allclose(
        np.sort(model.body_inertia[trunk]), np.linalg.eigvalsh(TRUNK_INERTIA), rtol=1e-6
    )
    for leg in LEGS:
        hip, thigh = _body(model, f"{leg}_hip"), _body(model, f"{leg}_thigh")
        assert model.body_mass[[hip, thigh, _body(model, f"{leg}_calf")]] == pytest.approx(
            [HIP_KG, THIGH_KG, CALF_KG]
        )
        np.testing.assert_allclose(np.sort(model.body_inertia[hip]), [4.6898e-4, 5.5293e-4, 8.0775e-4])
        np.testing.assert_allclose(np.sort(model.body_inertia[thigh]), [1.339e-3, 5.139e-3, 5.557e-3])


def test_home_pose_stands_the_trunk_about_0_27_m_above_the_feet(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)  # qpos0 is the home pose: hip 0.9, knee -1.8 on every leg
    np.testing.assert_allclose(data.qpos[7:], np.tile([0.0, 0.9, -1.8], 4))
    mujoco.mj_kinematics(model, data)
    radius = A1Params().foot_radius_m
    soles = [data.site(f"foot_{leg}").xpos[2] - radius for leg in LEGS]
    height = data.body("trunk").xpos[2] - np.mean(soles)
    assert height == pytest.approx(0.2686, abs=0.002)  # 0.2486 m of leg + the 0.02 m foot
    np.testing.assert_allclose(soles, soles[0], atol=1e-9)
    # each foot sits right under its thigh joint
    for leg in LEGS:
        thigh = data.body(f"{leg}_thigh").xpos
        np.testing.assert_allclose(data.site(f"foot_{leg}").xpos[:2], thigh[:2], atol=1e-6)


def test_the_simulator_accepts_it_and_it_spawns_standing() -> None:
    slot = parse_robot("r1", "a1", a1_mjcf(), 0)
    assert slot.joint_names == joint_names()
    np.testing.assert_allclose(slot.torque_limits, 33.5)
    sim = Simulation(scenario())
    sim.add_robot(
        SpawnRequest(robot_id="r1", kind="a1", mjcf=a1_mjcf(), initial_pose=(-2.0, 1.0, 0.5), at_step=0)
    )
    state = sim.robot_state("r1")
    assert len(state.foot_force) == 4
    assert state.base_position == pytest.approx((-2.0, 1.0, 0.27))
    np.testing.assert_allclose(state.joint_q, np.tile([0.0, 0.9, -1.8], 4), atol=1e-12)


def test_parameters_are_validated_with_the_fields_name() -> None:
    with pytest.raises(ValueError, match="trunk_mass_kg"):
        A1Params(trunk_mass_kg=0.0)
    with pytest.raises(ValueError, match="knee_range_rad"):
        A1Params(knee_range_rad=(0.5, -0.5))
    with pytest.raises(ValueError, match="plate_reach_m"):
        A1Params(plate_reach_m=0.1)
