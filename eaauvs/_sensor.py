"""The sensor base and fault injection: :class:`eaauvs.Sensor`, the base of every simulated sensor.

A sensor has a rate, a noise model (its ``Params``) and a ``measure`` that
turns the true plant state into a message with noise. Faults named in the
mission (``vehicle.faults``) are applied on top, between their start and end
times, the same way for every sensor:

- ``stuck``: the last good sample is repeated (with new times);
- ``dropout``: nothing is published;
- ``bias``: ``magnitude`` is added to the sensor's value fields;
- ``drift``: ``magnitude`` per second since the fault started is added;
- ``spike``: ``magnitude`` is added to the first sample of the fault only;
- ``noise_burst``: Gaussian noise of std ``magnitude`` is added;
- ``delay``: samples come out ``magnitude`` seconds late, with their own times;
- ``dark``: for cameras, the lights fail (the sensor implements it).

The fields a fault acts on are the sensor's ``fields`` (all their numbers,
scalars and tuples alike), or the one ``channel`` the fault names: a field
(``pressure``) or one element of a vector field (``angular_rate[2]``, the yaw
rate gyro; ``attitude[2]``, the heading). A sensor declares the fault types
that act on it (``fault_types``; ``dark`` only on a camera) and the sizes of
its vector fields (``field_sizes``), so that a fault that would do nothing is
refused before the mission starts. A faulted sample is validated again; one that the
fault has made impossible (a negative range, a state of charge above 1) is
not published, as a real driver would drop it, and is counted in
``fault_refused``.

Noise. A sensor draws its Gaussian noise through ``self.normals``, a
:class:`NormalStream` on its generator ``rng``: the standard normals of that
generator in order, drawn a block at a time when the sensor says
(``block_normals``) that it draws nothing else from ``rng``. numpy's
``Generator.normal(loc, scale, size)`` is ``loc + scale * z`` for the next
``size`` standard normals z of the same generator, and one draw of n of them
gives the same values as several smaller draws adding up to n, so a sensor
that computes ``0.0 + scale * z`` itself gets the numbers it got from
``rng.normal(0.0, scale)`` to the bit, for a fraction of the cost of a numpy
call per sample (``tests/test_sensor_fast_paths.py`` checks both claims).
"""

from __future__ import annotations

import math
import re
from collections import deque
from functools import partial
from typing import Any, ClassVar, Mapping, Sequence

import numpy as np
from pydantic import Field, PositiveFloat, ValidationError

from ._agent import Params
from ._errors import MissionError
from ._messages import Message

__all__ = ["Sensor", "SensorParams", "FAULT_TYPES", "NUMERIC_FAULTS", "build_sensors", "ActiveFault", "NormalStream",
           "parse_channel"]

NORMAL_BLOCK = 1024  # standard normals a block-drawing sensor draws at a time

FAULT_TYPES = ("stuck", "dropout", "bias", "drift", "spike", "noise_burst", "delay", "dark")


class SensorParams(Params):
    rate_hz: PositiveFloat = Field(10.0, description="Hz")
    enabled: bool = True


class NormalStream:
    """The standard normals of one generator, handed out in the order it draws them.

    They are drawn ``block`` at a time (and never more than a request needs
    beyond that), so a request of a few values is a list slice, not a numpy
    call. With ``block`` 1 nothing is drawn ahead: a sensor that also draws
    other numbers from the generator (uniforms, integers) keeps them in their
    order. :meth:`normals` is ``rng.normal(0.0, scale, n)`` to the bit, its
    refusal of a negative scale included.
    """

    __slots__ = ("rng", "block", "_buf", "_i")

    def __init__(self, rng: np.random.Generator, block: int) -> None:
        self.rng = rng
        self.block = block
        self._buf: list[float] = []
        self._i = 0

    def standard(self, n: int) -> list[float]:
        """The next ``n`` standard normals of the generator."""
        i = self._i
        j = i + n
        if j > len(self._buf):  # the rest of the block, then as many new ones as a block or the request needs
            rest = self._buf[i:]
            self._buf = rest + self.rng.standard_normal(max(self.block, n - len(rest))).tolist()
            i, j = 0, n
        self._i = j
        return self._buf[i:j]

    def normals(self, scale: float, n: int) -> list[float]:
        """``rng.normal(0.0, scale, n)`` as floats: ``0.0 + scale * z`` for the next ``n`` standard normals z,
        as numpy computes it (the ``0.0 +`` turns a -0.0 into 0.0, as numpy's does)."""
        if scale < 0.0 or (scale == 0.0 and math.copysign(1.0, scale) < 0.0):
            raise ValueError("scale < 0")  # numpy's refusal (a -0.0 included, a NaN not), before any draw
        return [0.0 + scale * z for z in self.standard(n)]


