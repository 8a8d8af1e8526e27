"""The key space, in one place.

``eaauvs/<vehicle>/<category>/...``. Every key, with its payload model, publishers, subscribers and
rate, is declared in :mod:`eaauvs._key_table`, which generates the README's key table.
"""

from __future__ import annotations

import re

from ._errors import BusError

__all__ = ["ROOT", "CATEGORIES", "LOSSLESS_CATEGORIES", "REMOTE_WRITABLE_CATEGORIES", "vehicle_root", "check_name", "category_of"]

ROOT = "eaauvs"

CATEGORIES = frozenset(
    {"sensor", "actuator", "rep", "validity", "event", "behaviour", "operator",
     "control", "telemetry", "health", "alive", "truth", "bench", "process", "setpoint", "safety",
     "command"}
)
# Streams where every message matters: commands and reports. Everything else
# (samples, setpoints, telemetry, representations) keeps the newest.
LOSSLESS_CATEGORIES = frozenset({"operator", "control", "validity", "event", "command"})
# What a vehicle's process takes from remote participants by default: operator commands, which the
# interface agent verifies (signature, signer's role, sequence number, age) before republishing them,
# in this process only, on ``command/<name>``. Every other category is the vehicle's own.
REMOTE_WRITABLE_CATEGORIES = frozenset({"operator"})

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def check_name(name: str, what: str = "name") -> str:
    """A vehicle, agent, kind or source name: one key chunk, no wildcards."""
    if not _NAME.match(name):
        raise BusError(
            f"{what} {name!r} is not usable in a key: use letters, digits, '_', '-' or '.',"
            " starting with a letter or digit"
        )
    return name


def vehicle_root(vehicle: str) -> str:
    return f"{ROOT}/{check_name(vehicle, 'vehicle name')}"


def category_of(key: str) -> str:
    parts = key.split("/", 3)
    return parts[2] if len(parts) > 2 else ""
