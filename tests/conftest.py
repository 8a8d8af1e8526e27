"""Shared test helpers: free loopback ports, mission files, the CLI as a real process."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from eaauvs import Registry

REPO = Path(__file__).resolve().parent.parent
MISSIONS = REPO / "missions"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


def run_cli(*args: str, timeout: float = 120, env: dict[str, str] | None = None,
            cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """Run ``python -m eaauvs ARGS`` as a real process and capture its output."""
    full_env = dict(os.environ)
    if env:
        full_env.update(env)
    return subprocess.run([sys.executable, "-m", "eaauvs", *args], capture_output=True, text=True,
                          timeout=timeout, env=full_env, cwd=cwd or REPO, stdin=subprocess.DEVNULL)


@pytest.fixture(scope="session")
def registry() -> Registry:
    return Registry.from_entry_points()


@pytest.fixture
def write_mission(tmp_path: Path):
    def write(text: str, name: str = "mission.yaml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text).lstrip("\n"))
        return path
    return write
