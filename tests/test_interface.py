"""The interface agent on a live wall-clock mission: telemetry, pause and resume, teleoperation, control
authority, the failsafe on a lost operator link, refusals with their reasons, abort.

Real runtime, real Zenoh on loopback, an OpenROV holding station; the operator is an
:class:`~eaauvs._operator_client.OperatorClient` in this process (or, for the killed console, in a process
of its own). Outcomes are read from the vehicle's truth and the recording; waits are on messages.
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from eaauvs import Mission, Registry, Setpoint, Truth
from eaauvs._operator_client import OperatorClient
from eaauvs.operator_messages import Axes, ControlRequest, MissionCommand, SkipTask
from eaauvs._messages import Acknowledge
from eaauvs._recording import read_json

from conftest import REPO, endpoint
from test_security import LiveMission

# wall-clock missions: on a warm numba cache, one after another on one xdist worker
pytestmark = [pytest.mark.mission, pytest.mark.usefixtures("warm_kernels"), pytest.mark.xdist_group("wall_clock")]

ROOT = "eaauvs/rov1"


def station_mission(listen: str, keys: Path, record: Path, until: float = 300.0) -> Mission:
    return Mission.model_validate({
        "name": "teleop", "clock": {"until": until},
        "vehicle": {"type": "openrov", "name": "rov1",
                    "params": {"thruster_inputs": True, "initial": {"position": [0.0, 0.0, 3.0]},
                               "sensors": {"dvl": {"enabled": True}}}},
        "environment": {"seed": 2, "bottom_depth": 20},
        "agents": [{"type": "depth-from-pressure"}, {"type": "ahrs"}, {"type": "velocity-from-dvl"},
                   {"type": "navigation"}, {"type": "rov-autopilot"}],
        "plan": {"tasks": [
            {"name": "hold", "behaviours": [{"type": "station-keep", "params": {"position": [0.0, 0.0], "depth": 3.0}}],
             "until": {"time": 250}},
            {"name": "second", "behaviours": [{"type": "station-keep", "params": {"position": [2.0, 0.0], "depth": 3.0}}],
             "until": {"time": 250}}],
            "always_needed": ["depth", "attitude", "heading", "velocity", "navigation"]},
        "safety": {"max_depth": {"limit_m": 15.0}},
        "network": {"listen": [listen], "commanders": [
            {"name": "pilot", "role": "operator", "public_key": str(keys / "operator.sign.pub")},
            {"name": "deck", "role": "viewer", "public_key": str(keys / "viewer.sign.pub")}]},
        "record": str(record)})


class TruthWatch:
    """The vehicle's truth, and the plan's position setpoints, as they arrive in the mission's own process."""

    def __init__(self, live: LiveMission) -> None:
        self.latest: Truth | None = None
        self.arrived = threading.Condition()
        self.north: list[Setpoint] = []
        self.got_north = threading.Event()

        def subscribe() -> None:
            live.runtime.bus.subscribe(f"{ROOT}/truth", Truth, callback=self._on)
            live.runtime.bus.subscribe(f"{ROOT}/setpoint/north", Setpoint, callback=self._on_north)
        live.box["loop"].call_soon_threadsafe(subscribe)

    def _on(self, key: str, truth: Truth) -> None:
        with self.arrived:
            self.latest = truth
            self.arrived.notify_all()

    def _on_north(self, key: str, sp: Setpoint) -> None:
        self.north.append(sp)
        self.got_north.set()

    def now(self) -> Truth:
        with self.arrived:
            assert self.arrived.wait_for(lambda: self.latest is not None, 10), "no truth"
            return self.latest  # type: ignore[return-value]


def wait_truth(watch: TruthWatch, predicate, timeout: float, what: str) -> Truth:
    """Wait, truth by truth as the plant publishes it, until ``predicate`` holds."""
    with watch.arrived:
        ok = watch.arrived.wait_for(lambda: watch.latest is not None and predicate(watch.latest), timeout)
        assert ok, f"{what}: last truth {watch.latest.eta if watch.latest else None}"
        return watch.latest  # type: ignore[return-value]


