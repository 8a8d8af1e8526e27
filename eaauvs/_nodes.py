"""One node of a distributed mission: the part of a mission's agents (and maybe its plant) one process runs.

A mission's ``nodes:`` section names processes and what each runs. ``eaauvs node MISSION --name NAME``
runs one of them with an ordinary :class:`~eaauvs._runtime.Runtime`, given a :class:`NodeRole`: the
runtime builds every agent's slot as in one process (so each agent gets the same seed wherever it runs)
and keeps the node's own. The agents meet on the bus as ever; Zenoh carries what they publish to the
other nodes. What a single process holds alone is placed so:

- The **lead** is the node that runs the plant (the vehicle). It holds the success criteria, the
  recording (its own messages, and every remote sample on the vehicle's keys through a
  :class:`RecordingTap`), and the mission's end (``until``, the plan's end); its result is the mission's.
  Other nodes end when the lead says so (``control/node/end``) or when the lead is gone.
- **Start and clock.** Each node declares the liveliness token ``eaauvs/<vehicle>/alive/node/<name>`` once
  its agents are set up. When the lead sees every node's token it sets the mission's t = 0 and publishes it
  (``control/node/start``: the lead's calendar time of t = 0, in UTC ns), again once a second; every node's
  :class:`NodeClock` counts from it, monotonically. So no agent steps before every node is set up, and
  stamps agree across nodes (across hosts, to within their NTP synchronisation). This is the wall clock;
  the lockstep simulated clock across processes is not built yet.
- **Health.** A node whose token goes (its process died: the socket closes at once; a silent partition:
  after Zenoh's lease) while the mission runs fails the mission, with a sentence naming it, on the lead
  (and on every node when it is the lead that went). Restarting a node, or the failsafe, is not built yet.
- **The representation database** is a replica in each node, fed by ``rep/**`` from every node.
- **What a node takes from the others**: every category of its vehicle except ``command``, which the
  interface agent writes after verifying a signed operator command, in its own process only.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Literal

import zenoh
from pydantic import Field

from ._clock import WallClock
from ._errors import EaauvsError
from ._inbound import RemotePolicy, origin_of
from ._keys import CATEGORIES
from ._messages import Event, Message
from ._mission import Mission, NetworkSpec, added_agents
from ._registry import Registry

if TYPE_CHECKING:
    from ._runtime import Runtime

__all__ = ["NodeRole", "NodeClock", "NodeStart", "NodeEnd", "NodeLink", "NodePolicy", "RecordingTap",
           "LocalOnly", "node_role", "lead_node", "node_network", "NODE_ACCEPTED", "SIMULATED_ACROSS_PROCESSES"]

log = logging.getLogger("eaauvs.nodes")

# what a node takes from the other nodes of its mission: every category but the verified commands
NODE_ACCEPTED = tuple(f"{c}/**" for c in sorted(CATEGORIES - {"command"}))
LOSS_CONFIRM_S = 0.1  # a token gone is a node lost unless the node's own end (or this node's) arrives within this
MATCH_TIMEOUT_S = 2.0  # how long the lead waits for the other nodes' subscriptions to its start and end
SIMULATED_ACROSS_PROCESSES = (
    "the simulated clock runs in one process only, so a run across processes would not be deterministic; "
    "give --realtime to run it on the wall clock, or run it in one process with 'eaauvs run' (without "
    "--processes)")


class NodeStart(Message):
    """``control/node/start``: the mission's t = 0, set by the lead node once every node is set up."""

    epoch_unix_ns: int = Field(ge=0, description="the lead's calendar time (UTC, ns) of the mission's t = 0")
    lead: str
    nodes: list[str]


class NodeEnd(Message):
    """``control/node/end``: a node ends (status None: normally); the lead's end is the mission's."""

    t: float
    node: str
    status: Literal["failed", "aborted"] | None = None
    text: str = ""


