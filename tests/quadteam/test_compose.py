"""compose.yaml: valid for Docker Compose, and run for real with podman (scripts/compose_smoke.sh)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.system

REPO = Path(__file__).resolve().parents[2]
SMOKE_TOOLS = ("podman", "runc", "debootstrap", "docker-compose")


def test_compose_file_is_valid_for_docker_compose() -> None:
    if shutil.which("docker-compose") is None:
        pytest.skip("docker-compose is not installed (Debian: apt-get install docker-compose)")
    result = subprocess.run(
        ["docker-compose", "-f", str(REPO / "compose.yaml"), "config", "-q"],
        capture_output=True, text=True, timeout=60, cwd=REPO,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr


def test_compose_runs_a_two_robot_scenario_with_podman(tmp_path: Path) -> None:
    if os.geteuid() != 0:
        pytest.skip("podman networks and the debootstrap base image need root")
    missing = [tool for tool in SMOKE_TOOLS if shutil.which(tool) is None]
    if missing:
        pytest.skip(f"not installed: {', '.join(missing)} (Debian: apt-get install {' '.join(SMOKE_TOOLS)})")
    result = subprocess.run(
        ["bash", str(REPO / "scripts" / "compose_smoke.sh"), str(tmp_path)],
        capture_output=True, text=True, timeout=1200, env={**os.environ, "PYTHON": sys.executable},
    )  # fmt: skip
    logs = (tmp_path / "compose.log").read_text() if (tmp_path / "compose.log").exists() else ""
    assert result.returncode == 0, f"{result.stdout[-3000:]}\n{result.stderr[-3000:]}\n{logs[-3000:]}"
    assert "compose smoke: OK: robots ['r1', 'r2', 'r3']" in result.stdout
