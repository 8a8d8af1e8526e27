"""Playing a recording back through the console: the same page, fed from an MCAP file.

The recording is read once (:func:`eaauvs._recording.iter_messages`), keeping the vehicle's own messages
(not what remote participants sent it) on the keys the console shows. Streams (truth, representations,
telemetry) are thinned at load to :data:`~eaauvs._operator_console.state.SAMPLE_DT_S` per key, which is
what the page keeps of them anyway; events, replies, health, decisions, safety, authority and camera
frames are kept whole. Payloads stay as bytes and are decoded when played.

:class:`Replay` holds the position (recording time, s since the first message), the speed (0.5x to 10x)
and whether it plays. Playing forward feeds the messages up to the new position to the states; a seek
backwards rebuilds the states from the start (the histories in time order, and for each "latest only"
key just its last message before the position), so any position looks as if played to.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pydantic

from .._errors import ConsoleReplayError
from .._messages import Message
from .._recording import iter_messages, summarize
from .state import SAMPLE_DT_S, route

__all__ = ["Replay", "ConsoleReplayError", "SPEEDS"]

SPEEDS = (0.5, 1.0, 2.0, 5.0, 10.0)
THINNED = frozenset({"truth", "rep", "telemetry"})
HISTORIES = frozenset({"truth", "telemetry", "event", "reply"})  # everything before a position matters


#: ``feed(what, key, message, at)``: ``at`` is the message's time in the recording (s from its start)
Feed = Callable[[str, str, Message, float], None]


@dataclass(frozen=True)
class _Item:
    t_ns: int
    key: str
    what: str
    data: bytes


class Replay:
    """A recording's console-relevant messages, and a play head over them."""

    def __init__(self, path: Path) -> None:
        summary = summarize(path)  # RecordingError, a sentence, for a missing or broken file
        self.path = path
        topics = [c.topic for c in summary.channels if not c.origin and route(c.topic) is not None]
        if not topics:
            raise ConsoleReplayError(f"{path} holds nothing the console shows (no telemetry, truth, representations, "
                                     "events or health of a vehicle)")
        items: list[_Item] = []
        last_kept: dict[str, int] = {}
        thin_ns = int(SAMPLE_DT_S * 1e9) - 1000
        for m in iter_messages(path, topics):
            if m.origin:
                continue
            what = route(m.topic)[0]  # type: ignore[index]
            if what in THINNED:
                last = last_kept.get(m.topic)
                if last is not None and 0 <= m.log_time_ns - last < thin_ns:
                    continue
                last_kept[m.topic] = m.log_time_ns
            items.append(_Item(m.log_time_ns, m.topic, what, m.data))
        items.sort(key=lambda i: i.t_ns)
        self.items = items
        self.times = [i.t_ns for i in items]
        self.t0_ns = items[0].t_ns if items else 0
        self.duration_s = (items[-1].t_ns - self.t0_ns) / 1e9 if items else 0.0
        self.vehicles = sorted({i.key.split("/")[1] for i in items})
        self.position_s = 0.0
        self.speed = 1.0
        self.playing = False
        self._index = 0  # items before it have been fed
        self.malformed = 0

    # -- the play head -----------------------------------------------------------------------------

    def status(self) -> dict[str, object]:
        return {"position_s": round(self.position_s, 3), "duration_s": round(self.duration_s, 3),
                "speed": self.speed, "playing": self.playing, "file": str(self.path), "speeds": list(SPEEDS)}

    def set_speed(self, speed: float) -> None:
        self.speed = min(max(float(speed), SPEEDS[0]), SPEEDS[-1])

    def advance(self, dt_wall_s: float, feed: Feed) -> None:
        """Play ``dt_wall_s`` of wall time at the current speed (nothing when paused)."""
        if not self.playing:
            return
        self.position_s = min(self.duration_s, self.position_s + dt_wall_s * self.speed)
        self._feed_to(self.position_s, feed)
        if self.position_s >= self.duration_s:
            self.playing = False

    def seek(self, position_s: float, reset: Callable[[], None], feed: Feed) -> None:
        """Jump to ``position_s``: forward by playing, backward by rebuilding from the start."""
        position_s = min(max(0.0, float(position_s)), self.duration_s)
        if position_s >= self.position_s:
            self.position_s = position_s
            self._feed_to(position_s, feed)
            return
        reset()
        self.position_s = position_s
        end = self._end_index(position_s)
        latest: dict[str, int] = {}
        for i in range(end):
            item = self.items[i]
            if item.what not in HISTORIES:
                latest[item.key] = i
        keep = set(latest.values())
        for i in range(end):
            item = self.items[i]
            if item.what in HISTORIES or i in keep:
                self._feed(item, feed)
        self._index = end

    def _end_index(self, position_s: float) -> int:
        return bisect.bisect_right(self.times, self.t0_ns + int(round(position_s * 1e9)))

    def _feed_to(self, position_s: float, feed: Feed) -> None:
        end = self._end_index(position_s)
        for i in range(self._index, end):
            self._feed(self.items[i], feed)
        self._index = max(self._index, end)

    def _feed(self, item: _Item, feed: Feed) -> None:
        what, model = route(item.key)  # type: ignore[misc]
        try:
            msg = model.model_validate_json(item.data)
        except pydantic.ValidationError:
            self.malformed += 1
            return
        feed(what, item.key, msg, (item.t_ns - self.t0_ns) / 1e9)
