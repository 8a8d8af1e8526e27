"""Record bus traffic to MCAP files and read it back.

A :class:`Recorder` writes every bus message it is given to a chunked,
lz4-compressed MCAP file. Each Zenoh key expression becomes one MCAP channel
(message encoding ``"json"``); each pydantic model class becomes one schema
(schema encoding ``"jsonschema"``, data = ``model.model_json_schema()``).
Output is deterministic: identical ``write`` calls give byte-identical files,
because nothing derived from the wall clock is written.

The reading side (:func:`summarize`, :func:`iter_messages`, :func:`read_json`)
uses the summary section of a properly closed file. A file without a readable
summary (e.g. the recorder process died, or the file was cut short) is scanned
from the start instead, and everything up to the last complete chunk is
recovered; such a summary has ``complete=False``. Files that are missing,
empty or not MCAP raise :class:`RecordingError`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import pydantic
from mcap.reader import SeekingReader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.summary import Summary
from mcap.writer import CompressionType, Writer

from ._errors import RecordingClosed, RecordingError  # with the others, so that the CLI catches them without mcap

__all__ = [
    "ChannelSummary",
    "RecordedMessage",
    "Recorder",
    "RecordingClosed",
    "RecordingError",
    "RecordingSummary",
    "format_summary",
    "iter_messages",
    "read_json",
    "read_metadata",
    "summarize",
]

_MAGIC = b"\x89MCAP0\r\n"
METADATA_NAME = "eaauvs.recording"
DEFAULT_CHUNK_SIZE = 1024 * 1024

StrPath = str | os.PathLike[str]


class Recorder:
    """Write bus messages to one MCAP file (chunked, lz4, deterministic).

    ``chunk_size`` is the uncompressed chunk size in bytes; at most one chunk
    of data is lost if the process dies before :meth:`close`.
    """

    def __init__(
        self,
        path: Path,
        *,
        profile: str = "",
        library: str = "eaauvs",
        metadata: dict[str, str] | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
    ) -> None:
        self._path = Path(path)
        self._path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self._path, "wb")
        try:
            self._writer = Writer(
                self._file, chunk_size=chunk_size, compression=CompressionType.LZ4
            )
            self._writer.start(profile=profile, library=library)
            if metadata:
                self._writer.add_metadata(METADATA_NAME, dict(sorted(metadata.items())))
        except BaseException:
            self._file.close()
            raise
        self._add_message = self._writer.add_message
        # topic -> [channel_id, next_sequence, model]: this process's own messages
        self._channels: dict[str, list[Any]] = {}
        # (topic, origin) -> the same, for what came from a remote participant
        self._remote_channels: dict[tuple[str, str], list[Any]] = {}
        self._schemas: dict[type[pydantic.BaseModel], int] = {}
        self._count = 0
        self._closed = False

    @property
    def path(self) -> Path:
        """The file being written."""
        return self._path

    @property
    def count(self) -> int:
        """Number of messages written so far."""
        return self._count

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has been called."""
        return self._closed

    def write(
        self, topic: str, model: type[pydantic.BaseModel], data: bytes, log_time_ns: int,
        origin: str = "",
    ) -> None:
        """Append one message (``data`` = JSON bytes) on ``topic``.

        ``origin`` is empty for this process's own messages; for a remote
        participant's, ``remote:<its declared Zenoh id>`` (or
        ``remote:unidentified``). Remote messages go to channels of their own
        whose metadata holds ``origin``, so a replay tells them from the
        vehicle's own even when the topic and payload are the same.

        Raises :class:`RecordingClosed` after :meth:`close`, and ``ValueError``
        if ``topic`` was first recorded with a different model class.
        """
        if origin:
            ch = self._remote_channels.get((topic, origin))
            if ch is None or ch[2] is not model:
                ch = self._channel(topic, model, origin)
        else:
            ch = self._channels.get(topic)
            if ch is None or ch[2] is not model:
                ch = self._channel(topic, model)
        seq = ch[1]
        ch[1] = seq + 1
        self._add_message(ch[0], log_time_ns, data, log_time_ns, seq)
        self._count += 1

    def _channel(self, topic: str, model: type[pydantic.BaseModel], origin: str = "") -> list[Any]:
        """Slow path of :meth:`write`: register the schema and channel."""
        if self._closed:
            raise RecordingClosed(f"recording {self._path} is closed")
        existing = self._remote_channels.get((topic, origin)) if origin else self._channels.get(topic)
        if existing is not None:
            raise ValueError(
                f"topic {topic!r} is recorded with {_schema_name(existing[2])}, "
                f"not {_schema_name(model)}"
            )
        schema_id = self._schemas.get(model)
        if schema_id is None:
            schema = json.dumps(model.model_json_schema()).encode()
            schema_id = self._writer.register_schema(
                name=_schema_name(model), encoding="jsonschema", data=schema
            )
            self._schemas[model] = schema_id
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding="json", schema_id=schema_id,
            metadata={"origin": origin} if origin else {},
        )
        ch: list[Any] = [channel_id, 0, model]
        if origin:
            self._remote_channels[(topic, origin)] = ch
        else:
            self._channels[topic] = ch
        return ch

    def close(self) -> int:
        """Finish the file (summary, footer) and close it; idempotent. Returns :attr:`count`."""
        if not self._closed:
            self._closed = True
            self._channels.clear()  # makes every later write take the slow path
            self._remote_channels.clear()
            try:
                self._writer.finish()
            finally:
                self._file.close()
        return self._count

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _schema_name(model: type) -> str:
    return f"{model.__module__}.{model.__qualname__}"


