"""Replaying a recording into agents: yesterday's sensor samples in, what today's agents publish out.

:func:`replay` runs the agents a mission file names on the simulated clock, open loop: no plant moves.
In the vehicle's slot a *source* publishes what the vehicle published in the recording (its sensor
samples, its truth and its own events) at the recorded times and in the recorded order; with
``with_reps`` it also publishes the representations (and their validity changes) of the recorded agents
the replay does not run, so a decision or action agent can be replayed alone. Everything the agents
publish is recorded to a new MCAP file, and :func:`~eaauvs._comparison.compare_recordings` says, per key,
where the new outputs differ from the recorded ones.

Determinism. A replay of a simulated recording into the same agents reproduces their outputs byte for
byte, because the agents see what they saw then:

- the same clock: the source takes the vehicle's place (slot 0) with its rate and its kind of step, so
  its ticks enter the simulated clock's schedule where the plant's did, and every agent steps at the same
  instants in the same order (:class:`~eaauvs._clock.SimClock` releases the wake-ups of one instant in
  the order they were requested);
- the same inputs in the same order: a tick publishes the samples recorded at its instant, in file order
  (the order the plant published them); a sample off the vehicle's tick grid (a remote sensor, a
  representation of an agent on another rate) is published by a one-shot timer at its own time;
- the same seeds: the agents' generators are spawned from the recorded seed by slot index, as the
  runtime does, and the vehicle keeps index 0;
- the same end: the recording holds the end in force (metadata ``until``); a mission that ended earlier
  (its plan ended, an agent failed it) is replayed to 1 ns past its last message, so that the agents end
  it themselves, at the same instant, for the same reason.

Limits are stated where they arise: a recording made on the wall clock cannot be reproduced on the
simulated clock (its steps happened at jittered wall times); fed representations are published from the
vehicle's slot, so one that a periodic agent produced at the very instant a replayed agent reads it may be
seen one step earlier or later; operator commands are not replayed (the interface agent refuses a signed
command sent before the vehicle started, by design).
"""

from __future__ import annotations

import importlib
import inspect
import json
import math
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import pydantic

from ._agent import Vehicle
from ._clock import NS_PER_S, SimClock, Ticker, to_ns
from ._comparison import REP_CATEGORIES, VEHICLE_CATEGORIES, Comparison, KeyDifference, Scope, compare_recordings
from ._errors import RecordingReplayError
from ._messages import Message
from ._mission import DECISION_AGENT, INTERFACE_AGENT, SAFETY_AGENT, ClockSpec, Mission, VehicleSpec, load_mission
from ._recording import RecordedMessage, iter_messages, read_metadata, summarize
from ._registry import GROUPS, Registry

__all__ = ["RecordingReplayError", "ReplayResult", "Comparison", "KeyDifference", "replay", "replay_async",
           "compare_recordings", "message_model", "default_output"]

REPLAY_LISTEN = "tcp/127.0.0.1:0"  # a free loopback port, connected to nothing: the replay is private
ONE_SHOT_NS = 1 << 62  # the period of a timer that fires once (it cancels itself)


# -- message models by schema name -----------------------------------------------------------------------


def message_model(schema_name: str, packages: Iterable[str] = ()) -> type[Message] | None:
    """The :class:`~eaauvs._messages.Message` class a recording names (``module.QualName``), or None.

    A module already imported is used as it is; one that is not is imported only from ``eaauvs`` or
    ``packages`` (the top-level packages of installed plug-ins), never from whatever a file names.
    """
    module_name, _, qualname = schema_name.rpartition(".")
    if not module_name:
        return None
    module = sys.modules.get(module_name)
    if module is None:
        if module_name.split(".", 1)[0] not in {"eaauvs", *packages}:
            return None
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            return None
    obj: Any = module
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
    return obj if inspect.isclass(obj) and issubclass(obj, Message) else None


def plugin_packages(registry: Registry) -> frozenset[str]:
    """The top-level packages the registry's plug-ins come from (where their message models live)."""
    return frozenset(p.obj.__module__.split(".", 1)[0] for g in GROUPS for p in registry.all(g))


# -- the source in the vehicle's slot --------------------------------------------------------------------


