"""Starting the nodes of a distributed mission: ``eaauvs node`` (one) and ``eaauvs run --processes`` (all).

``eaauvs run MISSION --processes`` starts every node of the mission's ``nodes:`` section as its own
process (``eaauvs node ... --report``) on this machine, connected over Zenoh on loopback: each node
listens on a free loopback port and connects to the nodes started before it (a full mesh, multicast
scouting off), or, with ``--connect ENDPOINT``, each node is a client of the router there (``eaauvs
router``). The parent reads each node's report lines (JSON on its standard output: ready, started,
progress, result), shows one progress display and one summary (the lead node's, with every node's
agents), and stops them together: SIGINT or SIGTERM to the parent is passed to every node, a node that
dies stops the others, and each node also asks the kernel for SIGTERM when its parent dies
(``PR_SET_PDEATHSIG``), so that no node outlives it.
"""

from __future__ import annotations

import asyncio
import ctypes
import json
import os
import signal
import socket
import sys
import time
from pathlib import Path
from typing import Any, Callable

from ._criteria import CriterionResult
from ._mission import Mission
from ._nodes import NodeClock, lead_node, node_role
from ._registry import Registry
from ._runtime import AgentReport, MissionResult

__all__ = ["run_node", "run_processes", "die_with_parent", "result_from_json"]

