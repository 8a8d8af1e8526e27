"""Watchdogs: a thread outside the event loop that notices when the loop, or an agent, stops making progress.

Agents are tasks on one event loop. An agent that blocks it (``time.sleep``, a
long computation, a blocking read) stops every agent and the plant with it,
and on the simulated clock an agent that awaits something other than the
clock stops time. Neither can be seen from inside the loop, so a thread
probes it (``call_soon_threadsafe``) ten times per bound and watches the
clock.

**Wall clock** (``clock.watchdog.stall_s``, 0.5 s). From the moment every
agent has set up until the mission stops (setting up may hold the loop:
imports, compiled kernels loaded), a probe unanswered for longer than the
bound means the loop is stalled. Without the loop, the thread then

- puts every actuator to its safe value on the actuator keys, through the
  Zenoh session (the action agents' safe outputs, the vehicle's own safe
  values for the actuators no action agent drives), again at every probe
  while the stall lasts, so a hardware driver outside this loop holds them;
- publishes a ``watchdog.loop_stalled`` event (critical) naming the agent
  whose code holds the loop, found in the loop thread's stack, and that
  agent's health with the state ``stalled``.

When the loop answers again, ``watchdog.loop_restored`` (a warning) says how
long it was held (to within a tenth of the bound), and control returns to the agents at their next step. What
the thread sent is also written to the recording. The thread's commands go to
the participants outside this process only: an in-process plant stalls with
the loop and integrates the stall on the inputs it held, so in a one-process
simulation the effect is on the bus, not in the physics. A periodic ``async`` step that awaits longer than
the bound while the loop runs makes its agent ``stalled``
(``watchdog.agent_stalled``; an actuating agent's ``safe()`` runs) until the
step returns (``watchdog.agent_resumed``).

**Simulated clock** (``clock.watchdog.no_progress_s``, 10 s of wall time).
When simulated time does not advance for that long while the loop answers its
probes, a participant awaits something other than the clock, and nothing will
ever wake it. The mission fails with ``watchdog.no_progress``, a sentence
naming each agent that is not waiting on the clock and what it awaits, and
those agents' health says ``stalled``. A loop *held* that long (a long
computation, such as a first compilation) is not a failure: simulated time
waits for it by design, and once the agents have set up a log line names the
agent.

Cost: the wall clock's periodic loop stores when each step starts (two
stores a step); the thread wakes ten times per bound (20 times a second at
0.5 s, once a second at the simulated clock's 10 s), and each wake-up posts
one callback to the loop. Which agent holds the loop is found only when it
does, from the stack. A computation that holds Python's GIL throughout (some C
extensions do) keeps the thread from running until it lets go.
"""

from __future__ import annotations

import asyncio
import logging
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from types import CodeType, FrameType
from typing import Any, Callable, Iterable, Protocol, Sequence

import zenoh

from ._agent import Agent, AgentStats, Vehicle
from ._clock import Clock, SimClock
from ._mailbox import Mailbox
from ._messages import ActuatorCommand, Event, Health, Message, make_command

__all__ = ["Watchdog", "safe_outputs"]

log = logging.getLogger("eaauvs.watchdog")

PROBES_PER_BOUND = 10
MIN_POLL_S = 0.005
MAX_POLL_S = 1.0
SOURCE = "watchdog"
_ASYNCIO_DIR = os.path.dirname(asyncio.__file__)


class SlotLike(Protocol):
    """What the watchdog reads of one agent (or the vehicle) of the runtime."""

    name: str
    cls: type[Agent]
    instance: Agent | None
    task: asyncio.Task[None] | None
    stats: AgentStats
    step_w0: float  # perf_counter when its current periodic step began; 0.0 between steps
    stalled: bool  # its current step overran the bound while the loop ran


@dataclass
class _Stall:
    """A stall of the whole loop, as the thread saw it."""

    slot: SlotLike | None
    where: str
    since: float  # perf_counter: the loop last answered then
    detected: float  # perf_counter
    t: float  # the mission clock at detection
    text: str
    safe: bool  # the actuators were put to safe values
    sent: list[tuple[str, type[Message], bytes, int]] = field(default_factory=list)  # for the recording


