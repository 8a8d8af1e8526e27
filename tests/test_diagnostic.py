"""The diagnostic agent.

1. Acceptance: the ``missions/diagnostics-*.yaml`` files run through the CLI
   as real processes (all at once, each on its own loopback port), measured
   from their MCAP recordings: the latency of each fault type against its
   bound, the recovery after each persistence window, and no false alarm in
   30 simulated minutes without faults. ``test_latency_table`` prints the
   table (``pytest -s``).
2. The checks the missions do not reach (internal coupling, resources,
   odometry against the gyro, flap damping, repeated spikes, dangers), on
   synthetic streams in the real runtime with a real Zenoh session.
"""

from __future__ import annotations

import asyncio
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any, ClassVar

import pytest
from pydantic import Field

from eaauvs import Agent, Params, Registry, Runtime
from eaauvs._messages import ActiveBehaviours, Prediction
from eaauvs._mission import Mission
from eaauvs._perception import PerceptionAgent, PerceptionParams
from eaauvs._recording import read_json

from agents.diagnostic import DiagnosticParams, SENSOR_POLICIES
from agents.diagnostic.alarm import Alarm
from agents.diagnostic.values import interpolate, slope

from conftest import MISSIONS, REPO, endpoint, run_cli

SLOW = 0.5  # s, the slow loop of every acceptance mission (clock.slow_hz: 2, the default)
RESTORE = 5.0  # s, StreamPolicy.restore_after (the default)
P = DiagnosticParams()
ACCEPTANCE = ("clean", "depth-faults", "drift", "dvl", "camera", "camera-frames")
WARNING_OR_WORSE = {"warning", "error", "critical"}


# -- running the acceptance missions ---------------------------------------------------------------

def _mission_path(name: str, tmp: Path) -> Path:
    if name != "camera-frames":
        return MISSIONS / f"diagnostics-{name}.yaml"
    # the same mission without camera-edges: the dark check falls back to the raw frames
    text = (MISSIONS / "diagnostics-camera.yaml").read_text()
    kept = [line for line in text.splitlines() if "type: camera-edges" not in line]
    assert len(kept) == len(text.splitlines()) - 1
    path = tmp / "diagnostics-camera-frames.yaml"
    path.write_text("\n".join(kept).replace("name: diagnostics-camera", "name: diagnostics-camera-frames") + "\n")
    return path


class Run:
    """One mission's recording, decoded: events, validity changes, truth."""

    def __init__(self, name: str, record: Path, proc: subprocess.CompletedProcess[str]) -> None:
        self.name = name
        self.proc = proc
        self.result = json.loads(proc.stdout) if proc.stdout.strip().startswith("{") else {}
        self.events: list[dict[str, Any]] = []
        self.validity: list[dict[str, Any]] = []
        self.truth: list[tuple[float, list[float]]] = []
        for topic, _, msg in read_json(record):
            category = topic.split("/")[2]
            if category == "event":
                self.events.append(msg)
            elif category == "validity":
                self.validity.append(msg)
            elif category == "truth":
                self.truth.append((msg["t"], msg["eta"]))

    def diag_events(self, kind: str | None = None, t0: float = 0.0, t1: float = math.inf) -> list[dict[str, Any]]:
        return [e for e in self.events if e["source"] == "diagnostic" and t0 <= e["t"] <= t1
                and (kind is None or e["kind"] == kind)]

    def first_event(self, kind: str, after: float, subject: str | None = None) -> dict[str, Any]:
        for e in self.diag_events(kind, after):
            if subject is None or subject in e["data"].get("subject", ""):
                return e
        raise AssertionError(f"{self.name}: no {kind} event after {after} s ({subject or 'any subject'})")

    def first_validity(self, kind: str, valid: bool, after: float) -> dict[str, Any]:
        for v in self.validity:
            if v["kind"] == kind and v["valid"] is valid and v["t"] >= after:
                return v
        raise AssertionError(f"{self.name}: no validity change of {kind} to {valid} after {after} s")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Run]:
    tmp = tmp_path_factory.mktemp("diagnostics")
    procs = {}
    for name in ACCEPTANCE:
        record = tmp / f"{name}.mcap"
        cmd = [sys.executable, "-m", "eaauvs", "run", str(_mission_path(name, tmp)), "--listen", endpoint(),
               "--record", str(record), "--json", "--no-progress"]
        procs[name] = (record, cmd, subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                                      stdin=subprocess.DEVNULL, text=True))
    out = {}
    try:
        for name, (record, cmd, proc) in procs.items():
            stdout, stderr = proc.communicate(timeout=280)
            done = subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)
            assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{stdout}\n{stderr}"
            out[name] = Run(name, record, done)
    finally:
        for _, _, proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return out