STOP_GRACE_S = 3.0  # how long the parent lets nodes end by themselves before SIGTERM, then before SIGKILL
PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """Have the kernel send this process SIGTERM when its parent dies (Linux); exit now if it already has."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the parent's own stop is all there is
        pass
    if os.getppid() != parent_pid:
        os._exit(1)


def run_node(mission: Mission, registry: Registry, name: str, *, seed: int | None, until: float | None,
             record: Path | None, listen: list[str] | None, connect: list[str] | None, client: bool,
             report: bool, quiet: bool = False) -> tuple[MissionResult, Callable[[dict[str, Any]], None]]:
    """Run node ``name`` of ``mission`` on the wall clock; its result, and the report writer."""
    from ._event_loop import run as run_loop
    from ._runtime import Runtime

    def emit(obj: dict[str, Any]) -> None:
        if report:
            print(json.dumps(obj), flush=True)

    def ready(endpoints: list[str], waiting: list[str]) -> None:
        where = f", listening on {', '.join(endpoints)}" if endpoints else ""
        wait = f"; waiting for node{'s' if len(waiting) != 1 else ''} {', '.join(waiting)}" if waiting else ""
        print(f"eaauvs: node {name!r} of mission '{mission.name}' set up{where}{wait}", file=sys.stderr, flush=True)
        emit({"event": "ready", "node": name, "listen": endpoints})

    def started(rt: Runtime) -> None:
        where = f", listening on {', '.join(rt.listening)}" if rt.listening else ""
        print(f"eaauvs: node {name!r} of mission '{mission.name}' started (wall clock){where}", file=sys.stderr,
              flush=True)
        emit({"event": "started", "node": name, "listen": rt.listening or []})

    def progress(t: float, end: float, rtf: float) -> None:
        emit({"event": "progress", "t": t, "until": end, "rtf": rtf})

    role = node_role(mission, registry, name, on_ready=ready)
    if client:  # a client of a router listens nowhere
        mission = mission.model_copy(update={"network": mission.network.model_copy(update={"mode": "client"})})
        listen = []
    runtime = Runtime(mission, registry, seed=seed, until=until, realtime=True, record=record, listen=listen,
                      connect=connect, clock=NodeClock(), node=role, on_started=started,
                      on_progress=progress if report and role.lead else None)
    return run_loop(runtime.run()), emit


def _free_loopback_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _how(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def result_from_json(d: dict[str, Any]) -> MissionResult:
    return MissionResult(
        mission=d["mission"], status=d["status"], reasons=list(d["reasons"]), sim_time=d["sim_time_s"],
        wall_time=d["wall_time_s"], agents=[AgentReport(**a) for a in d["agents"]], events=dict(d["events"]),
        criteria=[CriterionResult(**c) for c in d["criteria"]],
        record_path=Path(d["record_path"]) if d.get("record_path") else None, recorded=d.get("recorded"),
        stalls=list(d.get("stalls", [])), listen=d.get("listen"))


class _Node:
    def __init__(self, name: str, proc: asyncio.subprocess.Process) -> None:
        self.name = name
        self.proc = proc
        self.result: dict[str, Any] | None = None
        self.started = False
        self.listen: list[str] = []
        self.code: int | None = None


async def run_processes(path: Path, mission: Mission, *, seed: int | None, until: float | None,
                        record: Path | None, connect: list[str] | None, verbose: bool,
                        on_progress: Callable[[float, float, float], None] | None) -> MissionResult:
    """Start every node of ``mission`` as a process of this machine; the mission's result."""
    assert mission.nodes is not None
    wall0 = time.perf_counter()
    lead = lead_node(mission)
    names = [lead] + [n for n in mission.nodes if n != lead]
    routed = bool(connect)
    endpoints = {n: _free_loopback_endpoint() for n in names} if not routed else {}
    loop = asyncio.get_running_loop()
    nodes: list[_Node] = []
    reasons: list[str] = []
    stopping = asyncio.Event()
    signalled: list[str] = []
    all_started = asyncio.Event()

    def on_signal(sig: signal.Signals) -> None:
        signalled.append(sig.name)
        for n in nodes:
            if n.proc.returncode is None:
                try:
                    n.proc.send_signal(sig if len(signalled) == 1 else signal.SIGKILL)
                except ProcessLookupError:
                    pass
        stopping.set()

    installed = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            loop.add_signal_handler(sig, on_signal, sig)
            installed.append(sig)
        except (NotImplementedError, RuntimeError, ValueError):
            pass

    async def read_stdout(n: _Node) -> None:
        assert n.proc.stdout is not None
        async for raw in n.proc.stdout:
            try:
                obj = json.loads(raw)
            except ValueError:
                continue
            kind = obj.get("event")
            if kind == "started":
                n.started, n.listen = True, list(obj.get("listen") or [])
                if all(x.started for x in nodes):
                    all_started.set()
            elif kind == "progress" and on_progress is not None:
                on_progress(obj["t"], obj["until"], obj["rtf"])
            elif kind == "result":
                n.result = obj["result"]

    async def read_stderr(n: _Node) -> None:
        assert n.proc.stderr is not None
        async for raw in n.proc.stderr:
            print(f"[{n.name}] {raw.decode(errors='replace').rstrip()}", file=sys.stderr, flush=True)

    async def announce() -> None:
        await all_started.wait()
        where = sorted({e for n in nodes for e in n.listen})
        print(f"eaauvs: mission '{mission.name}' started (wall clock) on {len(nodes)} nodes: "
              + ", ".join(f"{n.name} (pid {n.proc.pid})" for n in nodes)
              + (f", listening on {', '.join(where)}" if where else f", through the router at {', '.join(connect or [])}"),
              file=sys.stderr, flush=True)

    async def watch(n: _Node, readers: list[asyncio.Task[None]]) -> None:
        n.code = await n.proc.wait()
        await asyncio.gather(*readers, return_exceptions=True)
        if n.result is None and not signalled:
            reasons.append(f"node {n.name!r} (pid {n.proc.pid}) {_how(n.code)} before it reported its result")
        stopping.set()

    try:
        async with asyncio.TaskGroup() as tg:
            for i, name in enumerate(names):
                cmd = [sys.executable, "-m", "eaauvs", *(["-v"] if verbose else []), "node", str(path), "--name", name,
                       "--realtime", "--report", "--parent-pid", str(os.getpid())]
                if routed:
                    cmd += ["--client"] + [a for ep in connect or [] for a in ("--connect", ep)]
                else:
                    cmd += ["--listen", endpoints[name]]
                    cmd += [a for other in names[:i] for a in ("--connect", endpoints[other])]
                if seed is not None:
                    cmd += ["--seed", str(seed)]
                if until is not None:
                    cmd += ["--until", repr(until)]
                if record is not None and name == lead:
                    cmd += ["--record", str(record)]
                proc = await asyncio.create_subprocess_exec(*cmd, stdin=asyncio.subprocess.DEVNULL,
                                                            stdout=asyncio.subprocess.PIPE,
                                                            stderr=asyncio.subprocess.PIPE, start_new_session=True,
                                                            limit=1 << 20)
                n = _Node(name, proc)
                nodes.append(n)
                print(f"eaauvs: node {name!r} started as pid {proc.pid}", file=sys.stderr, flush=True)
                readers = [tg.create_task(read_stdout(n)), tg.create_task(read_stderr(n))]
                tg.create_task(watch(n, readers))
            announcer = tg.create_task(announce())
            await stopping.wait()
            # one node has ended (or the parent was signalled): the others end by themselves (the lead's end,
            # or the lead gone), else they are told to, then made to
            for sig in (None, signal.SIGTERM, signal.SIGKILL):
                live = [n for n in nodes if n.proc.returncode is None]
                if not live:
                    break
                if sig is not None:
                    for n in live:
                        try:
                            n.proc.send_signal(sig)
                        except ProcessLookupError:
                            pass
                await asyncio.wait([asyncio.ensure_future(n.proc.wait()) for n in live], timeout=STOP_GRACE_S)
            announcer.cancel()
    finally:
        for n in nodes:  # whatever happened above, no node outlives the parent
            if n.proc.returncode is None:
                try:
                    n.proc.kill()
                except ProcessLookupError:
                    pass
                await n.proc.wait()
        for sig in installed:
            loop.remove_signal_handler(sig)
    return _merge(mission, nodes, lead, reasons, signalled, time.perf_counter() - wall0)


def _merge(mission: Mission, nodes: list[_Node], lead: str, reasons: list[str], signalled: list[str],
           wall: float) -> MissionResult:
    """The mission's result: the lead's, with every node's agents, and what the parent saw."""
    base = next((n.result for n in nodes if n.name == lead and n.result is not None), None)
    if base is None:
        result = MissionResult(mission=mission.name, status="failed", reasons=[], sim_time=0.0, wall_time=wall,
                               agents=[], events={}, criteria=[])
        if not reasons:
            reasons.append(f"the lead node {lead!r} reported no result")
    else:
        result = result_from_json(base)
        result.wall_time = wall
        result.agents = []
    for n in nodes:
        if n.result is not None:
            result.agents += result_from_json(n.result).agents
            if n.name != lead:
                result.stalls += [f"{n.name}: {s}" for s in n.result.get("stalls", [])]
    if signalled:
        result.reasons.insert(0, f"interrupted by {signalled[0]}")
        if result.status != "failed":
            result.status = "aborted"
    result.reasons = list(dict.fromkeys(result.reasons + reasons))  # each said once (the parent's and the lead's)
    if reasons and result.status == "succeeded":
        result.status = "failed"
    return result
