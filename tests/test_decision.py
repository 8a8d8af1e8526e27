"""The decision agent on the real runtime and bus: plan execution, scoring, switching, contingencies.

A scripted perception agent publishes representations of two made-up kinds
(``alpha``, ``beta``) with set confidences, stops one at a given time, and
raises events; test behaviours use them. Everything asserted comes from the
recording or the mission result: decisions with their scores, setpoints,
events and the mission's end.
"""

from __future__ import annotations

import asyncio

import pytest
from pydantic import Field

from conftest import endpoint
from eaauvs import Agent, Params, Registry, Runtime, load_mission
from eaauvs._behaviour import RUNNING, Behaviour, PredictionSpec, Status
from eaauvs._recording import read_json as _read_json


def read_json(record, prefixes):
    """Messages of the recording whose topic starts with one of ``prefixes`` (a trailing ** matches below)."""
    heads = [p[:-2] if p.endswith("**") else p for p in prefixes]
    return [(t, ts, d) for t, ts, d in _read_json(record) if any(
        t == h or (h.endswith("/") and t.startswith(h)) for h in heads)]


class ScriptParams(Params):
    alpha_until: float = 1e9
    alpha_confidence: float = 0.9
    beta_confidence: float = 0.6
    event_at: float | None = None
    event_kind: str = "sensor.stuck"
    events: list[tuple[float, str, str]] = []  # more events: (at, kind, severity)


class Script(Agent):
    """Publishes 'alpha' (until alpha_until) and 'beta' every fast tick; one event at event_at."""

    Params = ScriptParams
    loop = "fast"

    async def setup(self) -> None:
        self.fired = False
        self.more = sorted(self.params.events)  # type: ignore[attr-defined]

    def step(self) -> None:
        p: ScriptParams = self.params  # type: ignore[assignment]
        now = self.ctx.now()
        if now < p.alpha_until:
            self.ctx.represent("alpha", {"x": now}, p.alpha_confidence)
        self.ctx.represent("beta", {"x": now}, p.beta_confidence)
        if p.event_at is not None and now >= p.event_at and not self.fired:
            self.fired = True
            self.ctx.event(p.event_kind, "scripted fault", "warning", subject="depth/x",
                           targets=["depth/depth-from-pressure"])
        while self.more and now >= self.more[0][0]:
            _, kind, severity = self.more.pop(0)
            self.ctx.event(kind, f"scripted {kind}", severity)  # type: ignore[arg-type]


class ProposeParams(Params):
    value: float = 1.0
    complete_after: float | None = None


class UsesAlpha(Behaviour):
    """Proposes depth = value from 'alpha'."""

    Params = ProposeParams
    uses = {"alpha": 1.0}
    proposes = ("depth",)

    def propose(self) -> dict[str, float]:
        return {"depth": self.params.value}

    def predict(self, horizon: float) -> list[PredictionSpec]:
        rep = self.ctx.best("alpha")
        return [] if rep is None else [PredictionSpec("alpha", "x", rep.value["x"] + horizon,  # type: ignore[operator]
                                                      self.ctx.now() + horizon, 0.5)]

    def status(self) -> Status:
        after = self.params.complete_after
        if after is not None and self.ctx.elapsed >= after:
            return Status("completed", f"{after} s elapsed")
        return RUNNING


class UsesBeta(UsesAlpha):
    """Proposes depth = value from 'beta'."""

    uses = {"beta": 1.0}


def _registry() -> Registry:
    reg = Registry.from_entry_points()
    reg.register("agents", "test-script", Script)
    reg.register("behaviours", "uses-alpha", UsesAlpha)
    reg.register("behaviours", "uses-beta", UsesBeta)
    return reg


def _run(write_mission, text: str, tmp_path):
    reg = _registry()
    path = write_mission(text.replace("ENDPOINT", endpoint()))
    mission = load_mission(path, reg)
    record = tmp_path / "run.mcap"
    result = asyncio.run(Runtime(mission, reg, record=record).run())
    return result, record


