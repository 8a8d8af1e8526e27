"""What a process takes from remote participants, checked on Zenoh's thread before it reaches the loop.

Every remote sample passes three checks in the Zenoh callback, before any decoding and before the
event loop is woken:

1. its key holds no wildcard (a put on ``eaauvs/**`` would otherwise reach every subscriber at once);
2. its payload is no larger than its limit (the model's own ``max_wire_bytes``, else the default);
3. in a vehicle's process (a :class:`RemotePolicy`), its category is one remote participants may write
   (operator commands, and what the mission's ``network.accept_remote`` declares); operator commands
   also pass a per-origin token bucket, so that a flood is dropped here and never reaches the loops.

A refused sample is counted by (reason, origin, category) and reported once a second per
(reason, origin, category) as one event, not one per key. In a vehicle's process, Zenoh's transport
caps remote puts on the guarded categories at 10 a second each (:func:`eaauvs._network.guard_downsampling`),
so a flood costs the process almost nothing and the counts are of what got past that cap. The origin is what the sender declares
(Zenoh's source info: its session id) or ``unidentified``; it is not authenticated. The authenticated
identity of an operator is the signer of its command (:mod:`eaauvs.commands`).
"""

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import zenoh

from ._keys import CATEGORIES, REMOTE_WRITABLE_CATEGORIES, category_of

__all__ = ["InboundLimits", "RemotePolicy", "Rejections", "TokenBucket", "origin_of", "REJECTION_EVENTS"]

DEFAULT_PAYLOAD_BYTES = 64 * 1024
REPORT_PERIOD_S = 1.0

#: Reason -> (event kind, severity, what it means)
REJECTION_EVENTS: dict[str, tuple[str, str, str]] = {
    "denied": ("bus.remote_denied", "warning",
               "this vehicle takes only operator commands (and what network.accept_remote declares) "
               "from remote participants"),
    "wildcard": ("bus.wildcard_key", "warning", "a key with a wildcard is never delivered to an agent"),
    "oversize": ("bus.oversize_payload", "warning", "payloads larger than their limit are dropped before decoding"),
    "rate_limited": ("bus.rate_limited", "warning", "commands beyond the per-origin rate limit are dropped"),
    "overflow": ("bus.overflow", "error", "the buffer of a lossless category was full: these messages are lost"),
}


@dataclass(frozen=True)
class InboundLimits:
    """Limits on remote input: payload sizes (bytes; ``camera_bytes`` for models whose ``wire_size`` is
    ``"camera"``) and operator commands per origin (per second, burst)."""

    def payload_limit(self, model: type) -> int:
        return self.camera_bytes if getattr(model, "wire_size", "") == "camera" else self.payload_bytes


    payload_bytes: int = DEFAULT_PAYLOAD_BYTES
    camera_bytes: int = 4 * 1024 * 1024
    commands_per_s: float = 50.0
    command_burst: int = 100


class TokenBucket:
    """``rate`` tokens a second up to ``burst``; :meth:`take` is False when none is left. Wall time."""

    __slots__ = ("rate", "burst", "tokens", "stamp")

    def __init__(self, rate: float, burst: int) -> None:
        self.rate = rate
        self.burst = float(burst)
        self.tokens = float(burst)
        self.stamp = time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate)
        self.stamp = now
        if tokens < 1.0:
            self.tokens = tokens
            return False
        self.tokens = tokens - 1.0
        return True


def origin_of(sample: zenoh.Sample) -> str:
    """The sender's declared Zenoh session id, or ``unidentified``."""
    info = sample.source_info
    if info is None:
        return "unidentified"
    return str(info.source_id.zid)