@dataclass(frozen=True)
class NodeRole:
    """Which node of ``nodes`` this process is, what it runs, and whether it is the lead (runs the plant)."""

    name: str
    runs: frozenset[str]
    nodes: tuple[str, ...]
    lead_name: str
    on_ready: Callable[[list[str], list[str]], None] | None = field(default=None, compare=False)

    @property
    def lead(self) -> bool:
        return self.name == self.lead_name


def lead_node(mission: Mission) -> str:
    """The node that runs the vehicle (the plant)."""
    assert mission.nodes is not None
    return next(n for n, spec in mission.nodes.items() if mission.vehicle.name in spec.run)


def node_role(mission: Mission, registry: Registry, name: str,
              on_ready: Callable[[list[str], list[str]], None] | None = None) -> NodeRole:
    """The role of node ``name``; an EaauvsError (one sentence) when the mission has no such node."""
    if not mission.nodes:
        raise EaauvsError(f"mission '{mission.name}' has no 'nodes' section, so it has no node {name!r}; "
                          "add one (docs/distributed.md), or run it in one process with 'eaauvs run'")
    if name not in mission.nodes:
        raise EaauvsError(f"mission '{mission.name}' has no node {name!r}; its nodes are: "
                          f"{', '.join(mission.nodes)}")
    lead = lead_node(mission)
    runs = set(mission.nodes[name].run)
    if name == lead:  # what the runtime adds and no node names runs beside the plant
        placed = {n for spec in mission.nodes.values() for n in spec.run}
        runs |= {a for a in added_agents(mission, registry) if a not in placed}
    return NodeRole(name, frozenset(runs), tuple(mission.nodes), lead, on_ready)


def node_network(spec: NetworkSpec) -> NetworkSpec:
    """The network section of a node: it also takes every category but ``command`` from remote peers."""
    accept = list(spec.accept_remote) + [p for p in NODE_ACCEPTED if p not in spec.accept_remote]
    return spec.model_copy(update={"accept_remote": accept})


class NodePolicy(RemotePolicy):
    """A node's remote policy: it guards (and counts forgeries on) ``command`` only; sentinels on the other
    categories would match every other node's publishers and have them send everything here."""

    def denied_patterns(self) -> list[str]:
        return [f"{self.root}/command/**"]


class NodeClock(WallClock):
    """The wall clock of a node: t = 0 at the lead's start, counted on the monotonic clock from there."""

    def start_now(self) -> int:
        """t = 0 now; the calendar time of it (UTC ns), for the other nodes."""
        epoch = time.time_ns()
        self._t0 = time.monotonic_ns()
        return epoch

    def align(self, epoch_unix_ns: int) -> None:
        """t = 0 at ``epoch_unix_ns`` (UTC ns): the one reading of the calendar clock; monotonic after it, so
        a step of the host's clock later does not move the mission's time."""
        self._t0 = time.monotonic_ns() - (time.time_ns() - epoch_unix_ns)


class LocalOnly:
    """The lead's recorder as its bus sees it: the bus records this node's own messages; the tap records
    every remote one (also those no agent here subscribes to)."""

    def __init__(self, recorder: Any) -> None:
        self.recorder = recorder

    def write(self, topic: str, model: type[Any], data: bytes, log_time_ns: int, origin: str = "") -> None:
        if not origin:
            self.recorder.write(topic, model, data, log_time_ns)


def _message_models() -> dict[str, type[Message]]:
    found: dict[str, type[Message]] = {}
    todo: list[type[Message]] = [Message]
    while todo:
        cls = todo.pop()
        todo.extend(cls.__subclasses__())
        found.setdefault(cls.schema_id(), cls)
    return found


