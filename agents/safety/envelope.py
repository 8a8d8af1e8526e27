"""The ``safety-envelope`` agent: it measures each limit of :mod:`agents.safety.limits` through the stages of
:mod:`agents.safety.stages`, publishes the level and overrides on ``safety/state``, and takes acknowledgements."""

from __future__ import annotations

import math
from typing import Any

from eaauvs import Agent
from eaauvs import Acknowledge, BatterySample, Event, LeakSample, Representation, SafetyLevel, SafetyState

from agents.safety.limits import SafetyParams
from agents.safety.stages import EPS, RANK, Limit, Stage

OVERRIDE_LEVELS = ("hold", "surface")


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def _level_severity(level: str) -> str:
    return "warning" if level == "warn" else "critical"




class SafetyEnvelope(Agent[SafetyParams]):
    """Operating limits with graded, latched responses (warn, hold, surface, all_stop) on ``safety/state``."""

    Params = SafetyParams
    loop = "slow"
    overrun = "skip"

    @classmethod
    def preflight_limits(cls, params: SafetyParams) -> list[Any]:
        """The limits a mission's targets must keep within, for eaauvs.preflight."""
        from eaauvs import preflight

        out = []
        if params.max_depth is not None:
            out.append(preflight.Limit("max_depth", ("max_depth",), value=params.max_depth.limit_m))
        if params.min_altitude is not None:
            out.append(preflight.Limit("min_altitude", ("min_altitude",), value=params.min_altitude.limit_m))
        if params.region is not None:
            out.append(preflight.Limit("region", ("region",), distance=params.region.distance,
                                       text=params.region.describe()))
        return out

    async def setup(self) -> None:
        ctx = self.ctx
        p = self.params
        self.limits: dict[str, Limit] = {}
        self.by_kind: dict[str, list[Limit]] = {}
        self.leak_sample: LeakSample | None = None
        self.battery_sample: BatterySample | None = None
        self.last_depth_t: float | None = None
        self.level: SafetyLevel = "nominal"
        self.override: dict[str, float] = {}
        self.held_heading: float | None = None
        self.published: tuple[Any, ...] | None = None
        saved = ctx.stash.get("safety")
        if saved is not None:
            # restarted after a crash: the limits (and their latched stages) are the ones in force before it
            self.limits, self.by_kind = saved["limits"], saved["by_kind"]
            latched = [n for n, lim in self.limits.items() if lim.latched_stages()]
            ctx.event("safety.restarted", "safety envelope restarted; latched responses kept: "
                      f"{', '.join(latched) or 'none'}", "warning", latched=latched)
        else:
            self._build(p)
            ctx.stash["safety"] = {"limits": self.limits, "by_kind": self.by_kind}
        kinds = sorted(self.by_kind)
        for kind in kinds:
            ctx.subscribe(f"rep/{kind}/**", Representation, callback=self._on_rep)
        if p.leak is not None and p.leak.sensor:
            ctx.subscribe("sensor/leak", LeakSample, callback=self._on_leak)
        if p.battery is not None and p.battery.sensor:
            ctx.subscribe("sensor/battery", BatterySample, callback=self._on_battery)
        if any(lim.events for lim in self.limits.values()):
            ctx.subscribe("event/danger", Event, callback=self._on_danger)
        ctx.subscribe("command/ack", Acknowledge, callback=self._on_ack)
        ctx.log.info("safety envelope: %s", ", ".join(self.limits) or "no limits")

    # -- building the limits ----------------------------------------------------------------------

    def _add(self, limit: Limit, kinds: tuple[str, ...] = ()) -> Limit:
        self.limits[limit.name] = limit
        for kind in kinds:
            self.by_kind.setdefault(kind, []).append(limit)
        return limit

    def _escalation(self, base: Stage, after_s: float | None, level: SafetyLevel) -> Stage | None:
        if after_s is None:
            return None
        return Stage("escalation", level, after_s, unit="s",
                     condition=lambda t: base.in_force and base.present and t - base.since >= after_s - EPS)

    def _build(self, p: SafetyParams) -> None:
        if (d := p.max_depth) is not None:
            warn = d.warn_m if d.warn_m is not None else 0.9 * d.limit_m
            stages = [Stage("warn", "warn", warn, 1.0, d.hysteresis_m, d.persist_s, unit="m"),
                      Stage("limit", d.response, d.limit_m, 1.0, d.hysteresis_m, d.persist_s, unit="m")]
            if d.margin_m is not None:
                stages.append(Stage("margin", d.severe, d.limit_m + d.margin_m, 1.0, d.hysteresis_m, d.persist_s,
                                    unit="m"))
            if (esc := self._escalation(stages[1], d.escalate_after_s, d.severe)) is not None:
                stages.append(esc)
            self._add(Limit("max_depth", "depth", "m", self._depth, stages), ("depth", "navigation"))
            if d.lost_s is not None:
                self._add(Limit("depth_estimate", "time without a depth estimate", "s", self._depth_age,
                                [Stage("lost", d.lost_response, d.lost_s, 1.0, 0.5 * d.lost_s, unit="s")]))
        if (r := p.region) is not None:
            stages = []
            if r.warn_m is not None:
                stages.append(Stage("warn", "warn", -r.warn_m, 1.0, r.hysteresis_m, r.persist_s, unit="m"))
            stages.append(Stage("boundary", r.response, 0.0, 1.0, r.hysteresis_m, r.persist_s, unit="m"))
            base = stages[-1]
            if r.margin_m is not None:
                stages.append(Stage("margin", r.severe, r.margin_m, 1.0, r.hysteresis_m, r.persist_s, unit="m"))
            if (esc := self._escalation(base, r.escalate_after_s, r.severe)) is not None:
                stages.append(esc)
            self._add(Limit("region", "distance outside the region", "m", self._region, stages), ("navigation",))
        if (a := p.min_altitude) is not None:
            warn = a.warn_m if a.warn_m is not None else 1.5 * a.limit_m
            self._add(Limit("min_altitude", "altitude", "m", self._altitude, [
                Stage("warn", "warn", warn, -1.0, a.hysteresis_m, a.persist_s, unit="m"),
                Stage("limit", a.response, a.limit_m, -1.0, a.hysteresis_m, a.persist_s, unit="m")]), ("altitude",))
        if (m := p.mission_time) is not None:
            warn = m.warn_s if m.warn_s is not None else 0.9 * m.limit_s
            self._add(Limit("mission_time", "mission time", "s", lambda t: (t, "mission clock", t), [
                Stage("warn", "warn", min(warn, m.limit_s), unit="s"), Stage("limit", m.response, m.limit_s, unit="s")]))
        if (lk := p.leak) is not None:
            limit = self._add(Limit("leak", "leak detector", "", self._leak, [
                Stage("wet", lk.response, 0.5, persist_s=lk.persist_s, clear_s=lk.clear_s)],
                show=lambda v: "wet" if v > 0.5 else "dry"))
            if lk.events:
                limit.events["danger.leak"] = (0, lk.clear_s)
        if (ol := p.operator_link) is not None:
            limit = self._add(Limit("operator_link", "operator link", "", lambda t: (0.0, "linked", t), [
                Stage("lost", ol.response, 0.5)], show=lambda v: "lost" if v > 0.5 else "linked"))
            limit.events["danger.operator_link"] = (0, 0.0)  # latched at once; clears as soon as it is acknowledged
        if (b := p.battery) is not None:
            stages = [Stage("low", b.response, b.low_soc, -1.0, b.hysteresis_soc, b.persist_s),
                      Stage("critical", b.critical_response, b.critical_soc, -1.0, b.hysteresis_soc, b.persist_s)]
            if b.warn_soc is not None:
                stages.insert(0, Stage("warn", "warn", b.warn_soc, -1.0, b.hysteresis_soc, b.persist_s))
            limit = self._add(Limit("battery", "state of charge", "", self._battery, stages))
            if b.events:
                offset = 1 if b.warn_soc is not None else 0
                limit.events["danger.low_battery/warning"] = (offset, b.event_clear_s)
                limit.events["danger.low_battery/error"] = (offset + 1, b.event_clear_s)
        if (ad := p.adhesion) is not None:
            limit = self._add(Limit("adhesion", "hull range", "m", self._hull_range, [
                Stage("off", ad.response, ad.max_hull_range_m if ad.max_hull_range_m is not None else math.inf, 1.0,
                      ad.hysteresis_m, ad.persist_s, clear_s=0.0, unit="m")]),
                ("range",) if ad.max_hull_range_m is not None else ())
            if ad.events:
                limit.events["danger.adhesion"] = (0, ad.clear_s)

    # -- measurements -----------------------------------------------------------------------------

    def _rep_value(self, kind: str, name: str) -> tuple[float, Representation] | None:
        """The named field of the best valid, fresh representation of ``kind``, if it is a finite number."""
        rep = self.ctx.reps.best(kind, max_age=self.params.max_age_s)
        if rep is None:
            return None
        x = _number(rep.value.get(name))
        return None if x is None else (x, rep)

    def current_depth(self) -> tuple[float, str, float] | None:
        """The best valid depth rep, else the navigation estimate (a stuck pressure sensor is invalidated)."""
        found = self._rep_value("depth", "depth")
        if found is not None:
            return found[0], f"depth/{found[1].source}", found[1].stamp
        found = self._rep_value("navigation", "z")
        if found is not None:
            return found[0], f"navigation/{found[1].source}, depth invalid", found[1].stamp
        return None

    def current_heading(self) -> float | None:
        for kind, name in (("heading", "heading"), ("navigation", "psi"), ("attitude", "psi")):
            found = self._rep_value(kind, name)
            if found is not None:
                return found[0]
        return None

    def _depth(self, t: float) -> tuple[float, str, float] | None:
        found = self.current_depth()
        if found is not None:
            self.last_depth_t = t
        return found

    def _depth_age(self, t: float) -> tuple[float, str, float] | None:
        if self.last_depth_t is None:
            return None  # armed once a first estimate has been seen
        return t - self.last_depth_t, "depth and navigation", t

    def _region(self, t: float) -> tuple[float, str, float] | None:
        nav = self.ctx.reps.best("navigation", max_age=self.params.max_age_s)
        if nav is None:
            return None
        x, y = _number(nav.value.get("x")), _number(nav.value.get("y"))
        if x is None or y is None:
            return None
        return (self.params.region.distance(x, y), f"at N {x:.1f} m, E {y:.1f} m",
                nav.stamp)

    def _altitude(self, t: float) -> tuple[float, str, float] | None:
        found = self._rep_value("altitude", "altitude")
        return None if found is None else (found[0], f"altitude/{found[1].source}", found[1].stamp)

    def _hull_range(self, t: float) -> tuple[float, str, float] | None:
        found = self._rep_value("range", "range")
        return None if found is None else (found[0], f"range/{found[1].source}", found[1].stamp)

    def _leak(self, t: float) -> tuple[float, str, float] | None:
        s = self.leak_sample
        if s is None:
            return None
        return (1.0 if s.detected else 0.0), f"probe {s.probe_voltage:.2f} V", s.t

    def _battery(self, t: float) -> tuple[float, str, float] | None:
        s = self.battery_sample
        if s is None:
            return None
        return s.soc, f"{s.voltage:.2f} V", s.t

    # -- inputs -----------------------------------------------------------------------------------

    def _on_rep(self, key: str, rep: Representation) -> None:
        limits = self.by_kind.get(rep.kind, ())
        if not limits:
            return
        now = self.ctx.now()
        before = [limit.signature() for limit in limits]
        for limit in limits:
            limit.update(now)
        # what _publish reports (levels, events, the state) follows from the stages' in_force and present
        # alone: when none of these limits' changed, it would publish nothing, so it is not asked
        if any(limit.signature() != b for limit, b in zip(limits, before)):
            self._publish(now, tick=False)

    def _on_leak(self, key: str, sample: LeakSample) -> None:
        self.leak_sample = sample
        now = self.ctx.now()
        self.limits["leak"].update(now)
        self._publish(now, tick=False)

    def _on_battery(self, key: str, sample: BatterySample) -> None:
        self.battery_sample = sample
        now = self.ctx.now()
        self.limits["battery"].update(now)
        self._publish(now, tick=False)

    def _on_danger(self, key: str, event: Event) -> None:
        now = self.ctx.now()
        for limit in self.limits.values():
            hit = limit.events.get(event.kind) or limit.events.get(f"{event.kind}/{event.severity}")
            if hit is not None:
                index, hold_s = hit
                value = event.data.get("soc") if limit.name == "battery" else None
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    # one set of battery thresholds, the envelope's: the event's state of charge says which of
                    # its stages it reaches, whatever level the diagnostic agent raised it at
                    reached = [i for i, st in enumerate(limit.stages) if st.exceeded(float(value))]
                    if not reached:
                        continue
                    index = min(index, max(reached))
                limit.stages[index].force(now, hold_s)
                limit.source = f"{event.kind} from {event.source}"
        self._publish(now, tick=False)

    def _on_ack(self, key: str, ack: Acknowledge) -> None:
        ctx = self.ctx
        now = ctx.now()
        for limit in self.limits.values():
            limit.update(now)
        named = ack.limits or [n for n, lim in self.limits.items() if lim.latched_stages()]
        released, refused = [], []
        for name in named:
            limit = self.limits.get(name)
            if limit is None:
                refused.append(f"{name}: no such limit (the limits: {', '.join(self.limits) or 'none'})")
                continue
            latched = limit.latched_stages()
            if not latched:
                if ack.limits:
                    refused.append(f"{name}: nothing latched")
                continue
            holding = limit.holding()
            if holding:
                refused.append(f"{name}: the condition still holds, {limit.describe()}; {limit.clears(holding)}")
                continue
            for stage in latched:
                stage.release()
            released.append(name)
        if released:
            ctx.event("safety.acknowledged", f"{ack.by} acknowledged {', '.join(released)}", "info",
                      by=ack.by, limits=released, note=ack.text)  # type: ignore[arg-type]
        if refused:
            ctx.event("safety.ack_refused", f"acknowledgement by {ack.by} refused: " + "; ".join(refused), "warning",
                      by=ack.by, limits=list(ack.limits), reasons=refused)  # type: ignore[arg-type]
        if not released and not refused:
            ctx.event("safety.acknowledged", f"{ack.by} acknowledged; nothing was latched", "info",
                      by=ack.by, limits=[])
        self._publish(now, tick=False)

    # -- the tick ---------------------------------------------------------------------------------

    def step(self) -> None:
        now = self.ctx.now()
        for limit in self.limits.values():
            limit.update(now)
        self._publish(now, tick=True)

    def _publish(self, now: float, *, tick: bool) -> None:
        """Report each limit's changes, set the level and the override; publish on change or on a tick."""
        ctx = self.ctx
        for limit in self.limits.values():
            level = limit.level
            if RANK[level] > RANK[limit.reported]:
                stage = max((s for s in limit.stages if s.in_force), key=lambda s: RANK[s.level])
                ctx.event(f"safety.{limit.name}", f"{limit.name}: {level}: {limit.describe(stage)}"
                          + (f" for {stage.persist_s:g} s" if stage.persist_s else ""), _level_severity(level),
                          limit=limit.name, level=level, previous=limit.reported, stage=stage.name,
                          value=limit.value, threshold=stage.threshold if math.isfinite(stage.threshold) else None,
                          onset=stage.onset, persist_s=stage.persist_s)
            elif RANK[level] < RANK[limit.reported]:
                ctx.event("safety.cleared", f"{limit.name}: {limit.reported} cleared ({limit.describe()}); now "
                          f"{level}", "info", limit=limit.name, level=level, previous=limit.reported)
            if limit.holding():
                limit.clear_reported = False
            elif level != "nominal" and limit.latched_stages() and not limit.clear_reported:
                limit.clear_reported = True
                ctx.event("safety.cleared", f"{limit.name}: condition cleared ({limit.describe()}); "
                          f"{level} stays until acknowledged (operator/ack)", "info",
                          limit=limit.name, level=level, awaiting_ack=True)
            limit.reported = level
        level: SafetyLevel = "nominal"
        for limit in self.limits.values():
            if RANK[limit.level] > RANK[level]:
                level = limit.level
        if level != self.level:
            self._enter(level)
        latched = self._latched()
        state_key = (self.level, tuple(sorted(self.override.items())), latched,
                     tuple((n, lim.level, bool(lim.holding())) for n, lim in self.limits.items()))
        if not tick and state_key == self.published:
            return
        self.published = state_key
        ctx.publish("safety/state", SafetyState(t=now, level=self.level, reasons=self._reasons(),
                                                latched=list(latched), override=dict(self.override)))

    def _reasons(self) -> list[str]:
        out = []
        for limit in self.limits.values():
            level = limit.level
            if level == "nominal":
                continue
            text = f"{limit.name}: {level}: {limit.describe()}"
            if limit.latched_stages() and not limit.holding():
                text += "; cleared, awaiting acknowledgement"
            out.append(text)
        return out

    def _latched(self) -> tuple[str, ...]:
        return tuple(name for name, limit in self.limits.items() if limit.latched_stages())

    def _enter(self, level: SafetyLevel) -> None:
        """The override for a new level, from the representations at this instant."""
        p = self.params
        previous = self.level
        self.level = level
        if level not in OVERRIDE_LEVELS:
            self.override = {}
            self.held_heading = None
            return
        if previous not in OVERRIDE_LEVELS or self.held_heading is None:
            self.held_heading = self.current_heading()
        override: dict[str, float] = {}
        if self.held_heading is not None:
            override["heading"] = self.held_heading
        if level == "surface":
            override["depth"] = 0.0
            override["speed"] = p.surface_speed_m_s
        else:
            override["speed"] = p.hold_speed_m_s
            depth = self.current_depth()
            if depth is not None:
                z = max(0.0, depth[0])
                if p.max_depth is not None:  # hold inside the envelope, clear of the hysteresis band
                    z = min(z, max(0.0, p.max_depth.limit_m - 2.0 * p.max_depth.hysteresis_m))
                override["depth"] = z
            if p.hold_position:
                nav = self.ctx.reps.best("navigation", max_age=p.max_age_s)
                if nav is not None:
                    x, y = _number(nav.value.get("x")), _number(nav.value.get("y"))
                    if x is not None and y is not None:
                        override["north"], override["east"] = x, y
        self.override = override
