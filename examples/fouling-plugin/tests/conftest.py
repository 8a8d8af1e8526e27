"""Run EAAUVS as a user would: ``python -m eaauvs ...`` in a separate process, headless."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
MISSION = ROOT / "missions" / "fouled-weld.yaml"


def eaauvs(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """``python -m eaauvs ARGS`` with this interpreter, its output captured."""
    return subprocess.run([sys.executable, "-m", "eaauvs", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, stdin=subprocess.DEVNULL)


def run_mission(path: Path = MISSION, *args: str) -> dict[str, Any]:
    """Run a mission on the simulated clock; return its JSON summary (status, criteria, agents, events)."""
    proc = eaauvs("run", str(path), "--json", "--no-progress", *args)
    assert proc.returncode in (0, 1), f"eaauvs run exited {proc.returncode}:\n{proc.stderr}"
    return json.loads(proc.stdout)


def failures(summary: dict[str, Any]) -> list[str]:
    """Why a mission did not succeed, for an assertion's message."""
    return summary["reasons"] + [f"{c['name']}: {c['detail']}" for c in summary["criteria"] if not c["passed"]]
