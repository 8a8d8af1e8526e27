"""The simulated plant on the bus: integrates a rigid body under its force contributors.

A plant is a :class:`eaauvs.Vehicle`; :class:`Plant` is the base of the
built-in simulated vehicles and of any plug-in's. A subclass defines
``build(env)`` (its :class:`eaauvs.RigidBody` and force contributors),
``actuators()`` (:class:`ActuatorSpec`) and ``sensor_models()``
(:class:`eaauvs.Sensor`), and its ``Params`` (a :class:`PlantParams`).
At each control tick (the agent's
``loop`` rate) it

1. publishes the sensors that are due and the truth, for the state at t;
2. takes the newest actuator commands (``actuator/<name>``), clipped to
   each actuator's range (a NaN or an infinite command is refused: the last
   valid one is held, and an event says so);
3. integrates to the next tick in fixed steps of ``integration_step``
   (RK4 by default), the inputs held over the tick (zero-order hold).

The control sample rate is therefore decoupled from the integration step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Sequence

import numpy as np
from pydantic import BaseModel, Field, PositiveFloat

from ._agent import Params, Vehicle
from ._environment import Environment
from ._messages import ActuatorCommand, make_truth
from ._rigid_body import ForceContributor, PlantState, RigidBody, initial_state
from ._sensor import Sensor, build_sensors

__all__ = ["Plant", "PlantParams", "InitialState", "ActuatorSpec"]


@dataclass(frozen=True)
class ActuatorSpec:
    """An actuator: its input ``name`` (``actuator/<name>``), unit, range [low, high] and safe value."""

    name: str
    unit: str
    low: float
    high: float
    safe: float = 0.0


class InitialState(Params):
    """Where the vehicle starts: its position, attitude and velocity."""

    position: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="NED, m")
    euler_deg: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="phi, theta, psi, deg (ZYX)")
    nu: tuple[float, float, float, float, float, float] = Field(
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), description="u v w (m/s) p q r (rad/s)")


class PlantParams(Params):
    integration_step: PositiveFloat = Field(0.005, le=0.1, description="s, fixed integration step")
    integrator: Literal["rk4", "semi_implicit_euler"] = "rk4"
    truth_hz: PositiveFloat = Field(10.0, description="Hz")
    initial: InitialState = InitialState()
    sensors: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="per-sensor overrides, e.g. {pressure: {rate_hz: 5}}")


def _fault_problems(sensor: Any, override: dict[str, Any], fault: dict[str, Any]) -> list[tuple[tuple[Any, ...], str]]:
    """Why a fault on ``sensor`` would do nothing (or could not be applied), as (location, text)."""
    from ._sensor import NUMERIC_FAULTS, parse_channel

    enabled = override.get("enabled", sensor.params.enabled)
    if enabled is False:
        return [(("sensor",), f"the sensor {sensor.name!r} is disabled on this vehicle, so the fault would do nothing; "
                 f"enable it with vehicle.params.sensors.{sensor.name}.enabled: true")]
    kind = fault.get("type")
    if isinstance(kind, str) and kind not in sensor.fault_types:
        what = "a camera's lights" if kind == "dark" else "this sensor"
        return [(("type",), f"a {kind!r} fault applies to {what}, not to the {sensor.name!r} sensor; this one takes: "
                 f"{', '.join(sorted(sensor.fault_types))}")]
    channel = fault.get("channel")
    if not isinstance(channel, str) or kind not in NUMERIC_FAULTS:
        return []
    try:
        name, index = parse_channel(channel)  # type: ignore[misc]
    except ValueError as exc:
        return [(("channel",), str(exc))]
    fields = sensor.fields
    if name not in fields:
        return [(("channel",), f"the {sensor.name!r} sensor has no value field {name!r}; its fields: "
                 f"{', '.join(fields) or 'none (its faults act on the whole measurement)'}")]
    size = sensor.field_sizes.get(name)
    if index is not None and size is None:
        return [(("channel",), f"{name!r} of the {sensor.name!r} sensor is a single value; name it without an index")]
    if index is not None and size is not None and index >= size:
        return [(("channel",), f"{name!r} of the {sensor.name!r} sensor has {size} elements, indexed 0 to {size - 1}; "
                 f"got {index}")]
    return []


def _override_problems(sensor: Any, override: dict[str, Any]) -> list[tuple[tuple[Any, ...], str]]:
    """The mission's overrides of one sensor's parameters, checked as the plant applies them (over its defaults)."""
    from pydantic import ValidationError

    try:
        sensor.Params.model_validate({**sensor.params.model_dump(), **override})
    except ValidationError as exc:
        out = []
        for err in exc.errors(include_url=False):
            loc = ("vehicle", "params", "sensors", sensor.name, *err["loc"])
            if err["type"] == "extra_forbidden":
                text = f"unknown field {err['loc'][-1]!r}; expected one of: {', '.join(sensor.Params.model_fields)}"
            else:
                msg = str(err["msg"]).removeprefix("Value error, ").replace("Input should be", "must be", 1)
                text = f"{msg}, got {err.get('input')!r}"
            out.append((loc, text))
        return out
    return []


class Plant(Vehicle):
    """Base of the simulated vehicles. Subclasses provide the body, contributors, actuators and sensors."""

    Params: ClassVar[type[BaseModel]] = PlantParams
    loop: ClassVar[float] = 100.0

    # -- what a vehicle defines -----------------------------------------------

    def build(self, env: Environment) -> tuple[RigidBody, list[ForceContributor]]:
        raise NotImplementedError(f"{type(self).__name__} must define build()")

    def actuators(self) -> list[ActuatorSpec]:
        return []

    def sensor_models(self) -> list[Sensor]:
        return []

    @classmethod
    def check_mission(cls, params: dict[str, Any], faults: Sequence[Any]) -> list[tuple[tuple[Any, ...], str]]:
        """Problems with the mission's sensor overrides and faults, as (location, text), before anything runs."""
        try:
            probe = object.__new__(cls)
            probe.params = cls.Params.model_validate(params)
            names = sorted(s.name for s in probe.sensor_models())
        except Exception:  # invalid params are reported by their own check
            return []
        problems: list[tuple[tuple[Any, ...], str]] = []
        have = ", ".join(names) or "none"
        for name in (params.get("sensors") or {}):
            if name not in names:
                problems.append((("vehicle", "params", "sensors", name), f"no sensor {name!r}; this vehicle has: {have}"))
        models = {s.name: s for s in probe.sensor_models()}
        overrides = params.get("sensors") or {}
        for name, override in overrides.items():
            if name in models and isinstance(override, dict):
                problems += _override_problems(models[name], override)
        for i, f in enumerate(faults):
            sensor = f.get("sensor") if isinstance(f, dict) else None
            if not isinstance(sensor, str):
                continue
            if sensor not in names:
                problems.append((("vehicle", "faults", i, "sensor"), f"no sensor {sensor!r}; this vehicle has: {have}"))
                continue
            problems += [(("vehicle", "faults", i) + loc, text)
                         for loc, text in _fault_problems(models[sensor], overrides.get(sensor) or {}, f)]
        return problems

    @classmethod
    def preflight_vehicle(cls, params: BaseModel, environment: Any) -> Any:
        """Its actuators with their ranges and its initial position, from the parameters alone (eaauvs.preflight)."""
        from eaauvs.preflight import ActuatorRange, VehicleFacts

        probe = object.__new__(cls)
        probe.params = params
        actuators = tuple(ActuatorRange(a.name, a.unit, a.low, a.high) for a in probe.actuators())
        return VehicleFacts(actuators, tuple(float(v) for v in params.initial.position),  # type: ignore[attr-defined]
                            ("initial", "position"))

    def initial_state(self) -> np.ndarray:
        p: PlantParams = self.params  # type: ignore[assignment]
        i = p.initial
        return initial_state(i.position, [math.radians(a) for a in i.euler_deg], i.nu)

    # -- the loop ------------------------------------------------------------

    async def setup(self) -> None:
        p: PlantParams = self.params  # type: ignore[assignment]
        ctx = self.ctx
        self.env = Environment.from_spec(self.environment, rng=np.random.default_rng(ctx.rng.integers(2**63)))
        self.body, self.contributors = self.build(self.env)
        self.x = self.initial_state()
        self.t = ctx.now()
        start = self.body.state(self.t, self.x, self.env, {})
        for c in self.contributors:  # let each contributor see the initial state (contact anchors, reports)
            c.advance(0.0, start, {a.name: a.safe for a in self.actuators()}, self.env)
        dt = ctx.period or 0.01
        self.h = dt / max(1, round(dt / p.integration_step))  # a whole number of steps per tick
        self.integrate = self.body.rk4 if p.integrator == "rk4" else self.body.semi_implicit_euler
        self.specs = {a.name: a for a in self.actuators()}
        self.inputs = {a.name: a.safe for a in self.specs.values()}
        self.subs = {name: ctx.subscribe(f"actuator/{name}", ActuatorCommand, latest_only=True) for name in self.specs}
        self.refused = 0
        self.sensors = build_sensors(self.sensor_models(), p.sensors, self.faults, ctx.rng)
        # per-tick invariants: the enabled sensors with their full keys, the bus, the body's own tick
        self.sensor_keys = [(s, ctx.key(f"sensor/{s.name}")) for s in self.sensors if s.params.enabled]
        self.bus_publish = ctx.bus.publish
        tick = getattr(self.body, "integrate_tick", None)
        self._tick = tick if (tick is not None and p.integrator == "rk4") else None
        self.truth_every = max(1, round(1.0 / (p.truth_hz * dt)))
        self.k = 0
        self.internal: dict[str, float] = {}

    def read_inputs(self) -> None:
        for name, sub in self.subs.items():
            cmd = sub.latest
            if cmd is None:
                continue
            sub.latest = None
            spec = self.specs[name]
            if not math.isfinite(cmd.value):
                self.refused += 1
                self.ctx.event("actuator.refused", f"{name}: refused a non-finite command from {cmd.source or '?'};"
                               f" holding {self.inputs[name]:g} {spec.unit}", "warning", actuator=name)
                continue
            self.inputs[name] = min(spec.high, max(spec.low, cmd.value))

    def state(self) -> PlantState:
        return self.body.state(self.t, self.x, self.env, self.internal)

    def step(self) -> None:
        """Integrate from the last tick to now, then publish what is due at now, then take new commands.

        On the simulated clock the interval is exactly one period. On the wall
        clock a late tick integrates the whole interval that elapsed, so plant
        time never falls behind real time.

        A body may integrate a whole tick itself (``integrate_tick``, e.g. the
        torpedo's compiled step with its actuator lags): the same arithmetic as
        the loop below, without the per-step state objects its contributors do
        not read.
        """
        ctx = self.ctx
        now = ctx.now()
        steps = max(0, round((now - self.t) / self.h))
        t, x, h = self.t, self.x, self.h
        fused = False
        if steps:
            y = self._tick(t, x, h, steps, self.inputs, self.env, self.contributors, self.internal) \
                if self._tick is not None else None
            if y is not None:
                x, fused = y, True
            else:
                integrate, body, env, inputs, internal = self.integrate, self.body, self.env, self.inputs, self.internal
                contributors = self.contributors
                for _ in range(steps):
                    x = integrate(t, x, h, inputs, env, contributors, internal)
                    t += h
                    s = body.state(t, x, env, internal)
                    for c in contributors:
                        c.advance(h, s, inputs, env)
        self.x, self.t = x, now
        # The contributors' states (state.internal), collected when something reads them: after the generic
        # loop always (its contributors may read them in the next tick's steps), after a body's own tick
        # (which reads none) only for a due sensor that reads them, or for the truth.
        collected = not fused
        if collected:
            self.collect_internal()
        state = self.state()
        publish = self.bus_publish
        for sensor, key in self.sensor_keys:
            if now + 1e-9 < sensor._next_t:  # not due (what Sensor.due says first, without the call)
                continue
            if sensor.due(now):
                if not collected and sensor.reads_internal:
                    self.collect_internal()
                    collected = True
                msg = sensor.sample(state, self.env)
                if msg is not None:
                    publish(key, msg)
        if self.k % self.truth_every == 0:
            if not collected:
                self.collect_internal()
            self.publish_truth(state)
        self.k += 1
        self.read_inputs()

    def collect_internal(self) -> None:
        internal = self.internal
        internal.clear()
        for c in self.contributors:
            internal.update(c.internal())

    def publish_truth(self, state: PlantState) -> None:
        from .kinematics import quat_to_euler_floats  # loaded with the body's kernels; plain Python

        xs = state.x.tolist()
        eta = (xs[0], xs[1], xs[2], *quat_to_euler_floats(xs[3], xs[4], xs[5], xs[6]))  # PlantState.eta()
        extra = {k: float(v) for k, v in self.internal.items()}
        for name, v in self.inputs.items():
            extra[f"{name}_cmd"] = float(v)
        self.ctx.publish("truth", make_truth(float(self.t), eta, tuple(xs[7:13]), extra))

    def safe(self) -> None:
        self.inputs = {a.name: a.safe for a in self.specs.values()} if hasattr(self, "specs") else {}