def _latency(run: Run, event_kind: str, rep_kind: str, start: float, subject: str | None = None) -> float:
    """From the fault's start to both the event and the invalidation of ``rep_kind`` (the later of the two)."""
    event = run.first_event(event_kind, start, subject)
    invalid = run.first_validity(rep_kind, False, start)
    return max(event["t"], invalid["t"]) - start


def _recovery(run: Run, rep_kind: str, end: float) -> float:
    return run.first_validity(rep_kind, True, end)["t"] - end


def _period(sensor: str, rate_hz: float) -> float:
    policy = SENSOR_POLICIES[sensor]
    return max(policy.min_timeout, policy.timeout_periods / rate_hz)


# the rows: fault, bound (s), how it is measured
BOUNDS = {
    "stuck depth (pressure, OpenROV)": 2.0,
    "pressure dropout": _period("pressure", 10.0) + SLOW,
    "IMU dropout (50 Hz plant)": _period("imu", 50.0) + SLOW,
    "DVL dropout": _period("dvl", 5.0) + SLOW,
    "DVL bottom-lock loss (altitude > 80 m)": P.lock_persist + SLOW + 2 * 0.2,
    "depth drift 0.02 m/s (torpedo, vs DVL)": 60.0,
    "dark camera (hull_edges)": 1.0,
    "dark camera (raw frames)": 1.0,
}
_MEASURED: dict[str, float] = {}


def _measure(runs: dict[str, Run]) -> dict[str, float]:
    if _MEASURED:
        return _MEASURED
    faults = runs["depth-faults"]
    m = _MEASURED
    m["stuck depth (pressure, OpenROV)"] = _latency(faults, "sensor.stuck", "depth", 40.0)
    m["pressure dropout"] = _latency(faults, "sensor.timeout", "depth", 70.0)
    m["IMU dropout (50 Hz plant)"] = _latency(faults, "sensor.timeout", "attitude", 120.0)
    dvl = runs["dvl"]
    m["DVL dropout"] = _latency(dvl, "sensor.timeout", "velocity", 8.0)
    crossing = next(t for t, eta in dvl.truth if t > 15.0 and 95.0 - eta[2] > 80.0)
    m["DVL bottom-lock loss (altitude > 80 m)"] = _latency(dvl, "dvl.no_bottom_lock", "velocity", crossing)
    m["depth drift 0.02 m/s (torpedo, vs DVL)"] = _latency(runs["drift"], "sensor.drift", "depth", 40.0)
    m["dark camera (hull_edges)"] = _latency(runs["camera"], "camera.dark", "hull_edges", 8.0)
    m["dark camera (raw frames)"] = _latency(runs["camera-frames"], "camera.dark", "hull_edges", 8.0)
    return m


@pytest.mark.mission
@pytest.mark.timeout(300)
@pytest.mark.parametrize("fault", list(BOUNDS))
def test_fault_detected_and_invalidated_within_its_bound(runs, fault):
    measured = _measure(runs)[fault]
    assert 0.0 <= measured <= BOUNDS[fault], f"{fault}: {measured:.2f} s > {BOUNDS[fault]:.2f} s"