def test_scores_choose_by_priority_and_a_lost_representation_switches_within_a_slow_period(write_mission, tmp_path):
    result, record = _run(write_mission, """
        name: choose
        vehicle: {type: idle}
        clock: {until: 12, fast_hz: 10, slow_hz: 2}
        network: {listen: [ENDPOINT]}
        agents:
          - {type: test-script, params: {alpha_until: 5.0, alpha_confidence: 0.9, beta_confidence: 0.6}}
        plan:
          - name: work
            behaviours:
              - {type: uses-alpha, group: g, priority: 2, params: {value: 3.0}}
              - {type: uses-beta, group: g, priority: 1, params: {value: 7.0}}
    """, tmp_path)
    decisions = [d for _, _, d in read_json(record, ["eaauvs/auv1/behaviour/decision"])]
    # at t = 0 the slow tick runs before the first representation: nothing is eligible yet
    assert decisions[0]["t"] == 0.0 and decisions[0]["active"] == []
    first = decisions[1]
    assert first["t"] == 0.5 and first["active"] == ["uses-alpha"] and first["inhibited"] == ["uses-beta"]
    scores = {s["behaviour"]: s for s in first["scores"]}
    assert abs(scores["uses-alpha"]["score"] - 0.9) < 1e-9 and abs(scores["uses-beta"]["score"] - 0.6) < 1e-9
    switch = next(d for d in decisions if d["active"] == ["uses-beta"])
    # alpha stops at 5.0 s (last one at 4.9 s); it counts as absent past max_age = 2 s, i.e. from 6.9 s;
    # the first slow tick after that is 7.0 s.
    assert switch["t"] == 7.0, switch
    assert "uses-beta activated" in switch["reason"] and "uses-alpha" in switch["reason"]
    assert {s["behaviour"]: s["eligible"] for s in switch["scores"]} == {"uses-alpha": False, "uses-beta": True}
    sps = [(d["t"], d["value"], d["behaviour"]) for _, _, d in read_json(record, ["eaauvs/auv1/setpoint/depth"])]
    assert all(v == 3.0 and b == "uses-alpha" for t, v, b in sps if t < 7.0)
    assert all(v == 7.0 and b == "uses-beta" for t, v, b in sps if t >= 7.0)
    preds = [d for _, _, d in read_json(record, ["eaauvs/auv1/behaviour/prediction/uses-alpha"])]
    assert preds and all(p["t_for"] == p["t"] + 0.5 for p in preds)
    active = [d for _, _, d in read_json(record, ["eaauvs/auv1/behaviour/active"])]
    # the inhibited alternative's kinds are needed too, or it could never become eligible again
    assert all(a["needs"] == ["alpha", "beta"] for a in active)
    assert active[1]["behaviours"] == ["uses-alpha"] and active[-1]["behaviours"] == ["uses-beta"]


def test_a_plan_completes_task_by_task_and_ends_the_mission(write_mission, tmp_path):
    result, record = _run(write_mission, """
        name: complete
        vehicle: {type: idle}
        clock: {until: 100, fast_hz: 10, slow_hz: 2, linger: 1.0}
        network: {listen: [ENDPOINT]}
        agents:
          - {type: test-script}
        plan:
          - name: first
            behaviours: [{type: uses-alpha, params: {value: 1.0, complete_after: 3.0}}]
          - name: second
            behaviours: [{type: uses-beta, params: {value: 2.0, complete_after: 2.0}}]
        success:
          - {name: plan completed, event: plan.completed, min: 1, max: 1}
          - {name: no task failed, event: task.failed, max: 0}
    """, tmp_path)
    assert result.status == "succeeded", result.reasons
    events = [(d["t"], d["kind"]) for _, _, d in read_json(record, ["eaauvs/auv1/event/**"])
              if d["kind"].startswith(("task.", "plan."))]
    # nothing is eligible at the 0 s tick (no representation yet): the first behaviour starts at 0.5 s, and
    # completes 3 s later; the next task's behaviour starts on that same tick, and completes 2 s later
    assert events == [(0.0, "task.started"), (3.5, "task.completed"), (3.5, "task.started"),
                      (5.5, "task.completed"), (5.5, "plan.completed")]
    assert result.sim_time == 6.5  # the plan's end plus linger, not the 100 s of 'until'


