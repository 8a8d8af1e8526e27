"""A mission across processes on the wall clock: real node processes, real Zenoh on loopback.

``missions/openrov-two-nodes.yaml`` runs as two nodes: 'vehicle' (the plant, perception, the autopilot) and
'deck' (diagnostic, decision), peer to peer or through a router, on the wall clock. The tests synchronise on
the lines the processes print, never on sleeps.
"""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from eaauvs import MissionError, load_mission
from eaauvs._recording import summarize

from conftest import MISSIONS, REPO, endpoint, run_cli

# wall-clock missions: on a warm numba cache, one after another on one xdist worker
pytestmark = [pytest.mark.mission, pytest.mark.usefixtures("warm_kernels"), pytest.mark.xdist_group("wall_clock")]

MISSION = MISSIONS / "openrov-two-nodes.yaml"
STARTED = re.compile(r"^eaauvs: mission 'openrov-two-nodes' started \(wall clock\) on 2 nodes")
NODE_PID = re.compile(r"^eaauvs: node '([a-z]+)' started as pid (\d+)$")


class Process:
    """A CLI process whose standard error is read line by line, to wait on."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "eaauvs", *args], cwd=REPO, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.seen: list[str] = []
        self.pids: dict[str, int] = {}
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def wait_line(self, pattern: re.Pattern[str] | str, timeout: float = 60.0) -> str:
        """The first line (from here) matching ``pattern``; fails at the end of the output or of ``timeout``."""
        regex = re.compile(pattern) if isinstance(pattern, str) else pattern
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                pytest.fail(f"no line matching {regex.pattern!r} within {timeout} s; seen:\n" + "\n".join(self.seen))
            if line is None:
                pytest.fail(f"the output ended without a line matching {regex.pattern!r}; seen:\n"
                            + "\n".join(self.seen))
            self.seen.append(line)
            found = NODE_PID.match(line)
            if found:
                self.pids[found.group(1)] = int(found.group(2))
            if regex.search(line):
                return line

    def finish(self, timeout: float = 30.0) -> tuple[int, str]:
        """The exit status and the standard output (standard error stays with the reader)."""
        assert self.proc.stdout is not None
        out = self.proc.stdout.read()  # until the process closes it (the test's timeout bounds it)
        return self.proc.wait(timeout=timeout), out

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self.reader.join(timeout=10)
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def wait_gone(pid: int, timeout: float) -> bool:
    """Whether process ``pid`` (not a child of this one) has ended within ``timeout``: woken by its pidfd."""
    import select

    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True
    try:
        return bool(select.select([fd], [], [], timeout)[0])
    finally:
        os.close(fd)


@pytest.fixture
def processes():
    started: list[Process] = []

    def start(*args: str) -> Process:
        p = Process(*args)
        started.append(p)
        return p
    yield start
    for p in started:
        p.close()
        for pid in p.pids.values():  # a test that failed midway leaves no node behind either
            if not gone(pid):
                os.kill(pid, signal.SIGKILL)


def check_summary(out: str) -> dict:
    result = json.loads(out)
    assert result["status"] == "succeeded", result
    assert all(c["passed"] for c in result["criteria"]) and len(result["criteria"]) == 4, result["criteria"]
    names = {a["name"] for a in result["agents"]}
    assert names == {"rov1", "depth-from-pressure", "ahrs", "velocity-from-dvl", "navigation", "rov-autopilot",
                     "diagnostic", "decision"}, names
    return result


def test_two_nodes_run_to_success_peer_to_peer(tmp_path):
    record = tmp_path / "run.mcap"
    proc = run_cli("run", str(MISSION), "--processes", "--realtime", "--json", "--no-progress", "--record", str(record))
    assert proc.returncode == 0, proc.stderr
    check_summary(proc.stdout)
    assert re.search(r"^eaauvs: mission 'openrov-two-nodes' started \(wall clock\) on 2 nodes: vehicle \(pid \d+\), "
                     r"deck \(pid \d+\), listening on tcp/127\.0\.0\.1:\d+, tcp/127\.0\.0\.1:\d+$", proc.stderr,
                     re.M), proc.stderr
    # the lead (vehicle) records its own messages and the deck's, these under the deck's Zenoh id
    channels = {c.topic: c for c in summarize(record).channels}
    assert channels["eaauvs/rov1/truth"].origin == ""
    assert channels["eaauvs/rov1/behaviour/active"].origin.startswith("remote:")
    assert channels["eaauvs/rov1/event/plan"].count == 1


def test_two_nodes_run_to_success_through_a_router(processes):
    ep = endpoint()
    router = processes("router", "--listen", ep)
    router.wait_line(f"^eaauvs: router listening on {re.escape(ep)}$")
    proc = run_cli("run", str(MISSION), "--processes", "--realtime", "--json", "--no-progress", "--connect", ep)
    assert proc.returncode == 0, proc.stderr
    result = check_summary(proc.stdout)
    assert result["listen"] == []  # every node a client of the router: nobody listens but the router
    assert re.search(rf"on 2 nodes: vehicle \(pid \d+\), deck \(pid \d+\), through the router at {re.escape(ep)}$",
                     proc.stderr, re.M), proc.stderr
    router.proc.send_signal(signal.SIGTERM)
    code, _ = router.finish()
    assert code == 0


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_to_the_parent_stops_every_node_and_leaves_no_orphan(processes, sig):
    parent = processes("run", str(MISSION), "--processes", "--realtime", "--json", "--no-progress")
    parent.wait_line(STARTED)
    assert set(parent.pids) == {"vehicle", "deck"}
    parent.proc.send_signal(sig)
    code, out = parent.finish()
    assert code == 1
    result = json.loads(out)
    assert result["status"] == "aborted" and f"interrupted by {sig.name}" in result["reasons"], result
    assert all(gone(pid) for pid in parent.pids.values()), parent.pids


def test_a_parent_killed_with_sigkill_takes_its_nodes_with_it(processes):
    """The parent cannot pass on a SIGKILL: each node has asked the kernel for SIGTERM when its parent dies."""
    parent = processes("run", str(MISSION), "--processes", "--realtime", "--json", "--no-progress")
    parent.wait_line(STARTED)
    parent.proc.kill()
    parent.proc.wait()
    assert all(wait_gone(pid, 10.0) for pid in parent.pids.values()), parent.pids


def test_a_node_killed_is_noticed_within_a_second_and_fails_the_mission(processes):
    parent = processes("run", str(MISSION), "--processes", "--realtime", "--json", "--no-progress")
    parent.wait_line(STARTED)
    os.kill(parent.pids["deck"], signal.SIGKILL)
    t0 = time.monotonic()
    parent.wait_line(r"^\[vehicle\] ERROR eaauvs\.nodes: node 'deck' is gone", timeout=10)
    # from the link the kernel closed, not from the expiry of Zenoh's 10 s lease (how soon on a quiet
    # machine is a wall-clock figure, for bench/)
    assert time.monotonic() - t0 < 5.0
    code, out = parent.finish()
    assert code == 1
    result = json.loads(out)
    assert result["status"] == "failed", result
    assert any(r.startswith("node 'deck' is gone: its Zenoh liveliness token was withdrawn") for r in result["reasons"])
    assert f"node 'deck' (pid {parent.pids['deck']}) was killed by SIGKILL before it reported its result" \
        in result["reasons"], result["reasons"]
    assert all(gone(pid) for pid in parent.pids.values())


def test_a_simulated_clock_mission_is_refused_across_processes():
    proc = run_cli("run", str(MISSION), "--processes")
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        f"eaauvs: {MISSION}: clock.mode: the simulated clock runs in one process only, "
        "so a run across processes would not be deterministic; give --realtime to run it on the "
        "wall clock, or run it in one process with 'eaauvs run' (without --processes)")
    proc = run_cli("run", str(MISSIONS / "default.yaml"), "--processes", "--realtime")
    assert proc.returncode == 2 and "needs a 'nodes' section" in proc.stderr, proc.stderr


NODES_OK = """\
name: split
vehicle: {type: openrov, name: rov1}
agents:
  - type: depth-from-pressure
  - type: depth-hold
    params: {target: 3}
