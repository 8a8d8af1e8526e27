"""Camera image motion against the vehicle's own motion, and the opportunity events.

The missions run through the CLI as real processes on their own loopback ports:
``diagnostics-camera-frozen`` (the Searazor climbs and turns, its camera freezes from 10 to 14 s),
``diagnostics-camera`` (the clean climb with a dark spell from 8 to 12 s) and ``diagnostics-dvl``
(bottom lock lost and regained). Then :class:`CameraMotionCheck` on its own, for the rotation test
the missions do not reach (an image turning while the gyro is still).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from eaauvs._recording import read_json

from agents.diagnostic import DiagnosticParams
from agents.diagnostic.checks.camera_motion import CameraMotionCheck
from agents.diagnostic.geometry import rotation_from_quaternion

from conftest import MISSIONS, run_missions_in_parallel

P = DiagnosticParams()
SLOW = 0.5
FRAME = 0.1  # s, the camera at 10 Hz
RESTORE = 5.0
FROZEN_BOUND = P.motion_persist + SLOW + FRAME  # 1.1 s from the first frozen frame to event and invalidation


class Run:
    def __init__(self, record: Path, stdout: str) -> None:
        self.result = json.loads(stdout)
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

    def kind(self, kind: str) -> list[dict[str, Any]]:
        return [e for e in self.events if e["source"] == "diagnostic" and e["kind"] == kind]

    def validity_of(self, kind: str, valid: bool, after: float) -> dict[str, Any]:
        return next(v for v in self.validity if v["kind"] == kind and v["valid"] is valid and v["t"] >= after)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Run]:
    tmp = tmp_path_factory.mktemp("motion")
    paths = {name: MISSIONS / f"diagnostics-{name}.yaml" for name in ("camera-frozen", "camera", "dvl")}
    return {name: Run(record, stdout) for name, (record, stdout) in run_missions_in_parallel(paths, tmp).items()}


@pytest.mark.mission
@pytest.mark.timeout(300)
def test_a_frozen_camera_is_caught_from_the_vehicles_motion_and_hull_edges_invalidated(runs):
    run = runs["camera-frozen"]
    events = run.kind("camera.motion_inconsistent")
    assert len(events) == 1 and events[0]["severity"] == "warning"
    assert "frozen while the vehicle moves" in events[0]["text"] and events[0]["data"]["frozen"] is True
    invalid = run.validity_of("hull_edges", False, 10.0)
    assert "camera.motion_inconsistent" in invalid["reason"]
    latency = max(events[0]["t"], invalid["t"]) - 10.0
    assert 0.0 < latency <= FROZEN_BOUND, latency
    # nothing before the fault, though the crawler turned from 5 s (the seams turned in the image)
    assert events[0]["data"]["first_seen"] >= 10.0
    restored = run.validity_of("hull_edges", True, 14.0)["t"] - 14.0
    assert RESTORE <= restored <= RESTORE + SLOW + 0.5


@pytest.mark.mission
@pytest.mark.timeout(300)
def test_the_clean_camera_run_raises_no_motion_alarm(runs):
    run = runs["camera"]
    assert not run.kind("camera.motion_inconsistent")
    assert not [v for v in run.validity if "motion" in v.get("reason", "")]


@pytest.mark.mission
@pytest.mark.timeout(300)
def test_hull_edges_in_view_is_announced_once_when_they_come_into_view(runs):
    for name in ("camera", "camera-frozen"):
        seen = runs[name].kind("opportunity.hull_edges_in_view")
        # the first lit frames show a seam: once, persistence after the first frame; the dark spell and
        # the frozen spell do not take the edges out of view
        assert len(seen) == 1 and seen[0]["severity"] == "info", name
        assert P.in_view_persist <= seen[0]["t"] <= P.in_view_persist + SLOW + FRAME
        assert seen[0]["data"]["count"] >= 1


@pytest.mark.mission
@pytest.mark.timeout(300)
def test_camera_usable_again_is_announced_once_at_its_restoration(runs):
    run = runs["camera"]
    usable = run.kind("opportunity.camera_usable")
    restored = run.validity_of("hull_edges", True, 12.0)
    assert len(usable) == 1 and usable[0]["t"] == restored["t"]  # when hull_edges is trusted again
    assert usable[0]["data"]["unusable_for_s"] == pytest.approx(restored["t"] - run.kind("camera.dark")[0]["t"])


@pytest.mark.mission
@pytest.mark.timeout(300)
def test_bottom_lock_regained_is_announced_once(runs):
    run = runs["dvl"]
    lock = run.kind("opportunity.bottom_lock")
    back = next(t for t, eta in run.truth if t > 40.0 and 95.0 - eta[2] <= 80.0)  # within the DVL's 80 m
    restored = run.validity_of("velocity", True, back)
    assert len(lock) == 1 and lock[0]["t"] == restored["t"] and lock[0]["severity"] == "info"
    assert "dead-reckon" in lock[0]["text"]
    # the dropout (8-10 s) is no loss of lock: the lock alarm was not raised then, so no opportunity then
    assert lock[0]["t"] > back


# -- the check on its own ----------------------------------------------------------------------

def _check() -> CameraMotionCheck:
    return CameraMotionCheck(P.motion_allowance, P.motion_relative, P.motion_threshold, P.motion_match_gate,
                             P.motion_match_offset_px, P.motion_max_gap, P.moving_rate, P.moving_speed,
                             P.frozen_angle_rad, P.frozen_offset_px)


FACING = rotation_from_quaternion((1.0, 0.0, 0.0, 0.0))  # camera axis along body z, image x along body x
NORMAL = (0.0, 0.0, 1.0)


def test_an_image_turning_while_the_gyro_is_still_is_inconsistent():
    check = _check()
    rate = 0.2  # rad/s of image rotation, the vehicle still: a loose camera mount
    steps = 0
    t = 0.0
    while not check.inconsistent:
        check.feed(t, 2, math.remainder(0.1 + rate * t, math.pi), 5.0, (0.0, 0.0, 0.0), 0.0, NORMAL, FACING, 300.0)
        t += FRAME
        steps += 1
        assert steps < 1000
    # threshold / (rate - allowance), after the first frame
    assert t - FRAME == pytest.approx(P.motion_threshold / (rate - P.motion_allowance), abs=FRAME + 1e-9)


def test_an_image_turning_with_the_vehicle_is_consistent_and_a_still_one_is_not_frozen():
    check = _check()
    r = 0.3  # rad/s about the camera axis (body z): the lines turn at -r
    for k in range(200):
        t = k * FRAME
        jitter = 0.003 * math.sin(1.7 * k)
        check.feed(t, 2, math.remainder(0.4 - r * t + jitter, math.pi), 5.0 + jitter, (0.0, 0.0, r), 0.0, NORMAL,
                   FACING, 300.0)
        assert not check.inconsistent and not check.frozen
    assert check.checked == 199 and check.predicted_rate == pytest.approx(-r)
    still = _check()
    for k in range(20):  # a still vehicle, still lines: neither frozen (it does not move) nor inconsistent
        still.feed(k * FRAME, 1, 0.25, 7.5, (0.0, 0.0, 0.0), 0.0, NORMAL, FACING, 300.0)
        assert not still.frozen and not still.inconsistent
