"""Level 2: the allocation QP (eq. 20, lifted) on feasible and infeasible wrenches, and its bounds."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from coordinator.allocation import AllocationWeights, Allocator, ContactSite, achieved_wrench
from protocol.geometry import face

FOOTPRINT = (-0.5, 0.5, -0.3, 0.3)
RNG = np.random.default_rng(3)


def _site(
    robot_id: str, name: str, nominal: float, in_contact: bool = True, limit: float = 40.0
) -> ContactSite:
    f = face(FOOTPRINT, name)
    room = f.half_length_m - 0.05
    return ContactSite(robot_id, name, f.point(nominal), f.normal, f.tangent, -room - nominal, room - nominal,
                       limit, in_contact)  # fmt: skip


TEAMS = {
    2: [_site("r1", "-x", -0.15), _site("r2", "+y", 0.0)],
    3: [_site("r1", "-x", -0.15), _site("r2", "-x", 0.15), _site("r3", "-y", 0.1)],
    6: [_site(f"r{i}", name, off) for i, (name, off) in enumerate(
        [("-x", -0.1), ("-x", 0.1), ("+x", 0.0), ("-y", -0.2), ("-y", 0.2), ("+y", 0.0)])],
}  # fmt: skip


def _solver_forces(allocator: Allocator, sites: list[ContactSite]) -> np.ndarray:
    """The forces as the QP solver returned them at the last solve, before ``allocate`` puts them into their
    windows (the last rounding of the solver's tolerance): (n,), 0 for the sites the QP left out. Bounds are
    checked on these, so a bound missing from the QP cannot hide behind that rounding."""
    in_qp = [i for i, s in enumerate(sites) if s.in_contact and s.force_limit_n > 0]
    raw = np.zeros(len(sites))
    raw[in_qp] = allocator._qp.results.x[: len(in_qp)]  # x = [F (n), ...]
    return raw


def _check_bounds(sites: list[ContactSite], result, allocator: Allocator) -> None:
    raw = _solver_forces(allocator, sites)
    for site, f, f_raw, d in zip(sites, result.force_n, raw, result.offset_m, strict=True):
        assert -1e-9 <= f <= site.force_limit_n + 1e-9
        assert site.force_min_n - 1e-6 <= f_raw <= site.force_limit_n + 1e-6
        assert site.offset_lo_m - 1e-9 <= d <= site.offset_hi_m + 1e-9
        if not site.in_contact:
            assert f == 0.0


@pytest.mark.parametrize("size", sorted(TEAMS))
@pytest.mark.parametrize("trial", range(15))
def test_feasible_wrench_is_achieved_within_bounds(size: int, trial: int) -> None:
    sites = TEAMS[size]
    forces = RNG.uniform(0.0, 35.0, size)
    offsets = np.array([RNG.uniform(s.offset_lo_m, s.offset_hi_m) for s in sites])
    wrench = achieved_wrench(sites, forces, offsets)
    allocator = Allocator()
    result = allocator.allocate(sites, wrench, np.zeros(size), np.zeros(size))
    # the slack is weighted, not infinite: a feasible wrench comes out to well under a millinewton
    np.testing.assert_allclose(result.achieved_wrench, wrench, atol=1e-4)
    np.testing.assert_allclose(result.residual, 0.0, atol=1e-4)
    _check_bounds(sites, result, allocator)


def test_a_pull_cannot_be_produced_and_the_residual_is_the_whole_wrench() -> None:
    sites = [_site("r1", "-x", 0.0)]  # can only push +x
    result = Allocator().allocate(sites, np.array([-20.0, 0.0, 0.0]), np.zeros(1), np.zeros(1))
    assert result.force_n[0] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(result.residual, [-20.0, 0.0, 0.0], atol=1e-6)


def test_unreachable_lateral_force_leaves_the_least_squares_residual() -> None:
    sites = [_site("r1", "-x", -0.15), _site("r2", "-x", 0.15)]
    allocator = Allocator()
    result = allocator.allocate(sites, np.array([30.0, 12.0, 0.5]), np.zeros(2), np.zeros(2))
    # pushes along +x cannot make any y force: the best is to get x and the moment exactly, leave y
    np.testing.assert_allclose(result.residual, [0.0, 12.0, 0.0], atol=1e-5)
    _check_bounds(sites, result, allocator)


@pytest.mark.parametrize("fixed_offset_m", [None, np.zeros(2)])
def test_force_limits_make_the_residual_the_least_squares_one(fixed_offset_m) -> None:
    sites = [_site("r1", "-x", -0.15, limit=10.0), _site("r2", "-x", 0.15, limit=10.0)]
    allocator = Allocator()
    result = allocator.allocate(sites, np.array([50.0, 0.0, 0.0]), np.zeros(2), np.zeros(2), fixed_offset_m)
    np.testing.assert_allclose(result.force_n, [10.0, 10.0], atol=1e-5)
    np.testing.assert_allclose(_solver_forces(allocator, sites), [10.0, 10.0], atol=1e-5)
    np.testing.assert_allclose(result.residual, [30.0, 0.0, 0.0], atol=1e-4)
    _check_bounds(sites, result, allocator)


def test_at_their_force_limits_the_robots_move_their_contacts_to_still_give_the_whole_moment() -> None:
    sites = [_site("r1", "-x", -0.15, limit=10.0), _site("r2", "-x", 0.15, limit=14.0)]
    allocator = Allocator()
    result = allocator.allocate(sites, np.array([50.0, 0.0, 0.5]), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(result.residual[2], 0.0, atol=1e-4)
    np.testing.assert_allclose(result.residual[0], 50.0 - result.force_n.sum(), atol=1e-4)
    assert result.residual[0] > 25.0
    _check_bounds(sites, result, allocator)


def test_robots_out_of_contact_get_exactly_zero_and_keep_their_offset() -> None:
    sites = [_site("r1", "-x", -0.15), _site("r2", "-x", 0.15, in_contact=False)]
    result = Allocator().allocate(sites, np.array([20.0, 0.0, -1.0]), np.zeros(2), np.array([0.0, 0.07]))
    assert result.force_n[1] == 0.0
    assert result.offset_m[1] == 0.07
    assert result.force_n[0] > 0


def test_nobody_in_contact_gives_zero_forces_and_the_whole_residual() -> None:
    sites = [_site("r1", "-x", 0.0, in_contact=False)]
    result = Allocator().allocate(sites, np.array([5.0, 0.0, 0.0]), np.zeros(1), np.zeros(1))
    assert result.force_n.tolist() == [0.0] and result.status == "no robot in contact"
    np.testing.assert_allclose(result.residual, [5.0, 0.0, 0.0])


def test_an_empty_team_is_not_an_error() -> None:
    result = Allocator().allocate([], np.array([5.0, 1.0, 0.0]), np.zeros(0), np.zeros(0))
    assert result.force_n.shape == (0,)


def test_fixed_offsets_are_kept_and_only_forces_are_chosen() -> None:
    sites = [_site("r1", "-x", -0.15), _site("r2", "-x", 0.15)]
    result = Allocator().allocate(sites, np.array([20.0, 0.0, 0.0]), np.zeros(2), np.zeros(2),
                                  fixed_offset_m=np.array([0.05, 0.05]))  # fmt: skip
    np.testing.assert_array_equal(result.offset_m, [0.05, 0.05])
    np.testing.assert_allclose(result.achieved_wrench, [20.0, 0.0, 0.0], atol=1e-5)


def test_warm_started_solutions_follow_a_changing_wrench() -> None:
    sites, allocator = TEAMS[3], Allocator()
    force, offset = np.zeros(3), np.zeros(3)
    for k in range(50):
        wrench = np.array([30.0 + k * 0.2, 5.0, 0.5 * np.sin(k / 10)])
        result = allocator.allocate(sites, wrench, force, offset)
        force, offset = result.force_n, result.offset_m
        np.testing.assert_allclose(result.residual, 0.0, atol=1e-4)


@pytest.mark.parametrize("asked_n", [500.0, 2000.0, 1e4])
def test_a_wrench_far_out_of_reach_still_solves_and_gives_every_robot_its_most(asked_n: float) -> None:
    # a team of two at their limit and one just joined (its rate window still [0, 4] N), asked far more than
    # they can give: every robot gets the top of its window, warm-started or not
    at_limit = [
        replace(_site(rid, "-x", at, limit=36.0), force_min_n=32.0) for rid, at in (("r1", -0.3), ("r2", 0.3))
    ]
    sites = [*at_limit, _site("r3", "-x", 0.0, limit=4.0)]
    allocator, previous = Allocator(), np.array([36.0, 36.0, 0.0])
    for _ in range(3):
        result = allocator.allocate(sites, np.array([asked_n, 0.0, 0.0]), previous, np.zeros(3))
        assert result.solved, result.status
        np.testing.assert_allclose(result.force_n, [36.0, 36.0, 4.0], atol=1e-4)
        _check_bounds(sites, result, allocator)


def test_non_finite_wrench_is_refused_naming_it() -> None:
    with pytest.raises(ValueError, match="wrench_body: must be finite"):
        Allocator().allocate(TEAMS[2], np.array([np.nan, 0.0, 0.0]), np.zeros(2), np.zeros(2))


def test_negative_weight_is_refused() -> None:
    with pytest.raises(ValueError, match="gamma2: must be a finite number >= 0"):
        AllocationWeights(gamma2=-1.0)


def test_a_warm_start_that_fails_is_retried_cold_before_anything_is_held(monkeypatch) -> None:
    # proxsuite, warm-started, now and then calls this always-feasible QP primal infeasible; the cold retry
    # must answer instead
    sites, allocator = TEAMS[3], Allocator()
    first = allocator.allocate(sites, np.array([30.0, 5.0, 0.5]), np.zeros(3), np.zeros(3))
    solve, warm = Allocator._solve, []

    def warm_starts_fail(self, *args):
        warm.append(self._qp is not None)
        force, offset, status = solve(self, *args)
        return force, offset, "PROXQP_PRIMAL_INFEASIBLE" if warm[-1] else status

    monkeypatch.setattr(Allocator, "_solve", warm_starts_fail)
    result = allocator.allocate(sites, np.array([31.0, 5.0, 0.5]), first.force_n, first.offset_m)
    assert warm == [True, False] and result.solved
    np.testing.assert_allclose(result.residual, 0.0, atol=1e-4)


def test_an_allocator_given_new_weights_solves_with_them() -> None:
    sites, wrench = TEAMS[3], np.array([30.0, 5.0, 1.0])
    previous = np.array([10.0, 0.0, 5.0]), np.zeros(3)
    heavy = AllocationWeights(gamma3=10.0, slack=1e3)  # both held in the fixed entries of its matrices
    allocator = Allocator()
    allocator.allocate(sites, wrench, *previous)  # builds its matrices with the default weights
    allocator.weights = heavy
    allocator._qp = None  # a cold start, as a fresh allocator makes
    again = allocator.allocate(sites, wrench, *previous)
    fresh = Allocator(heavy).allocate(sites, wrench, *previous)
    np.testing.assert_array_equal(again.force_n, fresh.force_n)
    assert not np.allclose(fresh.force_n, Allocator().allocate(sites, wrench, *previous).force_n, atol=1e-3)
