"""Running a mission headless inside a test, and asserting on what happened.

:func:`run` runs a mission in this process on the simulated clock, with a real Zenoh session that
listens on a free loopback port, connects to nothing and does no multicast scouting, and records every
bus message to an MCAP file. :class:`MissionRun` then reads that recording: what the vehicle's process
published, in the order it was published, each with the simulated time it was published at. Reading
the recording after the run, rather than tapping the bus during it, sees every message (those an agent
publishes from inside another's delivery too), cannot slow or reorder the mission, and leaves a file to
open with ``eaauvs inspect``, ``eaauvs log`` or ``eaauvs plot`` when a test fails.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Generic, TypeVar

import zenoh

from .._messages import (ActuatorCommand, Decision, Event, Health, Message, Representation, SafetyState, Setpoint,
                        Truth, SEVERITY_ORDER)
from .._mission import TRUTH_FIELDS, FaultSpec, Mission
from .._recording import iter_messages
from .._registry import Registry
from .._replay import message_model, plugin_packages
from .._runtime import AgentReport, MissionResult
from ._build import TEST_LISTEN, load, registry_with, with_faults

__all__ = ["MissionRun", "Sample", "run", "run_async", "assert_within", "prepare"]

M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class Sample(Generic[M]):
    """One recorded message: ``t`` (s) the simulated time it was published at, ``key`` relative to the
    vehicle (``rep/depth/depth-from-pressure``), ``msg`` the message."""

    t: float
    key: str
    msg: M


def _matches(kind: str, pattern: str) -> bool:
    """An event kind matches ``pattern`` exactly, or by prefix when the pattern ends with '.'."""
    return kind.startswith(pattern) if pattern.endswith(".") else kind == pattern


def _field(value: Any, path: str) -> Any:
    """``value`` at a dotted path with optional indices: ``value.depth``, ``eta[2]``, ``state.attached``."""
    for part in path.replace("]", "").replace("[", ".").split("."):
        if part == "":
            continue
        if isinstance(value, Message):
            value = getattr(value, part)
        elif isinstance(value, Mapping):
            value = value[part]
        else:
            value = value[int(part)]
    return value


class MissionRun:
    """A finished mission: its result, and what its process published, read from its recording."""

    def __init__(self, mission: Mission, result: MissionResult, recording: Path, registry: Registry) -> None:
        self.mission = mission
        self.result = result
        self.recording = recording
        self.registry = registry
        self.vehicle = mission.vehicle.name
        self.root = f"eaauvs/{self.vehicle}"
        self._decoded: dict[str, list[tuple[int, Sample[Any]]]] = {}

    def __repr__(self) -> str:
        return f"<MissionRun {self.mission.name!r}: {self.status} at t = {self.result.sim_time:g} s, {self.recording}>"

    # -- the result ----------------------------------------------------------------------------------

    @property
    def status(self) -> str:
        """``succeeded``, ``failed`` or ``aborted``."""
        return self.result.status

    @property
    def succeeded(self) -> bool:
        return self.result.status == "succeeded"

    @property
    def sim_time(self) -> float:
        """Where the mission ended (s)."""
        return self.result.sim_time

    def agent(self, name: str) -> AgentReport:
        """The supervisor's report on one agent (state, steps, restarts, deadline misses, error)."""
        for a in self.result.agents:
            if a.name == name:
                return a
        raise KeyError(f"no agent {name!r} ran; the agents were: {', '.join(a.name for a in self.result.agents)}")

    # -- what was published ---------------------------------------------------------------------------------

    @cached_property
    def _raw(self) -> dict[str, list[tuple[int, int, str, bytes]]]:
        """topic -> (position in the file's log-time order, log time in ns, schema name, JSON)."""
        out: dict[str, list[tuple[int, int, str, bytes]]] = {}
        for i, m in enumerate(iter_messages(self.recording)):
            if not m.origin:
                out.setdefault(m.topic, []).append((i, m.log_time_ns, m.schema_name, m.data))
        return out

    @cached_property
    def _packages(self) -> frozenset[str]:
        return plugin_packages(self.registry)

    @property
    def keys(self) -> list[str]:
        """Every key published, relative to the vehicle."""
        n = len(self.root) + 1
        return sorted(t[n:] for t in self._raw if t.startswith(self.root + "/"))

    def messages(self, pattern: str = "**") -> list[Sample[Any]]:
        """The messages on keys matching ``pattern`` (relative to the vehicle; Zenoh's ``*`` and ``**``), in
        the order they were recorded: by time, and within an instant as the recorder received them."""
        full = zenoh.KeyExpr(f"{self.root}/{pattern}")
        found: list[tuple[int, Sample[Any]]] = []
        for topic in self._raw:
            if full.intersects(zenoh.KeyExpr(topic)):
                found.extend(self._decode(topic))
        found.sort(key=lambda item: item[0])
        return [sample for _, sample in found]

    def _decode(self, topic: str) -> list[tuple[int, Sample[Any]]]:
        got = self._decoded.get(topic)
        if got is None:
            key = topic[len(self.root) + 1:]
            got = []
            for i, t_ns, schema, data in self._raw[topic]:
                model = message_model(schema, self._packages)
                if model is None:
                    raise LookupError(f"{self.recording}: messages on {topic} are {schema}, which is not an installed "
                                      "message model")
                got.append((i, Sample(t_ns / 1e9, key, model.model_validate_json(data))))
            self._decoded[topic] = got
        return got

    def events(self, kind: str | None = None, *, source: str | None = None,
               severity: str | None = None) -> list[Event]:
        """Events, optionally of a ``kind`` (exact, or a prefix ending with '.'), from a ``source``, of at
        least a ``severity``."""
        least = SEVERITY_ORDER.get(severity, 0) if severity else 0
        return [s.msg for s in self.messages("event/**") if isinstance(s.msg, Event)
                and (kind is None or _matches(s.msg.kind, kind)) and (source is None or s.msg.source == source)
                and SEVERITY_ORDER.get(s.msg.severity, 0) >= least]

    def reps(self, kind: str, source: str | None = None, *, valid: bool | None = None) -> list[Representation]:
        """Representations of ``kind`` (optionally from ``source``; ``valid``: only valid or invalid ones)."""
        return [s.msg for s in self.messages(f"rep/{kind}/{source or '*'}")
                if isinstance(s.msg, Representation) and (valid is None or s.msg.valid == valid)]

    def truth(self) -> list[Truth]:
        """The plant's ground truth, as published (eta, nu, state)."""
        return [s.msg for s in self.messages("truth") if isinstance(s.msg, Truth)]

    def setpoints(self, variable: str | None = None) -> list[Setpoint]:
        """Setpoints, of one ``variable`` (depth, heading, speed, ...) or all."""
        return [s.msg for s in self.messages(f"setpoint/{variable or '*'}") if isinstance(s.msg, Setpoint)]

    def actuators(self, name: str | None = None) -> list[ActuatorCommand]:
        """Actuator commands, to one actuator (``thrust``, ``heave``, ...) or all."""
        return [s.msg for s in self.messages(f"actuator/{name or '*'}") if isinstance(s.msg, ActuatorCommand)]

    def decisions(self) -> list[Decision]:
        """The decision agent's choices, with the candidates' scores."""
        return [s.msg for s in self.messages("behaviour/decision") if isinstance(s.msg, Decision)]

    def safety(self) -> list[SafetyState]:
        """The safety envelope's states."""
        return [s.msg for s in self.messages("safety/state") if isinstance(s.msg, SafetyState)]

    def health(self, agent: str) -> list[Health]:
        """One agent's health, once a second."""
        return [s.msg for s in self.messages(f"health/{agent}") if isinstance(s.msg, Health)]

    def series(self, pattern: str, path: str) -> list[tuple[float, float]]:
        """``(t, value)`` of field ``path`` (``value.depth``, ``eta[2]``) of the messages on ``pattern``,
        at the times they were published."""
        return [(s.t, float(_field(s.msg, path))) for s in self.messages(pattern)]

    def truth_series(self, name: str) -> list[tuple[float, float]]:
        """``(t, value)`` of a truth field (x y z phi theta psi u v w p q r, or ``state.<name>``)."""
        if name.startswith("state."):
            return [(s.t, float(s.msg.state.get(name[6:], math.nan))) for s in self.messages("truth")]
        if name not in TRUTH_FIELDS:
            raise KeyError(f"no truth field {name!r}; expected one of {', '.join(TRUTH_FIELDS)} or state.<name>")
        i = TRUTH_FIELDS.index(name)
        return [(s.t, (s.msg.eta + s.msg.nu)[i]) for s in self.messages("truth")]

    def rep_series(self, kind: str, field: str, source: str | None = None) -> list[tuple[float, float]]:
        """``(t, value)`` of ``field`` of the valid representations of ``kind``."""
        return [(s.t, float(s.msg.value[field])) for s in self.messages(f"rep/{kind}/{source or '*'}")
                if isinstance(s.msg, Representation) and s.msg.valid and field in s.msg.value]

    # -- assertions -------------------------------------------------------------------------------------------

    def assert_succeeded(self) -> None:
        """Fail, saying why (the reasons, the failed criteria, the agents that crashed), unless it succeeded."""
        __tracebackhide__ = True
        if self.succeeded:
            return
        lines = [f"mission {self.mission.name!r} {self.status} at t = {self.sim_time:g} s"]
        lines += [f"  reason: {r}" for r in self.result.reasons]
        lines += [f"  agent {a.name}: {a.state}: {a.error}" for a in self.result.agents if a.error]
        lines.append(f"  recording: {self.recording}")
        raise AssertionError("\n".join(lines))

    def assert_event(self, kind: str, *, min: int = 1, max: int | None = None, source: str | None = None,
                     after: float = 0.0, before: float = math.inf) -> list[Event]:
        """The events of ``kind`` (exact, or a prefix ending with '.') in [after, before], between ``min`` and
        ``max`` of them; fail listing the events that were seen."""
        __tracebackhide__ = True
        found = [e for e in self.events(kind, source=source) if after <= e.t <= before]
        if len(found) >= min and (max is None or len(found) <= max):
            return found
        want = f"at least {min}" if max is None else (f"exactly {min}" if min == max else f"{min} to {max}")
        window = (f" between t = {after:g} and {before:g} s" if before != math.inf else
                  f" from t = {after:g} s" if after else "")
        seen = self.events()
        listing = "\n".join(f"  {e.t:9.3f} s  {e.severity:<8} {e.kind}  ({e.source}) {e.text}" for e in seen[:40])
        more = f"\n  ... and {len(seen) - 40} more" if len(seen) > 40 else ""
        raise AssertionError(f"expected {want} {kind!r} event{'' if min == 1 and max in (None, 1) else 's'}"
                             f"{f' from {source!r}' if source else ''}{window}, found {len(found)}; the events "
                             f"were:\n{listing or '  (none)'}{more}")

    def assert_no_event(self, kind: str, **options: Any) -> None:
        """No event of ``kind`` (exact, or a prefix ending with '.'), optionally in a window or from a source."""
        __tracebackhide__ = True
        self.assert_event(kind, min=0, max=0, **options)

    def assert_truth(self, name: str, low: float | None = None, high: float | None = None, *, after: float = 0.0,
                     before: float = math.inf) -> None:
        """Every truth sample of ``name`` in [after, before] lies within [low, high]."""
        __tracebackhide__ = True
        assert_within(self.truth_series(name), low, high, after=after, before=before, what=f"truth {name}")

    def assert_rep(self, kind: str, field: str, low: float | None = None, high: float | None = None, *,
                   after: float = 0.0, before: float = math.inf, source: str | None = None) -> None:
        """Every valid representation of ``kind`` in [after, before] has ``field`` within [low, high]."""
        __tracebackhide__ = True
        assert_within(self.rep_series(kind, field, source), low, high, after=after, before=before,
                      what=f"representation {kind}.{field}")

    def assert_setpoint(self, variable: str, value: float, *, tol: float = 1e-9, after: float = 0.0,
                        before: float = math.inf) -> None:
        """Every setpoint of ``variable`` in [after, before] is ``value`` within ``tol``."""
        __tracebackhide__ = True
        samples = [(s.t, s.msg.value) for s in self.messages(f"setpoint/{variable}")]
        assert_within(samples, value - tol, value + tol, after=after, before=before, what=f"setpoint {variable}")


