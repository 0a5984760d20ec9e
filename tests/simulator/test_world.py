"""The world a scenario builds: terrain cells, contact frictions, the object's truth, load drops."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from protocol.scenario import TerrainPatch
from simulator.simulation import Simulation
from simulator.world import terrain_cells

from helpers.worlds import scenario


def test_terrain_cells_do_not_overlap_and_later_patches_win() -> None:
    patches = (TerrainPatch(0.3, (-10.0, 10.0, -10.0, 10.0)), TerrainPatch(0.8, (0.0, 5.0, -1.0, 1.0)))
    cells = terrain_cells(patches)
    area = sum((c.region[1] - c.region[0]) * (c.region[3] - c.region[2]) for c in cells)
    assert area == pytest.approx(400.0)
    for x, y, mu in [(2.0, 0.0, 0.8), (-2.0, 0.0, 0.3), (2.0, 3.0, 0.3), (6.0, 0.0, 0.3)]:
        covering = [c for c in cells if c.region[0] <= x <= c.region[1] and c.region[2] <= y <= c.region[3]]
        assert [c.friction for c in covering] == [mu]


def test_terrain_cells_leave_gaps_between_patches_empty() -> None:
    cells = terrain_cells((TerrainPatch(0.5, (0.0, 1.0, 0.0, 1.0)), TerrainPatch(0.5, (2.0, 3.0, 0.0, 1.0))))
    assert not any(c.region[0] < 1.5 < c.region[1] for c in cells)


def _drag(mu_left: float, mu_right: float, x0: float, force_n: float, seconds: float = 1.0) -> float:
    """Displacement of a 5 kg box pushed along +x at its COM with a constant force."""
    sim = Simulation(
        scenario(
            object={"initial_pose": [x0, 0.0, 0.0]},
            terrain=[
                {"friction": mu_left, "region": [-20.0, 20.0, -20.0, 20.0]},
                {"friction": mu_right, "region": [0.0, 20.0, -20.0, 20.0]},
            ],
        )
    )
    body = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "object")
    for _ in range(50):  # settle on the ground
        sim.advance()
    start = sim.object_state().pose[0]
    sim.data.xfrc_applied[body, 0] = force_n
    for _ in range(round(seconds / sim.control_period_s)):
        sim.advance()
    return sim.object_state().pose[0] - start


def test_box_slides_on_a_low_friction_patch_as_coulomb_friction_predicts() -> None:
    # mu 0.2 on the right patch is below the object's own geom friction (0.5): it governs only by priority
    moved = _drag(0.9, 0.2, x0=3.0, force_n=20.0)
    expected = 0.5 * (20.0 - 0.2 * 5.0 * 9.81) / 5.0 * 1.0**2
    assert moved == pytest.approx(expected, rel=0.1)


def test_box_sticks_on_a_high_friction_patch() -> None:
    assert abs(_drag(0.2, 0.8, x0=3.0, force_n=20.0)) < 1e-3


def test_patch_under_the_box_decides_not_the_other_one() -> None:
    assert _drag(0.2, 0.8, x0=-3.0, force_n=20.0) > 0.5


def test_object_truth_comes_from_the_scenario() -> None:
    sim = Simulation(scenario(object={"mass": 7.5, "com_offset": [0.1, -0.05], "inertia": [0.3, 0.4, 0.5]}))
    body = sim.model.body("object")
    assert body.mass[0] == pytest.approx(7.5)
    np.testing.assert_allclose(body.ipos, [0.1, -0.05, 0.0])
    np.testing.assert_allclose(sorted(body.inertia), [0.3, 0.4, 0.5])


def test_object_state_is_measured_at_the_reference_point() -> None:
    sim = Simulation(scenario(object={"reference_point": [-0.4, 0.1], "initial_pose": [1.0, 2.0, 0.5]}))
    np.testing.assert_allclose(sim.object_state().pose, [1.0, 2.0, 0.5], atol=1e-9)


def test_dropped_load_lands_on_the_object() -> None:
    sim = Simulation(scenario(event=[{"at": 0.1, "kind": "drop_load", "mass": 2.0, "position": [0.1, 0.1]}]))
    events = []
    for _ in range(500):
        events += sim.advance()
    assert [(load.name, load.describe()) for load in events] == [("load_0", "load_0 dropped (2.0 kg)")]
    load = sim.data.body("load_0")
    np.testing.assert_allclose(load.xpos, [0.1, 0.1, 0.4 + 0.1], atol=0.01)