nodes:
"""


@pytest.mark.parametrize("nodes, expected", [
    ("  a: [rov1, depth-hold]\n  b: [depth-from-pressure, depth-hold]\n",
     ["mission.yaml:9:28: nodes.b[1]: 'depth-hold' is on two nodes, 'a' and 'b'; an agent or the vehicle runs in "
      "exactly one process"]),
    ("  a: {run: [rov1, depth-hold, depth-from-pressure, sonar]}\n",
     ["mission.yaml:8:52: nodes.a.run[3]: 'sonar' is neither the vehicle nor an agent of this mission; expected "
      "one of: rov1, depth-from-pressure, depth-hold"]),
    ("  a: [rov1, depth-hold]\n",
     ["mission.yaml:4:5: agents[0]: agent 'depth-from-pressure' is on no node; name it in the 'run' list of one "
      "of the nodes (a)"]),
    ("  a: [depth-hold, depth-from-pressure]\n",
     ["mission.yaml:2:26: vehicle.name: the vehicle 'rov1' is on no node; name it in the 'run' list of the node "
      "that runs the plant (one of: a)"]),
], ids=["two nodes", "unknown", "agent on no node", "vehicle on no node"])
def test_bad_nodes_are_refused_with_their_position(registry, tmp_path, nodes, expected):
    path = tmp_path / "mission.yaml"
    path.write_text(NODES_OK + nodes)
    with pytest.raises(MissionError) as exc:
        load_mission(path, registry)
    assert [p.replace(str(tmp_path) + "/", "") for p in exc.value.problems] == expected


def test_a_mission_with_nodes_runs_in_one_process_without_processes(registry, tmp_path):
    path = tmp_path / "mission.yaml"
    path.write_text(NODES_OK + "  a: [rov1, depth-hold]\n  b: [depth-from-pressure]\n")
    mission = load_mission(path, registry)
    assert mission.nodes is not None and mission.nodes["b"].run == ["depth-from-pressure"]
    proc = run_cli("run", str(path), "--until", "2", "--listen", endpoint(), "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert {a["name"] for a in json.loads(proc.stdout)["agents"]} == {"rov1", "depth-from-pressure", "depth-hold"}
