"""A vehicle that does nothing: for benchmarks of the runtime itself."""

from __future__ import annotations

from eaauvs import NoParams, Vehicle


class IdleVehicle(Vehicle):
    """No dynamics, no sensors: measures the framework alone."""

    Params = NoParams
    loop = 1.0