@dataclass(frozen=True)
class ChannelSummary:
    """One channel of a recording."""

    topic: str
    schema_name: str
    message_encoding: str
    count: int
    origin: str = ""  # "" for the recording process's own messages, else "remote:<id>"


@dataclass(frozen=True)
class RecordingSummary:
    """What a recording contains. ``start_ns``/``end_ns`` are 0 when it is empty.

    ``complete`` is False when the file had no readable summary section and was
    scanned instead (it was not closed properly or is truncated); the figures
    then cover only the recoverable messages.
    """

    path: Path
    message_count: int
    start_ns: int
    end_ns: int
    channels: list[ChannelSummary]
    complete: bool = True

    @property
    def duration_s(self) -> float:
        """Time between the first and last message, in seconds."""
        return (self.end_ns - self.start_ns) / 1e9


@dataclass(frozen=True)
class RecordedMessage:
    """One message read back from a recording."""

    topic: str
    log_time_ns: int
    sequence: int
    data: bytes
    schema_name: str
    origin: str = ""  # "" for the recording process's own messages, else "remote:<id>"


def _open(path: Path) -> IO[bytes]:
    """Open ``path`` and check the MCAP magic, raising RecordingError otherwise."""
    try:
        f = open(path, "rb")
    except FileNotFoundError:
        raise RecordingError(f"{path} does not exist") from None
    except OSError as exc:
        raise RecordingError(f"{path} cannot be read: {exc.strerror}") from exc
    magic = f.read(len(_MAGIC))
    if magic != _MAGIC:
        f.close()
        what = "is empty" if not magic else "is not an MCAP file"
        raise RecordingError(f"{path} {what}")
    f.seek(0)
    return f


def _reader(f: IO[bytes]) -> SeekingReader:
    # No record can be longer than the file; this keeps a corrupt length field
    # from making the library try to allocate gigabytes.
    return SeekingReader(f, validate_crcs=True, record_size_limit=_size(f))


def _size(f: IO[bytes]) -> int:
    return os.fstat(f.fileno()).st_size


def _read_summary(f: IO[bytes], reader: SeekingReader) -> Summary | None:
    """The summary section, or None if the file has none or it is unreadable."""
    size = _size(f)
    if size < 2 * len(_MAGIC):
        return None
    f.seek(size - len(_MAGIC))
    if f.read(len(_MAGIC)) != _MAGIC:  # not closed properly: no footer to trust
        return None
    try:
        summary = reader.get_summary()
    except Exception:  # truncated or corrupt tail: the caller falls back to scanning
        return None
    if summary is None or summary.statistics is None:
        return None
    return summary


def _scan(f: IO[bytes]) -> Iterator[tuple[Channel, Schema | None, Message]]:
    """Read records from the start, stopping quietly at the first unreadable one."""
    f.seek(0)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    records = StreamReader(f, validate_crcs=True, record_size_limit=_size(f)).records
    while True:
        try:
            record = next(records)
        except Exception:  # StopIteration, EOF, or a record cut short/corrupt
            return
        if isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is not None:
                yield channel, schemas.get(channel.schema_id), record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Footer):
            return


def summarize(path: StrPath) -> RecordingSummary:
    """Summarize a recording from its summary section, or by scanning it."""
    p = Path(path)
    with _open(p) as f:
        summary = _read_summary(f, _reader(f))
        if summary is not None and summary.statistics is not None:
            stats = summary.statistics
            channels = [
                ChannelSummary(
                    topic=ch.topic,
                    schema_name=_name_of(summary.schemas.get(ch.schema_id)),
                    message_encoding=ch.message_encoding,
                    count=stats.channel_message_counts.get(ch.id, 0),
                    origin=ch.metadata.get("origin", ""),
                )
                for ch in sorted(summary.channels.values(), key=lambda c: (c.topic, c.id))
            ]
            return RecordingSummary(
                p, stats.message_count, stats.message_start_time,
                stats.message_end_time, channels,
            )
        counts: dict[int, int] = {}
        seen: dict[int, tuple[Channel, Schema | None]] = {}
        total = 0
        start = end = 0
        for channel, schema, msg in _scan(f):
            if total == 0:
                start = end = msg.log_time
            else:
                start, end = min(start, msg.log_time), max(end, msg.log_time)
            total += 1
            counts[channel.id] = counts.get(channel.id, 0) + 1
            seen.setdefault(channel.id, (channel, schema))
    channels = [
        ChannelSummary(ch.topic, _name_of(sc), ch.message_encoding, counts[ch.id], ch.metadata.get("origin", ""))
        for ch, sc in sorted(seen.values(), key=lambda cs: (cs[0].topic, cs[0].id))
    ]
    return RecordingSummary(p, total, start, end, channels, complete=False)