@pytest.mark.mission
@pytest.mark.timeout(300)
@pytest.mark.parametrize("mission, rep_kind, end", [
    ("depth-faults", "depth", 50.0), ("depth-faults", "depth", 75.0), ("depth-faults", "attitude", 123.0),
    ("dvl", "velocity", 10.0), ("camera", "hull_edges", 12.0), ("camera-frames", "hull_edges", 12.0)],
    ids=["stuck", "pressure-dropout", "imu-dropout", "dvl-dropout", "dark", "dark-frames"])
def test_recovered_sensor_is_trusted_again_only_after_its_persistence_window(runs, mission, rep_kind, end):
    after = _recovery(runs[mission], rep_kind, end)
    # the window runs from the first good sample; the restoration is published at the next slow step
    assert RESTORE <= after <= RESTORE + SLOW + 0.5, f"{mission} {rep_kind}: restored {after:.2f} s after the end"


@pytest.mark.mission
@pytest.mark.timeout(300)
def test_lock_regained_restores_velocity_after_the_window(runs):
    dvl = runs["dvl"]
    back = next(t for t, eta in dvl.truth if t > 40.0 and 95.0 - eta[2] <= 80.0)
    assert RESTORE <= _recovery(dvl, "velocity", back) <= RESTORE + SLOW + 0.5


@pytest.mark.mission
@pytest.mark.timeout(300)
@pytest.mark.parametrize("mission, start", [("depth-faults", 100.0), ("drift", 20.0)])
def test_a_20_m_depth_spike_is_rejected_without_failsafe(runs, mission, start):
    run = runs[mission]
    window = (start, start + 10.0)
    rejected = [e for e in run.diag_events("sensor.spike", *window) if e["severity"] == "info"]
    assert rejected and rejected[0]["data"]["rejected"] is True
    assert not [e for e in run.diag_events(None, *window) if e["severity"] in WARNING_OR_WORSE]
    assert not [v for v in run.validity if window[0] <= v["t"] <= window[1]]


@pytest.mark.mission
@pytest.mark.timeout(300)
def test_thirty_minutes_without_faults_raise_no_false_alarm(runs):
    clean = runs["clean"]
    assert clean.result["status"] == "succeeded" and clean.truth[-1][0] == 1800.0
    alarms = [e for e in clean.events if e["kind"].startswith(("sensor.", "dvl.", "camera.", "danger."))
              and e["severity"] in WARNING_OR_WORSE]
    assert alarms == []
    assert [v for v in clean.validity if not v["valid"]] == []
    assert all(e["severity"] == "info" for e in clean.diag_events())


@pytest.mark.mission
@pytest.mark.timeout(300)
def test_drift_lowers_trust_before_it_invalidates(runs):
    drift = runs["drift"]
    invalid = drift.first_validity("depth", False, 40.0)["t"]
    trust = [e for e in drift.diag_events("diagnostic.trust", 40.0, invalid) if e["data"]["stream"].startswith("depth")]
    assert trust and all(e["data"]["trust"] < 1.0 for e in trust)  # partial evidence first, never an invalidation


@pytest.mark.mission
@pytest.mark.timeout(300)
def test_latency_table(runs):
    measured = _measure(runs)
    width = max(len(k) for k in BOUNDS)
    lines = [f"{'fault':<{width}}  bound (s)  measured (s)", f"{'-' * width}  ---------  ------------"]
    lines += [f"{k:<{width}}  {BOUNDS[k]:9.2f}  {measured[k]:12.2f}" for k in BOUNDS]
    lines.append(f"{'+20 m depth spike':<{width}}  {'no alarm':>9}  {'rejected':>12}")
    print("\n" + "\n".join(lines))
    assert all(measured[k] <= BOUNDS[k] for k in BOUNDS)


# -- the checks on their own -----------------------------------------------------------------------