class _Feed:
    """The recorded inputs, streamed from the file and published when the clock reaches their times."""

    def __init__(self, items: Iterator[RecordedMessage], period_ns: int, packages: frozenset[str]) -> None:
        self._items = items
        self._next: RecordedMessage | None = next(items, None)
        self.period_ns = period_ns
        self.packages = packages
        self.published = 0
        self.off_grid = 0  # of those, published between the vehicle's ticks (by a one-shot timer)
        self.malformed: dict[str, int] = {}  # schema name -> samples that did not decode
        self._models: dict[str, type[Message] | None] = {}
        self._publish: Callable[[str, Message], None] | None = None
        self._clock: SimClock | None = None
        self._timer: Ticker | None = None
        self._timer_ns = -1

    def attach(self, publish: Callable[[str, Message], None], clock: Any) -> None:
        assert isinstance(clock, SimClock), "a replay runs on the simulated clock"
        self._publish = publish
        self._clock = clock

    def due(self) -> None:
        """Publish every input recorded up to now, in order; arm a timer for the next one off the tick grid."""
        clock, publish = self._clock, self._publish
        assert clock is not None and publish is not None, "the source attaches the feed in its setup"
        now = clock.now_ns()
        item = self._next
        while item is not None and item.log_time_ns <= now:
            model = self._model(item.schema_name)
            msg = None
            if model is not None:
                try:
                    msg = model.model_validate_json(item.data)
                except pydantic.ValidationError:
                    pass
            if msg is None:
                self.malformed[item.schema_name] = self.malformed.get(item.schema_name, 0) + 1
            else:
                publish(item.topic, msg)
                self.published += 1
                if item.log_time_ns % self.period_ns:
                    self.off_grid += 1
            item = self._next = next(self._items, None)
        if item is not None and item.log_time_ns % self.period_ns and item.log_time_ns != self._timer_ns:
            self._timer_ns = item.log_time_ns
            self._timer = clock.every(item.log_time_ns, ONE_SHOT_NS, self._fire)

    def _fire(self, t_ns: int) -> None:
        if self._timer is not None:
            self._timer.cancel()
        self.due()

    def _model(self, schema_name: str) -> type[Message] | None:
        try:
            return self._models[schema_name]
        except KeyError:
            model = self._models[schema_name] = message_model(schema_name, self.packages)
            return model


class _Source(Vehicle):
    """Publishes the recording's inputs from the vehicle's slot (made per replay by :func:`_source_class`)."""

    feed: ClassVar[_Feed]
    description = "replays a recording's sensor samples (eaauvs replay)"

    async def setup(self) -> None:
        self.feed.attach(self.ctx.bus.publish, self.ctx.clock)

    def step(self) -> None:
        self.feed.due()


class _AsyncSource(_Source):
    async def step(self) -> None:  # type: ignore[override]
        self.feed.due()


def _source_class(template: type[Vehicle] | None, feed: _Feed) -> type[Vehicle]:
    """A source that stands where ``template`` (the recorded vehicle) stood: its parameter model, rate, kind
    of step (a plain one is a ticker of the simulated clock, an async one a task), overrun policy and the
    safety defaults it gives the envelope."""
    base: type[_Source] = _AsyncSource if template is not None and inspect.iscoroutinefunction(template.step) \
        else _Source
    attrs: dict[str, Any] = {"feed": feed}
    if template is not None:
        attrs.update(Params=template.Params, loop=template.loop, overrun=template.overrun,
                     safety_defaults=dict(getattr(template, "safety_defaults", {})))
    return type("ReplaySource", (base,), attrs)


def _replay_registry(registry: Registry, vehicle_type: str, source: type[Vehicle]) -> Registry:
    """The registry's plug-ins, with the source registered under the recorded vehicle's type."""
    out = Registry()
    for group in GROUPS:
        for p in registry.all(group):
            if not (group == "vehicles" and p.name == vehicle_type):
                out.register(group, p.name, p.obj, p.origin)
    out.register("vehicles", vehicle_type, source, "eaauvs replay")
    return out