def test_pause_teleoperation_release_failsafe_and_abort_on_a_live_rov(tmp_path, keys, registry: Registry):
    listen = endpoint()
    record = tmp_path / "teleop.mcap"
    with LiveMission(station_mission(listen, keys, record), registry) as live:
        truth = TruthWatch(live)
        with OperatorClient("rov1", [listen], keys, signer="pilot") as op:
            op.wait_for(lambda c: c.telemetry is not None and c.telemetry.depth is not None, what="telemetry")
            tel = op.telemetry
            assert tel.vehicle_type == "openrov" and tel.plan_state == "running" and tel.authority == "autonomy"
            assert tel.task == "hold" and tel.active == ["station-keep"]
            wait_truth(truth, lambda t: abs(t.eta[2] - 3.0) < 0.3, 30, "settled at 3 m")

            # pause: the plan's behaviours stop; the vehicle holds where it is
            assert op.send("mission", MissionCommand(t=0.0, action="pause")).accepted
            op.wait_for(lambda c: c.telemetry.plan_state == "paused", what="paused")
            at_pause = truth.now()
            refused = op.send("mission", MissionCommand(t=0.0, action="pause"))
            assert not refused.accepted and refused.reason == "cannot pause: the plan is paused"
            t0 = time.monotonic()
            while time.monotonic() - t0 < 2.0:  # the hold, sampled over 2 s of wall time
                t = truth.now()
                assert abs(t.eta[2] - at_pause.eta[2]) < 0.3 and math.dist(t.eta[:2], at_pause.eta[:2]) < 0.5
                time.sleep(0.1)
            assert op.send("mission", MissionCommand(t=0.0, action="resume")).accepted
            op.wait_for(lambda c: c.telemetry.plan_state == "running" and c.telemetry.active == ["station-keep"],
                        what="resumed")

            # take control and drive: full surge, then full yaw to starboard
            assert op.send("control", ControlRequest(t=0.0, action="request")).accepted
            op.wait_for(lambda c: c.authority is not None and c.authority.authority == "operator", what="control")
            beats = op.keep_alive()
            try:
                start = truth.now()
                t0 = time.monotonic()
                while time.monotonic() - t0 < 4.0:
                    op.post("axes", Axes(t=0.0, surge=1.0))
                    time.sleep(0.05)
                moved = truth.now()
                psi = start.eta[5]
                ahead = (moved.eta[0] - start.eta[0]) * math.cos(psi) + (moved.eta[1] - start.eta[1]) * math.sin(psi)
                assert ahead > 0.5, (start.eta, moved.eta)  # it went forward along its heading
                t0 = time.monotonic()
                while time.monotonic() - t0 < 3.0:
                    op.post("axes", Axes(t=0.0, yaw=1.0))
                    time.sleep(0.05)
                turned = truth.now()
                dpsi = (turned.eta[5] - moved.eta[5] + math.pi) % (2 * math.pi) - math.pi
                assert dpsi > 0.3, dpsi  # +yaw turns to starboard, at up to 0.3 rad/s
                assert op.send("control", ControlRequest(t=0.0, action="release")).accepted
                op.wait_for(lambda c: c.authority.authority == "autonomy", what="released")
                released_t = op.authority.t
                truth.got_north.clear()
                # the plan's station keeping steers again (its setpoints come at the slow loop's 2 Hz)
                assert truth.got_north.wait(5) and truth.north[-1].behaviour == "station-keep"
                assert truth.north[-1].value == 0.0 and truth.north[-1].t > released_t

                # silence: no heartbeat for the lease (2 s) and the failsafe takes over, latched
                assert op.send("control", ControlRequest(t=0.0, action="request")).accepted
                op.wait_for(lambda c: c.authority.authority == "operator", what="control again")
            finally:
                beats.set()
            op.wait_for(lambda c: c.authority.authority == "failsafe", timeout=10, what="the failsafe")
            assert op.authority.reason.startswith("no heartbeat from pilot"), op.authority  # the lease, not the link
            refused = op.send("control", ControlRequest(t=0.0, action="request"))
            assert not refused.accepted and refused.reason.startswith("the failsafe is in force")
            assert not op.send("skip", SkipTask(t=0.0, task="nowhere")).accepted
            assert op.send("ack", Acknowledge(t=0.0, by="x")).accepted
            op.wait_for(lambda c: c.authority.authority == "autonomy", what="acknowledged")

            # skip to the second task, then abort: the mission ends
            assert op.send("skip", SkipTask(t=0.0, task="second")).accepted
            op.wait_for(lambda c: c.telemetry.task == "second", what="skipped")
            assert op.send("mission", MissionCommand(t=0.0, action="abort", reason="test over")).accepted
            live.thread.join(20)
            assert not live.thread.is_alive(), "the mission did not end on abort"
    events = [d for topic, _, d in read_json(record) if topic.startswith(f"{ROOT}/event/")]
    kinds = [e["kind"] for e in events]
    for kind in ("plan.paused", "plan.resumed", "danger.operator_link", "task.skipped", "plan.aborted"):
        assert kind in kinds, kind
    # the safety envelope latched its hold on the lost link, and the acknowledgement released it
    # (the envelope answers within the interface agent's publication, so its event is recorded first)
    lost = next(e for e in events if e["kind"] == "danger.operator_link")
    held = next(e for e in events if e["kind"] == "safety.operator_link")
    assert abs(held["t"] - lost["t"]) < 0.05 and kinds.index("safety.operator_link") < kinds.index("safety.acknowledged")
    changes = [(e["data"]["previous"], e["data"]["authority"]) for e in events if e["kind"] == "operator.authority"]
    assert changes == [("autonomy", "operator"), ("operator", "autonomy"), ("autonomy", "operator"),
                       ("operator", "failsafe"), ("failsafe", "autonomy")], changes
    refusals = [e["data"]["reason"] for e in events if e["kind"] == "operator.command_refused"]
    assert "no plan task 'nowhere'; the tasks: hold, second" in refusals
    # released, the autopilot took the plan's position setpoints again
    assert any(e["kind"] == "autopilot.position_mode" and e["t"] >= released_t for e in events)