def test_alarm_needs_persistence_and_damps_flapping():
    alarm = Alarm("sensor.x", "s", on=1.0, off=5.0)
    assert not alarm.update(0.0, True) and not alarm.update(0.9, True) and alarm.update(1.0, True)
    assert alarm.raised_at == 0.0
    assert alarm.update(3.0, False) and not alarm.update(8.0, False)  # cleared after 5 s
    alarm.update(10.0, True), alarm.update(11.0, True)  # raised again within the flap window
    assert alarm.active and alarm.persistence.off == 10.0
    assert alarm.update(20.0, False) and not alarm.update(30.0, False)


def test_slope_and_interpolate():
    assert slope([(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)])[0] == pytest.approx(2.0)
    assert interpolate([(0.0, 0.0), (2.0, 4.0)], 0.5) == pytest.approx(1.0)
    assert interpolate([(0.0, 3.1), (1.0, -3.1)], 0.5, angular=True) == pytest.approx(math.pi, abs=1e-9)


# -- synthetic streams in the real runtime ---------------------------------------------------------

def signal(t: float) -> float:
    return 1.0 + 0.5 * math.sin(0.2 * t)


class StreamParams(Params):
    kind: str = "depth"
    field: str = "depth"
    noise: float = 0.001
    silent: list[tuple[float, float]] = Field(default_factory=list)
    spikes: list[float] = Field(default_factory=list)
    spike: float = 5.0
    extra: dict[str, float] = Field(default_factory=dict)


class Stream(Agent):
    """Publishes signal(t) + noise as one representation field, with silences and spikes."""

    Params = StreamParams
    loop = 10.0

    def step(self) -> None:
        p: StreamParams = self.params  # type: ignore[assignment]
        t = self.ctx.now()
        if any(a <= t < b for a, b in p.silent):
            return
        value = signal(t) + float(self.ctx.rng.normal(0.0, p.noise))
        if any(abs(t - s) < 1e-6 for s in p.spikes):
            value += p.spike
        extra = {k: v + float(self.ctx.rng.normal(0.0, 0.003)) for k, v in p.extra.items()}
        self.ctx.represent(p.kind, {p.field: value, **extra}, 0.9)


class YawParams(Params):
    offset_from: float = 20.0
    offset: float = 0.3


class Yaw(Agent):
    """An 'attitude' with the gyro r and an 'odometry' whose yaw rate slips by ``offset`` from offset_from."""

    Params = YawParams
    loop = 20.0

    def step(self) -> None:
        p: YawParams = self.params  # type: ignore[assignment]
        t = self.ctx.now()
        rng = self.ctx.rng
        r = 0.2 * math.sin(0.3 * t)
        self.ctx.represent("attitude", {"phi": float(rng.normal(0, 0.003)), "theta": float(rng.normal(0, 0.003)),
                                        "psi": 0.0, "p": 0.0, "q": 0.0, "r": r + float(rng.normal(0, 0.005))}, 0.9)
        slip = p.offset if t >= p.offset_from else 0.0
        self.ctx.represent("odometry", {"distance": 0.1 * t, "speed": 0.1 + float(rng.normal(0, 0.002)),
                                        "yaw_rate": r + slip + float(rng.normal(0, 0.01))}, 0.9)


class PredictorParams(Params):
    wrong_from: float = 20.0
    wrong_to: float = 40.0


class Predictor(Agent):
    """A behaviour predicting the depth 0.5 s ahead; wrong by 0.5 m between wrong_from and wrong_to."""

    Params = PredictorParams
    loop = 2.0

    def step(self) -> None:
        p: PredictorParams = self.params  # type: ignore[assignment]
        t = self.ctx.now()
        error = 0.5 if p.wrong_from <= t < p.wrong_to else 0.0
        self.ctx.publish("behaviour/prediction/hold", Prediction(t=t, behaviour="hold", kind="depth", field="depth",
                                                                 value=signal(t + 0.5) + error, t_for=t + 0.5,
                                                                 tolerance=0.05))


class ProcessParams(PerceptionParams):
    kind: str = "velocity"


