"""The A1 agent's kernels one by one: instructions and CPU time per tick, numpy forms against plain floats.

    mkdir /tmp/numpy_tree && git archive 653fbae | tar -x -C /tmp/numpy_tree    # the numpy kernels
    python scripts/agent_cost.py record /tmp/push.pkl
    python scripts/kernel_cost.py capture /tmp/push.pkl /tmp/calls.pkl --tree /tmp/numpy_tree
    valgrind --tool=callgrind --callgrind-out-file=/tmp/k.%p \\
        python scripts/kernel_cost.py run /tmp/calls.pkl --tree /tmp/numpy_tree --repeat 0
    python scripts/kernel_cost.py run /tmp/calls.pkl --tree .             # CPU times; --numba: numba's

``capture`` replays ticks 1500-2100 of the recorded push through the given tree's behaviour and keeps every
kernel call's arguments. ``run`` calls each kernel of the given tree on them (``--numba``: the numba
candidates below instead, if numba is installed), once to warm up, then once between two callgrind marks
(``scripts/agent_cost.py``: each dump's name is the kernel's), then prints the CPU time per tick (best of
``--repeat`` runs; 0 for none, under valgrind). The arguments are the numpy tree's; the float kernels are
called the way ``Locomotion`` calls them.
"""

from __future__ import annotations

import argparse
import copy
import math
import pickle
import sys
import timeit
from collections.abc import Callable
from pathlib import Path

import numpy as np

FIRST, LAST = 1500, 2100


def capture(recording: Path, out: Path) -> None:
    """Keep the arguments of each kernel call over ticks FIRST..LAST of the numpy tree's behaviour."""
    import robot_agent.a1.controller as controller
    import robot_agent.a1.locomotion as locomotion
    from robot_agent.a1.behaviour import A1Behaviour
    from robot_agent.a1.friction import FrictionBelief
    from robot_agent.a1.gait import Gait
    from robot_agent.a1.kinematics import RobotModel
    from robot_agent.a1.mpc import ConvexMpc

    names = ("leg_command", "foothold", "swing_point", "contact_target", "friction", "model", "condensed",
             "kinematics", "gait")  # fmt: skip
    calls: dict[str, list] = {k: [] for k in names}
    recording_on = [False]

    def keep(name: str, f: Callable, self_too: bool = False) -> Callable:
        def wrapped(*args: object) -> object:
            if recording_on[0]:
                calls[name].append(copy.deepcopy(args if self_too else args[1:]) if name != "gait" else args)
            return f(*args)

        return wrapped

    for module, name in ((locomotion, "leg_command"), (locomotion, "foothold"), (locomotion, "swing_point"),
                         (controller, "contact_target")):  # fmt: skip
        f = getattr(module, name)
        setattr(module, name, lambda *a, _f=f, _n=name: keep(_n, _f, self_too=True)(*a))
    FrictionBelief.update = keep("friction", FrictionBelief.update, self_too=True)
    ConvexMpc.solve = keep("model", ConvexMpc.solve)
    ConvexMpc.condensed = keep("condensed", ConvexMpc.condensed)
    RobotModel.update = keep("kinematics", RobotModel.update)
    Gait.state = keep("gait", Gait.state, self_too=True)
    info, reply, allocation, dt_s, ticks = pickle.loads(recording.read_bytes())
    behaviour = A1Behaviour(info, reply)
    for step, (state, obj) in enumerate(ticks[:LAST]):
        recording_on[0] = step >= FIRST
        behaviour.update(state, obj, allocation, dt_s)
    out.write_bytes(pickle.dumps(calls))
    print({k: len(v) for k, v in calls.items()})