def test_a_contingency_replans_on_an_event_and_ends_the_plan(write_mission, tmp_path):
    result, record = _run(write_mission, """
        name: contingency
        vehicle: {type: idle}
        clock: {until: 60, fast_hz: 10, slow_hz: 2, linger: 0.5}
        network: {listen: [ENDPOINT]}
        agents:
          - {type: test-script, params: {event_at: 4.0, event_kind: sensor.stuck}}
        plan:
          tasks:
            - name: survey
              behaviours: [{type: uses-alpha, params: {value: 10.0}}]
          contingencies:
            - name: go-up
              events: [sensor.stuck, danger.]
              match: {targets: depth}
              task:
                name: surface
                behaviours: [{type: uses-beta, params: {value: 0.0, complete_after: 2.0}}]
        success:
          - {name: aborted by the contingency, event: plan.aborted, min: 1}
    """, tmp_path)
    assert result.status == "succeeded", result.reasons
    events = [(d["t"], d["kind"]) for _, _, d in read_json(record, ["eaauvs/auv1/event/**"])
              if d["kind"].startswith(("task.", "plan."))]
    # the event of 4.0 s arrives after the slow tick of 4.0 s has run: it is handled on the next one, one
    # slow period later at most
    assert events[:4] == [(0.0, "task.started"), (4.5, "plan.contingency"), (4.5, "task.interrupted"),
                          (4.5, "task.started")]
    assert events[4:] == [(6.5, "task.completed"), (6.5, "plan.aborted")]
    sps = [(d["t"], d["value"]) for _, _, d in read_json(record, ["eaauvs/auv1/setpoint/depth"])]
    assert {v for t, v in sps if t < 4.5} == {10.0} and {v for t, v in sps if t >= 4.5} == {0.0}


def test_no_eligible_behaviour_fails_the_task_and_the_mission(write_mission, tmp_path):
    result, record = _run(write_mission, """
        name: nothing-eligible
        vehicle: {type: idle}
        clock: {until: 60, fast_hz: 10, slow_hz: 2, linger: 0.0}
        network: {listen: [ENDPOINT]}
        agents:
          - {type: test-script, params: {alpha_until: 1.0}}
        plan:
          - name: work
            behaviours: [{type: uses-alpha}]
    """, tmp_path)
    assert result.status == "failed"
    assert any("no eligible behaviour in group 'uses-alpha'" in r for r in result.reasons), result.reasons
    failed = [d for _, _, d in read_json(record, ["eaauvs/auv1/event/**"]) if d["kind"] == "task.failed"]
    # alpha's last sample at 0.9 s is too old from 2.9 s: not eligible at the 3.0 s tick; 2 s of grace
    assert [f["t"] for f in failed] == [5.0]


def test_plan_errors_name_file_line_and_field(write_mission):
    reg = _registry()
    path = write_mission("""
        name: bad
        vehicle: {type: idle}
        plan:
          tasks:
            - name: work
              behaviours:
                - {type: uses-gamma}
                - {type: uses-alpha, params: {valu: 1}}
              until: {completed: [nobody]}
              on_failure: panic
    """)
    import pytest
    from eaauvs import MissionError
    with pytest.raises(MissionError) as err:
        load_mission(path, reg)
    text = str(err.value)
    assert f"{path}:7:" in text and "unknown behaviour type 'uses-gamma'; expected one of:" in text
    assert f"{path}:8:" in text and "plan.tasks[0].behaviours[1].params.valu: unknown field 'valu'" in text
    assert "until.completed names 'nobody'" in text


