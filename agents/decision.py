"""The decision agent: it executes the mission plan by choosing behaviours (seed 001, section 4).

"The Decision Agent module develops an action plan by choosing the
sensor-motor behavior to be activated or inhibited depending on the target,
performances and events available emitted from the Diagnostic Agent." It
runs on the slow loop, like a MOOS-IvP helm (4 Hz there).

**The plan** (the mission's ``plan``) is an ordered list of tasks. A task runs
its behaviours together until its until-condition: a time, the completion of
named behaviours, or by default the completion of every behaviour that can
complete. A behaviour's failure, or a group with no eligible behaviour for
``no_candidate_grace`` s, fails the task; its ``on_failure`` then aborts the
plan, goes on to the next task, or runs a contingency.

**Choosing.** Each behaviour's score is ``sum(weight x confidence x validity)``
over the representation kinds it uses (the seed's "this weight is combined
with the intrinsic evaluation of the data representation"): the confidence of
the best fresh valid representation of each kind, validity 0 when there is
none (invalidated by the diagnostic agent, or older than ``max_age``). A
behaviour is eligible when its score reaches its ``min_score`` (default: half
the sum of its weights); once running, it stays eligible down to
``(1 - hysteresis)`` of it, so a score hovering at the threshold does not flap. In each group the eligible behaviour of highest
priority runs (the best score breaks ties; the running one keeps its place on
a tie, so scores that wobble do not flap it); the others are inhibited.
Behaviours of different groups run together; where two propose the same
setpoint, the higher priority (then the higher score) wins.

**Re-planning on events.** A contingency (``plan.contingencies``) names
event kinds (or prefixes ending in '.'), data to match and a minimum
severity. When such an event arrives, its task interrupts the current one;
when that task ends, the plan ends (``then: end``, as ``plan.aborted``) or
the interrupted task starts again (``then: resume``). Scores are recomputed
on every tick, so a representation invalidated by the diagnostic agent (a
dark camera, say) changes the choice within one slow period without any
contingency.

**Operator commands** (verified by the interface agent, on ``command/<name>``): ``mission`` starts a
plan that waits for it (``plan.start: operator``), pauses it (the current task's clock stops and its
behaviours propose nothing; the interface agent holds the vehicle), resumes it where it was, or aborts
it (``plan.aborted``, which ends the mission); ``skip`` ends the current task and starts the named one;
``behaviour`` forces a behaviour of the plan active (``select``: the others of its group are inhibited)
or off (``inhibit``), or gives it back to the scores (``release``). While the operator or the failsafe
holds control (``telemetry/authority``), the plan waits as when paused, and goes on from there when
autonomy is back. Each is an event (``plan.paused``, ``plan.resumed``, ``task.skipped``,
``decision.operator_override``).

**What it publishes.** ``setpoint/<variable>`` (:class:`Setpoint`) every tick
from the active behaviours; ``behaviour/prediction/<behaviour>``
(:class:`Prediction`) for the diagnostic agent's internal coupling;
``behaviour/active`` (:class:`ActiveBehaviours`: the active behaviours and the
kinds the current task's behaviours need -- the inhibited alternatives too,
or they could never become eligible again -- plus ``plan.always_needed``, so
that the diagnostic agent inhibits only processes nobody needs); ``behaviour/decision``
(:class:`Decision`) on every change of the active set, with every
candidate's score terms and the reason; and events ``task.*``, ``plan.*``,
``decision.*`` a person can read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pydantic import Field, NonNegativeFloat, PositiveFloat, ValidationError

from eaauvs import (SEVERITY_ORDER, ActiveBehaviours, Agent, Behaviour, BehaviourContext, BehaviourSpec,
                    CandidateScore, Contingency, Decision, Event, Params, Plan, PlanTask, Status, make_prediction,
                    make_setpoint)
from eaauvs.operator_messages import AuthorityState, BehaviourCommand, MissionCommand, SkipTask

__all__ = ["DecisionAgent", "DecisionParams"]


def _matches(value: Any, want: str) -> bool:
    """An event data field matches ``want`` when it equals it or starts with ``want/`` (for a list: any element)."""
    if isinstance(value, list):
        return any(_matches(v, want) for v in value)
    text = str(value) if value is not None else ""
    return text == want or text.startswith(want + "/")


class DecisionParams(Params):
    plan: Plan = Field(default_factory=Plan, description="set by the runtime from the mission's 'plan'")
    max_age: PositiveFloat = Field(2.0, description="s; an older representation counts as absent in a score")
    no_candidate_grace: NonNegativeFloat = Field(2.0, description="s a group may go without an eligible behaviour "
                                                 "before the task fails")
    prediction_horizon: PositiveFloat | None = Field(None, description="s ahead the behaviours predict; "
                                                     "default one slow period")
    active_period: PositiveFloat = Field(1.0, description="s between repeats of behaviour/active")
    hysteresis: float = Field(0.25, ge=0.0, lt=1.0, description="a running behaviour stays eligible down to "
                              "(1 - hysteresis) x its min_score, so a score hovering at the threshold does not "
                              "flap it")


@dataclass
class _Candidate:
    spec: BehaviourSpec
    behaviour: Behaviour
    group: str
    weights: dict[str, float]
    min_score: float
    score: float = 0.0
    terms: dict[str, float] = field(default_factory=dict)
    eligible: bool = False
    active: bool = False
    done: Status | None = None
    crashed: str | None = None  # what the behaviour's own code raised, if it did
    started: bool = False  # start() has run (in this task); a later activation is a resume()

    @property
    def name(self) -> str:
        return self.spec.behaviour_name


@dataclass
class _RunningTask:
    task: PlanTask
    index: int  # in plan.tasks, or -1 for a contingency's task
    started: float
    candidates: list[_Candidate]
    contingency: Contingency | None = None
    severity: int = -1  # the rank of the event that triggered the contingency (-1: a plan task)
    unsatisfied_since: dict[str, float] = field(default_factory=dict)


class DecisionAgent(Agent[DecisionParams]):
    """Executes the mission plan: scores, activates and inhibits behaviours, publishes setpoints and decisions."""

    Params = DecisionParams
    loop = "slow"

    async def setup(self) -> None:
        p = self.params
        ctx = self.ctx
        self.plan = p.plan
        self.horizon = p.prediction_horizon or (ctx.period or 0.5)
        self.pending: list[tuple[Contingency, Event]] = []
        self.current: _RunningTask | None = None
        # the runs a contingency interrupted, innermost last: (task index, contingency name or None, severity)
        self.stack: list[tuple[int, str | None, int]] = []
        self.next_index = 0
        self.ended = False
        self._last_active: tuple[str, ...] | None = None
        self._last_active_t = -math.inf
        self._undeclared: set[tuple[str, str]] = set()
        self._resume_contingency: tuple[str, int] | None = None
        saved = ctx.stash.get("decision")
        if saved is not None:  # restarted after a crash: pick the plan up where it was
            self.ended = bool(saved.get("ended"))
            self.next_index = saved["next"]
            self.stack = list(saved["stack"])
            if saved["contingency"] is not None:
                self._resume_contingency = (saved["contingency"], saved["severity"])
            elif saved["index"] >= 0:
                self.next_index = saved["index"]  # that task starts again, from its beginning
            ctx.event("decision.restarted", "decision agent restarted: " + (
                "the plan had ended" if self.ended else
                f"running contingency {saved['contingency']!r} again" if saved["contingency"] else
                f"task {saved['index'] + 1} starts again"), "warning")
        if self.plan.contingencies:
            ctx.subscribe("event/**", Event, callback=self._on_event)
        self.waiting = self.plan.start == "operator" and saved is None  # for an operator's start
        self.paused_by: str | None = None  # who paused the plan, or None
        self.authority = "autonomy"
        self.held_since: float | None = None  # when the plan last stopped moving (pause or authority)
        self.overrides: dict[str, str] = {}  # behaviour -> "select" | "inhibit", by an operator
        ctx.subscribe("command/mission", MissionCommand, callback=self._on_mission)
        ctx.subscribe("command/skip", SkipTask, callback=self._on_skip)
        ctx.subscribe("command/behaviour", BehaviourCommand, callback=self._on_behaviour)
        ctx.subscribe("telemetry/authority", AuthorityState, callback=self._on_authority)

    # -- operator commands -----------------------------------------------------------------------------

    @property
    def held(self) -> bool:
        """The plan stands still: paused, waiting for its start, or someone else holds control."""
        return self.waiting or self.paused_by is not None or self.authority != "autonomy"

    def _hold(self, why: str) -> None:
        """The plan stops moving: the behaviours propose nothing, the task's clock stops."""
        if self.held_since is not None:
            return
        now = self.ctx.now()
        self.held_since = now
        if self.current is not None:
            self._deactivate_all(self.current)
            self._publish_decision(self.current, now, why)
        self._publish_active_none(now)

    def _release_hold(self, why: str) -> None:
        if self.held or self.held_since is None:
            return
        now = self.ctx.now()
        if self.current is not None:
            self.current.started += now - self.held_since  # the task's time did not run while held
            for group in list(self.current.unsatisfied_since):
                self.current.unsatisfied_since[group] += now - self.held_since
        self.held_since = None
        self.ctx.log.info("plan goes on: %s", why)

    def _publish_active_none(self, now: float) -> None:
        self._last_active = ()
        self._last_active_t = now
        self.ctx.publish("behaviour/active", ActiveBehaviours(t=now, behaviours=[],
                                                              needs=sorted(self._needs())))

    def _needs(self) -> set[str]:
        needs = set(self.plan.always_needed)
        if self.current is not None:
            for c in self.current.candidates:
                needs.update(c.weights)
        return needs

    def _on_mission(self, key: str, cmd: MissionCommand) -> None:
        ctx = self.ctx
        if self.ended:
            return
        by = getattr(cmd, "by", "") or "an operator"
        if cmd.action == "start" and self.waiting:
            self.waiting = False
            ctx.event("plan.started", f"plan started by {by}", "info", by=by)
            self._release_hold("started")
        elif cmd.action == "pause" and self.paused_by is None:
            self.paused_by = by
            ctx.event("plan.paused", f"plan paused by {by}" + (f": {cmd.reason}" if cmd.reason else ""), "info", by=by)
            self._hold(f"paused by {by}")
        elif cmd.action == "resume" and self.paused_by is not None:
            self.paused_by = None
            ctx.event("plan.resumed", f"plan resumed by {by}", "info", by=by)
            self._release_hold("resumed")
        elif cmd.action == "abort":
            self._end("plan.aborted", "warning", f"aborted by {by}" + (f": {cmd.reason}" if cmd.reason else ""))

    def _on_skip(self, key: str, cmd: SkipTask) -> None:
        if self.ended:
            return
        index = next((i for i, t in enumerate(self.plan.tasks) if t.name == cmd.task), None)
        if index is None:
            return
        now = self.ctx.now()
        run = self.current
        if run is not None:
            self._deactivate_all(run)
        self.ctx.event("task.skipped", f"{'task ' + repr(run.task.name) if run else 'the plan'} skipped to "
                       f"{cmd.task!r} by {getattr(cmd, 'by', '') or 'an operator'}", "info",
                       task=run.task.name if run else "", to=cmd.task)
        self.stack.clear()
        self.current = None
        self.next_index = index
        self._start_next(now)
        if self.held and self.current is not None:
            self.held_since = None
            self._hold(f"skipped to {cmd.task!r} while held")

    def _on_behaviour(self, key: str, cmd: BehaviourCommand) -> None:
        by = getattr(cmd, "by", "") or "an operator"
        if cmd.action == "release":
            self.overrides.pop(cmd.behaviour, None)
        else:
            self.overrides[cmd.behaviour] = cmd.action
        self.ctx.event("decision.operator_override", f"{cmd.behaviour}: {cmd.action} by {by}", "info",
                       behaviour=cmd.behaviour, action=cmd.action, by=by)

    def _on_authority(self, key: str, state: AuthorityState) -> None:
        if state.authority == self.authority:
            return
        self.authority = state.authority
        if state.authority == "autonomy":
            self._release_hold(f"autonomy again: {state.reason}")
        else:
            self._hold(f"{state.authority} holds control: {state.reason}")

    # -- events ------------------------------------------------------------------

    def _on_event(self, key: str, ev: Event) -> None:
        if ev.source == self.ctx.name or self.ended:
            return
        for c in self.plan.contingencies:
            if SEVERITY_ORDER[ev.severity] < SEVERITY_ORDER[c.min_severity]:
                continue
            if not any(ev.kind == k or (k.endswith(".") and ev.kind.startswith(k)) for k in c.events):
                continue
            if not all(_matches(ev.data.get(f), v) for f, v in c.match.items()):
                continue
            self.pending.append((c, ev))
            return

    # -- the slow step -------------------------------------------------------------

    def step(self) -> None:
        if self.ended:
            return
        now = self.ctx.now()
        if self.held:
            if now - self._last_active_t >= self.params.active_period:
                self._publish_active_none(now)
            return
        if self._resume_contingency is not None:
            name, severity = self._resume_contingency
            c = next(c for c in self.plan.contingencies if c.name == name)
            self._resume_contingency = None
            self._begin(c.task, -1, now, c, reason=f"contingency {c.name!r}, again after a restart", severity=severity)
        if self.current is None:
            self._start_next(now)
        self._contingencies(now)
        if self.current is None:
            return
        for _ in range(len(self.plan.tasks) + len(self.plan.contingencies) + 1):
            run = self.current
            if run is None or self.ended:
                return
            self._score_and_choose(run, now)
            if self.current is not run or self.ended:
                continue  # the task failed on scores: its successor runs on this tick
            self._propose(run, now)
            self._check_end(run, now)
            if self.current is run:
                return  # otherwise a new task began: let it choose and propose on this same tick

    def _contingencies(self, now: float) -> None:
        while self.pending:
            c, ev = self.pending.pop(0)
            run = self.current
            severity = SEVERITY_ORDER[ev.severity]
            if run is not None and run.contingency is c:
                continue  # already handling it
            if run is not None and run.contingency is not None and (
                    severity <= run.severity or (run.contingency.then == "end" and c.then == "resume")):
                # a running contingency yields only to a more severe trigger, and one that ends the plan
                # never to one that would resume it
                self.ctx.event("plan.contingency_ignored", f"{ev.kind} from {ev.source} would run contingency "
                               f"{c.name!r}, but {run.contingency.name!r} runs for a trigger as severe or more",
                               "info", contingency=c.name, running=run.contingency.name, trigger=ev.kind)
                continue
            self.ctx.event("plan.contingency", f"re-planning on {ev.kind} from {ev.source} ({ev.text}): "
                           f"running contingency {c.name!r}", "warning", contingency=c.name, trigger=ev.kind,
                           trigger_source=ev.source)
            if run is not None:
                self.ctx.event("task.interrupted", f"task {run.task.name!r} interrupted by contingency {c.name!r}",
                               "info", task=run.task.name, contingency=c.name)
                self.stack.append((run.index, run.contingency.name if run.contingency else None, run.severity))
            self._begin(c.task, -1, now, c, reason=f"contingency {c.name!r} on {ev.kind}: {ev.text}",
                        severity=severity)

    def _start_next(self, now: float) -> None:
        tasks = self.plan.tasks
        if not tasks:
            return  # a plan of contingencies only: nothing runs until one is triggered
        if self.next_index >= len(tasks):
            self._end("plan.completed", "info", f"all {len(tasks)} tasks completed")
            return
        i = self.next_index
        self.next_index += 1
        self._begin(tasks[i], i, now, None, reason=f"task {i + 1} of {len(tasks)}")

    def _begin(self, task: PlanTask, index: int, now: float, contingency: Contingency | None, reason: str,
               severity: int = -1) -> None:
        p = self.params
        if self.current is not None:
            self._deactivate_all(self.current)
        registry = self.ctx.registry
        candidates = []
        shared: dict[str, Any] = {}
        for spec in task.behaviours:
            plug = registry.get("behaviours", spec.type)
            assert plug is not None, "load_mission checks behaviour types"
            cls = plug.obj
            bctx = BehaviourContext(self.ctx, spec.behaviour_name, task.name, p.max_age, shared)
            behaviour = cls(bctx, cls.Params.model_validate(spec.params))
            weights = {**cls.uses, **spec.weights}
            total = sum(weights.values())
            floor = spec.min_score if spec.min_score is not None else cls.min_score
            candidates.append(_Candidate(spec, behaviour, spec.group or spec.behaviour_name, weights,
                                         floor if floor is not None else 0.5 * total))
        self.current = _RunningTask(task, index, now, candidates, contingency, severity)
        self.ctx.stash["decision"] = {"index": index, "next": self.next_index, "stack": list(self.stack),
                                      "contingency": contingency.name if contingency is not None else None,
                                      "severity": severity}
        self._last_active = None
        self.ctx.event("task.started", f"task {task.name!r} started ({reason})", "info", task=task.name,
                       behaviours=[c.name for c in candidates])

    # -- scoring and choosing ----------------------------------------------------------

    def _score(self, c: _Candidate) -> None:
        reps = self.ctx.reps
        p = self.params
        terms = {}
        for kind, w in c.weights.items():
            rep = reps.best(kind, max_age=p.max_age)
            terms[kind] = w * rep.confidence if rep is not None else 0.0
        c.terms = terms
        c.score = sum(terms.values())
        # hysteresis: a running behaviour keeps running down to (1 - hysteresis) of its threshold
        floor = c.min_score * (1.0 - p.hysteresis) if c.active else c.min_score
        c.eligible = c.score >= floor - 1e-9
        override = self.overrides.get(c.name)
        if override == "inhibit":
            c.eligible = False
        elif override == "select":
            c.eligible = True

    def _score_and_choose(self, run: _RunningTask, now: float) -> None:
        p = self.params
        groups: dict[str, list[_Candidate]] = {}
        for c in run.candidates:
            if c.done is None:
                self._score(c)
            groups.setdefault(c.group, []).append(c)
        changes: list[str] = []
        for group, cands in groups.items():
            if any(c.done is not None for c in cands):
                continue  # the group's job is done: its alternatives are not started
            live = cands
            eligible = [c for c in live if c.eligible]
            current = next((c for c in live if c.active), None)
            if not eligible:
                if current is not None:
                    self._set_active(current, False)
                    changes.append(f"{current.name} inhibited: score {current.score:.2f} < {current.min_score:.2f}")
                since = run.unsatisfied_since.setdefault(group, now)
                if now - since >= p.no_candidate_grace:
                    scores = ", ".join(f"{c.name} {c.score:.2f}/{c.min_score:.2f}" for c in live)
                    self._fail(run, now, f"no eligible behaviour in group {group!r} for {now - since:.1f} s "
                               f"(score/needed: {scores})")
                    return
                continue
            run.unsatisfied_since.pop(group, None)
            best = max(eligible, key=lambda c: (self.overrides.get(c.name) == "select", c.spec.priority, c.score))
            if current is not None and current.eligible and current.spec.priority == best.spec.priority:
                best = current
            if best is not current:
                if current is not None:
                    self._set_active(current, False)
                self._set_active(best, True)
                why = f"{best.name} activated (priority {best.spec.priority}, score {best.score:.2f})"
                if current is not None:
                    why += (f" in place of {current.name} (priority {current.spec.priority}: lower)"
                            if current.eligible else
                            f" in place of {current.name} (score {current.score:.2f}: below its "
                            f"{current.min_score * (1 - p.hysteresis):.2f})")
                changes.append(why)
        if changes or self._last_active is None:
            self._publish_decision(run, now, "; ".join(changes) or "task started")

    def _set_active(self, c: _Candidate, active: bool) -> None:
        c.active = active
        if active:
            first = not c.started
            c.started = True
            if first:
                c.behaviour.ctx.started = self.ctx.now()
            try:
                c.behaviour.start() if first else c.behaviour.resume()
            except Exception as exc:  # a plug-in's bug fails its task, never the decision agent
                self._crash(c, "start" if first else "resume", exc)

    def _crash(self, c: _Candidate, where: str, exc: Exception) -> None:
        if c.crashed is None:
            c.crashed = f"{where}() raised {type(exc).__name__}: {exc}"
            self.ctx.log.debug("behaviour %s raised", c.name, exc_info=exc)
            self.ctx.event("behaviour.crashed", f"{c.name}: {c.crashed}", "error", behaviour=c.name)

    def _deactivate_all(self, run: _RunningTask) -> None:
        for c in run.candidates:
            c.active = False

    def _publish_decision(self, run: _RunningTask, now: float, reason: str) -> None:
        ctx = self.ctx
        active = [c.name for c in run.candidates if c.active]
        inhibited = [c.name for c in run.candidates if not c.active and c.done is None]
        ctx.publish("behaviour/decision", Decision(
            t=now, task=run.task.name, task_index=run.index, active=active, inhibited=inhibited,
            scores=[CandidateScore(behaviour=c.name, type=c.spec.type, score=c.score, terms=c.terms,
                                   eligible=c.eligible, reason="active" if c.active else
                                   ("completed" if c.done is not None else
                                    ("inhibited: lower priority or score" if c.eligible else
                                     f"not eligible: score below {c.min_score:.2f}")))
                    for c in run.candidates],
            reason=reason))
        if self._last_active is not None:
            ctx.event("decision.switch", f"task {run.task.name!r}: {reason}", "info", task=run.task.name,
                      active=active)
        self._publish_active(run, now, force=True)

    def _publish_active(self, run: _RunningTask, now: float, force: bool = False) -> None:
        p = self.params
        active = tuple(c.name for c in run.candidates if c.active)
        if not force and active == self._last_active and now - self._last_active_t < p.active_period:
            return
        # An inhibited alternative needs its representations too: without them it can never be eligible again.
        needs = sorted({k for c in run.candidates if c.done is None for k, w in c.weights.items() if w > 0}
                       | set(self.plan.always_needed))
        self.ctx.publish("behaviour/active", ActiveBehaviours(t=now, behaviours=list(active), needs=needs))
        self._last_active = active
        self._last_active_t = now

    # -- control laws, predictions ----------------------------------------------------------

    def _propose(self, run: _RunningTask, now: float) -> None:
        ctx = self.ctx
        chosen: dict[str, tuple[float, str]] = {}
        active = sorted((c for c in run.candidates if c.active), key=lambda c: (-c.spec.priority, -c.score))
        for c in active:
            if c.crashed is not None:
                continue
            try:
                proposal = {str(var): float(value) for var, value in c.behaviour.propose().items()}
            except Exception as exc:  # not a dict of numbers, or the law raised
                self._crash(c, "propose", exc)
                continue
            for var, value in proposal.items():
                if var not in type(c.behaviour).proposes:
                    if (c.name, var) not in self._undeclared:
                        self._undeclared.add((c.name, var))
                        ctx.event("behaviour.undeclared_setpoint", f"{c.name} proposed {var!r}, which it does "
                                  f"not declare in 'proposes' ({', '.join(type(c.behaviour).proposes)}); ignored",
                                  "error", behaviour=c.name, variable=var)
                    continue
                chosen.setdefault(var, (value, c.name))
        for var, (value, name) in chosen.items():
            ctx.publish(f"setpoint/{var}", make_setpoint(t=now, variable=var, value=value, source=ctx.name,
                                                         behaviour=name))
        for c in active:
            if c.crashed is not None:
                continue
            try:
                predictions = list(c.behaviour.predict(self.horizon))
            except Exception as exc:
                self._crash(c, "predict", exc)
                continue
            for pred in predictions:
                if not (isinstance(pred.value, (int, float)) and math.isfinite(pred.value)
                        and isinstance(pred.tolerance, (int, float)) and pred.tolerance > 0):
                    continue
                try:
                    msg = make_prediction(t=now, behaviour=c.name, kind=pred.kind, field=pred.field,
                                          value=pred.value, t_for=pred.t_for, tolerance=pred.tolerance)
                except (ValidationError, AttributeError) as exc:
                    self._crash(c, "predict", exc)
                    break
                ctx.publish(f"behaviour/prediction/{c.name}", msg)
        self._publish_active(run, now)

    # -- the end of a task, of the plan -------------------------------------------------------

    def _check_end(self, run: _RunningTask, now: float) -> None:
        task = run.task
        for c in run.candidates:
            if not c.active or c.done is not None:
                continue
            if c.crashed is not None:
                self._fail(run, now, f"behaviour {c.name!r} {c.crashed}")
                return
            try:
                st = c.behaviour.status()
            except Exception as exc:
                self._crash(c, "status", exc)
                self._fail(run, now, f"behaviour {c.name!r} {c.crashed}")
                return
            if st.state == "failed":
                self._fail(run, now, f"behaviour {c.name!r} failed: {st.reason}")
                return
            if st.state == "completed":
                c.done = st
                c.active = False
                self.ctx.event("behaviour.completed", f"{c.name} completed: {st.reason}", "info",
                               behaviour=c.name, task=task.name)
                self._publish_decision(run, now, f"{c.name} completed")
        elapsed = now - run.started
        names = {c.name: c for c in run.candidates}
        if task.until.completed:
            if all(names[n].done is not None or any(o.done is not None for o in run.candidates
                                                     if o.group == names[n].group) for n in task.until.completed):
                self._succeed(run, now, f"{', '.join(task.until.completed)} completed")
                return
            if task.until.time is not None and elapsed >= task.until.time - 1e-9:
                self._fail(run, now, f"timed out after {task.until.time:g} s before "
                                     f"{', '.join(task.until.completed)} completed")
            return
        if task.until.time is not None:
            if elapsed >= task.until.time - 1e-9:
                self._succeed(run, now, f"{task.until.time:g} s elapsed")
            return
        groups: dict[str, list[_Candidate]] = {}
        for c in run.candidates:
            groups.setdefault(c.group, []).append(c)
        completing = [g for g, cs in groups.items() if any(c.behaviour.can_complete for c in cs)]
        if completing and all(any(c.done is not None for c in groups[g]) for g in completing):
            self._succeed(run, now, "its behaviours completed")

    def _succeed(self, run: _RunningTask, now: float, why: str) -> None:
        self.ctx.event("task.completed", f"task {run.task.name!r} completed: {why} (after {now - run.started:.1f} s)",
                       "info", task=run.task.name, duration_s=now - run.started)
        self._after(run, now)

    def _after(self, run: _RunningTask, now: float) -> None:
        self._deactivate_all(run)
        if run.contingency is not None:
            if run.contingency.then == "end":
                self._end("plan.aborted", "warning", f"contingency {run.contingency.name!r} completed; "
                          "the plan ends there")
                return
            if self.stack:  # back to what it interrupted: a task starts again from its beginning
                index, name, severity = self.stack.pop()
                if name is not None:
                    c = next(c for c in self.plan.contingencies if c.name == name)
                    self._begin(c.task, -1, now, c, reason=f"contingency {name!r} resumed", severity=severity)
                    return
                self.next_index = index
        self.current = None
        self._start_next(now)

    def _fail(self, run: _RunningTask, now: float, why: str) -> None:
        task = run.task
        self.ctx.event("task.failed", f"task {task.name!r} failed: {why}", "error", task=task.name)
        self._deactivate_all(run)
        if task.on_failure == "next" and run.contingency is None:
            self.current = None
            self._start_next(now)
        elif task.on_failure in ("abort", "next") or run.contingency is not None:
            # a contingency's task that fails ends the plan: there is nothing safer to fall back on
            self._end("plan.failed", "error", f"task {task.name!r} failed: {why}")
        else:
            c = next(c for c in self.plan.contingencies if c.name == task.on_failure)
            self.stack.append((run.index, None, -1))
            self._begin(c.task, -1, now, c, reason=f"on_failure of {task.name!r}: {why}",
                        severity=SEVERITY_ORDER["error"])

    def _end(self, kind: str, severity: str, why: str) -> None:
        self.ended = True
        self.ctx.stash["decision"] = {**self.ctx.stash.get("decision", {"index": -1, "next": self.next_index,
                                                                        "stack": [], "contingency": None,
                                                                        "severity": -1}),
                                      "ended": True}
        if self.current is not None:
            self._deactivate_all(self.current)
        self.ctx.event(kind, why, severity)  # type: ignore[arg-type]
        self.ctx.publish("behaviour/active", ActiveBehaviours(t=self.ctx.now(), behaviours=[],
                                                              needs=sorted(self.plan.always_needed)))
