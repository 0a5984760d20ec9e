"""Every wall-clock limit of the team, in one place: the processes' flags default to these.

A lockstep run depends on no wall clock for its numbers; these only say how long one process waits for
another before it goes on without it. Each is a bound on waiting for something that may never come, never
on something that is known to be on its way: a live agent that has asked to be spawned waits as long as the
simulator is alive (``robot_agent.node``), and the simulator waits for a participant whose liveliness token
it holds (``simulator.startup``). See docs/architecture.md, "Timeouts".
"""

from __future__ import annotations

TICK_DEADLINE_S = 2.0
"""lockstep: how long the simulator waits for a participant's answer to one tick (``--deadline``)"""
WORKING_PERIOD_S = 0.5
"""lockstep: how often a participant still computing its answer to a tick says so (``Working``); well
inside ``TICK_DEADLINE_S``, so that one late message does not cost the tick"""
MAX_WORKING_S = 600.0
"""lockstep: the longest a tick waits for a participant that keeps saying it is working on its answer,
counted from the tick; a bound on a participant stuck in a computation that never ends, far above any
plan's (seconds)"""
MAX_MISSES = 3
"""lockstep: missed deadlines in a row before a participant is dropped from the barrier (``--max-misses``)"""
STARTUP_GRACE_S = 60.0
"""the simulator's start: how long it waits for an expected participant that has never shown a liveliness
token, counted from the last time the start-up moved on (a participant appeared, asked, or went). A start-up
that keeps moving, however slowly, is never cut short (``--startup-timeout``)"""
JOIN_GRACE_S = 30.0
"""a join the scenario schedules mid-run: how long the run waits at that step for a robot with no liveliness
token to ask (``--join-timeout``); a robot whose agent is alive is waited for"""
WORLD_WAIT_S = 60.0
"""an agent or the coordinator: how long it looks for a simulator before giving up (``--wait-timeout``)"""
INPUT_TIMEOUT_S = 10.0
"""a lockstep participant: how long it waits for an input a tick promises (a state, the allocation the tick
names, a report) before acting without it. Long: the simulator waits for it meanwhile, and acting without
the input would make the run depend on the machine's load"""
SIMULATOR_GONE_GRACE_S = 0.25
"""how long a participant waits, once the simulator's token is gone, before it wakes its loop: a clean end
announces itself with run_end first, which may still be on its way on another thread"""