@pytest.mark.mission
def test_a_leak_replans_to_the_surface_on_the_real_vehicle(write_mission, tmp_path):
    """The OpenROV holds 5 m; its housing leaks from 30 s; the diagnostic agent raises danger.leak and the
    decision agent (no safety envelope in this mission) surfaces it by its contingency."""
    result, record = _run(write_mission, """
        name: leak
        vehicle:
          type: openrov
          name: rov1
          params:
            thruster_inputs: true
            sensors:
              leak: {housing: {leak_start_s: 30.0}}
              internal_pressure: {housing: {leak_start_s: 30.0}}
        clock: {until: 120, linger: 0.5}
        network: {listen: [ENDPOINT]}
        agents:
          - {type: depth-from-pressure}
          - {type: ahrs}
          - {type: diagnostic}
          - {type: rov-autopilot}
        plan:
          tasks:
            - name: hold
              behaviours: [{type: hold-depth, params: {depth: 5.0}}, {type: hold-heading, params: {heading_deg: 90}}]
          contingencies:
            - name: leak
              events: [danger.leak]
              task: {name: surface, behaviours: [{type: surface, params: {speed: null}}]}
        success:
          - {name: holds 5 m before the leak, truth: z, min: 4.7, max: 5.3, from: 20, to: 30}
          - {name: ends at the surface, truth: z, max: 0.5, final: true}
    """, tmp_path)
    assert result.status == "succeeded", result.reasons
    events = [d for t, _, d in _read_json(record) if "/event/" in t]
    danger = next(e for e in events if e["kind"] == "danger.leak")
    replan = next(e for e in events if e["kind"] == "plan.contingency")
    assert 30.0 < danger["t"] < 34.0 and replan["data"]["trigger"] == "danger.leak"
    assert 0.0 <= replan["t"] - danger["t"] <= 0.5  # within one slow period
    ended = next(e for e in events if e["kind"] == "plan.aborted")
    assert ended["t"] < 100.0 and result.sim_time == ended["t"] + 0.5


class Broken(UsesAlpha):
    """Its control law raises from 2 s of activity."""

    def propose(self) -> dict[str, float]:
        if self.ctx.elapsed >= 2.0:
            raise ZeroDivisionError("a bug in a plug-in")
        return {"depth": 1.0}


def test_a_behaviour_that_raises_fails_its_task_not_the_decision_agent(write_mission, tmp_path):
    reg = _registry()
    reg.register("behaviours", "broken", Broken)
    path = write_mission("""
        name: broken
        vehicle: {type: idle}
        clock: {until: 30, fast_hz: 10, slow_hz: 2, linger: 0.5}
        network: {listen: [ENDPOINT]}
        agents: [{type: test-script}]
        plan:
          tasks:
            - name: work
              behaviours: [{type: broken}]
              on_failure: fallback
          contingencies:
            - name: fallback
              events: [never.]
              task: {name: safe, behaviours: [{type: uses-beta, params: {value: 0.0, complete_after: 1.0}}]}
        success:
          - {name: the fallback ran, event: plan.aborted, min: 1}
    """.replace("ENDPOINT", endpoint()))
    mission = load_mission(path, reg)
    record = tmp_path / "run.mcap"
    result = asyncio.run(Runtime(mission, reg, record=record).run())
    assert result.status == "succeeded", result.reasons
    decision = next(a for a in result.agents if a.name == "decision")
    assert decision.restarts == 0 and not decision.error
    events = [(d["t"], d["kind"], d["text"]) for _, _, d in read_json(record, ["eaauvs/auv1/event/**"])]
    crashed = [e for e in events if e[1] == "behaviour.crashed"]
    # active from 0.5 s (the first representation), raising on the tick of 2.5 s: the task fails on that tick
    assert len(crashed) == 1 and crashed[0][0] == 2.5 and "ZeroDivisionError: a bug in a plug-in" in crashed[0][2]
    failed = next(e for e in events if e[1] == "task.failed")
    assert failed[0] == 2.5 and "propose() raised ZeroDivisionError" in failed[2]
    assert [k for _, k, _ in events if k.startswith("plan.")] == ["plan.aborted"]