CONSOLE = """
import sys, time
from pathlib import Path
from eaauvs._operator_client import OperatorClient
from eaauvs.operator_messages import ControlRequest
op = OperatorClient("rov1", [sys.argv[1]], Path(sys.argv[2]), signer="pilot")
assert op.send("control", ControlRequest(t=0.0, action="request")).accepted
op.keep_alive()
print("in control", flush=True)
time.sleep(120)
"""


def test_a_killed_console_hands_the_vehicle_to_the_failsafe_on_its_lost_liveliness_token(tmp_path, keys, registry):
    listen = endpoint()
    record = tmp_path / "killed.mcap"
    with LiveMission(station_mission(listen, keys, record), registry):
        with OperatorClient("rov1", [listen], keys, role="viewer", signer="deck") as watcher:
            console = subprocess.Popen([sys.executable, "-c", CONSOLE, listen, str(keys)], cwd=REPO,
                                       stdout=subprocess.PIPE, text=True)
            try:
                assert console.stdout.readline().strip() == "in control"
                watcher.wait_for(lambda c: c.authority is not None and c.authority.authority == "operator",
                                 what="the console's control")
                console.kill()
                watcher.wait_for(lambda c: c.authority.authority == "failsafe", timeout=5, what="the failsafe")
                failsafe = watcher.authority
            finally:
                if console.poll() is None:
                    console.kill()
                console.wait(10)
                console.stdout.close()
    assert "liveliness token" in failsafe.reason, failsafe  # the token, not the 2 s lease: at once
    events = [d for topic, _, d in read_json(record) if topic == f"{ROOT}/event/danger"]
    assert [e["kind"] for e in events] == ["danger.operator_link"]
    assert "liveliness token" in events[0]["text"]


@pytest.mark.parametrize("command, body, reason", [
    ("heartbeat", {"t": 0.0}, "'deck' has the role 'viewer', which may not send 'heartbeat'"),
])
def test_a_viewer_cannot_take_part(tmp_path, keys, registry, command, body, reason):
    listen = endpoint()
    from eaauvs.operator_messages import Heartbeat
    with LiveMission(station_mission(listen, keys, tmp_path / "v.mcap", until=60), registry):
        with OperatorClient("rov1", [listen], keys, role="viewer", signer="deck") as viewer:
            reply = viewer.send(command, Heartbeat(**body))
    assert not reply.accepted and reply.reason == reason


