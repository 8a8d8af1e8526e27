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


class RecordingError(Exception):
    """A recording file is missing, unreadable, not MCAP, or corrupt (:mod:`eaauvs._recording`)."""