def test_a_restarted_decision_agent_resumes_its_plan(write_mission, tmp_path):
    from agents.decision import DecisionAgent

    class Crashing(DecisionAgent):
        def step(self) -> None:
            if self.ctx.now() >= 4.0 and not self.ctx.stash.get("crashed"):
                self.ctx.stash["crashed"] = True
                raise RuntimeError("injected")
            super().step()

    reg = _registry()
    reg.register("agents", "crashing-decision", Crashing)
    path = write_mission("""
        name: resume
        vehicle: {type: idle}
        clock: {until: 60, fast_hz: 10, slow_hz: 2, linger: 0.5}
        network: {listen: [ENDPOINT]}
        agents: [{type: test-script}, {type: crashing-decision, name: decision}]
        plan:
          - name: first
            behaviours: [{type: uses-alpha, params: {complete_after: 2.0}}]
          - name: second
            behaviours: [{type: uses-beta, params: {complete_after: 5.0}}]
    """.replace("ENDPOINT", endpoint()))
    mission = load_mission(path, reg)
    record = tmp_path / "run.mcap"
    result = asyncio.run(Runtime(mission, reg, record=record).run())
    assert result.status == "succeeded", result.reasons
    assert next(a for a in result.agents if a.name == "decision").restarts == 1
    events = [(d["t"], d["kind"]) for _, _, d in read_json(record, ["eaauvs/auv1/event/**"])
              if d["kind"].startswith(("task.", "plan.", "decision.restarted"))]
    # first completes at 2.5 s; second starts then, the agent crashes at 4.0 s and restarts 0.1 s later
    # (its first restart's backoff), and the second task starts again rather than the first
    started = [t for t, k in events if k == "task.started"]
    assert events[0:3] == [(0.0, "task.started"), (2.5, "task.completed"), (2.5, "task.started")]
    assert ("decision.restarted" in [k for _, k in events]) and len(started) == 3
    assert [k for _, k in events][-2:] == ["task.completed", "plan.completed"]


def test_a_leak_contingency_is_not_cancelled_by_a_lesser_one_that_would_resume(write_mission, tmp_path):
    result, record = _run(write_mission, """
        name: preempt
        vehicle: {type: idle}
        clock: {until: 60, fast_hz: 10, slow_hz: 2, linger: 0.5}
        network: {listen: [ENDPOINT]}
        agents:
          - {type: test-script, params: {events: [[3.0, danger.leak, critical], [5.0, power.low, warning],
                                                 [6.0, sensor.stuck, error]]}}
        plan:
          tasks:
            - name: survey
              behaviours: [{type: uses-alpha, params: {value: 5.0}}]
          contingencies:
            - name: leak
              events: [danger.leak]
              task: {name: go-up, behaviours: [{type: uses-beta, params: {value: 0.0, complete_after: 5.0}}]}
            - name: battery
              events: [power.low]
              task: {name: pause, behaviours: [{type: uses-beta, params: {value: 2.0, complete_after: 1.0}}]}
              then: resume
            - name: stuck
              events: [sensor.stuck]
              min_severity: error
              task: {name: level, behaviours: [{type: uses-beta, params: {value: 1.0, complete_after: 1.0}}]}
              then: resume
    """, tmp_path)
    events = [(d["t"], d["kind"], d["data"].get("contingency")) for _, _, d in read_json(
        record, ["eaauvs/auv1/event/**"]) if d["kind"].startswith("plan.")]
    # the leak (critical) runs; the low battery (warning, would resume) and the stuck sensor (error, less
    # severe) are ignored; the leak's contingency ends the plan
    assert events == [(3.5, "plan.contingency", "leak"), (5.5, "plan.contingency_ignored", "battery"),
                      (6.5, "plan.contingency_ignored", "stuck"), (8.5, "plan.aborted", None)]
    sps = [(d["t"], d["value"]) for _, _, d in read_json(record, ["eaauvs/auv1/setpoint/depth"])]
    assert {v for t, v in sps if t >= 3.5} == {0.0}