def agent_names(mission: Mission, registry: Registry) -> list[str]:
    """The agents the runtime runs for ``mission``: those listed, and those it adds (the decision agent for a
    plan without a listed taker, the interface agent, the safety envelope)."""
    names = [a.agent_name for a in mission.agents]
    takers = [a for a in mission.agents if (p := registry.get("agents", a.type)) is not None
              and p.params_model is not None and "plan" in p.params_model.model_fields]
    if (mission.plan.tasks or mission.plan.contingencies) and not takers:
        names.append(DECISION_AGENT)
    if (mission.safety is not None or mission.network.commanders) and INTERFACE_AGENT not in names:
        names.append(INTERFACE_AGENT)
    if mission.safety is not None:
        names.append(SAFETY_AGENT)
    return names


# -- replaying ----------------------------------------------------------------------------------------------


@dataclass
class ReplayResult:
    """What a replay did: the agents it ran, what it fed them, where it recorded them, how they compare."""

    recording: Path
    output: Path
    vehicle: str
    agents: list[str]
    fed: int  # input messages published
    until: float  # s, where the replay stopped
    status: str  # the replay mission's: succeeded, failed or aborted
    reasons: list[str]
    comparison: Comparison | None
    notes: list[str] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        """True when compared and every compared key is identical."""
        return self.comparison is not None and self.comparison.identical

    def format(self) -> str:
        agents = ", ".join(self.agents) or "no agents"
        lines = [f"replayed {self.recording} into {len(self.agents)} agent{'s' if len(self.agents) != 1 else ''} "
                 f"of {self.vehicle} ({agents}) for {self.until:.3f} s: fed {self.fed} recorded messages, "
                 f"recorded the replay to {self.output} (mission {self.status})"]
        lines += [f"  reason: {r}" for r in self.reasons]
        lines += [f"note: {n}" for n in self.notes]
        if self.comparison is not None:
            lines.append(self.comparison.format())
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        return {"recording": str(self.recording), "output": str(self.output), "vehicle": self.vehicle,
                "agents": self.agents, "fed": self.fed, "until_s": self.until, "status": self.status,
                "reasons": self.reasons, "notes": self.notes,
                "comparison": self.comparison.to_json() if self.comparison is not None else None}


def default_output(recording: Path) -> Path:
    """Where a replay of ``recording`` is recorded by default: beside it, ``<name>.replay.mcap``."""
    return recording.with_name(f"{recording.stem}.replay.mcap")


def replay(recording: Path | str, agents: Path | str | Mission, **options: Any) -> ReplayResult:
    """Replay ``recording`` into the agents of ``agents`` (a mission file, or a :class:`Mission`); see
    :func:`replay_async` for the options. Runs its own event loop."""
    from ._event_loop import run

    return run(replay_async(recording, agents, **options))