def _name_of(schema: Schema | None) -> str:
    return schema.name if schema is not None else ""


def iter_messages(
    path: StrPath, topics: Iterable[str] | None = None, log_time_order: bool = True
) -> Iterator[RecordedMessage]:
    """Yield the messages of a recording (optionally only ``topics``) in log-time order, or in file order
    with ``log_time_order=False`` (faster, for a reader that sorts what it keeps).

    The file is checked eagerly (RecordingError on a missing/non-MCAP file). An
    incomplete file yields its recoverable messages, in file order, and stops.
    """
    p = Path(path)
    _open(p).close()
    wanted = None if topics is None else frozenset(topics)
    return _iter_messages(p, wanted, log_time_order)


def _iter_messages(p: Path, wanted: frozenset[str] | None, log_time_order: bool = True) -> Iterator[RecordedMessage]:
    with _open(p) as f:
        reader = _reader(f)
        summary = _read_summary(f, reader)  # cached by the reader for iter_messages
        if summary is None:
            for channel, schema, msg in _scan(f):
                if wanted is None or channel.topic in wanted:
                    yield RecordedMessage(
                        channel.topic, msg.log_time, msg.sequence, msg.data, _name_of(schema),
                        channel.metadata.get("origin", ""),
                    )
            return
        it = reader.iter_messages(topics=wanted, log_time_order=log_time_order)
        while True:
            try:
                schema, channel, msg = next(it)
            except StopIteration:
                return
            except Exception as exc:
                raise RecordingError(f"{p} is corrupt: {exc}") from exc
            yield RecordedMessage(
                channel.topic, msg.log_time, msg.sequence, msg.data, _name_of(schema),
                channel.metadata.get("origin", ""),
            )


def read_metadata(path: StrPath) -> dict[str, str]:
    """The recording's own metadata record (``eaauvs._recording``: the mission's name, the seed and the mission
    as JSON, ``mission_json``), or {} when it has none. A file not closed properly is scanned for it."""
    p = Path(path)
    with _open(p) as f:
        reader = _reader(f)
        if _read_summary(f, reader) is not None:
            try:
                return next((dict(m.metadata) for m in reader.iter_metadata() if m.name == METADATA_NAME), {})
            except Exception as exc:
                raise RecordingError(f"{p} is corrupt: {exc}") from exc
        f.seek(0)
        records = StreamReader(f, validate_crcs=True, record_size_limit=_size(f)).records
        while True:
            try:
                record = next(records)
            except Exception:  # StopIteration, EOF, or a record cut short/corrupt
                return {}
            if isinstance(record, Metadata) and record.name == METADATA_NAME:
                return dict(record.metadata)
            if isinstance(record, (Message, Footer)):  # the recorder writes its metadata before any message
                return {}


def read_json(
    path: StrPath, topics: Iterable[str] | None = None
) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """Yield ``(topic, log_time_ns, decoded JSON)`` for each message, as :func:`iter_messages`."""
    for m in iter_messages(path, topics):
        try:
            value = json.loads(m.data)
        except ValueError as exc:
            raise RecordingError(
                f"{path}: message {m.sequence} on {m.topic} is not valid JSON"
            ) from exc
        yield m.topic, m.log_time_ns, value


def format_summary(s: RecordingSummary) -> str:
    """Render a summary as a small human-readable table."""
    lines = [
        f"file:      {s.path}",
        f"duration:  {s.duration_s:.3f} s",
        f"messages:  {s.message_count}",
    ]
    if not s.complete:
        lines.append("note:      file was not closed properly; figures cover recoverable data")
    rows = sorted(s.channels, key=lambda c: c.topic)
    if rows:
        tw = max(len("topic"), *(len(c.topic) for c in rows))
        cw = max(len("count"), *(len(str(c.count)) for c in rows))
        lines.append("")
        lines.append(f"{'topic':<{tw}}  {'count':>{cw}}  schema")
        lines.extend(f"{c.topic:<{tw}}  {c.count:>{cw}}  {c.schema_name}"
                     + (f"  [from {c.origin}]" if c.origin else "") for c in rows)
    return "\n".join(lines)
