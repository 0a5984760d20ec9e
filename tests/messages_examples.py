"""One valid example of every message type, shared by the codec tests."""

from __future__ import annotations

from protocol.messages import (
    AgentStatus,
    Allocation,
    Message,
    ObjectState,
    ProcessStats,
    RobotAllocation,
    RobotCommand,
    RobotState,
    SpawnReply,
    SpawnRequest,
    StepDone,
    WorldEvent,
    WorldInfo,
    WorldTick,
)

EXAMPLES: dict[str, Message] = {
    "world_tick": WorldTick(step=12, sim_time_s=0.024, allocation_step=10),
    "object_state": ObjectState(step=12, sim_time_s=0.024, pose=(1.0, -0.5, 0.3), velocity=(0.1, 0.0, -0.02)),
    "robot_state": RobotState(
        robot_id="r1",
        step=12,
        sim_time_s=0.024,
        base_position=(0.0, 1.0, 0.27),
        base_quat=(1.0, 0.0, 0.0, 0.0),
        base_lin_vel=(0.1, 0.0, 0.0),
        base_ang_vel=(0.0, 0.0, 0.2),
        joint_q=(0.0, 0.9, -1.8),
        joint_dq=(0.0, 0.0, 0.0),
        joint_tau=(0.5, -2.0, 3.0),
        foot_force=(40.0, 0.0, 41.0, 0.0),
        plate_force=(-5.0, 0.0, 0.0),
    ),
    "robot_command": RobotCommand(
        robot_id="r1",
        step=12,
        command_token="ab" * 16,
        q=(0.0, 0.9, -1.8),
        dq=(0.0, 0.0, 0.0),
        kp=(20.0, 20.0, 20.0),
        kd=(0.5, 0.5, 0.5),
        tau=(0.0, 1.0, -1.0),
    ),
    "step_done": StepDone(participant_id="coordinator", step=12, allocation_step=10),
    "allocation": Allocation(
        step=10,
        sim_time_s=0.02,
        robots=(
            RobotAllocation(
                robot_id="r1",
                active=True,
                face="-x",
                force_n=12.5,
                direction_body=(1.0, 0.0),
                contact_point_body=(-0.5, 0.1),
                contact_offset_m=0.1,
            ),
            RobotAllocation(
                robot_id="r2",
                active=False,
                face="+y",
                force_n=0.0,
                direction_body=(0.0, -1.0),
                contact_point_body=(0.0, 0.3),
                contact_offset_m=0.0,
            ),
        ),
    ),
    "agent_status": AgentStatus(
        robot_id="r2",
        step=12,
        mode="push",
        in_contact=True,
        contact_point=(-0.5, 0.1),
        contact_normal=(1.0, 0.0),
        fallen=False,
    ),
    "spawn_request": SpawnRequest(
        robot_id="r3", kind="pusher", mjcf="<mujoco/>", initial_pose=(-2.0, 1.0, 0.0), at_step=0
    ),
    "spawn_reply": SpawnReply(
        robot_id="r3",
        accepted=True,
        reason="",
        step=3,
        command_token="cd" * 16,
        joint_names=("x", "y", "yaw"),
        torque_limits=(40.0, 40.0, 15.0),
    ),
    "world_info": WorldInfo(
        step=0,
        physics_dt_s=0.001,
        control_period_s=0.002,
        lockstep=True,
        footprint_about_p=(0.0, 1.0, -0.3, 0.3),
        object_height_m=0.4,
        robots=("r1", "r2"),
    ),
    "world_event": WorldEvent(
        step=5, sim_time_s=0.01, kind="robot_joined", subject="r3", detail="pusher spawned"
    ),
    "process_stats": ProcessStats(
        participant_id="simulator", step=100, names=("missed_deadlines",), values=(0.0,)
    ),
}
