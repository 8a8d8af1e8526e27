"""The bus: typed publish/subscribe of pydantic messages over Eclipse Zenoh.

In-process delivery is direct: ``publish`` hands the (frozen, already
validated) message object to every matching local subscription, in order, on
the event loop, without serialising it. Zenoh carries the same message to
remote participants: each key gets a publisher restricted to
``Locality.REMOTE`` whose matching listener tells whether anybody outside this
session listens, so the JSON is produced only when someone (a remote peer or
the recorder) needs it.

Remote samples arrive on Zenoh's threads. The callback first applies the
checks of :mod:`eaauvs._inbound` (no wildcard in the key, the payload within its
size limit, and in a vehicle's process the category one a remote participant
may write, within its rate), then appends the raw bytes to a bounded buffer
(drop-oldest for streams; for lossless categories, refuse-newest with an
overflow report) and schedules a drain on the loop with
``call_soon_threadsafe``. Decoding happens on the loop, in the bus, never in
an agent, and it is strict: no string or boolean becomes a number, and a
model's ``unit`` and ``source`` must be given. A malformed payload is dropped,
counted per key and reported as a ``bus.malformed_payload`` event.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Generic, Protocol, Sequence, TypeVar

import pydantic
import zenoh

from ._clock import Clock
from ._errors import BusError
from ._inbound import REJECTION_EVENTS, InboundLimits, RemotePolicy, Rejections, origin_of
from ._keys import LOSSLESS_CATEGORIES, category_of
from ._mailbox import Mailbox
from ._messages import Event, Message

__all__ = ["Bus", "Subscription", "BusStats", "RecorderLike"]

log = logging.getLogger("eaauvs.bus")

M = TypeVar("M", bound=Message)


class RecorderLike(Protocol):
    def write(self, topic: str, model: type[Any], data: bytes, log_time_ns: int, origin: str = "") -> None: ...


@dataclass
class BusStats:
    published: int = 0
    delivered: int = 0
    remote_sent: int = 0
    remote_received: int = 0
    malformed: dict[str, int] = field(default_factory=dict)
    rejected: dict[tuple[str, str], int] = field(default_factory=dict)  # (reason, category) -> count
    type_mismatch: int = 0
    callback_errors: int = 0


class Subscription(Generic[M]):
    """What one subscriber receives: a mailbox, the latest message, or a callback.

    ``latest``/``latest_key`` always hold the newest message. Messages also go
    to the mailbox (``get``, ``drain``, ``async for``) unless the subscription
    was made with a ``callback``, which the bus calls synchronously instead.
    """

    def __init__(
        self,
        bus: "Bus",
        pattern: str,
        model: type[M],
        mailbox: Mailbox[tuple[str, M]] | None,
        callback: Callable[[str, M], None] | None,
        owner: str,
    ) -> None:
        self.bus = bus
        self.pattern = pattern
        self.model = model
        self.mailbox = mailbox
        self.callback = callback
        self.owner = owner
        self.latest: M | None = None
        self.latest_key: str | None = None
        self.closed = False

    async def get(self) -> tuple[str, M]:
        if self.mailbox is None:
            raise BusError("this subscription has no mailbox (it delivers to a callback, or keeps only the latest)")
        return await self.mailbox.get()

    def drain(self) -> list[tuple[str, M]]:
        return self.mailbox.drain() if self.mailbox is not None else []

    def __aiter__(self) -> "Subscription[M]":
        return self

    async def __anext__(self) -> tuple[str, M]:
        return await self.get()

    @property
    def dropped(self) -> int:
        return self.mailbox.dropped if self.mailbox is not None else 0

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.bus._unsubscribe(self)


class _Outlet:
    """The remote side of one key: a Zenoh publisher and whether anyone listens."""

    __slots__ = ("publisher", "matching", "listener", "loop", "waiters", "id", "sn")

    def __init__(self, session: zenoh.Session, key: str, model: type[Message],
                 loop: asyncio.AbstractEventLoop) -> None:
        lossless = category_of(key) in LOSSLESS_CATEGORIES
        self.publisher = session.declare_publisher(
            key,
            allowed_destination=zenoh.Locality.REMOTE,
            congestion_control=zenoh.CongestionControl.BLOCK if lossless else zenoh.CongestionControl.DROP,
            encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(model.schema_id()),
        )
        self.loop = loop
        self.waiters: list[asyncio.Event] = []
        # every put names this publisher (this session's id) as its source, so a remote recorder or console
        # can tell whose sample it is (with access control on, only a vehicle may put on a vehicle's keys)
        self.id = self.publisher.id
        self.sn = 0
        self.listener = self.publisher.declare_matching_listener(self._on_matching)
        self.matching = bool(self.publisher.matching_status.matching)

    def _on_matching(self, status: Any) -> None:  # Zenoh thread: a bool store is atomic
        self.matching = bool(status.matching)
        if self.matching:
            for event in list(self.waiters):
                try:
                    self.loop.call_soon_threadsafe(event.set)
                except RuntimeError:  # the loop has closed
                    pass

    def close(self) -> None:
        for thing in (self.listener, self.publisher):
            try:
                thing.undeclare()
            except zenoh.ZError:
                pass


class _Inlet:
    """The remote side of one (pattern, model): a Zenoh subscriber feeding the loop."""

    def __init__(self, bus: "Bus", pattern: str, model: type[Message], capacity: int) -> None:
        self.bus = bus
        self.pattern = pattern
        self.model = model
        self.lossless = category_of(pattern) in LOSSLESS_CATEGORIES
        self.limit = bus.limits.payload_limit(model)
        self.policy = bus.policy
        self.rejections = bus.rejections
        # Both bounded, both thread-safe for one appender and one popper. A stream drops its oldest;
        # a lossless category refuses the newcomer and reports it, rather than blocking Zenoh's thread
        # (which would stall every other sample on the link).
        self.buffer: deque[tuple[str, bytes, str]] = deque(maxlen=None if self.lossless else capacity)
        self.capacity = capacity
        self.dropped = 0
        self.subscriptions: list[Subscription[Any]] = []  # the local subscriptions it feeds
        self._scheduled = False
        self._lock = threading.Lock()
        self.subscriber = bus.session.declare_subscriber(
            pattern, self._on_sample, allowed_origin=zenoh.Locality.REMOTE
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:  # runs on a Zenoh thread
        key = str(sample.key_expr)
        policy = self.policy
        if "*" in key or "$" in key:
            # with a policy, the first guarding sentinel counts a wildcard that spans categories
            if policy is None or "*" not in category_of(key):
                self.rejections.count("wildcard", origin_of(sample), category_of(key))
            return
        payload = sample.payload
        if len(payload) > self.limit:
            self.rejections.count("oversize", origin_of(sample), category_of(key))
            return
        if policy is not None:
            if not policy.allows(key):
                return  # a sentinel of the policy counts it
            category = category_of(key)
            if not policy.rate_ok(category, origin_of(sample)):
                self.rejections.count("rate_limited", origin_of(sample), category)
                return
        item = (key, payload.to_bytes(), origin_of(sample) if self.bus.recorder is not None else "")
        buf = self.buffer
        if self.lossless:
            if len(buf) >= self.capacity:
                self.rejections.count("overflow", origin_of(sample), category_of(key))
                return
        elif len(buf) == buf.maxlen:
            self.dropped += 1
        buf.append(item)
        with self._lock:
            if self._scheduled:
                return
            self._scheduled = True
        try:
            self.bus.loop.call_soon_threadsafe(self._drain)
        except RuntimeError:  # the loop has closed: the process is stopping
            pass

    def _pop_all(self) -> list[tuple[str, bytes, str]]:
        buf = self.buffer
        items = []
        while buf:
            items.append(buf.popleft())
        return items

    def _drain(self) -> None:  # on the loop
        with self._lock:
            self._scheduled = False
        for key, data, origin in self._pop_all():
            self.bus._receive_remote(self, key, data, origin)

    def close(self) -> None:
        try:
            self.subscriber.undeclare()
        except zenoh.ZError:
            pass


class _Sentinel:
    """Counts remote samples on a category the vehicle's process keeps for itself; delivers nothing."""

    def __init__(self, bus: "Bus", pattern: str, first: bool) -> None:
        self.category = category_of(pattern)
        self.first = first  # counts a wildcard key that spans categories, once
        self.policy = bus.policy
        self.rejections = bus.rejections
        self.subscriber = bus.session.declare_subscriber(pattern, self._on_sample,
                                                         allowed_origin=zenoh.Locality.REMOTE)

    def _on_sample(self, sample: zenoh.Sample) -> None:  # runs on a Zenoh thread
        key = str(sample.key_expr)
        category = category_of(key)
        if "*" in key or "$" in key:
            if category == self.category or (self.first and "*" in category):
                self.rejections.count("wildcard", origin_of(sample), category)
            return
        assert self.policy is not None
        if category == self.category and not self.policy.allows(key):
            self.rejections.count("denied", origin_of(sample), category)

    def close(self) -> None:
        try:
            self.subscriber.undeclare()
        except zenoh.ZError:
            pass