def test_a_resuming_contingency_returns_to_the_task_it_interrupted(write_mission, tmp_path):
    result, record = _run(write_mission, """
        name: resume
        vehicle: {type: idle}
        clock: {until: 60, fast_hz: 10, slow_hz: 2, linger: 0.5}
        network: {listen: [ENDPOINT]}
        agents:
          - {type: test-script, params: {events: [[3.0, power.low, warning], [3.6, danger.leak, critical]]}}
        plan:
          tasks:
            - name: survey
              behaviours: [{type: uses-alpha, params: {value: 5.0, complete_after: 4.0}}]
          contingencies:
            - name: battery
              events: [power.low]
              task: {name: pause, behaviours: [{type: uses-beta, params: {value: 2.0, complete_after: 2.0}}]}
              then: resume
            - name: leak
              events: [danger.leak]
              task: {name: hover, behaviours: [{type: uses-beta, params: {value: 1.0, complete_after: 1.0}}]}
              then: resume
    """, tmp_path)
    assert result.status == "succeeded", result.reasons
    started = [(d["t"], d["data"]["task"]) for _, _, d in read_json(record, ["eaauvs/auv1/event/**"])
               if d["kind"] == "task.started"]
    # the leak (more severe) interrupts the pause; when it ends, the pause starts again; when the pause
    # ends, the survey starts again from its beginning, and completes 4 s later
    assert started == [(0.0, "survey"), (3.5, "pause"), (4.0, "hover"), (5.0, "pause"), (7.0, "survey")]
    kinds = [d["kind"] for _, _, d in read_json(record, ["eaauvs/auv1/event/**"])]
    assert kinds[-1] == "plan.completed"


class NavParams(Params):
    speed: float = 2.0
    gap: tuple[float, float] = (7.0, 10.0)


class NavScript(Agent):
    """A navigation estimate moving north at ``speed``, silent during ``gap``."""

    Params = NavParams
    loop = "fast"

    def step(self) -> None:
        p: NavParams = self.params  # type: ignore[assignment]
        now = self.ctx.now()
        if not p.gap[0] <= now < p.gap[1]:
            self.ctx.represent("navigation", {"x": p.speed * now, "y": 0.0, "z": 0.0, "psi": 0.0, "u": p.speed,
                                              "v": 0.0, "w": 0.0}, 0.9)
            self.ctx.represent("heading", {"heading": 0.0}, 0.9)


def test_a_route_survives_a_short_loss_of_navigation(write_mission, tmp_path):
    reg = _registry()
    reg.register("agents", "nav-script", NavScript)
    path = write_mission("""
        name: route
        vehicle: {type: idle}
        clock: {until: 60, fast_hz: 10, slow_hz: 2, linger: 0.5}
        network: {listen: [ENDPOINT]}
        agents: [{type: nav-script}]
        plan:
          - name: route
            behaviours: [{type: waypoints, params: {points: [[10, 0], [40, 0], [80, 0]], capture_radius: 3}}]
    """.replace("ENDPOINT", endpoint()))
    mission = load_mission(path, reg)
    record = tmp_path / "run.mcap"
    result = asyncio.run(Runtime(mission, reg, record=record).run())
    assert result.status == "succeeded", result.reasons
    events = [d for _, _, d in read_json(record, ["eaauvs/auv1/event/**"])]
    reached = [(e["t"], e["data"]["index"]) for e in events if e["kind"] == "behaviour.waypoint"]
    switches = [(e["t"], e["data"]["active"]) for e in events if e["kind"] == "decision.switch"]
    # navigation is silent from 7 s: too old at 9.0 s; it is back at 10 s. The route goes on at waypoint 2.
    lost = next(t for t, a in switches if a == [])
    back = next(t for t, a in switches if t > lost and a == ["waypoints"])
    assert lost == 9.0 and back == 10.5, switches  # the 10.0 s tick ran before the first new estimate
    assert [i for _, i in reached] == [0, 1, 2]
    heading = [(d["t"], d["value"]) for _, _, d in read_json(record, ["eaauvs/auv1/setpoint/heading"])]
    assert all(abs(v) < 0.2 for _, v in heading)  # never told to turn back to waypoint 1