def kernels(calls: dict[str, list], floats: bool) -> dict[str, Callable[[], None]]:
    """Each kernel over its captured calls, in the tree on sys.path (``floats``: it has the float forms)."""
    from robot_agent import modes
    from robot_agent.a1 import leg_control, mpc, swing
    from robot_agent.a1.kinematics import RobotModel

    def leg() -> None:
        for args in calls["leg_command"]:
            leg_control.leg_command(*args)

    def swing_targets() -> None:
        for (base, yaw, nominal, v, v_des, rate, _, stance_s, h, prm), (lift, _, s, swing_s, height) in zip(
            calls["foothold"], calls["swing_point"], strict=True
        ):
            if not floats:
                target = lift.copy()
                t_td = (1.0 - s) * swing_s
                target[:, :2] = swing.foothold(base, yaw, nominal, v, v_des, rate, t_td, stance_s, h, prm)
                swing.swing_point(lift, target, s, swing_s, height)
                continue
            lift_l, s_l, base_l = lift.tolist(), s.tolist(), base.tolist()
            v_l, vd_l = v.tolist(), v_des.tolist()
            for leg_i in range(4):
                if s_l[leg_i] > 0.0:
                    x, y = swing.foothold(base_l, yaw, nominal[leg_i], v_l, vd_l, rate,
                                          (1.0 - s_l[leg_i]) * swing_s, stance_s, h, prm)  # fmt: skip
                    swing.swing_point(lift_l[leg_i], (x, y, lift_l[leg_i][2]), s_l[leg_i], swing_s, height)

    def target() -> None:
        for args in calls["contact_target"]:
            modes.contact_target(*args).offsets(np.array([0.1, 0.2]), 0.3)

    def friction() -> None:
        for belief, *args in calls["friction"]:
            copy.copy(belief).update(*args)

    def model() -> None:
        for x0, _, _, r_feet, inertia, mass in calls["model"]:
            a, b = mpc.continuous_model(float(x0[2]), inertia, r_feet, mass)
            mpc.discretise(a, b, 0.04)

    convex = mpc.ConvexMpc()

    def condensed() -> None:
        for args in calls["condensed"]:
            convex.condensed(*args)

    robot = RobotModel()

    def kinematics() -> None:
        for args in calls["kinematics"]:
            robot.update(*args)

    def gait() -> None:
        for g, t_s in calls["gait"]:
            g.state(t_s)

    return {"leg_command": leg, "swing targets": swing_targets, "contact_target + offsets": target,
            "friction.update": friction, "mpc model + discretise": model, "mpc condensed": condensed,
            "kinematics update": kinematics, "gait.state": gait}  # fmt: skip