_REQUIRED_IF_DECLARED = ("unit", "source")
_MAX_RECORDING_OWNERS = 4096  # remote keys whose recording inlet is remembered; forgotten all at once beyond
_required_cache: dict[type[Message], tuple[str, ...]] = {}


def _required(model: type[Message]) -> tuple[str, ...]:
    """The fields a remote payload of ``model`` must give even where the model has a default."""
    req = _required_cache.get(model)
    if req is None:
        req = _required_cache[model] = tuple(f for f in _REQUIRED_IF_DECLARED if f in model.model_fields)
    return req


def _deliver(bus: "Bus", subs: Sequence[Subscription[Any]], key: str, msg: Message) -> int:
    """Hand ``msg`` to each of ``subs`` whose model it is, in order: the one delivery of a local message and of a
    remote sample. Each subscription keeps it as ``latest``, and calls its callback (whose exception is counted
    and logged, never raised to the publisher) or puts it in its mailbox (a full lossless one refuses it, and
    ``bus`` reports the overflow); one of another model is counted as a type mismatch. Returns how many took
    it."""
    delivered = 0
    for sub in subs:
        if not isinstance(msg, sub.model):  # a subscriber of another model on this key (never a remote sample's)
            bus.stats.type_mismatch += 1
            continue
        delivered += 1
        sub.latest = msg
        sub.latest_key = key
        cb = sub.callback
        if cb is not None:
            try:
                cb(key, msg)
            except Exception:  # a subscriber's bug must not reach the publisher
                bus.stats.callback_errors += 1
                log.exception("subscription callback of %s on %s failed", sub.owner, sub.pattern)
            continue
        mb = sub.mailbox
        if mb is not None and not mb.put((key, msg)) and mb._lossless:
            bus._overflow(sub, key)
    return delivered