#: the fault types that offset values, and so may name a channel
NUMERIC_FAULTS = frozenset(("bias", "drift", "spike", "noise_burst"))
_CHANNEL = re.compile(r"^([a-z_]+)(?:\[([0-9]+)\])?$")


def parse_channel(channel: str | None) -> tuple[str, int | None] | None:
    """``"angular_rate[2]"`` -> ``("angular_rate", 2)``; ``"pressure"`` -> ``("pressure", None)``."""
    if channel is None:
        return None
    m = _CHANNEL.match(channel)
    if m is None:
        raise ValueError(f"{channel!r} is not a channel: expected a field name, or a field and an element "
                         "index such as angular_rate[2]")
    return m.group(1), (int(m.group(2)) if m.group(2) is not None else None)


class ActiveFault:
    def __init__(self, spec: Any) -> None:
        self.type: str = spec.type
        self.start: float = spec.start
        self.end: float = math.inf if spec.end is None else spec.end
        self.magnitude: float = spec.magnitude
        self.channel = parse_channel(getattr(spec, "channel", None))
        self.fired = False

    def active(self, t: float) -> bool:
        return self.start <= t < self.end

    def offset(self, t: float) -> float | None:
        """What a ``bias``, ``drift`` or ``spike`` adds to a value at ``t``: the magnitude, the magnitude per
        second since the start, the magnitude until the spike has fired (on its first sample); None for the
        other types and for a spike that has fired."""
        kind = self.type
        if kind == "bias":
            return self.magnitude
        if kind == "drift":
            return self.magnitude * (t - self.start)
        if kind == "spike" and not self.fired:
            return self.magnitude
        return None