def numba_kernels(calls: dict[str, list]) -> dict[str, Callable[[], None]]:
    """The leg command and the swing targets as numba functions (cache=True), called like the float ones."""
    import numba

    @numba.njit(cache=True)
    def leg_kernel(stance, forces, foot_pos, foot_vel, pos_des, vel_des, jac, bias, dq, damping, kp, kd,
                   swing_kd, stance_kd):  # fmt: skip
        tau, dq_des, kd_out = np.empty(12), np.zeros(12), np.full(12, stance_kd)
        f = np.empty(3)
        r = np.empty(3)
        for i in range(4):
            for a in range(3):
                f[a] = (
                    -forces[i, a]
                    if stance[i]
                    else (kp[a] * (pos_des[i, a] - foot_pos[i, a]) + kd[a] * (vel_des[i, a] - foot_vel[i, a]))
                )
            for a in range(3):
                s = bias[i, a] + damping[3 * i + a] * dq[3 * i + a]
                for b in range(3):
                    s += jac[i, b, a] * f[b]
                tau[3 * i + a] = s
            if stance[i] or stance.all():
                continue
            for a in range(3):
                s = vel_des[i, a] - foot_vel[i, a]
                for b in range(3):
                    s += jac[i, a, b] * dq[3 * i + b]
                r[a] = s
            j00, j01, j02 = jac[i, 0, 0], jac[i, 0, 1], jac[i, 0, 2]
            j10, j11, j12 = jac[i, 1, 0], jac[i, 1, 1], jac[i, 1, 2]
            j20, j21, j22 = jac[i, 2, 0], jac[i, 2, 1], jac[i, 2, 2]
            c0, c1, c2 = j11 * j22 - j12 * j21, j12 * j20 - j10 * j22, j10 * j21 - j11 * j20
            inv_det = 1.0 / (j00 * c0 + j01 * c1 + j02 * c2)  # J^-1 = adj(J) / det(J), as the float kernel
            dq_des[3 * i] = (
                c0 * r[0] + (j02 * j21 - j01 * j22) * r[1] + (j01 * j12 - j02 * j11) * r[2]
            ) * inv_det
            dq_des[3 * i + 1] = (
                c1 * r[0] + (j00 * j22 - j02 * j20) * r[1] + (j02 * j10 - j00 * j12) * r[2]
            ) * inv_det
            dq_des[3 * i + 2] = (
                c2 * r[0] + (j01 * j20 - j00 * j21) * r[1] + (j00 * j11 - j01 * j10) * r[2]
            ) * inv_det
            kd_out[3 * i : 3 * i + 3] = swing_kd
        return tau, dq_des, kd_out

    @numba.njit(cache=True)
    def swing_kernel(progress, base, yaw, nominal, v, v_des, rate, swing_s, stance_s, h, k, limit, height,
                     lift):  # fmt: skip
        pos, vel = lift.copy(), np.zeros((4, 3))
        lean = 0.5 * math.sqrt(h / 9.81) * rate
        off_x = min(max(0.5 * stance_s * v[0] + k * (v[0] - v_des[0]) + lean * v[1], -limit), limit)
        off_y = min(max(0.5 * stance_s * v[1] + k * (v[1] - v_des[1]) - lean * v[0], -limit), limit)
        for leg in range(4):
            s = min(max(progress[leg], 0.0), 1.0)
            if s <= 0.0:
                continue
            t_td = (1.0 - s) * swing_s
            heading = yaw + rate * (t_td + 0.5 * stance_s)
            c, sn = math.cos(heading), math.sin(heading)
            x = c * nominal[leg, 0] - sn * nominal[leg, 1] + base[0] + v_des[0] * t_td + off_x
            y = sn * nominal[leg, 0] + c * nominal[leg, 1] + base[1] + v_des[1] * t_td + off_y
            u = 1.0 - s
            b, db = s * s * (3.0 - 2.0 * s), 6.0 * s * u / swing_s
            a = lift[leg]
            pos[leg, 0], pos[leg, 1] = a[0] + b * (x - a[0]), a[1] + b * (y - a[1])
            pos[leg, 2] = a[2] + height * 64.0 * (s * u) ** 3
            vel[leg, 0], vel[leg, 1] = db * (x - a[0]), db * (y - a[1])
            vel[leg, 2] = height * 192.0 * (s * u) ** 2 * (1.0 - 2.0 * s) / swing_s
        return pos, vel

    def leg() -> None:
        for stance, forces, p, v, p_des, v_des, jac, bias, _, dq, damping, gains in calls["leg_command"]:
            leg_kernel(stance, forces, p, v, p_des, v_des, jac, bias, dq, damping, np.asarray(gains.swing_kp),
                       np.asarray(gains.swing_kd), gains.swing_joint_kd, gains.stance_joint_kd)  # fmt: skip

    def swing_targets() -> None:
        for (base, yaw, nominal, v, v_des, rate, _, stance_s, h, prm), (lift, _, s, swing_s, height) in zip(
            calls["foothold"], calls["swing_point"], strict=True
        ):
            swing_kernel(s, base, yaw, nominal, v, v_des, rate, swing_s, stance_s, h, prm.raibert_gain,
                         prm.max_offset_m, height, lift)  # fmt: skip

    return {"leg_command (numba)": leg, "swing targets (numba)": swing_targets}


def run(calls_path: Path, floats: bool, use_numba: bool, repeat: int) -> None:
    sys.path.insert(0, str(Path(__file__).parent))
    from agent_cost import callgrind_mark

    calls = pickle.loads(calls_path.read_bytes())
    segments = numba_kernels(calls) if use_numba else kernels(calls, floats)
    for f in segments.values():
        f()  # warm-up: first calls, the JIT
    mark = callgrind_mark()
    if mark is not None:
        mark.mark(b"setup")
    for name, f in segments.items():
        f()
        if mark is not None:
            mark.mark(name.encode())
    for name, f in segments.items() if repeat > 0 else ():
        best = min(timeit.repeat(f, number=1, repeat=repeat))
        print(f"{name}: {1e6 * best / (LAST - FIRST):.1f} us per tick")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    cap = sub.add_parser("capture")
    cap.add_argument("recording", type=Path)
    cap.add_argument("out", type=Path)
    rn = sub.add_parser("run")
    rn.add_argument("calls", type=Path)
    rn.add_argument("--numba", action="store_true")
    rn.add_argument(
        "--repeat", type=int, default=7, help="CPU timing: best of this many (0: none, e.g. under valgrind)"
    )
    for p in (cap, rn):
        p.add_argument("--tree", type=Path, required=True, help="the source tree whose kernels to import")
    args = parser.parse_args()
    sys.path.insert(0, str(args.tree.resolve()))
    if args.verb == "capture":
        capture(args.recording, args.out)
    else:
        from robot_agent.a1 import swing

        floats = "Sequence" in swing.foothold.__annotations__.get("base_xy", "")
        run(args.calls, floats, args.numba, args.repeat)


if __name__ == "__main__":
    main()
