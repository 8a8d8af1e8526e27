"""Listening ports: a free loopback port by default, printed at start and in the summary; a taken port named by
the mission or ``--listen`` is a sentence. Real processes, real sockets, real Zenoh sessions."""

from __future__ import annotations

import asyncio
import json
import re
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from eaauvs import _network as network
from eaauvs._errors import NetworkError
from eaauvs._mission import NetworkSpec
from eaauvs._network import free_port_wanted, open_bound_session, open_session

from conftest import REPO, run_cli

STARTED = re.compile(r"^eaauvs: mission 'default' started \((simulated|wall) clock\), listening on (tcp/127\.0\.0\.1:(\d+))$")


def run_default(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "eaauvs", "run", "missions/default.yaml", "--json", "--no-progress",
                             *args], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, text=True)


def started_line(stderr: str) -> re.Match[str]:
    found = [m for m in map(STARTED.match, stderr.splitlines()) if m]
    assert len(found) == 1, stderr
    return found[0]


def test_two_default_missions_at_once_each_listen_on_a_port_of_their_own_and_say_which():
    procs = [run_default(), run_default()]
    try:
        outs = [p.communicate(timeout=240) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    endpoints = []
    for p, (stdout, stderr) in zip(procs, outs):
        assert p.returncode == 0, stdout + stderr
        line = started_line(stderr)
        assert int(line[3]) > 0
        summary = json.loads(stdout)
        assert summary["status"] == "succeeded" and summary["listen"] == [line[2]]
        endpoints.append(line[2])
    assert endpoints[0] != endpoints[1]


def test_a_console_reaches_a_mission_at_the_endpoint_it_printed():
    from eaauvs._bus import Bus
    from eaauvs._clock import WallClock
    from eaauvs._messages import Truth

    proc = run_default("--realtime", "--until", "60")
    killer = threading.Timer(120, proc.kill)  # should the mission never say it started
    killer.start()
    try:
        line, said = None, []  # what comes before the line that says it started (a watchdog's warning under load, ...)
        for text in proc.stderr:
            said.append(text)
            if line := STARTED.match(text.rstrip("\n")):
                break
        assert line is not None and line[1] == "wall", "".join(said)
        printed = line[2]

        async def first_truth() -> Truth:
            session = open_session(NetworkSpec(listen=[], connect=[printed]))
            try:
                bus = Bus(session, WallClock(), event_key="eaauvs/console/event/bus")
                truth = bus.subscribe("eaauvs/rov1/truth", Truth)
                _, msg = await asyncio.wait_for(truth.get(), 20)
                bus.close()
                return msg
            finally:
                session.close()
        assert isinstance(asyncio.run(first_truth()), Truth)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        killer.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, stderr
    assert json.loads(stdout)["listen"] == [printed]


def test_a_named_port_in_use_is_a_sentence(tmp_path: Path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        busy = f"tcp/127.0.0.1:{port}"
        named = tmp_path / "named.yaml"
        named.write_text((REPO / "missions" / "default.yaml").read_text()
                         .replace("listen: [tcp/127.0.0.1:0]", f"listen: [{busy}]"))
        assert busy in named.read_text()
        for args in (["missions/default.yaml", "--listen", busy], [str(named)]):
            proc = run_cli("run", *args, "--no-progress")
            assert proc.returncode == 2, proc.stdout + proc.stderr
            assert proc.stderr.splitlines()[-1] == (
                f"eaauvs: cannot listen on {busy}: the address is already in use (another mission or program listens "
                "there); name a free port with --listen or network.listen, or port 0 for any free one"), proc.stderr
            assert "Traceback" not in proc.stderr and "started (" not in proc.stderr and proc.stdout == ""


def test_a_free_port_another_process_takes_first_is_chosen_again(monkeypatch: pytest.MonkeyPatch):
    """Between choosing a free port and Zenoh listening there, another process may take it: the session is
    opened on another free port. The first choice is steered onto a port a real socket holds."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = f"tcp/127.0.0.1:{taken.getsockname()[1]}"
        choose = network._with_free_port
        chosen: list[str] = []

        def first_the_taken_one(endpoint: str) -> str:
            chosen.append(busy if not chosen else choose(endpoint))
            return chosen[-1]
        monkeypatch.setattr(network, "_with_free_port", first_the_taken_one)
        session, listen = open_bound_session(NetworkSpec())
        try:
            assert chosen[0] == busy and listen == [chosen[1]] and listen[0] != busy
            with socket.create_connection(("127.0.0.1", int(listen[0].rsplit(":", 1)[1])), timeout=5):
                pass  # Zenoh listens there
        finally:
            session.close()
        # a port that stays taken however often it is chosen ends in the sentence
        monkeypatch.setattr(network, "_with_free_port", lambda endpoint: busy)
        with pytest.raises(NetworkError, match=f"cannot listen on {busy}: the address is already in use"):
            open_bound_session(NetworkSpec())


def test_which_endpoints_ask_for_a_free_port():
    assert NetworkSpec().listen == ["tcp/127.0.0.1:0"]
    for endpoint in ("tcp/127.0.0.1:0", "tls/localhost:0", "udp/[::1]:0", "quic/10.0.0.1:0?iface=eth0"):
        assert free_port_wanted(endpoint), endpoint
    for endpoint in ("tcp/127.0.0.1:7447", "tcp/127.0.0.1:70", "unixsock-stream/tmp/zenoh:0", "tcp/[::1]:10"):
        assert not free_port_wanted(endpoint), endpoint