class Sensor:
    """Subclass: set ``name``, ``Params``, ``fields`` and implement ``measure``."""

    name: ClassVar[str] = "sensor"
    Params: ClassVar[type[SensorParams]] = SensorParams
    fields: ClassVar[tuple[str, ...]] = ("value",)
    #: the fault types that act on this sensor (a camera adds ``dark``)
    fault_types: ClassVar[frozenset[str]] = frozenset(FAULT_TYPES) - {"dark"}
    #: the number of elements of each vector field among ``fields`` (the others are scalars)
    field_sizes: ClassVar[Mapping[str, int]] = {}
    #: whether ``measure`` reads ``state.internal`` (the contributors' states): the plant collects them for
    #: a tick only when such a sensor is due (or the truth is); a sensor that never does says False
    reads_internal: ClassVar[bool] = True
    #: whether every draw of the sensor from ``rng`` goes through ``normals``: then they are drawn in blocks
    #: (``NORMAL_BLOCK``); a sensor that draws anything else from ``rng`` (the sonar's lost echoes, the
    #: camera's OpenCV seed) says False, and its ``normals`` draw nothing ahead
    block_normals: ClassVar[bool] = False

    def __init__(self, params: SensorParams | None = None, name: str | None = None) -> None:
        self.params = params if params is not None else self.Params()
        if name is not None:
            self.name = name  # type: ignore[misc]
        self.rng = np.random.default_rng(0)
        self.faults: list[ActiveFault] = []
        self._next_t = -math.inf
        self._last_good: Message | None = None
        self._delayed: deque[Message] = deque()
        self.published = 0
        self.fault_refused = 0  # faulted samples refused by their message's validation

    @property
    def rng(self) -> np.random.Generator:
        """The sensor's generator (``build_sensors`` seeds one per sensor)."""
        return self._rng

    @rng.setter
    def rng(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self.normals = NormalStream(rng, NORMAL_BLOCK if self.block_normals else 1)  # a new generator, a new stream

    @property
    def period(self) -> float:
        return 1.0 / self.params.rate_hz

    def due(self, t: float) -> bool:
        if not self.params.enabled or t + 1e-9 < self._next_t:
            return False
        k = math.floor((t + 1e-9) * self.params.rate_hz) + 1
        self._next_t = k / self.params.rate_hz
        return True

    def measure(self, state: Any, env: Any) -> Message | None:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} must implement measure(state, env)")

    def on_fault(self, fault: ActiveFault, active: bool) -> None:
        """Hook for sensor-specific faults (``dark`` for cameras)."""

    # -- faults ---------------------------------------------------------------

    def sample(self, state: Any, env: Any) -> Message | None:
        t = state.t
        if not self.faults and not self._delayed:  # no fault injected: the measurement as it is
            msg = self.measure(state, env)
            if msg is not None:
                self._last_good = msg
            return msg
        active = [f for f in self.faults if f.active(t)]
        for f in self.faults:
            self.on_fault(f, f in active)
        msg = self.measure(state, env)
        if msg is None:
            return None
        if not active:
            self._last_good = msg
            return self._release(msg, t, 0.0)
        delay = 0.0
        for f in active:
            kind = f.type
            faulted: Message | None = msg
            if kind == "dropout":
                return None
            if kind == "stuck":
                if self._last_good is not None:
                    faulted = self._last_good.model_copy(update={"t": msg.t})  # type: ignore[attr-defined]
            elif kind in NUMERIC_FAULTS:
                offset = self._offset if f.channel is None else partial(self._offset, channel=f.channel)
                if kind == "noise_burst":
                    faulted = offset(msg, None, noise=f.magnitude)
                else:
                    amount = f.offset(t)
                    if amount is not None:
                        faulted = offset(msg, amount)
                    f.fired = True  # a spike acts on its first sample only
            elif kind == "delay":
                delay = max(delay, f.magnitude)
            if faulted is None:
                self.fault_refused += 1
                return None
            msg = faulted
        return self._release(msg, t, delay)

    def _release(self, msg: Message, t: float, delay: float) -> Message | None:
        if delay <= 0.0 and not self._delayed:
            return msg
        self._delayed.append(msg)
        out = None
        while self._delayed and getattr(self._delayed[0], "t", t) <= t - delay + 1e-9:
            out = self._delayed.popleft()  # the newest that is old enough
        return out

    def _offset(self, msg: Message, amount: float | None, noise: float = 0.0,
                channel: tuple[str, int | None] | None = None) -> Message | None:
        # (v + amount) + noise element by element, in floats: what the array expression
        # np.asarray(v) + amount + rng.normal(0.0, noise, len(v)) gives, drawn through ``normals``
        update: dict[str, Any] = {}
        add = amount or 0.0
        for name in (self.fields if channel is None else (channel[0],)):
            v = getattr(msg, name)
            if v is None:
                continue
            if channel is not None and channel[1] is not None and isinstance(v, tuple):
                i = channel[1]
                n = self.normals.normals(noise, 1)[0] if noise else 0.0
                update[name] = v[:i] + (float(v[i]) + add + n,) + v[i + 1:]
            elif isinstance(v, tuple):
                n = self.normals.normals(noise, len(v)) if noise else [0.0] * len(v)
                update[name] = tuple(float(a) + add + b for a, b in zip(v, n))
            elif isinstance(v, float):
                update[name] = v + add + (self.normals.normals(noise, 1)[0] if noise else 0.0)
        # validate again: a fault must not smuggle a NaN or an out-of-range value into a message
        try:
            return type(msg).model_validate({**msg.model_dump(), **update})
        except ValidationError:
            return None


def build_sensors(models: Sequence[Sensor], overrides: Mapping[str, Mapping[str, Any]], faults: Sequence[Any],
                  rng: np.random.Generator) -> list[Sensor]:
    """Apply the mission's per-sensor overrides and faults; give each sensor its own seeded generator."""
    by_name = {s.name: s for s in models}
    for name in overrides:
        if name not in by_name:
            raise MissionError([f"vehicle.params.sensors.{name}: no such sensor; this vehicle has "
                                f"{', '.join(sorted(by_name)) or 'none'}"])
    out: list[Sensor] = []
    for s in models:
        if s.name in overrides:
            try:
                s.params = s.Params.model_validate({**s.params.model_dump(), **overrides[s.name]})
            except ValidationError as exc:
                first = exc.errors()[0]
                raise MissionError([f"vehicle.params.sensors.{s.name}.{'.'.join(map(str, first['loc']))}:"
                                    f" {first['msg']}"]) from None
        s.rng = np.random.default_rng(rng.integers(2**63))
        s.faults = [ActiveFault(f) for f in faults if f.sensor == s.name]
        out.append(s)
    for f in faults:
        if f.sensor not in by_name:
            raise MissionError([f"vehicle.faults: no sensor named {f.sensor!r}; this vehicle has "
                                f"{', '.join(sorted(by_name)) or 'none'}"])
    return out