class Process(PerceptionAgent):
    """A perception process at 10 Hz declaring 0.01 s per sample (a load of 0.1 core)."""

    Params = ProcessParams
    loop = 10.0
    cost_s: ClassVar[float] = 0.01

    async def prepare(self) -> None:
        self.kinds = (self.params.kind,)  # type: ignore[attr-defined, misc]

    def step(self) -> None:
        self.process(self.ctx.now())

    def on_sample(self, sample: Any) -> None:
        self.ctx.represent(self.params.kind, {"x": signal(sample)}, 0.9)  # type: ignore[attr-defined]


class Decision(Agent):
    """Active behaviours: 'transit' needs velocity from 5 s; 'inspect' adds hull_edges from 20 s."""

    loop = 1.0

    def step(self) -> None:
        t = self.ctx.now()
        if t < 5.0:
            return
        behaviours, needs = (["transit"], ["velocity"]) if t < 20.0 else (["transit", "inspect"],
                                                                          ["velocity", "hull_edges"])
        self.ctx.publish("behaviour/active", ActiveBehaviours(t=t, behaviours=behaviours, needs=needs))


def run_synthetic(tmp_path: Path, agents: list[dict[str, Any]], until: float,
                  diagnostic: dict[str, Any] | None = None) -> Run:
    registry = Registry.from_entry_points()
    for name, cls in (("stream", Stream), ("yaw", Yaw), ("predictor", Predictor), ("process", Process),
                      ("scripted-decision", Decision)):
        registry.register("agents", name, cls)
    record = tmp_path / "synthetic.mcap"
    mission = Mission.model_validate({
        "name": "synthetic", "vehicle": {"type": "idle"}, "clock": {"until": until},
        "network": {"listen": [endpoint()]}, "record": str(record),
        "agents": [*agents, {"type": "diagnostic", "params": diagnostic or {"watch_sensors": []}}]})
    result = asyncio.run(Runtime(mission, registry).run())
    assert result.status == "succeeded", result.reasons
    return Run("synthetic", record, subprocess.CompletedProcess([], 0, "", ""))


def test_internal_coupling_reports_an_abnormal_behaviour_with_persistence(tmp_path):
    run = run_synthetic(tmp_path, [{"type": "stream"}, {"type": "predictor"}], until=50.0)
    abnormal = run.diag_events("behaviour.abnormal")
    normal = run.diag_events("behaviour.normal")
    assert len(abnormal) == 1 and len(normal) == 1
    assert 20.5 + P.coupling_on <= abnormal[0]["t"] <= 20.5 + P.coupling_on + 1.0  # one tick and persistence
    assert abnormal[0]["severity"] == "warning" and abnormal[0]["data"]["residual"] == pytest.approx(-0.5, abs=0.02)
    assert 40.5 + P.coupling_off <= normal[0]["t"] <= 40.5 + P.coupling_off + 1.0
    assert run.validity == []  # a behaviour that runs abnormally invalidates no representation


def test_processes_no_behaviour_needs_are_inhibited_and_reactivated(tmp_path):
    run = run_synthetic(tmp_path, [
        {"type": "process", "name": "dvl-proc", "params": {"kind": "velocity"}},
        {"type": "process", "name": "edges-proc", "params": {"kind": "hull_edges"}},
        {"type": "process", "name": "depth-proc", "params": {"kind": "depth"}},
        {"type": "scripted-decision"}], until=30.0, diagnostic={"watch_sensors": [], "load_budget": 0.25})
    # the process's own acknowledgements (eaauvs/_perception.py spells the first 'perception.inhibitd')
    inhibited = [e for e in run.events if e["kind"].startswith("perception.inhibit")]
    activated = [e for e in run.events if e["kind"] == "perception.activated"]
    assert [e["source"] for e in inhibited] == ["edges-proc"]  # depth is kept for the safety envelope
    assert 5.0 + P.inhibit_after <= inhibited[0]["t"] <= 5.0 + P.inhibit_after + 1.5
    assert [e["source"] for e in activated] == ["edges-proc"] and 20.0 <= activated[0]["t"] <= 21.5
    # three processes at 0.1 core exceed 0.25 until one is inhibited
    overload, nominal = run.diag_events("resources.overload"), run.diag_events("resources.nominal")
    assert overload and overload[0]["t"] <= 5.0 and nominal and nominal[0]["t"] > inhibited[0]["t"]
    # an inhibited process falls silent: that is no timeout
    assert not run.diag_events("sensor.timeout") and run.validity == []


