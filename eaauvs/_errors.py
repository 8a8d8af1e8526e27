"""The exceptions of EAAUVS, in one place.

Every error a user can meet carries a sentence that says what is wrong and,
where it helps, what was expected. The CLI prints that sentence and exits with
code 2 (bad input) or 1 (mission failure); it never shows a traceback for
these.
"""

from __future__ import annotations

__all__ = [
    "EaauvsError",
    "MissionError",
    "PluginError",
    "NetworkError",
    "BusError",
    "ClockError",
    "PkiError",
    "RecordingError",
    "RecordingClosed",
    "MissionSourceError",
    "PlotError",
    "RecordingReplayError",
    "ConsoleReplayError",
    "ConsoleError",
    "CommandRefused",
]


class EaauvsError(Exception):
    """Base class of every error the framework raises on purpose."""


class MissionError(EaauvsError):
    """A mission file is invalid. ``problems`` holds one line per problem,
    each of the form ``file:line:column: field.path: what was expected``."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class PluginError(EaauvsError):
    """A plug-in cannot be loaded, fails its checks, or clashes with another."""


class NetworkError(EaauvsError):
    """Zenoh could not be configured or a session could not be opened."""


class BusError(EaauvsError):
    """The bus was used wrongly (bad key, wrong message type, closed bus)."""


class ClockError(EaauvsError):
    """The clock was used wrongly (for example, waiting on a stopped clock)."""


class PkiError(EaauvsError):
    """A key or certificate cannot be made, read or used."""


class RecordingError(EaauvsError):
    """A recording file is missing, unreadable, not MCAP, or corrupt (:mod:`eaauvs._recording`)."""


class RecordingClosed(EaauvsError, RuntimeError):
    """``Recorder.write`` was called after ``Recorder.close`` (:mod:`eaauvs._recording`)."""


class MissionSourceError(EaauvsError):
    """A mission file cannot be read or parsed; carries the position if known (:mod:`eaauvs._yamlsource`)."""

    def __init__(self, path: str, line: int | None, column: int | None, message: str) -> None:
        super().__init__(path, line, column, message)
        self.path = path
        self.line = line
        self.column = column
        self.message = message

    def __str__(self) -> str:
        if self.line is None:
            return f"{self.path}: {self.message}"
        return f"{self.path}:{self.line}:{self.column}: {self.message}"


class PlotError(EaauvsError):
    """A recording cannot be plotted as asked (a sentence for the user; :mod:`eaauvs._plot`)."""


class RecordingReplayError(EaauvsError):
    """A recording's sensor samples cannot be replayed into these agents (the sentence says why;
    :mod:`eaauvs._replay`)."""


class ConsoleReplayError(EaauvsError):
    """The operator console cannot play a recording back: it holds nothing the console shows
    (:mod:`eaauvs._operator_console.replay`)."""


class ConsoleError(EaauvsError):
    """The operator console cannot start: a port in use, a bad vehicle name, keys that do not load."""


class CommandRefused(EaauvsError):
    """A signed command failed a check; the message is the reason, for a person (:mod:`eaauvs.commands`)."""
