#!/usr/bin/env bash
# Run compose.yaml for real with podman: build the image, run a short two-robot scenario with
# `docker-compose up --scale agent=2`, add a third replica once the run has begun (`--scale agent=3`: it joins
# as an extra robot, r3), and check the report the recorder writes to the mounted results folder.
#
# Usage: scripts/compose_smoke.sh [WORKDIR]   (default: a new temporary folder; it keeps the results and logs)
# Needs root, podman, runc, debootstrap and docker-compose (Debian: apt-get install podman runc debootstrap
# docker-compose). Debian's docker-compose talks to podman's Docker API on a socket of its own; no Docker
# engine and no registry are needed (the python:3.11-slim base is built locally if missing, scripts/base_image.sh).
# Exit code 0 when the run succeeded and its report is right.
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-$(mktemp -d /tmp/quadteam-compose.XXXXXX)}
mkdir -p "$work/scenarios" "$work/results"
rm -f "$work/results/metrics.json" "$work/results/run.mcap"

# podman settings for these commands only: runc (crun fails on this kernel's cgroups), no default ulimits
printf '[containers]\ndefault_ulimits = []\n\n[engine]\nruntime = "runc"\n' >"$work/containers.conf"
export CONTAINERS_CONF="$work/containers.conf"

seconds() { date +%s.%N; }
elapsed() { python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" "$1" "$(seconds)"; }

t0=$(seconds)
bash "$repo/scripts/base_image.sh"
echo "base image: $(elapsed "$t0") s"

# podman's Docker-compatible API, for docker-compose
podman system service --time=0 "unix://$work/podman.sock" >"$work/podman-service.log" 2>&1 &
service_pid=$!
export DOCKER_HOST="unix://$work/podman.sock"
export COMPOSE_PROJECT_NAME=quadteam_smoke
export SCENARIO=/scenarios/smoke.toml SCENARIOS="$work/scenarios" RESULTS="$work/results" NAMESPACE=smoke
bash "$repo/scripts/make_secrets.sh" "$work/secrets"
export ZENOH_SECRETS="$work/secrets"
ROUTER_PORT=$(python3 -c "import socket; s = socket.socket(); s.bind(('127.0.0.1', 0)); print(s.getsockname()[1])")
export ROUTER_PORT
compose() { docker-compose --project-directory "$repo" -f "$repo/compose.yaml" "$@"; }

cleanup() {
    compose logs --no-color >"$work/compose.log" 2>&1 || true
    compose down --volumes --remove-orphans >/dev/null 2>&1 || true
    kill "$service_pid" 2>/dev/null || true
    wait "$service_pid" 2>/dev/null || true
    # if the API service was gone, remove what compose made with podman itself
    podman ps -aq --filter "label=com.docker.compose.project=$COMPOSE_PROJECT_NAME" | xargs -r podman rm -f >/dev/null
    podman network rm "${COMPOSE_PROJECT_NAME}_default" >/dev/null 2>&1 || true
}
trap cleanup EXIT

for _ in $(seq 50); do [ -S "$work/podman.sock" ] && break; sleep 0.1; done

# two robots, 10 s of simulated time (the third replica takes a few seconds to come up): r1 pushes from -x, r2 from -y (built by scenarios/box_world.py, with the
# Python that has the packages: $PYTHON, or python3 with the repository on its path)
PYTHONPATH="$repo${PYTHONPATH:+:$PYTHONPATH}" "${PYTHON:-python3}" - "$work/scenarios/smoke.toml" <<'PY'
import sys
from pathlib import Path

from protocol.scenario import RobotSpec
from scenarios.box_world import box_world, write_world

robots = [RobotSpec(id="r1", face="-x", offset_m=0.0, start=(-1.3, 0.0, 0.0), join_at_s=0.0),
          RobotSpec(id="r2", face="-y", offset_m=0.0, start=(0.0, -1.3, 1.5708), join_at_s=0.0)]
write_world(box_world("compose_smoke", 10.0, robots, path_x_m=0.8), Path(sys.argv[1]))
PY

t0=$(seconds)
compose build
echo "image build: $(elapsed "$t0") s"

t0=$(seconds)
compose up --detach --scale agent=2
recorder=$(compose ps -q recorder)
# a replica added while the team pushes
for _ in $(seq 1200); do compose logs --no-color simulator 2>/dev/null | grep -q ' started ' && break; sleep 0.1; done
sleep 1
compose up --detach --no-recreate --scale agent=3 agent
code=$(podman wait "$recorder")
echo "run: $(elapsed "$t0") s (recorder exit code $code)"
simulator_code=$(podman inspect --format '{{.State.ExitCode}}' "$(compose ps -q simulator)")

python3 - "$work/results" "$code" "$simulator_code" <<'PY'
import json
import sys
from pathlib import Path

results, recorder_code, simulator_code = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
problems = []
if recorder_code != 0 or simulator_code != 0:
    problems.append(f"exit codes: recorder {recorder_code}, simulator {simulator_code}")
metrics_path = results / "metrics.json"
if not metrics_path.is_file():
    sys.exit(f"compose smoke: FAILED: no {metrics_path} ({'; '.join(problems)})")
metrics = json.loads(metrics_path.read_text())
robots = sorted((r["id"], r["joined_at"]) for r in metrics["robots"])
if [r for r, _ in robots] != ["r1", "r2", "r3"] or robots[0][1] != 0.0 or robots[1][1] != 0.0:
    problems.append(f"robots: expected r1 and r2 joined at 0 and r3 later, got {robots}")
elif not 0.0 < robots[2][1] < 9.0:
    problems.append(f"r3: expected to join while the run went on, joined at {robots[2][1]} s")
if metrics["missed_deadlines"] or metrics["late_commands"]:
    problems.append(f"missed deadlines {metrics['missed_deadlines']}, late commands {metrics['late_commands']}")
if abs(metrics["sim_time_s"] - 10.0) > 0.003:
    problems.append(f"sim_time_s: expected 10.0, got {metrics['sim_time_s']}")
if (results / "run.mcap").stat().st_size < 10_000:
    problems.append("run.mcap: smaller than 10 kB")
if problems:
    sys.exit("compose smoke: FAILED: " + "; ".join(problems))
print(f"compose smoke: OK: robots {[r for r, _ in robots]} (r3 joined at {robots[2][1]} s), "
      f"{metrics['sim_time_s']} s simulated, "
      f"real-time factor {metrics['real_time_factor']:.2f}, report in {results}")
PY