class RecordingTap:
    """Every remote sample on ``root/**``, recorded on the lead with the model its encoding names.

    Samples arrive on Zenoh's threads and are handed to the loop in a bounded buffer (beyond
    ``capacity`` waiting, newcomers are dropped and counted in :attr:`dropped`)."""

    def __init__(self, session: zenoh.Session, root: str, recorder: Any, clock: Any,
                 capacity: int = 65536) -> None:
        self.recorder = recorder
        self.clock = clock
        self.loop = asyncio.get_running_loop()
        self.capacity = capacity
        self.dropped = 0
        self.unknown = 0
        self._buffer: deque[tuple[str, str, bytes, str]] = deque()
        self._lock = threading.Lock()
        self._scheduled = False
        self._models = _message_models()
        self._closed = False
        self.subscriber = session.declare_subscriber(f"{root}/**", self._on_sample,
                                                     allowed_origin=zenoh.Locality.REMOTE)

    def _on_sample(self, sample: zenoh.Sample) -> None:  # a Zenoh thread
        key = str(sample.key_expr)
        if "*" in key or "$" in key:
            return
        if len(self._buffer) >= self.capacity:
            self.dropped += 1
            return
        schema = str(sample.encoding).partition(";")[2]
        self._buffer.append((key, schema, sample.payload.to_bytes(), origin_of(sample)))
        with self._lock:
            if self._scheduled:
                return
            self._scheduled = True
        try:
            self.loop.call_soon_threadsafe(self._drain)
        except RuntimeError:  # the loop has closed
            pass

    def _drain(self) -> None:  # on the loop
        with self._lock:
            self._scheduled = False
        buf = self._buffer
        while buf:
            key, schema, data, origin = buf.popleft()
            if self._closed:
                continue
            model = self._models.get(schema)
            if model is None:
                self._models = _message_models()  # a plug-in's model, imported since
                model = self._models.get(schema)
                if model is None:
                    self.unknown += 1
                    continue
            self.recorder.write(key, model, data, self.clock.now_ns(), origin=f"remote:{origin}")

    def close(self) -> None:
        self._drain()
        self._closed = True
        try:
            self.subscriber.undeclare()
        except zenoh.ZError:
            pass