def test_odometry_yaw_rate_against_the_gyro(tmp_path):
    run = run_synthetic(tmp_path, [{"type": "yaw"}], until=40.0)
    event = run.first_event("sensor.inconsistent", 0.0, "odometry")
    # 0.3 rad/s of slip against a 0.05 rad/s allowance reaches 0.5 rad in 2 s (+ the window)
    assert 20.0 < event["t"] <= 20.0 + P.yaw_window + P.yaw_threshold / (0.3 - P.yaw_allowance) + 1.0
    invalid = run.first_validity("odometry", False, 20.0)
    assert invalid["source"] == "yaw" and not [v for v in run.validity if v["kind"] == "attitude"]


def test_a_flapping_stream_does_not_flap_its_validity(tmp_path):
    silences = [(10.0 + 8.0 * k, 11.5 + 8.0 * k) for k in range(5)]  # 1.5 s silent every 8 s
    run = run_synthetic(tmp_path, [{"type": "stream", "params": {"silent": silences}}], until=70.0)
    changes = [(v["t"], v["valid"]) for v in run.validity]
    invalid = [t for t, valid in changes if not valid]
    assert len(run.diag_events("sensor.timeout")) == len(invalid) == 2  # not 5: the second raise doubles the window
    last_silence_end = silences[-1][1]
    restored = [t for t, valid in changes if valid]
    assert restored[-1] >= last_silence_end + 2 * RESTORE - SLOW


def test_repeated_spikes_invalidate_a_single_one_does_not(tmp_path):
    run = run_synthetic(tmp_path, [
        {"type": "stream", "name": "one", "params": {"spikes": [10.0]}},
        {"type": "stream", "name": "many", "params": {"spikes": [10.0, 10.3, 10.6]}}], until=25.0)
    assert [v["source"] for v in run.validity if not v["valid"]] == ["many"]
    warning = run.first_event("sensor.spike", 10.0, "depth/many")
    assert warning["severity"] == "warning" and warning["t"] <= 11.0
    assert [e["severity"] for e in run.diag_events("sensor.spike") if "depth/one" in e["text"]] == ["info"]
    # the condition (3 rejections within spike_window) ends when the first leaves the window
    cleared = 10.0 + SENSOR_POLICIES["pressure"].spike_window
    assert RESTORE <= run.first_validity("depth", True, 10.6)["t"] - cleared <= RESTORE + 1.0


def test_dangers_leak_latched_and_low_battery(write_mission, tmp_path):
    path = write_mission("""
        name: dangers
        vehicle:
          type: openrov
          name: rov1
          params:
            sensors:
              leak: {housing: {leak_start_s: 3.0}}
              internal_pressure: {housing: {leak_start_s: 3.0}}
              battery: {initial_soc: 0.2}
        clock: {until: 20}
        agents:
          - type: depth-from-pressure
          - type: diagnostic
        """)
    record = tmp_path / "dangers.mcap"
    proc = run_cli("run", str(path), "--listen", endpoint(), "--record", str(record), "--json", "--no-progress")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    run = Run("dangers", record, proc)
    leak = run.diag_events("danger.leak")
    assert len(leak) == 1 and leak[0]["severity"] == "critical" and 3.0 < leak[0]["t"] <= 3.0 + 0.5 + 1.5 + 1.5
    battery = run.diag_events("danger.low_battery")
    assert len(battery) == 1 and battery[0]["severity"] == "warning" and battery[0]["data"]["soc"] < 0.25
    assert not run.diag_events("sensor.recovered")  # the leak is latched: it never clears by itself
