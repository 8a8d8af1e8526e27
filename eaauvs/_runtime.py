"""The runtime and its supervisor.

The runtime builds the agents of a mission, owns every task in one
``TaskGroup``, supervises them (restart with backoff, fail the mission, or
ignore, by each agent's policy), and stops cleanly: on the mission's end, on
a failure, or on SIGINT/SIGTERM, within 2 s, with actuators in their safe
state, the recording flushed and Zenoh closed.

One agent's exception never kills the process silently nor stops unrelated
agents: it is caught at the agent task's root, logged as a sentence, and
published as an ``agent.crashed`` event.
"""

from __future__ import annotations

import asyncio
import inspect
import logging
import signal
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np
import zenoh

from ._agent import Agent, AgentContext, AgentStats, Vehicle
from ._bus import Bus
from ._chart import mission_chart
from ._clock import NS_PER_S, Clock, SimClock, WallClock, to_ns
from ._criteria import CriteriaEvaluator
from ._errors import EaauvsError
from ._keys import vehicle_root
from ._messages import Event, Health
from ._mission_result import AgentReport, MissionResult, MissionStatus
from .operator_messages import ParamChange
from ._inbound import InboundLimits, RemotePolicy
from ._mission import DECISION_AGENT, INTERFACE_AGENT, SAFETY_AGENT, AgentSpec, Mission
from ._network import check_listening, insecure_endpoints, open_bound_session
from ._nodes import NodeLink, NodePolicy, NodeRole, LocalOnly, node_network
from ._recording import Recorder
from ._registry import Registry
from ._representations import RepresentationDB
from ._watchdog import Watchdog

__all__ = ["Runtime", "MissionResult", "AgentReport"]

log = logging.getLogger("eaauvs.runtime")

PLAN_ENDS = frozenset({"plan.completed", "plan.failed", "plan.aborted"})
TEARDOWN_TIMEOUT_S = 0.5
BACKOFF_INITIAL_S = 0.1
BACKOFF_MAX_S = 5.0
HEALTH_PERIOD_S = 1.0


@dataclass(frozen=True)
class _SlotSpec:
    """What one slot is built from, before it has a context: the vehicle, an agent the mission lists, or one the
    runtime adds (the decision agent for the plan, the interface agent, the safety envelope)."""

    name: str
    cls: type[Agent]
    params: Any  # its Params, validated
    agent_spec: AgentSpec | None  # the mission's entry, or the runtime's for an agent it adds; None for the vehicle
    rate_hz: float | None  # None: an event-driven agent (run, not step)
    overrun: str
    environment: Any = None  # the vehicle's environment; None for an agent


class _Slot:
    """One agent (or the vehicle) as the supervisor sees it."""

    def __init__(self, name: str, cls: type[Agent], params: Any, spec: AgentSpec | None,
                 period_ns: int | None, overrun: str, ctx: AgentContext, environment: Any = None) -> None:
        self.name = name
        self.cls = cls
        self.params = params
        self.spec = spec
        self.period_ns = period_ns
        self.overrun = overrun
        self.ctx = ctx
        self.stats = ctx.stats
        self.environment = environment
        self.instance: Agent | None = None
        self.task: asyncio.Task[None] | None = None
        self.token: Any = None
        self.arrived = False  # has passed the first-setup barrier
        self.step_w0 = 0.0  # perf_counter when its current periodic step began, 0.0 between steps (for the watchdog)
        self.stalled = False  # its current step overran the watchdog's bound

    @property
    def policy(self) -> str:
        return self.spec.on_crash if self.spec is not None else "fail"

    @property
    def max_restarts(self) -> int:
        return self.spec.max_restarts if self.spec is not None else 0


