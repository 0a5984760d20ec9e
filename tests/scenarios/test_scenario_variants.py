"""scenarios.variants: the same task with its unknowns drawn again, within the documented ranges."""

from __future__ import annotations

import tomllib

import pytest

from protocol.errors import FieldError
from protocol.scenario import load_scenario, parse_scenario, scenario_toml, solid_box_inertia
from scenarios import builtin_path
from scenarios.variants import COM_LIMIT, FRICTION_SCALE, MASS_SCALE, START_M, variant

BUILTIN = ("adaptive_drop", "qp_vs_heuristic", "terrain_transition", "heavy_join", "heavy_join_pusher")


def test_variant_zero_is_the_scenario_itself() -> None:
    scenario = load_scenario(builtin_path("adaptive_drop"))
    assert variant(scenario, 0) is scenario


@pytest.mark.parametrize("name", BUILTIN)
def test_a_variant_keeps_the_task_and_redraws_the_unknowns_within_their_ranges(name: str) -> None:
    scenario = load_scenario(builtin_path(name))
    for k in (1, 2, 3):
        v = variant(scenario, k)
        assert v.seed == k and v.name == scenario.name and v.duration_s == scenario.duration_s
        assert v.trajectory == scenario.trajectory
        assert [(r.id, r.face, r.offset_m, r.join_at_s) for r in v.robots] == [
            (r.id, r.face, r.offset_m, r.join_at_s) for r in scenario.robots
        ]
        ratio = v.object.mass_kg / scenario.object.mass_kg
        assert MASS_SCALE[0] <= ratio <= MASS_SCALE[1] and ratio != 1.0
        assert v.object.inertia == solid_box_inertia(v.object.size, v.object.mass_kg)
        for axis in range(2):
            assert abs(v.object.com_offset[axis]) <= COM_LIMIT * v.object.size[axis] / 2 + 1e-12
        for before, after in zip(scenario.terrain, v.terrain, strict=True):
            assert before.region == after.region
            assert FRICTION_SCALE[0] <= after.friction / before.friction <= FRICTION_SCALE[1]
        assert all(a.friction != b.friction for a, b in zip(scenario.terrain, v.terrain, strict=True))
        assert len(v.events) == len(scenario.events)
        assert all(a.mass_kg != b.mass_kg for a, b in zip(scenario.events, v.events, strict=True))
        for before, after in zip(scenario.robots, v.robots, strict=True):
            assert max(abs(a - b) for a, b in zip(before.start[:2], after.start[:2], strict=True)) <= START_M


def test_the_same_scenario_and_seed_give_the_same_variant_and_other_seeds_differ() -> None:
    scenario = load_scenario(builtin_path("heavy_join"))
    assert variant(scenario, 4) == variant(scenario, 4)
    assert variant(scenario, 4).object.mass_kg != variant(scenario, 5).object.mass_kg


def test_a_variant_written_as_toml_reads_back_equal() -> None:
    v = variant(load_scenario(builtin_path("terrain_transition")), 2)
    assert parse_scenario(tomllib.loads(scenario_toml(v))) == v


@pytest.mark.parametrize("k", [-1, 1.5, True])
def test_a_variant_number_that_is_not_a_non_negative_integer_is_refused(k: object) -> None:
    with pytest.raises(FieldError, match="k must be an integer >= 0"):
        variant(load_scenario(builtin_path("adaptive_drop")), k)  # type: ignore[arg-type]