class RemotePolicy:
    """What the process of vehicle ``root`` (``eaauvs/<vehicle>``) takes from remote participants.

    ``accept``: key expressions relative to the root (``sensor/**``) that other nodes of the same
    mission publish, beyond operator commands.
    """

    def __init__(self, root: str, accept: list[str] | tuple[str, ...] = (), limits: InboundLimits | None = None) -> None:
        self.root = root
        self.limits = limits or InboundLimits()
        self.accept = tuple(zenoh.KeyExpr(f"{root}/{pattern}") for pattern in accept)
        self._buckets: dict[str, TokenBucket] = {}
        # origins are self-declared: a sender that claims a new one for every command would get a new
        # burst each time, so all origins together also share one bucket, four times one origin's
        self._all = TokenBucket(4.0 * self.limits.commands_per_s, 2 * self.limits.command_burst)
        self._lock = threading.Lock()

    def allows(self, key: str) -> bool:
        """May a remote participant write ``key`` (a key with no wildcards)?"""
        if not key.startswith(self.root + "/"):
            return True  # another vehicle's keys are that vehicle's business
        if category_of(key) in REMOTE_WRITABLE_CATEGORIES:
            return True
        if self.accept:
            ke = zenoh.KeyExpr(key)
            return any(a.includes(ke) for a in self.accept)
        return False

    def allows_pattern(self, pattern: str) -> bool:
        """Could any key matching ``pattern`` be allowed (does a remote inlet make sense)?"""
        if not pattern.startswith(self.root + "/"):
            return True
        cat = category_of(pattern)
        if cat in REMOTE_WRITABLE_CATEGORIES or "*" in cat:
            return True
        ke = zenoh.KeyExpr(pattern)
        return any(a.intersects(ke) for a in self.accept)

    def denied_patterns(self) -> list[str]:
        """One key expression per category this process guards, for the sentinels that count forgeries."""
        return [f"{self.root}/{cat}/**" for cat in sorted(CATEGORIES - REMOTE_WRITABLE_CATEGORIES)]

    def rate_ok(self, category: str, origin: str) -> bool:
        """The per-origin token bucket of operator commands (any other category passes)."""
        if category not in REMOTE_WRITABLE_CATEGORIES:
            return True
        with self._lock:
            bucket = self._buckets.get(origin)
            if bucket is None:
                if len(self._buckets) > 1024:  # origins are self-declared: keep the table bounded
                    self._buckets.clear()
                bucket = self._buckets[origin] = TokenBucket(self.limits.commands_per_s, self.limits.command_burst)
            return bucket.take() and self._all.take()


@dataclass
class Rejections:
    """Refused remote samples: counted on Zenoh's threads, reported on the loop once a second.

    ``report(reason, origin, category, count, total)`` is called on the loop for each
    (reason, origin, category) seen since the last report.
    """

    loop: asyncio.AbstractEventLoop
    report: Callable[[str, str, str, int, int], None]
    totals: dict[tuple[str, str], int] = field(default_factory=dict)  # (reason, category) -> count
    _window: dict[tuple[str, str, str], int] = field(default_factory=dict)
    _all: dict[tuple[str, str, str], int] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _scheduled: bool = False
    _next: float = 0.0

    def count(self, reason: str, origin: str, category: str) -> None:  # any thread
        ident = (reason, origin, category)
        with self._lock:
            self._window[ident] = self._window.get(ident, 0) + 1
            self.totals[(reason, category)] = self.totals.get((reason, category), 0) + 1
            if self._scheduled:
                return
            now = time.monotonic()
            delay = max(0.0, self._next - now)
            self._scheduled = True
        try:
            if delay == 0.0:
                self.loop.call_soon_threadsafe(self.flush)
            else:
                self.loop.call_soon_threadsafe(self.loop.call_later, delay, self.flush)
        except RuntimeError:  # the loop has closed: the process is stopping
            pass

    def flush(self) -> None:  # on the loop
        with self._lock:
            window, self._window = self._window, {}
            self._scheduled = False
            self._next = time.monotonic() + REPORT_PERIOD_S
            for ident, n in window.items():
                self._all[ident] = self._all.get(ident, 0) + n
            alls = dict(self._all)
        for (reason, origin, category), n in sorted(window.items()):
            self.report(reason, origin, category, n, alls[(reason, origin, category)])

    @property
    def total(self) -> int:
        return sum(self.totals.values())