class Runtime:
    """Runs one mission in this process.

    Overrides (``seed``, ``until``, ``realtime``, ``record``, ``listen``,
    ``connect``) take precedence over the mission file, as the CLI flags do.
    ``on_progress(sim_t, until, rtf)`` is called about five times a second of
    wall time; ``on_started(runtime)`` once every agent has finished its setup.
    """

    def __init__(
        self,
        mission: Mission,
        registry: Registry,
        *,
        seed: int | None = None,
        until: float | None = None,
        realtime: bool | None = None,
        record: Path | None = None,
        listen: list[str] | None = None,
        connect: list[str] | None = None,
        on_progress: Callable[[float, float, float], None] | None = None,
        on_started: Callable[["Runtime"], None] | None = None,
        clock: Clock | None = None,
        session: zenoh.Session | None = None,
        handle_signals: bool = True,
        node: "NodeRole | None" = None,
    ) -> None:
        self.mission = mission
        self.registry = registry
        self.seed = mission.environment.seed if seed is None else seed
        self.until = mission.clock.until if until is None else until
        self.realtime = (mission.clock.mode == "realtime") if realtime is None else realtime
        self.record_path = record if record is not None else (mission.record.path if mission.record else None)
        self.wall_stats = self.realtime or bool(mission.record and mission.record.include_wall_stats)
        net = mission.network
        self.network = net.model_copy(update={
            "listen": list(listen) if listen is not None else net.listen,
            "connect": list(connect) if connect is not None else net.connect,
        })
        self.on_progress = on_progress
        self.on_started = on_started
        # one node of a distributed mission (eaauvs._nodes): only the lead (the plant's node) records
        self.node = node
        self._node_link: Any = None
        if node is not None:
            self.network = node_network(self.network)
            if not node.lead:
                self.record_path = None
        self.root = vehicle_root(mission.vehicle.name)
        # A clock and a session may be shared by several runtimes in one process (eaauvs._fleet): then
        # this runtime neither drives nor stops the clock, nor closes the session.
        self._own_clock = clock is None
        self._own_session = session is None
        self.clock: Clock = clock if clock is not None else (WallClock() if self.realtime else SimClock())
        self.session: zenoh.Session | None = session
        # the endpoints this runtime's own session listens on, each port 0 resolved (None when given a session)
        self.listening: list[str] | None = None
        self.handle_signals = handle_signals
        self._end_t: float | None = None
        self.bus: Bus | None = None
        self.reps: RepresentationDB | None = None
        self.recorder: Recorder | None = None
        self._slots: list[_Slot] = []
        self._stop = asyncio.Event()
        self._stopping = False
        self._status: MissionStatus | None = None
        self._reasons: list[str] = []
        self._events: dict[str, int] = {}
        self._criteria: CriteriaEvaluator | None = None
        self._set_up = 0
        self._all_set_up = asyncio.Event()
        self._plan_ended = False
        self._plan_failed = False
        self._end_task: asyncio.Task[None] | None = None
        self._task_group: asyncio.TaskGroup | None = None  # the owner of every task of the run, while it runs
        self._started_error: Exception | None = None  # what the on_started hook raised, raised again by run()
        self._watchdog: Watchdog | None = None

    # -- public control ----------------------------------------------------

    def request_stop(self, reason: str = "", status: MissionStatus | None = "aborted") -> None:
        """Stop the mission now; ``status`` None means it ended normally."""
        if self._stopping:
            return
        self._stopping = True
        if status is not None:
            self._status = status
        if reason:
            self._reasons.append(reason)
        self._end_t = self.clock.now()
        if self._node_link is not None:
            self._node_link.stopping(status, self._reasons)
        if isinstance(self.clock, SimClock) and self._own_clock:
            self.clock.stop()  # time stands still from here: the recording ends where the mission did
        self._stop.set()

    @property
    def agents(self) -> list[str]:
        return [s.name for s in self._slots]

    def stats(self, name: str) -> AgentStats:
        return next(s.stats for s in self._slots if s.name == name)

    # -- running -----------------------------------------------------------

    async def run(self) -> MissionResult:
        loop = asyncio.get_running_loop()
        wall0 = time.perf_counter()
        installed: list[int] = []
        for sig in (signal.SIGINT, signal.SIGTERM) if self.handle_signals else ():
            try:
                loop.add_signal_handler(sig, self.request_stop, f"interrupted by {signal.Signals(sig).name}")
                installed.append(sig)
            except (NotImplementedError, RuntimeError, ValueError):  # not the main thread
                pass
        try:
            if self.session is None:
                check_listening(self.network, self.until)  # --listen, --connect, --until may differ from the file
                self.session, self.listening = open_bound_session(self.network, guarded_roots=[self.root])
                self.network = self.network.model_copy(update={"listen": self.listening})
            try:
                await self._run_in_session()
            finally:
                self._close()
        finally:
            for sig in installed:
                loop.remove_signal_handler(sig)
        if self._started_error is not None:
            raise self._started_error
        wall = time.perf_counter() - wall0
        return self._result(wall)

    async def _run_in_session(self) -> None:
        if self.record_path is not None:
            self.recorder = Recorder(Path(self.record_path), profile="eaauvs",
                                     metadata={"mission": self.mission.name, "seed": str(self.seed),
                                               "until": repr(float(self.until)),  # the end in force (eaauvs._replay)
                                               "mission_json": self.mission.model_dump_json(by_alias=True,
                                                                                            exclude_defaults=True)})
        net = self.network
        limits = InboundLimits(payload_bytes=net.limits.payload_bytes, camera_bytes=net.limits.camera_bytes,
                               commands_per_s=net.limits.commands_per_s, command_burst=net.limits.command_burst)
        # A vehicle's process takes from remote participants only operator commands and what the mission
        # declares other processes publish (eaauvs._inbound); the interface agent verifies the commands.
        policy = (NodePolicy if self.node is not None else RemotePolicy)(self.root, net.accept_remote, limits)
        self.bus = Bus(self.session, self.clock, event_key=f"{self.root}/event/bus",
                       recorder=self.recorder if self.node is None or self.recorder is None
                       else LocalOnly(self.recorder), policy=policy, limits=limits)
        self.reps = RepresentationDB(self.bus, self.clock, self.root)
        self.bus.subscribe(f"{self.root}/event/**", Event, owner="runtime", callback=self._on_event)
        self.bus.subscribe(f"{self.root}/command/param", ParamChange, owner="runtime", callback=self._on_param)
        lead = self.node is None or self.node.lead  # the criteria are the lead's (eaauvs._nodes)
        self._criteria = CriteriaEvaluator(self.bus, self.clock, self.root,
                                           list(self.mission.success) if lead else [], self.until)
        if self.node is not None:
            self._node_link = NodeLink(self, self.node)
        self._build_slots()
        wd = self.mission.clock.watchdog
        self._watchdog = Watchdog(
            clock=self.clock, session=self.session, root=self.root, slots=self._slots, stall_s=wd.stall_s,
            no_progress_s=wd.no_progress_s if self._own_clock else None, publish=self.bus.publish,
            health=self._health, on_event=self._on_event, fail=lambda text: self.request_stop(text, "failed"),
            stopping=lambda: self._stopping, record=self.recorder.write if self.recorder is not None else None,
            idle_codes=[Runtime._ticked.__code__], barrier_codes=[Runtime._barrier.__code__])
        self._watchdog.start()
        try:
            await self._run_tasks()
        finally:
            self._watchdog.stop()

    async def _run_tasks(self) -> None:
        assert self.bus is not None
        try:
            async with asyncio.TaskGroup() as tg:
                self._task_group = tg
                if isinstance(self.clock, SimClock) and self._own_clock:
                    self.clock.external_pending = self.bus.remote_pending  # this bus is all that comes from outside
                    driver = tg.create_task(self.clock.drive(), name="clock")
                else:
                    driver = None
                # Participants start busy: the clock waits for each to reach its first wait.
                vehicle_slots = [s for s in self._slots if issubclass(s.cls, Vehicle)]
                agent_slots = [s for s in self._slots if not issubclass(s.cls, Vehicle)]
                for slot in vehicle_slots + agent_slots:
                    self.clock.activity.enter()
                    slot.task = tg.create_task(self._supervise(slot), name=f"agent:{slot.name}")
                self.clock.activity.enter()
                housekeeping = tg.create_task(self._housekeeping(), name="health")
                progress = tg.create_task(self._progress(), name="progress") if self.on_progress else None
                await self._stop.wait()
                await self._shutdown(agent_slots, vehicle_slots)
                for task in (housekeeping, progress, driver, self._end_task):
                    if task is not None:
                        task.cancel()
        finally:
            self._task_group = None

    def _build_slots(self) -> None:
        m = self.mission
        assert self.bus is not None and self.reps is not None
        vplug = self.registry.get("vehicles", m.vehicle.type)
        assert vplug is not None, "load_mission checks vehicle types"
        vcls = vplug.obj
        vrate = m.vehicle.rate_hz or float(vcls.loop)
        specs = [_SlotSpec(m.vehicle.name, vcls, vcls.Params.model_validate(m.vehicle.params), None, vrate,
                           vcls.overrun, m.environment)]
        # the safety envelope's parameters this vehicle declares, under the mission's own
        safety_defaults = dict(getattr(vcls, "safety_defaults", {}))
        for spec in m.agents:
            plug = self.registry.get("agents", spec.type)
            assert plug is not None, "load_mission checks agent types"
            cls = plug.obj
            loop = spec.rate_hz or spec.loop or cls.loop
            rate = {"fast": m.clock.fast_hz, "slow": m.clock.slow_hz, "event": None}.get(loop, loop)  # type: ignore[arg-type]
            given = {**safety_defaults, **spec.params} if spec.type == SAFETY_AGENT else spec.params
            specs.append(_SlotSpec(spec.agent_name, cls, cls.Params.model_validate(given), spec,
                                   None if rate is None else float(rate), spec.overrun or cls.overrun))
        # The plan goes to the decision agent: the one listed, or one added for it (named 'decision').
        # a listed agent takes the plan when its Params has a 'plan' field (the decision agent, or a subclass)
        deciders = [i for i, sp in enumerate(specs)
                    if sp.agent_spec is not None and "plan" in sp.cls.Params.model_fields]
        if m.plan.tasks or m.plan.contingencies or deciders:
            dplug = self.registry.get("agents", DECISION_AGENT)
            assert dplug is not None, "load_mission checks that the decision agent is installed"
            dcls = dplug.obj
            plan = m.plan.model_dump(by_alias=True)
            if deciders:
                i = deciders[0]
                sp = specs[i]
                assert sp.agent_spec is not None
                specs[i] = replace(sp, params=sp.cls.Params.model_validate({**sp.agent_spec.params, "plan": plan}))
            else:
                drate = {"fast": m.clock.fast_hz, "slow": m.clock.slow_hz}.get(dcls.loop, dcls.loop)
                specs.append(_SlotSpec(DECISION_AGENT, dcls, dcls.Params.model_validate({"plan": plan}),
                                       AgentSpec(type=DECISION_AGENT, on_crash="restart"), float(drate), dcls.overrun))
        listed = {sp.name for sp in specs}
        if (m.safety is not None or m.network.commanders) and INTERFACE_AGENT not in listed:
            iplug = self.registry.get("agents", INTERFACE_AGENT)
            assert iplug is not None, "load_mission checks that the interface agent is installed"
            icls = iplug.obj
            iparams = {"commanders": [c.model_dump() for c in m.network.commanders],
                       "window_s": m.network.command_window_s, "vehicle_type": m.vehicle.type,
                       "tasks": [t.name for t in m.plan.tasks], "start": m.plan.start,
                       "behaviours": sorted({b.behaviour_name for t in m.plan.tasks for b in t.behaviours}),
                       "tunables": {sp.name: {k: list(v) for k, v in getattr(sp.cls, "tunable", {}).items()}
                                    for sp in specs if getattr(sp.cls, "tunable", None)}}
            iparams["chart"] = mission_chart(m, self.registry).model_dump(exclude={"t"})
            if isinstance(m.safety, dict) and m.safety.get("operator_link_timeout") is not None:
                iparams["lease_s"] = m.safety["operator_link_timeout"]
            specs.append(_SlotSpec(INTERFACE_AGENT, icls, icls.Params.model_validate(iparams),
                                   AgentSpec(type=INTERFACE_AGENT, on_crash="restart"), float(icls.loop), icls.overrun))
        if m.safety is not None:
            splug = self.registry.get("agents", SAFETY_AGENT)
            assert splug is not None, "load_mission checks that the safety envelope is installed"
            scls = splug.obj
            srate = {"fast": m.clock.fast_hz, "slow": m.clock.slow_hz}.get(scls.loop, scls.loop)
            sspec = AgentSpec(type=SAFETY_AGENT, on_crash="restart")
            specs.append(_SlotSpec(SAFETY_AGENT, scls, scls.Params.model_validate({**safety_defaults, **m.safety}),
                                   sspec, float(srate), scls.overrun))
        seeds = np.random.SeedSequence(self.seed).spawn(len(specs))
        for sp, ss in zip(specs, seeds):
            period_ns = None if sp.rate_hz is None else max(1, to_ns(1.0 / sp.rate_hz))
            ctx = AgentContext(
                name=sp.name, type_name=sp.agent_spec.type if sp.agent_spec else m.vehicle.type,
                vehicle_root=self.root,
                bus=self.bus, reps=self.reps, clock=self.clock, rng=np.random.default_rng(ss),
                period=None if period_ns is None else period_ns / NS_PER_S, stats=AgentStats(),
            )
            ctx.registry = self.registry
            if self.node is None or sp.name in self.node.runs:  # a node builds every slot, runs its own
                self._slots.append(_Slot(sp.name, sp.cls, sp.params, sp.agent_spec, period_ns, sp.overrun, ctx,
                                         sp.environment))

    # -- supervision -------------------------------------------------------

    async def _supervise(self, slot: _Slot) -> None:
        """The root of an agent's task: runs it, and handles its crashes by policy."""
        activity = self.clock.activity
        try:
            while not self._stopping:
                try:
                    await self._run_once(slot)
                    slot.stats.state = "stopped"
                    return
                except asyncio.CancelledError:
                    raise
                except Exception as exc:  # the root of the task: every agent failure lands here
                    if self._stopping:
                        slot.stats.state = "stopped"
                        return
                    if not await self._crashed(slot, exc):
                        return
        except asyncio.CancelledError:
            if slot.stats.state not in ("failed", "stalled"):  # stalled: the watchdog's finding stands
                slot.stats.state = "stopped"
            raise
        finally:
            activity.leave()

    async def _crashed(self, slot: _Slot, exc: Exception) -> bool:
        """Report a crash; True when the agent is to be started again."""
        stats = slot.stats
        stats.error = f"{type(exc).__name__}: {exc}"
        policy = slot.policy
        if policy == "restart" and stats.restarts >= slot.max_restarts:
            policy = "fail"
            why = f"after {stats.restarts} restarts"
        else:
            why = ""
        delay = min(BACKOFF_MAX_S, BACKOFF_INITIAL_S * (2 ** stats.restarts))
        action = {"restart": f"restarting it in {delay:g} s (restart {stats.restarts + 1} of {slot.max_restarts})",
                  "fail": f"failing the mission{(' ' + why) if why else ''}",
                  "ignore": "leaving it stopped (policy: ignore)"}[policy]
        text = f"agent {slot.name!r} crashed: {stats.error}; {action}"
        log.error("%s", text)
        log.debug("traceback of the crash of %s", slot.name, exc_info=exc)
        assert self.bus is not None
        self.bus.publish(f"{self.root}/event/agent", Event(
            t=self.clock.now(), kind="agent.crashed", severity="critical" if policy == "fail" else "error",
            source=slot.name, text=text, data={"error": stats.error, "policy": policy}))
        if policy == "restart":
            stats.state = "restarting"
            stats.restarts += 1
            await self.clock.sleep(delay)
            return not self._stopping
        if policy == "fail":
            stats.state = "failed"
            self.request_stop(text, "failed")
        else:
            stats.state = "crashed"
        return False

    async def _run_once(self, slot: _Slot) -> None:
        ctx = slot.ctx
        if issubclass(slot.cls, Vehicle):
            agent: Agent = slot.cls(ctx, slot.params, slot.environment, self.mission.vehicle.faults)
        else:
            agent = slot.cls(ctx, slot.params)
        slot.instance = agent
        slot.stalled = False
        stats = slot.stats
        stats.state = "starting"
        try:
            try:
                await agent.setup()
                if self.session is not None:
                    slot.token = self.session.liveliness().declare_token(f"{self.root}/alive/{slot.name}")
            finally:
                await self._barrier(slot)
            stats.state = "running"
            if slot.period_ns is None:
                await agent.run()
            else:
                await self._periodic(slot, agent)
        finally:
            await self._finish(slot, agent)

    async def _barrier(self, slot: _Slot) -> None:
        """On the first start, nobody steps before every agent has finished setup
        (so subscriptions made in setup see the first messages)."""
        if slot.arrived:
            return
        slot.arrived = True
        self._set_up += 1
        if self._set_up == len(self._slots):
            if self._node_link is not None:
                await self._node_link.gate()  # every node set up, and t = 0 the same on all
            self._all_set_up.set()
            if self._watchdog is not None:
                self._watchdog.arm()
            self._warn_if_insecure()
            if self.on_started is not None:
                self._call_on_started()
        await self._all_set_up.wait()

    def _call_on_started(self) -> None:
        """The ``on_started`` hook. What it raises is the run's error, not the crash of the agent that happened to
        arrive last at the barrier: the mission stops (failed) and :meth:`run` raises it once all is closed."""
        assert self.on_started is not None
        try:
            self.on_started(self)
        except Exception as exc:
            text = f"the on_started hook raised {type(exc).__name__}: {exc}; stopping the mission"
            log.error("%s", text)
            self._started_error = exc
            self.request_stop(text, "failed")

    def _warn_if_insecure(self) -> None:
        """``network.insecure: true`` with a listener beyond loopback: say so, where everyone sees it."""
        exposed = insecure_endpoints(self.network)
        if exposed and self.bus is not None:
            text = (f"listening on {', '.join(exposed)} beyond loopback without TLS and authentication "
                    "(network.insecure: true): anyone who reaches the port sees the vehicle's traffic; only "
                    "signed operator commands are obeyed")
            log.warning("%s", text)
            self.bus.publish(f"{self.root}/event/network", Event(
                t=self.clock.now(), kind="network.insecure", severity="warning", source="runtime", text=text,
                data={"endpoints": list(exposed)}))

    async def _periodic(self, slot: _Slot, agent: Agent) -> None:
        """Steps at t0 + k*dt on the clock; overruns are skipped or caught up, and counted."""
        clock = self.clock
        stats = slot.stats
        period = slot.period_ns
        assert period is not None
        skip = slot.overrun == "skip"
        step = agent.step
        is_async = inspect.iscoroutinefunction(step)
        perf = time.perf_counter
        t0 = clock.now_ns()
        if not is_async and isinstance(clock, SimClock):
            await self._ticked(slot, step, t0, period)
            return
        k = 0
        while True:
            target = t0 + k * period
            if clock.now_ns() < target:
                await clock.sleep_until_ns(target)
            w0 = perf()
            slot.step_w0 = w0  # for the watchdog: a step that overruns its bound while the loop runs
            try:
                if is_async:
                    await step()  # type: ignore[misc]
                else:
                    step()
            finally:
                slot.step_w0 = 0.0
            took = perf() - w0
            stats.step_wall_total_s += took
            if slot.stalled:
                assert self._watchdog is not None
                self._watchdog.step_done(slot, took)
            stats.steps += 1
            k += 1
            now = clock.now_ns()
            stats.last_step_t = now / NS_PER_S
            late = now - (t0 + k * period)
            if late > 0:
                if skip:
                    missed = late // period + 1
                    k += missed
                    stats.deadline_misses += missed
                else:
                    stats.deadline_misses += 1

    async def _ticked(self, slot: _Slot, step: Callable[[], None], t0: int, period: int) -> None:
        """A synchronous step on the simulated clock: the first one now, the others called by the clock at
        t0 + k*period (:meth:`SimClock.every`), not from this task, which waits for the agent's exception.

        The same steps at the same instants in the same order as the loop of :meth:`_periodic`, without a task
        wake-up each. A step takes no simulated time, so none is late and the overrun policy has nothing to
        do. An exception ends this wait with it, and the supervisor applies the crash policy.
        """
        clock = self.clock
        assert isinstance(clock, SimClock)
        stats = slot.stats
        perf = time.perf_counter
        activity = clock.activity
        failed: asyncio.Future[None] = asyncio.get_running_loop().create_future()

        def fire(t_ns: int) -> None:
            w0 = perf()
            try:
                step()
            except Exception as exc:  # the agent's crash: to its supervisor (this task), never the clock's
                ticker.cancel()
                if not failed.done():
                    activity.enter()  # the supervisor is busy again until its next wait
                    failed.set_exception(exc)
                return
            stats.step_wall_total_s += perf() - w0
            stats.steps += 1
            stats.last_step_t = t_ns / NS_PER_S

        w0 = perf()
        step()  # the first step, in this task (an exception here is the task's own)
        stats.step_wall_total_s += perf() - w0
        stats.steps += 1
        stats.last_step_t = t0 / NS_PER_S
        ticker = clock.every(t0 + period, period, fire)
        activity.leave()  # waiting for a failure does not hold the clock
        try:
            await failed
        except asyncio.CancelledError:
            if not failed.done() or failed.cancelled():  # not woken by a failure: not counted busy
                activity.enter()
            raise
        finally:
            ticker.cancel()

    async def _finish(self, slot: _Slot, agent: Agent) -> None:
        """Safe state, teardown (bounded in time), subscriptions and token released."""
        try:
            agent.safe()
        except Exception as exc:
            log.error("agent %r failed to reach its safe state: %s: %s", slot.name, type(exc).__name__, exc)
        try:
            await asyncio.wait_for(agent.teardown(), TEARDOWN_TIMEOUT_S)
        except asyncio.TimeoutError:
            log.error("agent %r did not finish its teardown within %g s", slot.name, TEARDOWN_TIMEOUT_S)
        except Exception as exc:
            log.error("agent %r failed in teardown: %s: %s", slot.name, type(exc).__name__, exc)
        slot.ctx._close_subscriptions()
        if slot.token is not None:
            try:
                slot.token.undeclare()
            except zenoh.ZError:
                pass
            slot.token = None

    async def _shutdown(self, agents: list[_Slot], vehicles: list[_Slot]) -> None:
        """Agents first (their safe commands still reach the vehicle), then the vehicle."""
        for group, budget in ((agents, 0.9), (vehicles, 0.5)):
            tasks = [s.task for s in group if s.task is not None and not s.task.done()]
            for t in tasks:
                t.cancel()
            if tasks:
                done, pending = await asyncio.wait(tasks, timeout=budget)
                for t in pending:
                    log.error("task %s did not stop within %g s", t.get_name(), budget)

    async def _housekeeping(self) -> None:
        """Health once a second, and the mission's end at ``until``."""
        clock = self.clock
        assert self.bus is not None
        try:
            t = 0
            end = to_ns(self.until)
            step = to_ns(HEALTH_PERIOD_S)
            while True:
                self._publish_health()
                if self._node_link is not None:
                    self._node_link.tick()
                t += step
                if t >= end and (self.node is None or self.node.lead):  # the lead ends a distributed one
                    await clock.sleep_until_ns(end)
                    self.request_stop(status=None)
                    return
                await clock.sleep_until_ns(t)
        finally:
            clock.activity.leave()

    def _publish_health(self) -> None:
        assert self.bus is not None
        now = self.clock.now()
        for s in self._slots:
            self.bus.publish(f"{self.root}/health/{s.name}", self._health(s, now))

    def _health(self, s: _Slot, now: float | None = None) -> Health:
        """An agent's health now (also built by the watchdog's thread, which only reads)."""
        st = s.stats
        mean = (st.step_wall_total_s / st.steps) if (self.wall_stats and st.steps) else None
        return Health(
            t=self.clock.now() if now is None else now, agent=s.name, type=s.ctx.type, state=st.state,  # type: ignore[arg-type]
            steps=st.steps, restarts=st.restarts, deadline_misses=st.deadline_misses, last_step_t=st.last_step_t,
            error=st.error, step_wall_mean_s=mean, stalls=st.stalls)

    async def _progress(self) -> None:
        assert self.on_progress is not None
        w0 = time.perf_counter()
        while True:
            await asyncio.sleep(0.2)
            wall = time.perf_counter() - w0
            sim = self.clock.now()
            self.on_progress(sim, self.until, sim / wall if wall > 0 else 0.0)

    def _on_param(self, key: str, change: ParamChange) -> None:
        """An operator's change of a parameter its agent declares tunable (``Agent.tunable``; the interface agent
        has checked the bounds): the running agent reads the new value at its next step, and a restart keeps it."""
        slot = next((s for s in self._slots if s.name == change.agent), None)
        bounds = getattr(slot.cls, "tunable", {}).get(change.name) if slot is not None else None
        if slot is None or bounds is None:
            return
        try:
            params = slot.params.model_copy(update={change.name: type(getattr(slot.params, change.name))(change.value)})
        except (TypeError, ValueError):
            return
        old = getattr(slot.params, change.name)
        slot.params = params
        if slot.instance is not None:
            slot.instance.params = params
            try:
                slot.instance.params_changed()
            except Exception as exc:  # an agent's bug: its own crash, reported, not the runtime's
                log.warning("%s: params_changed() raised %s: %s", slot.name, type(exc).__name__, exc)
        assert self.bus is not None
        by = getattr(change, "by", "") or "an operator"
        self.bus.publish(f"{self.root}/event/agent", Event(
            t=self.clock.now(), kind="agent.param_changed", severity="info", source="runtime",
            text=f"{change.agent}.{change.name}: {old} -> {getattr(params, change.name)} (by {by})",
            data={"agent": change.agent, "name": change.name, "old": old, "new": getattr(params, change.name)}))

    def _on_event(self, key: str, ev: Event) -> None:
        self._events[ev.severity] = self._events.get(ev.severity, 0) + 1
        if ev.kind in PLAN_ENDS and not self._plan_ended:
            self._plan_ended = True
            if ev.kind == "plan.failed":
                self._reasons.append(f"the plan failed: {ev.text}")
                self._plan_failed = True
            if self.mission.clock.end_with_plan and not self._stopping and (self.node is None or self.node.lead):
                self._start_end_after_plan()

    def _start_end_after_plan(self) -> None:
        """The task that ends the mission ``linger`` s after its plan, in the runtime's task group: cancelled at
        shutdown, and what it raises ends the run with it."""
        tg = self._task_group
        if tg is None:  # the run's tasks have not started, or have all ended: nothing to end
            return
        self.clock.activity.enter()  # the ending task is busy until its first wait
        try:
            self._end_task = tg.create_task(self._end_after_plan(), name="plan-end")
        except RuntimeError:  # the task group is shutting down (a task of the run failed): the run is ending
            self.clock.activity.leave()

    async def _end_after_plan(self) -> None:
        try:
            await self.clock.sleep(self.mission.clock.linger)
            self.request_stop(status=None)
        finally:
            self.clock.activity.leave()

    # -- ending --------------------------------------------------------------

    def _close(self) -> None:
        if self._node_link is not None:
            self._node_link.close()
        if self._criteria is not None:
            self._criteria.close()
        if self.reps is not None:
            self.reps.close()
        if self.bus is not None:
            self.bus.close()
        if self.recorder is not None:
            self.recorder.close()
        if self.session is not None and self._own_session:
            try:
                self.session.close()
            except zenoh.ZError as exc:
                log.warning("closing the Zenoh session: %s", exc)

    def _result(self, wall: float) -> MissionResult:
        end = self._end_t if self._end_t is not None else self.clock.now()
        criteria = self._criteria.results(end) if self._criteria is not None else []
        status: MissionStatus = self._status or ("failed" if self._plan_failed else "succeeded")
        reasons = list(self._reasons)
        if status == "succeeded":
            failed = [c for c in criteria if not c.passed]
            if failed:
                status = "failed"
                reasons += [f"criterion '{c.name}' {'failed: ' if c.evaluated else ''}{c.detail}" for c in failed]
        return MissionResult(
            mission=self.mission.name, status=status, reasons=reasons,
            sim_time=end, wall_time=wall,
            agents=[AgentReport(s.name, s.ctx.type, s.stats.state, s.stats.steps, s.stats.restarts,
                                s.stats.deadline_misses, s.stats.error, s.stats.stalls) for s in self._slots],
            events=dict(self._events), criteria=criteria, record_path=self.record_path,
            recorded=self.recorder.count if self.recorder is not None else None,
            stalls=list(self._watchdog.stalls) if self._watchdog is not None else [],
            listen=self.listening,
        )


async def run_mission(mission: Mission, registry: Registry, **overrides: Any) -> MissionResult:
    """Convenience: ``await Runtime(mission, registry, **overrides).run()``."""
    return await Runtime(mission, registry, **overrides).run()


__all__ += ["run_mission", "EaauvsError"]