def assert_within(samples: Iterable[tuple[float, float]], low: float | None, high: float | None, *,
                  after: float = 0.0, before: float = math.inf, what: str = "the signal") -> None:
    """Every ``(t, value)`` with t in [after, before] lies within [low, high] (None: no bound), and there is
    at least one; fail with the first sample outside, how many are, and the range seen."""
    __tracebackhide__ = True
    inside = [(t, v) for t, v in samples if after <= t <= before]
    window = f"between t = {after:g} and {before:g} s" if before != math.inf else f"from t = {after:g} s"
    bounds = f"[{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}]"
    if not inside:
        raise AssertionError(f"{what}: no sample {window}, so none within {bounds}")
    bad = [(t, v) for t, v in inside if not math.isfinite(v) or (low is not None and v < low)
           or (high is not None and v > high)]
    if bad:
        values = [v for _, v in inside]
        t0, v0 = bad[0]
        raise AssertionError(f"{what} left {bounds} {window}: first at t = {t0:.3f} s ({v0:.6g}); {len(bad)} of "
                             f"{len(inside)} samples outside; seen from {min(values):.6g} to {max(values):.6g}")


def prepare(source: Mission | Mapping[str, Any] | Path | str, registry: Registry, *,
            faults: Iterable[FaultSpec | Mapping[str, Any]] = (), directory: Path | None = None) -> Mission:
    """The mission to run headless: checked, with ``faults`` added, on a free loopback port, connected to
    nothing, without multicast scouting."""
    m = load(source, registry, directory)
    if faults:
        m = with_faults(m, *faults)
    net = m.network.model_copy(update={"listen": [TEST_LISTEN], "connect": [], "multicast_scouting": False,
                                       "mode": "peer"})
    clock = m.clock.model_copy(update={"mode": "simulated"})
    return m.model_copy(update={"network": net, "clock": clock, "record": None})