class NodeLink:
    """A node's part in the mission beside its agents: its token, the start, the end, the other nodes' health."""

    def __init__(self, runtime: "Runtime", role: NodeRole) -> None:
        assert runtime.bus is not None and runtime.session is not None
        self.rt = runtime
        self.role = role
        self.root = runtime.root
        self.bus = runtime.bus
        self.start_key = f"{self.root}/control/node/start"
        self.end_key = f"{self.root}/control/node/end"
        self.token_prefix = f"{self.root}/alive/node/"
        self.present: set[str] = set()
        self.ended: set[str] = set()  # nodes that said they end: their token going is no loss
        self._pending: list[asyncio.TimerHandle] = []
        self.live = False  # the mission has started across the nodes
        self._start: NodeStart | None = None
        self._changed = asyncio.Event()
        self._token: Any = None
        self.tap: RecordingTap | None = None
        if role.lead and runtime.recorder is not None:
            self.tap = RecordingTap(runtime.session, self.root, runtime.recorder, runtime.clock)
        if not role.lead:
            self.bus.subscribe(self.start_key, NodeStart, owner="node", callback=self._on_start)
        self.bus.subscribe(self.end_key, NodeEnd, owner="node", callback=self._on_end)
        self.bus.watch_liveliness(self.token_prefix + "*", self._on_token)

    # -- the start ---------------------------------------------------------

    async def gate(self) -> None:
        """Once this node's agents are set up: declare it, wait for the others (lead) or the start (others)."""
        rt, role = self.rt, self.role
        assert rt.session is not None
        self._token = rt.session.liveliness().declare_token(self.token_prefix + role.name)
        clock = rt.clock
        assert isinstance(clock, NodeClock)
        if role.on_ready is not None:
            role.on_ready(list(rt.listening or rt.network.listen), self._missing())
        if role.lead:
            while self._missing():
                self._changed.clear()
                await self._changed.wait()
            # the outlets made now, and matched: a first put on a fresh publisher may not know its subscribers yet
            await asyncio.gather(self.bus.wait_remote_subscriber(self.start_key, NodeStart, MATCH_TIMEOUT_S),
                                 self.bus.wait_remote_subscriber(self.end_key, NodeEnd, MATCH_TIMEOUT_S))
            epoch = clock.start_now()
            self._start = NodeStart(epoch_unix_ns=epoch, lead=role.name, nodes=list(role.nodes))
            self.bus.publish(self.start_key, self._start)
        else:
            while self._start is None:
                self._changed.clear()
                await self._changed.wait()
            clock.align(self._start.epoch_unix_ns)
            await self.bus.wait_remote_subscriber(self.end_key, NodeEnd, MATCH_TIMEOUT_S)
        self.live = True

    def _missing(self) -> list[str]:
        wanted = self.role.nodes if not self.role.lead else [n for n in self.role.nodes if n != self.role.name]
        return [n for n in wanted if n not in self.present and n != self.role.name]

    def tick(self) -> None:
        """Once a second (the runtime's health): the lead says the start again, for a node that missed it."""
        if self.role.lead and self._start is not None:
            self.bus.publish(self.start_key, self._start)

    def _on_start(self, key: str, msg: NodeStart) -> None:
        if self._start is None:
            self._start = msg
            self._changed.set()

    # -- the end -----------------------------------------------------------

    def stopping(self, status: str | None, reasons: list[str]) -> None:
        """This node ends: said before its token goes, so that the lead ends the mission (a node stopped, as
        by a signal, is not a node lost), and every other node ends with the lead."""
        if self.live:
            rt = self.rt
            if self.role.lead and status is None:  # the other nodes say what the mission's summary will
                failed = [c.name for c in rt._criteria.results(rt.clock.now()) if not c.passed] if rt._criteria else []
                if failed or rt._plan_failed:
                    status = "failed"
                    reasons = reasons + [f"criterion {name!r} not passed" for name in failed]
            self.bus.publish(self.end_key, NodeEnd(t=self.rt.clock.now(), node=self.role.name,
                                                   status=status, text="; ".join(reasons)))  # type: ignore[arg-type]

    def _on_end(self, key: str, msg: NodeEnd) -> None:
        if msg.node == self.role.name or msg.node not in self.role.nodes:
            return
        self.ended.add(msg.node)
        if msg.node == self.role.lead_name:
            if msg.status is None:
                self.rt.request_stop(status=None)
            else:
                self.rt.request_stop(f"the lead node {msg.node!r} ended the mission as {msg.status}: {msg.text}",
                                     msg.status)
        elif self.role.lead:  # a node stopped: the mission cannot go on without its agents
            self.rt.request_stop(f"node {msg.node!r} stopped ({msg.text or msg.status or 'it ended'}), so the "
                                 "mission ends", msg.status or "aborted")

    # -- health ------------------------------------------------------------

    def _on_token(self, key: str, alive: bool) -> None:
        name = key[len(self.token_prefix):] if key.startswith(self.token_prefix) else ""
        if name not in self.role.nodes or name == self.role.name:
            return
        if alive:
            self.present.add(name)
            self._changed.set()
            return
        self.present.discard(name)
        if not self.live or self.rt._stopping or not (self.role.lead or name == self.role.lead_name):
            return
        # Zenoh may deliver the token's end before the node's last message (its end), and this node may be
        # stopping itself (a signal to every node): the verdict waits a moment for either
        self._pending.append(asyncio.get_running_loop().call_later(LOSS_CONFIRM_S, self._lost, name))

    def _lost(self, name: str) -> None:
        if name in self.present or name in self.ended or self.rt._stopping:
            return
        text = (f"node {name!r} is gone: its Zenoh liveliness token was withdrawn (its process died or its link "
                f"was cut); failing the mission (policy: fail)")
        log.error("%s", text)
        self.bus.publish(f"{self.root}/event/node", Event(
            t=self.rt.clock.now(), kind="node.lost", severity="critical", source=self.role.name, text=text,
            data={"node": name}))
        self.rt.request_stop(text, "failed")

    def close(self) -> None:
        for handle in self._pending:
            handle.cancel()
        if self.tap is not None:
            self.tap.close()
        if self._token is not None:
            try:
                self._token.undeclare()
            except zenoh.ZError:
                pass
            self._token = None