def test_a_tunable_parameter_changes_within_its_bounds_and_nothing_else_changes(tmp_path, keys, registry):
    """depth-hold declares ``target`` tunable in [0, 100] m: 4 -> 4.6 m moves the vehicle down; 150 m, a gain,
    an agent that declares nothing, and a boolean are refused with the reason."""
    from eaauvs.operator_messages import ParamChange

    listen = endpoint()
    record = tmp_path / "param.mcap"
    mission = Mission.model_validate({
        "name": "tune", "clock": {"until": 120},
        "vehicle": {"type": "openrov", "name": "rov1", "params": {"initial": {"position": [0.0, 0.0, 4.0]}}},
        "agents": [{"type": "depth-from-pressure"}, {"type": "heading-from-imu"},
                   {"type": "depth-hold", "params": {"target": 4.0}},
                   {"type": "heading-hold", "params": {"heading_deg": 0, "thrust": 0.0}}],
        "safety": {"max_depth": {"limit_m": 15.0}},
        "network": {"listen": [listen], "commanders": [
            {"name": "pilot", "role": "operator", "public_key": str(keys / "operator.sign.pub")}]},
        "record": str(record)})
    with LiveMission(mission, registry) as live:
        truth = TruthWatch(live)
        with OperatorClient("rov1", [listen], keys, signer="pilot") as op:
            refusals = [op.send("param", ParamChange(t=0.0, agent=a, name=n, value=v)).reason for a, n, v in [
                ("depth-hold", "target", 150.0), ("depth-hold", "kp", 1.0), ("heading-from-imu", "x", 1.0),
                ("depth-hold", "target", True)]]
            assert op.send("param", ParamChange(t=0.0, agent="depth-hold", name="target", value=4.6)).accepted
            wait_truth(truth, lambda t: t.eta[2] > 4.45, 30, "deeper, to the new target")
    assert refusals == [
        "depth-hold.target = 150 is outside its bounds [0, 100]",
        "depth-hold.kp is not tunable at run time; tunable: target",
        "agent 'heading-from-imu' declares no parameter tunable at run time; those that do: depth-hold, heading-hold",
        "depth-hold.target takes a number in [0, 100]"]
    changed = [d for topic, _, d in read_json(record) if topic == f"{ROOT}/event/agent"]
    assert [(d["kind"], d["data"]["old"], d["data"]["new"]) for d in changed] == [("agent.param_changed", 4.0, 4.6)]


def test_commands_on_different_keys_are_taken_in_the_order_they_were_sent(tmp_path, keys, registry):
    """Axes and heartbeats back to back, on two keys: every one accepted (their sequence numbers rise in the
    order sent; a vehicle that took each key on its own could see a later one first and refuse the other)."""
    from eaauvs.operator_messages import Heartbeat

    listen = endpoint()
    with LiveMission(station_mission(listen, keys, tmp_path / "order.mcap", until=60), registry):
        with OperatorClient("rov1", [listen], keys, signer="pilot") as op:
            assert op.send("control", ControlRequest(t=0.0, action="request")).accepted
            seqs = [op.post("axes" if k % 2 else "heartbeat", Axes(t=0.0, surge=0.1) if k % 2 else Heartbeat(t=0.0))
                    for k in range(60)]
            op.wait_for(lambda c: {r.seq for r in c.replies} >= set(seqs), what="every answer")
            answers = {r.seq: r for r in op.replies}
    refused = [answers[s].reason for s in seqs if not answers[s].accepted]
    assert refused == []


def test_a_console_that_joins_late_gets_the_decision_made_before_it_joined(tmp_path, keys, registry):
    from eaauvs._messages import Decision

    listen = endpoint()
    with LiveMission(station_mission(listen, keys, tmp_path / "late.mcap", until=60), registry) as live:
        with OperatorClient("rov1", [listen], keys, role="viewer", signer="deck") as late:
            got: list[Decision] = []
            arrived = threading.Event()
            late.session.declare_subscriber(f"{ROOT}/telemetry/decision", lambda s: (
                got.append(Decision.model_validate_json(s.payload.to_bytes())), arrived.set()))
            late.wait_for(lambda c: c.telemetry is not None, what="telemetry")
            joined = live.runtime.clock.now()
            assert arrived.wait(3), "no decision"
    assert got[0].task == "hold" and got[0].active == ["station-keep"]
    assert got[0].scores and got[0].scores[0].terms  # every candidate's score terms, as published on change
    assert got[0].t < joined  # it was decided before this console joined