async def run_async(source: Mission | Mapping[str, Any] | Path | str, *, record: Path | str,
                    registry: Registry | None = None, plugins: Mapping[str, type] | None = None,
                    seed: int | None = None, until: float | None = None,
                    faults: Iterable[FaultSpec | Mapping[str, Any]] = (), directory: Path | None = None) -> MissionRun:
    """:func:`run` in a running event loop (for an ``async`` test)."""
    from .._runtime import Runtime

    registry = registry_with(plugins, registry)
    m = prepare(source, registry, faults=faults, directory=directory)
    record = Path(record)
    runtime = Runtime(m, registry, seed=seed, until=until, record=record, realtime=False, handle_signals=False)
    result = await runtime.run()
    return MissionRun(m, result, record, registry)


def run(source: Mission | Mapping[str, Any] | Path | str, *, record: Path | str, **options: Any) -> MissionRun:
    """Run a mission headless on the simulated clock and record it to ``record``; see :func:`run_async`.

    ``source`` is a :class:`Mission` (e.g. from :func:`~eaauvs.testing.mission`), a mission file, or its
    tree as a mapping; ``plugins`` (name -> class) add a test's own plug-ins; ``seed`` and ``until``
    override the file's; ``faults`` are added to the vehicle's.
    """
    from .._event_loop import run as run_loop

    return run_loop(run_async(source, record=record, **options))