class Bus:
    """Typed publish/subscribe, local on the loop and remote over Zenoh.

    ``event_key`` is where the bus reports its own problems (malformed
    payloads, overflowing lossless mailboxes, refused remote samples), as
    ``bus.*`` events: ``eaauvs/<vehicle>/event/bus`` by the key rule.
    ``policy``: in a vehicle's process, what remote participants may write
    (:class:`~eaauvs._inbound.RemotePolicy`); None takes every category (a
    console, a replica). ``limits`` bound remote payloads and commands.
    """

    def __init__(
        self,
        session: zenoh.Session | None,
        clock: Clock,
        *,
        event_key: str,
        recorder: RecorderLike | None = None,
        remote_capacity: int = 256,
        policy: RemotePolicy | None = None,
        limits: InboundLimits | None = None,
    ) -> None:
        self.session = session
        self.clock = clock
        self.event_key = event_key
        self.recorder = recorder
        self.remote_capacity = remote_capacity
        self.loop = asyncio.get_running_loop()
        self.stats = BusStats()
        self._subs: list[Subscription[Any]] = []
        self._routes: dict[str, tuple[Subscription[Any], ...]] = {}
        self._outlets: dict[str, _Outlet | None] = {}
        self._inlets: dict[tuple[str, type[Message]], _Inlet] = {}
        self._recording_owners: dict[str, _Inlet] = {}  # remote key -> the inlet that records its samples
        self._keyexprs: dict[str, zenoh.KeyExpr] = {}
        self._malformed_reported: dict[str, float] = {}
        self._closed = False
        self.policy = policy
        self.limits = limits or (policy.limits if policy is not None else InboundLimits())
        self.rejections = Rejections(self.loop, self._report_rejection)
        self.stats.rejected = self.rejections.totals
        self._liveliness: list[Callable[[], None]] = []
        self._sentinels: list[_Sentinel] = []
        if policy is not None and session is not None:
            patterns = policy.denied_patterns()
            self._sentinels = [_Sentinel(self, p, i == 0) for i, p in enumerate(patterns)]

    def remote_pending(self) -> bool:
        """True while a remote sample has been received on a Zenoh thread and not yet delivered on the loop."""
        for inlet in self._inlets.values():
            if inlet._scheduled:
                return True
        return False

    # -- publishing -------------------------------------------------------

    def publish(self, key: str, msg: Message) -> None:
        """Deliver ``msg`` to local subscribers now, in order, and to remote ones."""
        if self._closed:
            return
        stats = self.stats
        stats.published += 1
        subs = self._routes.get(key)
        if subs is None:
            subs = self._route(key)
        if subs:
            stats.delivered += _deliver(self, subs, key, msg)
        try:
            outlet = self._outlets[key]
        except KeyError:
            outlet = self._outlet(key, type(msg))
        recorder = self.recorder
        if recorder is None and (outlet is None or not outlet.matching):
            return
        data = msg.__pydantic_serializer__.to_json(msg)
        if recorder is not None:
            recorder.write(key, type(msg), data, self.clock.now_ns())
        if outlet is not None and outlet.matching:
            try:
                outlet.sn += 1
                outlet.publisher.put(data, source_info=zenoh.SourceInfo(outlet.id, outlet.sn))
                stats.remote_sent += 1
            except zenoh.ZError as exc:
                log.warning("could not send %s to remote peers: %s", key, exc)

    def _outlet(self, key: str, model: type[Message]) -> _Outlet | None:
        self._check_key(key, wildcards=False)
        outlet = _Outlet(self.session, key, model, self.loop) if self.session is not None else None
        self._outlets[key] = outlet
        return outlet

    async def wait_remote_subscriber(self, key: str, model: type[Message], timeout: float) -> bool:
        """Wait (on Zenoh's matching event) until a remote participant subscribes to ``key``."""
        outlet = self._outlets.get(key) or self._outlet(key, model)
        if outlet is None:
            return False
        if outlet.matching:
            return True
        event = asyncio.Event()
        outlet.waiters.append(event)
        try:
            if outlet.matching:
                return True
            await asyncio.wait_for(event.wait(), timeout)
            return True
        except asyncio.TimeoutError:
            return False
        finally:
            outlet.waiters.remove(event)

    # -- subscribing ------------------------------------------------------

    def subscribe(
        self,
        pattern: str,
        model: type[M],
        *,
        owner: str = "",
        maxlen: int | None = None,
        lossless: bool | None = None,
        callback: Callable[[str, M], None] | None = None,
        remote: bool = True,
        latest_only: bool = False,
    ) -> Subscription[M]:
        """Receive every ``model`` message on keys matching ``pattern``.

        Streams keep the newest ``maxlen`` messages (default 64); lossless
        categories (operator, control, validity, event) keep up to ``maxlen``
        (default 4096) and report an overflow instead of dropping silently.
        ``latest_only``: no mailbox and no callback, only ``latest`` (for a
        reader that samples the newest message, as a plant its commands).
        """
        if self._closed:
            raise BusError("the bus is closed")
        self._check_key(pattern, wildcards=True)
        if lossless is None:
            lossless = category_of(pattern) in LOSSLESS_CATEGORIES
        if latest_only and callback is not None:
            raise BusError("a latest-only subscription has no callback")
        mailbox = None
        if callback is None and not latest_only:
            mailbox = Mailbox(self.clock.activity, maxlen or (4096 if lossless else 64), lossless)
        sub = Subscription(self, pattern, model, mailbox, callback, owner)
        self._subs.append(sub)
        self._routes.clear()
        if remote and self.session is not None and self._remote_inlet_allowed(pattern, model):
            ident = (pattern, model)
            inlet = self._inlets.get(ident)
            if inlet is None:
                inlet = self._inlets[ident] = _Inlet(self, pattern, model, self.remote_capacity)
                self._recording_owners.clear()
            inlet.subscriptions.append(sub)
            sub._inlet_ident = ident  # type: ignore[attr-defined]
        return sub

    def _remote_inlet_allowed(self, pattern: str, model: type[Message]) -> bool:
        """Under a policy, remote samples reach a subscription only where a remote participant may write,
        and operator commands only as signed commands, for the interface agent to verify."""
        policy = self.policy
        if policy is None:
            return True
        if not policy.allows_pattern(pattern):
            return False
        if category_of(pattern) == "operator" and pattern.startswith(policy.root + "/"):
            from ._messages import SignedCommand
            return issubclass(model, SignedCommand)
        return True

    def _unsubscribe(self, sub: Subscription[Any]) -> None:
        if sub in self._subs:
            self._subs.remove(sub)
            self._routes.clear()
        ident = getattr(sub, "_inlet_ident", None)
        inlet = self._inlets.get(ident) if ident is not None else None
        if inlet is not None:
            inlet.subscriptions.remove(sub)
            if not inlet.subscriptions:
                self._inlets.pop(ident).close()
                self._recording_owners.clear()

    def _keyexpr(self, key: str) -> zenoh.KeyExpr:
        ke = self._keyexprs.get(key)
        if ke is None:
            ke = self._keyexprs[key] = zenoh.KeyExpr(key)
        return ke

    def _route(self, key: str) -> tuple[Subscription[Any], ...]:
        ke = self._keyexpr(key)
        subs = tuple(s for s in self._subs if self._keyexpr(s.pattern).intersects(ke))
        self._routes[key] = subs
        return subs

    def _check_key(self, key: str, *, wildcards: bool) -> None:
        if not wildcards and "*" in key:
            raise BusError(f"cannot publish on {key!r}: a published key has no wildcards")
        try:
            self._keyexpr(key)
        except zenoh.ZError:
            raise BusError(
                f"{key!r} is not a valid key expression: chunks are separated by single '/',"
                " with no empty chunk and no leading or trailing '/'"
            ) from None

    # -- remote input -----------------------------------------------------

    def _receive_remote(self, inlet: _Inlet, key: str, data: bytes, origin: str = "") -> None:
        self.stats.remote_received += 1
        model = inlet.model
        try:
            msg = model.model_validate_json(data, strict=True)
        except pydantic.ValidationError as exc:
            first = exc.errors()[0]
            self._malformed(key, model, ".".join(str(p) for p in first.get("loc", ())) or "payload", first["msg"])
            return
        missing = [f for f in _required(model) if f not in msg.model_fields_set]
        if missing:
            self._malformed(key, model, missing[0], "Field required (a remote payload names it)")
            return
        _deliver(self, inlet.subscriptions, key, msg)
        if self.recorder is not None and self._records(inlet, key):
            self.recorder.write(key, model, data, self.clock.now_ns(), origin=f"remote:{origin or 'unidentified'}")

    def _records(self, inlet: _Inlet, key: str) -> bool:
        """Whether ``inlet`` is the one that records the remote samples on ``key``.

        Zenoh hands a sample to every subscriber whose pattern matches its key, so under overlapping
        patterns (``rep/**`` and ``rep/depth/**``) several inlets receive the same sample. The oldest
        open inlet whose pattern includes the key records it, so it is written once, with that inlet's
        model (a sample that model refuses is reported as malformed and not recorded). An inlet closed
        with samples still buffered records them only if no open inlet covers the key.
        """
        owners = self._recording_owners
        owner = owners.get(key)
        if owner is None:
            ke = zenoh.KeyExpr(key)  # not cached in _keyexprs: remote peers choose these keys
            owner = next((i for i in self._inlets.values() if self._keyexpr(i.pattern).includes(ke)), inlet)
            if len(owners) >= _MAX_RECORDING_OWNERS:
                owners.clear()
            owners[key] = owner
        return owner is inlet

    def _malformed(self, key: str, model: type[Message], where: str, what: str) -> None:
        stats = self.stats
        stats.malformed[key] = stats.malformed.get(key, 0) + 1
        text = f"dropped a malformed {model.__name__} from a remote peer on {key}: {where}: {what}"
        now = self.clock.now()
        wall = time.monotonic()  # a remote peer's rate is a wall-clock matter, whatever clock the mission runs on
        last = self._malformed_reported.get(key)
        if last is not None and wall - last < 1.0:
            return  # counted; at most one event per key per second
        self._malformed_reported[key] = wall
        log.warning("%s", text)
        self.publish(
            self.event_key,
            Event(t=now, kind="bus.malformed_payload", severity="warning", source="bus",
                  text=text, data={"key": key, "count": stats.malformed[key]}),
        )

    def _report_rejection(self, reason: str, origin: str, category: str, count: int, total: int) -> None:
        if self._closed:
            return
        kind, severity, meaning = REJECTION_EVENTS[reason]
        where = f"{category!r} keys" if category and "*" not in category else "a wildcard key"
        text = (f"dropped {count} remote sample{'s' if count != 1 else ''} on {where} from {origin} "
                f"({total} in all): {meaning}")
        log.warning("%s", text)
        self.publish(self.event_key, Event(t=self.clock.now(), kind=kind, severity=severity, source="bus", text=text,  # type: ignore[arg-type]
                                           data={"reason": reason, "origin": origin, "category": category,
                                                 "count": count, "total": total}))

    def _overflow(self, sub: Subscription[Any], key: str) -> None:
        text = (f"mailbox of {sub.owner or 'a subscriber'} on {sub.pattern} is full;"
                f" a message on {key} was refused ({sub.dropped} so far)")
        log.error("%s", text)
        if category_of(key) != "event":  # never recurse on the event stream itself
            self.publish(self.event_key, Event(t=self.clock.now(), kind="bus.overflow",
                                               severity="error", source="bus", text=text))

    # -- liveliness -------------------------------------------------------

    def watch_liveliness(self, pattern: str, callback: Callable[[str, bool], None]) -> Callable[[], None]:
        """Call ``callback(key, alive)`` on the loop when a remote Zenoh liveliness token matching ``pattern``
        appears (True; those alive already count) or goes (False: undeclared, or its session died or was cut
        off). Returns a function that stops the watch. Without a session nothing is ever seen."""
        if self.session is None:
            return lambda: None
        loop = self.loop

        def on_token(sample: zenoh.Sample) -> None:  # a Zenoh thread
            alive = sample.kind == zenoh.SampleKind.PUT
            try:
                loop.call_soon_threadsafe(callback, str(sample.key_expr), alive)
            except RuntimeError:  # the loop has closed
                pass

        sub = self.session.liveliness().declare_subscriber(pattern, on_token, history=True)

        def stop() -> None:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._liveliness.append(stop)
        return stop

    # -- lifecycle --------------------------------------------------------

    def close(self) -> None:
        """Undeclare every Zenoh entity (the session itself belongs to the caller), after reporting what
        was refused since the last report."""
        if self._closed:
            return
        for stop in self._liveliness:
            stop()
        for sentinel in self._sentinels:
            sentinel.close()
        for inlet in self._inlets.values():
            inlet.close()
        self.rejections.flush()  # what was refused since the last report: nothing refused goes unreported
        self._closed = True
        for outlet in self._outlets.values():
            if outlet is not None:
                outlet.close()
        self._inlets.clear()
        self._outlets.clear()
