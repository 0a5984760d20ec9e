"""Spawn scheduling: robots join in id order whatever order they asked in, and races are settled at once."""

from __future__ import annotations

from protocol.messages import SpawnRequest
from simulator.spawns import SpawnQueue


def _request(robot_id: str, at_step: int = 0) -> SpawnRequest:
    return SpawnRequest(robot_id=robot_id, kind="pusher", mjcf="<mujoco/>", initial_pose=(0.0, 0.0, 0.0),
                        at_step=at_step)  # fmt: skip


def test_requests_due_go_in_robot_id_order_whatever_order_they_came_in() -> None:
    queue: SpawnQueue[str] = SpawnQueue({"r1": 0, "r2": 0, "r3": 0})
    for robot_id in ("r3", "r1", "r2"):
        queue.add(f"query-{robot_id}", _request(robot_id))
    assert [handle for handle, _ in queue.due(0)] == ["query-r1", "query-r2", "query-r3"]
    assert queue.due(0) == []  # they left the queue


def test_a_request_waits_for_its_step() -> None:
    queue: SpawnQueue[str] = SpawnQueue({"r1": 0, "r2": 500})
    queue.add("q1", _request("r1", 0))
    queue.add("q2", _request("r2", 500))
    assert [r.robot_id for _, r in queue.due(10)] == ["r1"]
    assert [r.robot_id for _, r in queue.due(500)] == ["r2"]


def test_the_requests_due_wait_until_every_robot_scheduled_by_then_has_asked() -> None:
    queue: SpawnQueue[str] = SpawnQueue({"r1": 0, "r2": 0, "late": 1000})
    queue.add("q2", _request("r2"))
    assert not queue.may_spawn(0, joined=set())
    assert queue.unrequested(0, joined=set()) == ["r1"]
    queue.add("q1", _request("r1"))
    assert queue.may_spawn(0, joined=set())  # the late robot is not waited for before its step


def test_robots_in_the_world_or_departed_are_not_expected_to_ask_again() -> None:
    queue: SpawnQueue[str] = SpawnQueue({"r1": 0, "r2": 0})
    assert queue.expected(0, joined={"r1", "r2"}) == []
    assert queue.may_spawn(0, joined={"r1", "r2"})


def test_two_requests_for_one_id_may_spawn_at_once_so_the_loser_is_refused_without_waiting() -> None:
    queue: SpawnQueue[str] = SpawnQueue({"r1": 0, "r2": 0})
    queue.add("replica-a", _request("r1"))
    queue.add("replica-b", _request("r1"))
    assert queue.contested()
    assert queue.may_spawn(0, joined=set())  # r2 has not asked, but the race is settled now


def test_a_robot_given_up_on_is_no_longer_waited_for() -> None:
    queue: SpawnQueue[str] = SpawnQueue({"r1": 0, "r2": 0})
    queue.add("q1", _request("r1"))
    queue.give_up("r2")
    assert queue.may_spawn(0, joined=set())
    assert queue.expected(0, joined=set()) == ["r1"]


def test_a_robot_given_up_on_after_it_asked_leaves_the_queue_and_is_never_spawned() -> None:
    queue: SpawnQueue[str] = SpawnQueue({"r1": 0, "r2": 0})
    queue.add("q1", _request("r1"))
    queue.add("q2", _request("r2"))
    assert [handle for handle, _ in queue.give_up("r2")] == ["q2"]  # answered with a refusal
    assert [r.robot_id for _, r in queue.due(0)] == ["r1"]
