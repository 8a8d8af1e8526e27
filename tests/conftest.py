"""Shared test helpers: free loopback ports, mission files, the CLI as a real process."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from pydantic import ValidationError

from eaauvs import Registry

REPO = Path(__file__).resolve().parent.parent
MISSIONS = REPO / "missions"


@dataclass
class Fault:
    """A sensor fault as the plant's ``build_sensors`` takes it (the fields of a mission's FaultSpec)."""

    sensor: str
    type: str
    start: float
    end: float | None = None
    magnitude: float = 0.0
    channel: str | None = None


def bits(v: Any) -> Any:
    """A value with every float replaced by its hex form: equal exactly when equal to the bit (-0.0 is not 0.0)."""
    if isinstance(v, float):
        return ("float", v.hex())
    if isinstance(v, (tuple, list)):
        return (type(v).__name__, tuple(bits(a) for a in v))
    if isinstance(v, dict):
        return {k: bits(a) for k, a in v.items()}
    return (type(v).__name__, v)


def refusal(exc: ValidationError) -> str:
    """What a ValidationError says, comparable (a NaN input is not equal to itself, its repr is)."""
    return repr(exc.errors(include_url=False))


#: the ports this process has handed out: a port is never given to two tests, so a Zenoh session still
#: retrying an earlier test's endpoint cannot join a later test's vehicle
_HANDED_OUT: set[int] = set()
#: each xdist worker takes its ports from a range of its own, below Linux's ephemeral range (32768-60999)
#: where the missions' own `tcp/127.0.0.1:0` listeners get theirs
_WORKER = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw") or 0)
_FIRST, _SPAN = 20000, 1500


def free_port() -> int:
    lo = _FIRST + (_WORKER % 8) * _SPAN
    for port in range(lo, lo + _SPAN):
        if port in _HANDED_OUT:
            continue
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        _HANDED_OUT.add(port)
        return port
    raise RuntimeError(f"no free port left in {lo}-{lo + _SPAN - 1}")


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


@pytest.fixture(scope="session")
def keys(tmp_path_factory) -> Path:
    """A directory of keys as ``eaauvs keys init`` makes them: a CA, the vehicle's, operator's and viewer's
    TLS certificates and keys, and their Ed25519 command-signing keys."""
    from eaauvs._pki import init_keys

    directory = tmp_path_factory.mktemp("keys")
    init_keys(directory)
    return directory


@pytest.fixture
def write_mission(tmp_path: Path):
    def write(text: str, name: str = "mission.yaml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text).lstrip("\n"))
        return path
    return write


def shared_dir(tmp_path_factory: pytest.TempPathFactory, name: str) -> Path:
    """A directory of this test session's, shared by pytest-xdist's workers (pytest-of-<user>/pytest-<n>/NAME)."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    shared = base / name
    shared.mkdir(exist_ok=True)
    return shared


#: one mission of each vehicle type with its agents: what runs them compiles every kernel the shipped missions use
WARM_UP_MISSIONS = ("torpedo-survey", "remus100-depth-heading", "hull-inspection", "openrov-station-keeping")


@pytest.fixture(scope="session")
def warm_kernels(tmp_path_factory) -> None:
    """numba's cache holds every kernel the shipped missions use, before a wall-clock test starts its clock.

    A cold cache (a fresh clone, an edited kernel) compiles a vehicle's kernels at its first tick and an
    estimator's at its first sample, 10 to 40 s, more while the other workers compile theirs: a wall-clock
    test would spend its waits on the compiler. One short simulated run of each vehicle type, once per
    session across xdist's workers (the others wait on the lock), compiles and caches them.
    """
    import fcntl

    shared = shared_dir(tmp_path_factory, "warm-kernels")
    with open(shared / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not (shared / "done").exists():
            for name in WARM_UP_MISSIONS:
                proc = run_cli("run", str(MISSIONS / f"{name}.yaml"), "--until", "2", "--listen", endpoint(),
                               "--no-progress", timeout=600)
                assert proc.returncode in (0, 1), proc.stdout + proc.stderr  # its criteria are for the whole run
            (shared / "done").write_text("")


@pytest.fixture(scope="session")
def shipped_run(tmp_path_factory):
    """Run a shipped mission through the CLI once per test session: (result JSON, recording path).

    The generic every-mission test and the mission-specific tests share the run, so each mission in
    ``missions/`` costs its simulation once, also across pytest-xdist's workers: the run goes to the
    session's shared temporary directory, under a lock per mission, and a worker that asks second reads it.
    """
    import fcntl
    import json

    shared = shared_dir(tmp_path_factory, "shipped-runs")

    def run(name: str) -> tuple[dict, Path]:
        record, result = shared / f"{name}.mcap", shared / f"{name}.json"
        with open(shared / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
            if not result.exists():
                proc = run_cli("run", str(MISSIONS / f"{name}.yaml"), "--listen", endpoint(), "--record",
                               str(record), "--json", "--no-progress", timeout=600)
                assert proc.returncode in (0, 1), proc.stdout + proc.stderr
                json.loads(proc.stdout)  # whole before it is shared
                result.write_text(proc.stdout)
        return json.loads(result.read_text()), record
    return run


def run_missions_in_parallel(paths: dict[str, Path], tmp: Path, timeout: float = 280) -> dict[str, tuple[Path, str]]:
    """Run several missions through the CLI at once (the suite's machine has two cores): name -> (recording,
    the JSON summary printed). Every one must exit 0; a failure names the mission with its output."""
    procs = {}
    for name, path in paths.items():
        record = tmp / f"{name}.mcap"
        cmd = [sys.executable, "-m", "eaauvs", "run", str(path), "--listen", endpoint(), "--record", str(record),
               "--json", "--no-progress"]
        procs[name] = (record, subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                                stdin=subprocess.DEVNULL, text=True))
    out = {}
    try:
        for name, (record, proc) in procs.items():
            stdout, stderr = proc.communicate(timeout=timeout)
            assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{stdout}\n{stderr}"
            out[name] = (record, stdout)
    finally:
        for _, proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return out