def test_go_to_a_waypoint_from_its_own_line_heads_for_it(write_mission, tmp_path):
    reg = _registry()
    reg.register("agents", "nav-script", NavScript)
    path = write_mission("""
        name: goto
        vehicle: {type: idle}
        clock: {until: 60, fast_hz: 10, slow_hz: 2, linger: 0.5}
        network: {listen: [ENDPOINT]}
        agents: [{type: nav-script, params: {gap: [100, 101]}}]
        plan:
          - name: go
            behaviours: [{type: go-to-waypoint, params: {point: [30, 0], capture_radius: 3,
                                                         start_from_here: false}}]
    """.replace("ENDPOINT", endpoint()))
    mission = load_mission(path, reg)
    record = tmp_path / "run.mcap"
    asyncio.run(Runtime(mission, reg, record=record).run())
    reached = [d["t"] for _, _, d in read_json(record, ["eaauvs/auv1/event/**"]) if d["kind"] == "behaviour.waypoint"]
    assert len(reached) == 1 and 13.5 <= reached[0] <= 14.0  # at 27 m of 30 (2 m/s), not at once


def test_a_plan_of_contingencies_only_waits_for_its_trigger(write_mission, tmp_path):
    result, record = _run(write_mission, """
        name: watchdog
        vehicle: {type: idle}
        clock: {until: 30, fast_hz: 10, slow_hz: 2, linger: 0.5}
        network: {listen: [ENDPOINT]}
        agents: [{type: test-script, params: {events: [[3.0, danger.leak, critical]]}}]
        plan:
          contingencies:
            - name: leak
              events: [danger.leak]
              task: {name: up, behaviours: [{type: uses-beta, params: {value: 0.0, complete_after: 1.0}}]}
    """, tmp_path)
    kinds = [(d["t"], d["kind"]) for _, _, d in read_json(record, ["eaauvs/auv1/event/**"])
             if d["kind"].startswith("plan.")]
    assert kinds == [(3.5, "plan.contingency"), (4.5, "plan.aborted")]


def test_malformed_plan_sections_are_sentences(write_mission):
    from conftest import run_cli
    for text, field in (("plan: {tasks: 5}", "plan.tasks"), ("plan: {contingencies: 7}", "plan.contingencies")):
        path = write_mission(f"name: bad\nvehicle: {{type: idle}}\n{text}\n", f"{field}.yaml")
        proc = run_cli("validate", str(path))
        assert proc.returncode == 2 and "Traceback" not in proc.stderr and field in proc.stderr, proc.stderr


def test_seam_geometry_ignores_malformed_lines():
    from agents.behaviours.hull import CameraGeometry, seam_geometry
    cam = CameraGeometry(320, 240, 70, 45, 0.168, 0.2)
    good = [100.0, 240.0, 140.0, 0.0]
    assert seam_geometry({"lines": [["nan", 240, 140, 0], [None, 1, 2, 3], [True, 1, 2, 3]]}, cam, 0.6) is None
    assert seam_geometry({"lines": [["nan", 240, 140, 0], good]}, cam, 0.6) == seam_geometry({"lines": [good]}, cam, 0.6)
    assert seam_geometry({"lines": [good]}, CameraGeometry(320, 240, 70, 0.0, 0.2, 0.2), 0.6) is None  # along the plate