async def replay_async(recording: Path | str, agents: Path | str | Mission, *, until: float | None = None,
                       record: Path | str | None = None, compare: bool = True, with_reps: bool = False,
                       registry: Registry | None = None, handle_signals: bool = False) -> ReplayResult:
    """Feed ``recording``'s inputs to the agents ``agents`` names, open loop, on the simulated clock.

    ``until`` (s) stops earlier than the recording's end; ``record`` is where the replay is recorded
    (default :func:`default_output`); ``compare`` compares the outputs with the recorded ones;
    ``with_reps`` also feeds the representations of the recorded agents the replay does not run;
    ``registry`` holds the plug-ins (default: the installed ones). Bad input raises
    :class:`~eaauvs._errors.RecordingReplayError`, :class:`~eaauvs._recording.RecordingError` or
    :class:`~eaauvs._errors.MissionError`, each a sentence.
    """
    from ._runtime import Runtime

    recording = Path(recording)
    summary = summarize(recording)
    metadata = read_metadata(recording)
    registry = registry if registry is not None else Registry.from_entry_points()
    mission = agents if isinstance(agents, Mission) else load_mission(Path(agents), registry)
    output = Path(record) if record is not None else default_output(recording)
    if output.resolve() == recording.resolve():
        raise RecordingReplayError(f"the replay would overwrite the recording {recording}; give another --record path")
    if output.is_dir():
        raise RecordingReplayError(f"--record {output} is a directory; give a file path such as {output}/replay.mcap")

    notes: list[str] = []
    recorded_vehicle, recorded_clock = _recorded(metadata)
    vehicle = _vehicle_name(recording, summary, mission)
    spec, template = _vehicle_spec(vehicle, recorded_vehicle, mission, registry, notes)
    if recorded_clock is not None and recorded_clock.mode == "realtime":
        notes.append(WALL_CLOCK_NOTE)
    end_ns, inclusive = _end(summary.end_ns, until, _float(metadata.get("until"))
                             or (recorded_clock.until if recorded_clock is not None else None))
    seed = _int(metadata.get("seed"), mission.environment.seed)

    participants = {c.topic.rsplit("/", 1)[1] for c in summary.channels
                    if not c.origin and c.topic.startswith(f"eaauvs/{vehicle}/health/")}
    names = agent_names(mission, registry)
    scope = Scope(f"eaauvs/{vehicle}", vehicle, frozenset(names), frozenset(participants - set(names)) | {vehicle},
                  with_reps)
    rate = spec.rate_hz or float(template.loop if template is not None else Vehicle.loop)
    feed = _Feed(_inputs(recording, summary, scope), max(1, to_ns(1.0 / rate)), plugin_packages(registry))
    source = _source_class(template, feed)
    runtime = Runtime(_replay_mission(mission, spec, seed, end_ns), _replay_registry(registry, spec.type, source),
                      seed=seed, record=output, realtime=False, handle_signals=handle_signals)
    result = await runtime.run()

    ran = [n for n in runtime.agents if n != vehicle]
    if feed.off_grid and WALL_CLOCK_NOTE not in notes:
        notes.append(f"{feed.off_grid} of the messages fed were recorded between the vehicle's ticks (a recording "
                     "made on the wall clock, or samples from another process): each was fed at its own time, but "
                     "where it falls among the agents' steps of that instant is not recorded")
    for schema, n in sorted(feed.malformed.items()):
        notes.append(f"{n} recorded message{'s' if n != 1 else ''} of {schema} could not be decoded (the model is "
                     "not installed, or has changed since) and were not fed")
    comparison = None
    if compare:
        comparison = compare_recordings(recording, output, vehicle=vehicle, agents=ran, participants=participants,
                                        with_reps=with_reps, until=min(end_ns, summary.end_ns) / NS_PER_S,
                                        inclusive=inclusive)
    return ReplayResult(recording, output, vehicle, ran, feed.published, end_ns / NS_PER_S, result.status,
                        list(result.reasons), comparison, notes)


WALL_CLOCK_NOTE = ("the recording was made on the wall clock: its agents stepped at jittered wall times, which the "
                   "simulated clock does not reproduce, so differences are expected")


def _vehicle_name(recording: Path, summary: Any, mission: Mission) -> str:
    """The vehicle whose samples are replayed: the agents file's, or the recording's only one."""
    roots = sorted({parts[1] for c in summary.channels
                    if len(parts := c.topic.split("/")) >= 4 and parts[0] == "eaauvs" and parts[2] == "sensor"})
    if not roots:
        raise RecordingReplayError(f"{recording} holds no sensor samples to replay "
                                   f"(no eaauvs/<vehicle>/sensor/... key)")
    if mission.vehicle.name in roots:
        return mission.vehicle.name
    if len(roots) == 1:
        return roots[0]
    raise RecordingReplayError(f"{recording} holds the sensor samples of {', '.join(roots)}; name the one to replay "
                               f"as the vehicle's name in the agents file (it names {mission.vehicle.name!r})")


def _vehicle_spec(vehicle: str, recorded: VehicleSpec | None, mission: Mission, registry: Registry,
                  notes: list[str]) -> tuple[VehicleSpec, type[Vehicle] | None]:
    """The vehicle section the source stands in for (the recorded one), and its class if it is installed."""
    spec = recorded if recorded is not None and recorded.name == vehicle else None
    if spec is None:
        spec = mission.vehicle.model_copy(update={"name": vehicle})
        notes.append("the recording does not say which vehicle made it; the agents file's vehicle section stands "
                     "in for it (its rate sets the source's ticks)")
    plugin = registry.get("vehicles", spec.type)
    if plugin is None:
        notes.append(f"the recorded vehicle type {spec.type!r} is not installed: the source ticks at "
                     f"{spec.rate_hz or Vehicle.loop:g} Hz, which may not be where the vehicle ticked")
        return spec.model_copy(update={"params": {}, "faults": []}), None
    return spec.model_copy(update={"faults": []}), plugin.obj