def _place(frame: FrameType) -> str:
    """``Class.method at dir/file.py:line``."""
    code = frame.f_code
    parts = code.co_filename.replace("\\", "/").rsplit("/", 2)
    return f"{code.co_qualname} at {'/'.join(parts[-2:])}:{frame.f_lineno}"


def _codes_of(obj: Any, out: set[CodeType]) -> None:
    if isinstance(obj, (classmethod, staticmethod)):
        obj = obj.__func__
    if isinstance(obj, property):
        for f in (obj.fget, obj.fset, obj.fdel):
            _codes_of(f, out)
        return
    code = getattr(obj, "__code__", None)
    stack = [code] if isinstance(code, CodeType) else []
    while stack:
        c = stack.pop()
        if c not in out:
            out.add(c)
            stack.extend(k for k in c.co_consts if isinstance(k, CodeType))  # nested functions and lambdas


def _code_map(slots: Iterable[SlotLike]) -> dict[CodeType, tuple[str, ...]]:
    """Code object -> the agents whose own classes (not the framework's bases) define it."""
    owners: dict[CodeType, list[str]] = {}
    for slot in slots:
        cls = type(slot.instance) if slot.instance is not None else slot.cls
        codes: set[CodeType] = set()
        for klass in cls.__mro__:
            if klass is object or klass.__module__.split(".", 1)[0] == "eaauvs":
                continue
            for value in vars(klass).values():
                _codes_of(value, codes)
        for c in codes:
            owners.setdefault(c, []).append(slot.name)
    return {c: tuple(names) for c, names in owners.items()}


def safe_outputs(instances: Iterable[Agent]) -> dict[str, tuple[float, str]]:
    """Actuator name -> (safe value, unit): each action agent's safe outputs (``ActionAgent.actuators``), then
    the vehicle's own safe values (a plant's ``actuators()``) for the actuators no action agent declares."""
    out: dict[str, tuple[float, str]] = {}
    vehicles = []
    for inst in instances:
        if isinstance(inst, Vehicle):
            vehicles.append(inst)
            continue
        acts = getattr(inst, "actuators", None)
        if isinstance(acts, dict):
            units = getattr(inst, "units", {}) or {}
            for name, value in acts.items():
                out.setdefault(str(name), (float(value), str(units.get(name, ""))))
    for inst in vehicles:
        acts = getattr(inst, "actuators", None)
        if not callable(acts):
            continue
        try:
            specs = list(acts())
        except Exception as exc:  # a plug-in's bug: the watchdog goes on with what it knows
            log.warning("the vehicle's actuators() raised %s: %s; the watchdog uses the action agents' only",
                        type(exc).__name__, exc)
            continue
        for a in specs:
            name = getattr(a, "name", None)
            if isinstance(name, str):
                out.setdefault(name, (float(getattr(a, "safe", 0.0)), str(getattr(a, "unit", ""))))
    return out


def _await_chain(task: asyncio.Task[Any]) -> list[FrameType]:
    """The frames of a suspended task, outermost first, down the chain of awaits."""
    frames: list[FrameType] = []
    obj: Any = task.get_coro()
    while obj is not None:
        frame = getattr(obj, "cr_frame", None) or getattr(obj, "gi_frame", None) or getattr(obj, "ag_frame", None)
        if frame is None:
            break
        frames.append(frame)
        obj = getattr(obj, "cr_await", None) or getattr(obj, "gi_yieldfrom", None) or getattr(obj, "ag_await", None)
    return frames


def _awaited(task: asyncio.Task[Any], frames: Sequence[FrameType]) -> str:
    """What a suspended task awaits, and where: 'awaits a Future in Hang.step (myplug/__init__.py:14)'."""
    own = [f for f in frames if not f.f_code.co_filename.startswith(_ASYNCIO_DIR)]
    inner = frames[-1] if frames else None
    if inner is not None and inner.f_code.co_filename.startswith(_ASYNCIO_DIR):
        what = f"asyncio's {inner.f_code.co_qualname}()"
    else:
        waiter = getattr(task, "_fut_waiter", None)
        if isinstance(waiter, asyncio.Task):
            what = f"the task {waiter.get_name()!r}"
        elif waiter is not None:
            what = f"a {type(waiter).__name__}"
        else:
            what = "something other than the clock"
    return f"awaits {what}" + (f" in {_place(own[-1])}" if own else "")