def test_teleoperating_the_searazor_drives_its_wheels_along_the_hull(tmp_path, keys, registry):
    """On the hull, surge drives both wheels (hull_speed) and yaw turns the crawler (turn_rate)."""
    listen = endpoint()
    record = tmp_path / "crawler.mcap"
    mission = Mission.model_validate({
        "name": "crawler", "clock": {"until": 60},
        "vehicle": {"type": "searazor", "name": "rov1", "params": {
            "initial": {"position": [2.0, 0.0, 6.0]}, "thrust": 0.0, "sensors": {"camera": {"enabled": False}}}},
        "environment": {"seed": 14, "hull": {"inclination_deg": 90, "origin": [2.0, 0.0, 0.0]}},
        "agents": [{"type": "hull-attitude", "params": {"hull_inclination_deg": 90}}, {"type": "wheel-odometry"},
                   {"type": "searazor-wheels", "params": {"kp": 0.4, "ki": 2.0}}],
        "safety": {"adhesion": True},
        "network": {"listen": [listen], "commanders": [
            {"name": "pilot", "role": "operator", "public_key": str(keys / "operator.sign.pub")}]},
        "record": str(record)})
    with LiveMission(mission, registry) as live:
        truth = TruthWatch(live)
        with OperatorClient("rov1", [listen], keys, signer="pilot") as op:
            op.wait_for(lambda c: c.telemetry is not None, what="telemetry")
            assert op.send("control", ControlRequest(t=0.0, action="request")).accepted
            start = truth.now()
            t0 = time.monotonic()
            while time.monotonic() - t0 < 3.0:
                op.post("axes", Axes(t=0.0, surge=1.0))
                time.sleep(0.05)
            moved = truth.now()
            t0 = time.monotonic()
            while time.monotonic() - t0 < 2.0:
                op.post("axes", Axes(t=0.0, surge=0.5, yaw=1.0))
                time.sleep(0.05)
            turned = truth.now()
            assert op.send("control", ControlRequest(t=0.0, action="release")).accepted
    assert moved.state["attached"] == 1.0 and turned.state["attached"] == 1.0
    travelled = math.dist(moved.eta[:3], start.eta[:3])
    assert 0.15 < travelled < 0.45, travelled  # about 0.1 m/s for 3 s, the wheels spinning up first
    dh = turned.state["heading_surface_rad"] - moved.state["heading_surface_rad"]
    assert dh > 0.2, dh  # 0.3 rad/s for 2 s, to the right


def test_camera_images_for_consoles_are_small_jpegs_with_the_hull_edges_drawn(tmp_path, keys, registry):
    """hull-inspection with an operator named: the interface agent sends the camera at 2 Hz, 320 px wide, as
    JPEG with the detected weld drawn (and no edges while the lamps are out, 12 to 20 s)."""
    import base64

    import cv2
    import numpy as np

    from eaauvs import load_mission
    from conftest import MISSIONS

    base = load_mission(MISSIONS / "hull-inspection.yaml", registry)
    record = tmp_path / "hull.mcap"
    from eaauvs._mission import CommanderSpec
    network = base.network.model_copy(update={"listen": [endpoint()], "commanders": [
        CommanderSpec(name="pilot", role="operator", public_key=keys / "operator.sign.pub")]})
    mission = base.model_copy(update={"network": network, "clock": base.clock.model_copy(update={"until": 30.0}),
                                      "success": []})
    from eaauvs import Runtime
    import asyncio
    result = asyncio.run(Runtime(mission, registry, record=record, handle_signals=False).run())
    assert result.status == "succeeded", result.reasons
    images = [d for topic, _, d in read_json(record) if topic == "eaauvs/crawler1/telemetry/camera"]
    stamps = [d["t"] for d in images]
    assert 50 <= len(images) <= 62  # 2 Hz over 30 s
    assert all(b - a >= 0.45 for a, b in zip(stamps, stamps[1:]))
    img = cv2.imdecode(np.frombuffer(base64.b64decode(images[-1]["jpeg"]), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape[1] == 320 == images[-1]["width"] and img.shape[0] == images[-1]["height"]
    lit = [d["edges"] for d in images if 2.0 < d["t"] < 11.0]
    dark = [d["edges"] for d in images if 13.0 < d["t"] < 19.0]
    assert min(lit) >= 1 and max(dark) == 0, (lit, dark)  # the weld drawn while lit; nothing in the dark