def _end(last_ns: int, until: float | None, end_in_force: float | None) -> tuple[int, bool]:
    """Where the replay stops (ns), and whether messages at that instant are compared.

    A recording that ran to its end in force is replayed to it; one that ended before (its plan ended, an
    agent failed it) to 1 ns past its last message, so that the agents end it themselves, at the same instant
    and for the same reason, rather than the replay's clock ending it first; ``until`` earlier than that stops
    there, and the instant itself, where the agents go to their safe state, is not compared.
    """
    if until is not None and to_ns(until) < last_ns:
        return to_ns(until), False
    if end_in_force is not None and to_ns(end_in_force) == last_ns:
        return last_ns, True
    return last_ns + 1, True


def _replay_mission(mission: Mission, vehicle: VehicleSpec, seed: int, end_ns: int) -> Mission:
    """The agents file's mission, with the recorded vehicle, seed and end, on a private session, without the
    success criteria (which judge the vehicle's motion) and the stall watchdog (which reacts to wall time)."""
    clock, net = mission.clock, mission.network
    return mission.model_copy(update={
        "vehicle": vehicle,
        "environment": mission.environment.model_copy(update={"seed": seed}),
        "clock": clock.model_copy(update={"mode": "simulated", "until": end_ns / NS_PER_S,
                                          "watchdog": clock.watchdog.model_copy(update={"stall_s": None})}),
        "success": [], "record": None,
        "network": net.model_copy(update={"mode": "peer", "listen": [REPLAY_LISTEN], "connect": [],
                                          "multicast_scouting": False, "tls": None, "auth": None, "access": None,
                                          "insecure": False}),
    })


def _inputs(path: Path, summary: Any, scope: Scope) -> Iterator[RecordedMessage]:
    """The recorded messages to feed, in log-time order (file order within an instant)."""
    topics = [c.topic for c in summary.channels
              if (rel := scope.relative(c.topic)) is not None
              and rel.partition("/")[0] in (VEHICLE_CATEGORIES | REP_CATEGORIES | {"event"})
              and (not c.origin or rel.partition("/")[0] == "sensor")]
    if not topics:
        return iter(())

    def select() -> Iterator[RecordedMessage]:
        for m in iter_messages(path, topics):
            rel = scope.relative(m.topic) or ""
            if m.origin and rel.partition("/")[0] != "sensor":
                continue
            payload = None
            if scope.needs_payload(rel):
                try:
                    payload = json.loads(m.data)
                except ValueError:
                    continue
            if scope.fed(rel, payload):
                yield m
    return select()


def _recorded(metadata: dict[str, str]) -> tuple[VehicleSpec | None, ClockSpec | None]:
    """The recorded mission's vehicle and clock sections (``mission_json``), each None when it is not there
    or no longer validates."""
    try:
        data = json.loads(metadata.get("mission_json") or "{}")
    except ValueError:
        return None, None
    if not isinstance(data, dict):
        return None, None
    out: list[Any] = []
    for name, model in (("vehicle", VehicleSpec), ("clock", ClockSpec)):
        try:
            out.append(model.model_validate(data[name]) if name in data or name == "vehicle" else model())
        except (KeyError, pydantic.ValidationError):
            out.append(None)
    return out[0], out[1]


def _int(text: str | None, default: int) -> int:
    try:
        return int(text) if text is not None else default
    except ValueError:
        return default


def _float(text: str | None) -> float | None:
    try:
        value = float(text) if text is not None else None
    except ValueError:
        return None
    return value if value is not None and math.isfinite(value) and value > 0 else None


# -- the command ----------------------------------------------------------------------------------------------


def replay_command(recording: Path, agents: Path, *, until: float | None, record: Path | None, compare: bool,
                   with_reps: bool, as_json: bool) -> int:
    """``eaauvs replay``: print the result; exit 0, or with ``compare`` 0 identical and 1 different."""
    from ._event_loop import run

    result = run(replay_async(recording, agents, until=until, record=record, compare=compare,
                              with_reps=with_reps, handle_signals=True))
    if as_json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        print(result.format())
    return 0 if not compare or result.identical else 1