class Watchdog:
    """The watchdog of one runtime (see the module doc). ``start`` and ``stop`` on the loop; ``arm`` once every
    agent has set up, with the slots' instances in place."""

    def __init__(
        self,
        *,
        clock: Clock,
        session: zenoh.Session | None,
        root: str,
        slots: Sequence[SlotLike],
        stall_s: float | None,
        no_progress_s: float | None,
        publish: Callable[[str, Message], None],
        health: Callable[[SlotLike], Health],
        on_event: Callable[[str, Event], None],
        fail: Callable[[str], None],
        stopping: Callable[[], bool],
        record: Callable[[str, type[Message], bytes, int], None] | None = None,
        idle_codes: Iterable[CodeType] = (),
        barrier_codes: Iterable[CodeType] = (),
    ) -> None:
        self.clock = clock
        self.simulated = isinstance(clock, SimClock)
        self.session = session
        self.root = root
        self.slots = slots
        self.stall_s = None if self.simulated else stall_s
        self.no_progress_s = no_progress_s if self.simulated else None
        bound = self.no_progress_s if self.simulated else self.stall_s
        self.enabled = bound is not None
        self.poll_s = min(MAX_POLL_S, max(MIN_POLL_S, (bound or 1.0) / PROBES_PER_BOUND))
        self.publish = publish
        self.health = health
        self.on_event = on_event
        self.fail = fail
        self.stopping = stopping
        self.record = record
        # where a suspended task is waiting on the clock (or on a mailbox, which the clock counts as waiting)
        self.idle_codes = frozenset([SimClock.sleep_until_ns.__code__, Mailbox.get.__code__, *idle_codes])
        self.barrier_codes = frozenset(barrier_codes)
        #: sentences of the stalls that have ended (for the mission's summary)
        self.stalls: list[str] = []
        self._loop: asyncio.AbstractEventLoop | None = None
        self._loop_thread = 0
        self._thread: threading.Thread | None = None
        self._halt = threading.Event()
        self._lock = threading.Lock()
        self._sent = 0  # the last probe posted
        self._answered = 0  # the last probe the loop ran
        self._sent_t = 0.0
        self._answered_t = 0.0
        self._stall: _Stall | None = None
        self._codes: dict[CodeType, tuple[str, ...]] = {}
        self._safe: list[tuple[str, float, str]] = []  # (actuator name, safe value, unit)
        self._publishers: dict[str, Any] = {}
        self._sn: dict[str, int] = {}
        self._armed = False
        self._failed = False
        self._stopped = False

    # -- on the loop ---------------------------------------------------------------------------------------

    def start(self) -> None:
        if not self.enabled or self._thread is not None:
            return
        self._loop = asyncio.get_running_loop()
        self._loop_thread = threading.get_ident()
        now = time.perf_counter()
        self._sent_t = self._answered_t = now
        if self.stall_s is not None:
            self._declare(f"{self.root}/event/{SOURCE}", Event)
        self._thread = threading.Thread(target=self._run, name=f"eaauvs-watchdog:{self.root}", daemon=True)
        self._thread.start()

    def arm(self) -> None:
        """Every agent has set up: learn their code (to name who holds the loop) and the safe actuator values."""
        if not self.enabled:
            return
        instances = [s.instance for s in self.slots if s.instance is not None]
        codes = _code_map(self.slots)
        safe = [(name, value, unit) for name, (value, unit) in sorted(safe_outputs(instances).items())]
        if self.stall_s is not None:
            for name, _, _ in safe:
                self._declare(f"{self.root}/actuator/{name}", ActuatorCommand)
            for s in self.slots:
                self._declare(f"{self.root}/health/{s.name}", Health)
        with self._lock:
            self._codes = codes
            self._safe = safe
            self._armed = True

    def stop(self) -> None:
        """Stop the thread and undeclare its publishers (before the session and the recording close)."""
        self._halt.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout=2.0)
            if thread.is_alive():
                log.warning("the watchdog's thread did not stop within 2 s")
        with self._lock:
            self._stopped = True
            stall, self._stall = self._stall, None
        if stall is not None:  # the loop is back (this runs on it) but has not answered the probe yet
            self._restored(stall, time.perf_counter())
        with self._lock:
            publishers, self._publishers = self._publishers, {}
        for pub in publishers.values():
            try:
                pub.undeclare()
            except zenoh.ZError:
                pass

    def step_done(self, slot: SlotLike, took_s: float) -> None:
        """A step that had overrun (``slot.stalled``) has returned."""
        slot.stalled = False
        stats = slot.stats
        if stats.state == "stalled":
            stats.state = "running"
        text = f"agent {slot.name!r} returned from its step after {took_s:.2f} s and steps again"
        self.stalls.append(text)
        self.publish(f"{self.root}/event/{SOURCE}", Event(
            t=self.clock.now(), kind="watchdog.agent_resumed", severity="info", source=SOURCE, text=text,
            data={"agent": slot.name, "stall_s": round(took_s, 6)}))
        self.publish(f"{self.root}/health/{slot.name}", self.health(slot))

    def _answer(self, seq: int) -> None:
        """A probe, run by the loop: the loop is alive."""
        t = time.perf_counter()
        with self._lock:
            if self._stopped:
                return
            self._answered = seq
            self._answered_t = t
            stall, self._stall = self._stall, None
        if stall is not None:
            self._restored(stall, t)

    def _restored(self, stall: _Stall, t: float) -> None:
        held = t - stall.since
        slot = stall.slot
        who = f"agent {slot.name!r}" if slot is not None else "no agent"
        safe = (f"the actuators were at their safe values from {stall.detected - stall.since:.2f} s into the "
                f"stall; " if stall.safe else "")
        text = (f"the event loop is back after {held:.2f} s held by {who} ({stall.where}); {safe}control returns "
                f"to the agents")
        log.warning("%s", text)
        self.stalls.append(text)
        if self.record is not None:
            for key, model, data, t_ns in stall.sent:
                self.record(key, model, data, t_ns)
        key = f"{self.root}/event/{SOURCE}"
        self.on_event(key, Event(t=stall.t, kind="watchdog.loop_stalled", severity="critical", source=SOURCE,
                                 text=stall.text, data={"agent": slot.name if slot is not None else None}))
        self.publish(key, Event(
            t=self.clock.now(), kind="watchdog.loop_restored", severity="warning", source=SOURCE, text=text,
            data={"agent": slot.name if slot is not None else None, "where": stall.where,
                  "stall_s": round(held, 6), "safe_after_s": round(stall.detected - stall.since, 6)}))
        if slot is not None:
            if slot.stats.state == "stalled":
                slot.stats.state = "running"
            self.publish(f"{self.root}/health/{slot.name}", self.health(slot))

    def _agent_stalled(self, slot: SlotLike, w0: float) -> None:
        """Posted by the thread: ``slot``'s step, begun at ``w0``, has awaited longer than the bound."""
        if slot.step_w0 != w0 or slot.stalled or self.stopping():
            return  # it has returned meanwhile
        slot.stalled = True
        stats = slot.stats
        stats.state = "stalled"
        stats.stalls += 1
        took = time.perf_counter() - w0
        where = _awaited(slot.task, _await_chain(slot.task)) if slot.task is not None else "in its step"
        inst = slot.instance
        actuates = inst is not None and getattr(inst, "actuates", False)
        then = "its actuators go to their safe values" if actuates else "it commands no actuator"
        text = (f"agent {slot.name!r} has been in one step for {took:.2f} s on the wall clock (bound "
                f"{self.stall_s:g} s): it {where}; {then}")
        log.error("%s", text)
        self.publish(f"{self.root}/event/{SOURCE}", Event(
            t=self.clock.now(), kind="watchdog.agent_stalled", severity="error", source=SOURCE, text=text,
            data={"agent": slot.name, "where": where, "stall_s": round(took, 6)}))
        self.publish(f"{self.root}/health/{slot.name}", self.health(slot))
        if actuates and inst is not None:
            try:
                inst.safe()
            except Exception as exc:  # the agent's bug, reported; the watchdog goes on
                log.error("agent %r failed to reach its safe state: %s: %s", slot.name, type(exc).__name__, exc)

    def _no_progress(self, waited_s: float) -> None:
        """Posted by the thread: simulated time has stood still for ``waited_s`` s of wall time, the loop free."""
        if self._failed or self.stopping():
            return
        self._failed = True
        culprits: list[tuple[SlotLike, str]] = []
        at_barrier: list[SlotLike] = []
        for slot in self.slots:
            task = slot.task
            if task is None or task.done():
                continue
            frames = _await_chain(task)
            if frames and frames[-1].f_code in self.idle_codes:
                continue
            if any(f.f_code in self.barrier_codes for f in frames):
                at_barrier.append(slot)
                continue
            culprits.append((slot, _awaited(task, frames)))
        t = self.clock.now()
        head = (f"simulated time has not advanced for {waited_s:.1f} s of wall time (at t = {t:.2f} s; "
                f"clock.watchdog.no_progress_s: {self.no_progress_s:g})")
        if culprits:
            said = "; ".join(f"{'the vehicle' if issubclass(s.cls, Vehicle) else 'agent'} {s.name!r} {where}"
                             for s, where in culprits)
            names = " and ".join(repr(s.name) for s, _ in culprits)
            verb = "is" if len(culprits) == 1 else "are"
            text = f"{head}: {names} {verb} not waiting on the clock: {said}"
        elif at_barrier:
            text = f"{head}: every agent waits for the others to finish their setup"
        else:
            pending = getattr(self.clock, "external_pending", None)
            why = ("a remote sample is still on its way in" if pending is not None and pending() else
                   f"{self.clock.activity.busy} participant(s) of the runtime itself are busy")
            text = f"{head}, yet every agent waits on the clock: {why}"
        for slot, _ in culprits:
            slot.stats.state = "stalled"
            slot.stats.stalls += 1
        log.error("%s", text)
        self.publish(f"{self.root}/event/{SOURCE}", Event(
            t=t, kind="watchdog.no_progress", severity="critical", source=SOURCE, text=text,
            data={"agents": [s.name for s, _ in culprits], "waited_s": round(waited_s, 3)}))
        for slot, _ in culprits:
            self.publish(f"{self.root}/health/{slot.name}", self.health(slot))
        self.fail(text)

    # -- on the thread -------------------------------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._watch()
        except Exception:  # the root of the thread: say so, never die silently
            log.exception("the watchdog stopped watching")

    def _watch(self) -> None:
        perf = time.perf_counter
        poll = self.poll_s
        last = perf()
        clock = self.clock
        advances = getattr(clock, "advances", 0)
        progress_t = last
        warned_held = False
        reported: dict[str, float] = {}  # agent -> the start of the step already reported as overrunning
        while not self._halt.wait(poll):
            now = perf()
            starved = now - last > 2.0 * poll + 0.05  # this thread woke late: the whole process was held
            last = now
            with self._lock:
                responsive = self._answered == self._sent
                if responsive:
                    warned_held = False
                    self._sent += 1
                    self._sent_t = now
                    try:
                        assert self._loop is not None
                        self._loop.call_soon_threadsafe(self._answer, self._sent)
                    except RuntimeError:  # the loop has closed
                        return
                else:
                    held = now - self._sent_t
                    if self.stall_s is not None:
                        if self._stall is not None:
                            self._send_safe()
                        elif not starved and held > self.stall_s and self._armed and not self.stopping():
                            self._loop_stalled(now)
            if self.simulated:
                if not responsive:
                    progress_t = now  # a held loop is not a lack of progress: time waits for it
                    if (not warned_held and not starved and self._armed and self.no_progress_s is not None
                            and held > self.no_progress_s):
                        warned_held = True
                        slot, where = self._holder()
                        who = f"agent {slot.name!r}" if slot is not None else "no agent"
                        log.warning("simulated time waits: %s has held the event loop for %.1f s (%s)", who, held,
                                    where)
                    continue
                adv = getattr(clock, "advances", 0)
                if adv != advances:
                    advances, progress_t = adv, now
                elif (self.no_progress_s is not None and now - progress_t > self.no_progress_s
                      and not self._failed and not self.stopping()):
                    try:
                        assert self._loop is not None
                        self._loop.call_soon_threadsafe(self._no_progress, now - progress_t)
                    except RuntimeError:
                        return
                    progress_t = now
            elif responsive and self.stall_s is not None:
                for slot in self.slots:
                    w0 = slot.step_w0
                    if w0 and now - w0 > self.stall_s and reported.get(slot.name) != w0:
                        reported[slot.name] = w0
                        try:
                            assert self._loop is not None
                            self._loop.call_soon_threadsafe(self._agent_stalled, slot, w0)
                        except RuntimeError:
                            return

    def _holder(self) -> tuple[SlotLike | None, str]:
        """Which agent's code the loop thread is running, and where: its stack, innermost first, against each
        agent's own code; the loop's current task breaks a tie (two agents of one class)."""
        loop = self._loop
        task = asyncio.current_task(loop) if loop is not None else None
        task_name = task.get_name() if task is not None else ""
        by_name = {s.name: s for s in self.slots}
        task_slot = by_name.get(task_name.split(":", 1)[1]) if task_name.startswith("agent:") else None
        frame = sys._current_frames().get(self._loop_thread)
        innermost = frame
        while frame is not None:
            names = self._codes.get(frame.f_code)
            if names:
                if len(names) == 1:
                    return by_name.get(names[0]), f"in {_place(frame)}"
                if task_slot is not None and task_slot.name in names:
                    return task_slot, f"in {_place(frame)}"
            frame = frame.f_back
        where = f"in {_place(innermost)}" if innermost is not None else "outside Python code"
        return task_slot, where

    def _loop_stalled(self, now: float) -> None:
        """The loop has not run a probe for longer than the bound (called with the lock held)."""
        slot, where = self._holder()
        held = now - self._answered_t
        who = f"agent {slot.name!r} holds it" if slot is not None else "no agent holds it"
        safe = self._safe
        if safe:
            then = "the watchdog puts the actuators to their safe values: " + ", ".join(
                f"{name} {value:g}{(' ' + unit) if unit else ''}" for name, value, unit in safe)
        else:
            then = "no actuator is known to put to a safe value"
        text = (f"the event loop has not run for {held:.2f} s (clock.watchdog.stall_s: {self.stall_s:g}): {who} "
                f"({where}); {then}")
        log.error("%s", text)
        stall = _Stall(slot, where, self._answered_t, now, self.clock.now(), text, bool(safe))
        self._stall = stall
        self._send_safe(stall.sent)
        self._put(f"{self.root}/event/{SOURCE}", Event(
            t=stall.t, kind="watchdog.loop_stalled", severity="critical", source=SOURCE, text=text,
            data={"agent": slot.name if slot is not None else None, "where": where, "stall_s": round(held, 6),
                  "actuators": {name: value for name, value, _ in safe}}), stall.sent)
        if slot is not None:
            slot.stats.state = "stalled"
            slot.stats.stalls += 1
            self._put(f"{self.root}/health/{slot.name}", self.health(slot), stall.sent)

    def _send_safe(self, sent: list[tuple[str, type[Message], bytes, int]] | None = None) -> None:
        t = self.clock.now()
        for name, value, unit in self._safe:
            self._put(f"{self.root}/actuator/{name}", make_command(t, value, SOURCE, unit), sent)

    # -- Zenoh, from either thread -------------------------------------------------------------------------

    def _declare(self, key: str, model: type[Message]) -> None:
        if self.session is None or key in self._publishers:
            return
        try:
            self._publishers[key] = self.session.declare_publisher(
                key, allowed_destination=zenoh.Locality.REMOTE, congestion_control=zenoh.CongestionControl.DROP,
                express=True, encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(model.schema_id()))
        except zenoh.ZError as exc:
            log.warning("the watchdog cannot publish on %s: %s", key, exc)

    def _put(self, key: str, msg: Message, sent: list[tuple[str, type[Message], bytes, int]] | None) -> None:
        """Send ``msg`` to remote participants now, without the loop (Zenoh's publishers are thread-safe)."""
        data = msg.__pydantic_serializer__.to_json(msg)
        if sent is not None:
            sent.append((key, type(msg), data, self.clock.now_ns()))
        pub = self._publishers.get(key)
        if pub is None:
            return
        sn = self._sn[key] = self._sn.get(key, 0) + 1
        try:
            pub.put(data, source_info=zenoh.SourceInfo(pub.id, sn))
        except zenoh.ZError as exc:
            log.warning("the watchdog could not send %s: %s", key, exc)
