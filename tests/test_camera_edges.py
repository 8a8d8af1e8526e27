"""The camera-edges perception agent: real OpenCV on frames rendered by vehicles.sensors.camera.

The expected lines come from the geometry, not from a second detector: each
seam (a line of constant height on the wall) is projected through the
camera's pose with its intrinsics, as tests/test_sensors.py does.
"""

from __future__ import annotations

import asyncio
import json
import math
from typing import ClassVar

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from agents.perception.camera_edges import CameraEdges
from agents.perception.edge_pipeline import CameraEdgesParams, EdgePipeline
from eaauvs import Agent, ProcessReport, Registry, Representation, Runtime, Truth
from eaauvs._mission import Mission
from eaauvs._environment import Environment, PlateHull
from eaauvs._rigid_body import RigidBody, initial_state
from vehicles.searazor import SearazorParams, searazor_initial_state
from eaauvs._sensor import build_sensors
from vehicles.sensors.camera import Camera, CameraParams, HullTexture

from conftest import Fault

BODY = RigidBody(50.0, (0.0, 0.0, 0.02), np.diag((1.0, 5.0, 5.0)), np.diag((5.0, 40.0, 40.0, 0.5, 5.0, 5.0)))
PLATE_X = 2.0
HULL = PlateHull(math.pi / 2, (PLATE_X, 0.0, 0.0))  # a vertical wall x = 2 m, facing south
SPACING = 0.25
SEAMS = HullTexture(seam_spacing_m=SPACING, butt_spacing_m=0.0, welds=False, fouling_fraction=0.05)
# the Searazor's camera (vehicles/searazor.py): at the front, looking ahead and down at 45 deg onto the plate
SEARAZOR_CAMERA = dict(position_body_m=(0.2, 0.0, -0.12), direction_body=(1.0, 0.0, 1.0))


def camera(faults=(), seed=7, **params) -> Camera:
    params = {**SEARAZOR_CAMERA, "texture": SEAMS, **params}
    return build_sensors([Camera(CameraParams(**params))], {}, list(faults), np.random.default_rng(seed))[0]


def on_wall(y=0.6, z=6.0, heading_deg=0.0, t=0.0, env=None):
    """The Searazor's state on the wall at (y, z), turned by ``heading_deg`` about the plate normal."""
    env = env or Environment(hull=HULL)
    p = SearazorParams(initial={"position": (PLATE_X, y, z)}, initial_heading_deg=heading_deg)
    return BODY.state(t, searazor_initial_state(p, env), env, {}), env


def axial(a: float) -> float:
    return (a + 0.5 * math.pi) % math.pi - 0.5 * math.pi


def expected_seams(cam: Camera, s, frame, margin_px=10.0):
    """(angle, offset) of every seam z = k * SPACING seen in the middle column of the image."""
    centre, r_nc = cam.pose(s)
    out = []
    for k in range(-80, 80):
        z = k * SPACING
        pts = np.array([(PLATE_X, centre[1] - 0.2, z), (PLATE_X, centre[1] + 0.2, z)])
        pc = (pts - centre) @ r_nc
        if np.any(pc[:, 2] <= 0.0):
            continue
        x = frame.fx * pc[:, 0] / pc[:, 2] + frame.cx
        y = frame.fy * pc[:, 1] / pc[:, 2] + frame.cy
        a = axial(math.atan2(y[1] - y[0], x[1] - x[0]))
        d = -(x[0] - frame.cx) * math.sin(a) + (y[0] - frame.cy) * math.cos(a)
        y_mid = frame.cy + d / math.cos(a)
        if margin_px < y_mid < frame.height - margin_px:
            out.append((a, d))
    return out


def nearest(lines, offset):
    return min(lines, key=lambda ad: abs(ad[1] - offset))


# -- geometry --------------------------------------------------------------------------------------

@pytest.mark.parametrize("heading_deg", [0.0, 15.0, -30.0])
def test_dominant_line_is_a_seam_where_the_pose_puts_it(heading_deg):
    cam = camera()
    s, env = on_wall(heading_deg=heading_deg)
    frame = cam.sample(s, env)
    r = EdgePipeline().process(frame)
    assert r.valid and r.reason == ""
    v = r.value
    seams = expected_seams(cam, s, frame)
    assert seams
    a_e, d_e = nearest(seams, v["lateral_offset_px"])
    assert math.degrees(abs(axial(v["dominant_angle"] - a_e))) < 2.0
    assert v["lateral_offset_px"] == pytest.approx(d_e, abs=4.0)
    # one line per seam in view (a groove's two edges are merged), and no other line; a seam cut by the
    # border may show one edge only (half a groove off its centre line)
    partly = expected_seams(cam, s, frame, margin_px=-20.0)
    for a, d, (x1, y1, x2, y2) in zip(v["angles"], [ln.offset for ln in r.lines], v["lines"]):
        assert math.degrees(abs(axial(math.atan2(y2 - y1, x2 - x1) - a))) < 0.5
        a_s, d_s = nearest(partly, d)
        assert math.degrees(abs(axial(a - a_s))) < 2.0 and abs(d - d_s) < 10.0
    assert len(seams) <= v["count"] <= len(partly)
    assert len({nearest(partly, ln.offset) for ln in r.lines}) == v["count"]


@pytest.mark.parametrize("heading_deg, forward_m, starboard_m", [(0.0, 0.02, 0.0), (0.0, -0.03, 0.0),
                                                                   (30.0, 0.0, 0.04), (30.0, 0.0, -0.04)])
def test_lateral_offset_moves_the_way_the_vehicle_does(heading_deg, forward_m, starboard_m):
    """Forward (up the wall) slides the seams down the image; turned 30 deg, a sideways step moves them too."""
    cam = camera()
    pipe = EdgePipeline()
    s0, env = on_wall(heading_deg=heading_deg)
    f0 = cam.sample(s0, env)
    first = pipe.process(f0).value
    step = s0.R[:, 0] * forward_m + s0.R[:, 1] * starboard_m  # in the plate: body x and y
    p1 = s0.position + step
    s1, _ = on_wall(y=0.6 + step[1], z=6.0 + step[2], heading_deg=heading_deg, t=0.1)
    assert np.allclose(s1.position[1:], p1[1:])
    f1 = cam.sample(s1, env)
    second = pipe.process(f1)
    # the seam that was the dominant line, and where the geometry says it went (the same seam: the move
    # is much smaller than the spacing)
    a0, d0 = nearest(expected_seams(cam, s0, f0), first["lateral_offset_px"])
    _, predicted = nearest([ad for ad in expected_seams(cam, s1, f1) if abs(axial(ad[0] - a0)) < 0.1], d0)
    centre0, centre1 = cam.pose(s0)[0], cam.pose(s1)[0]
    detected = min(second.lines, key=lambda ln: abs(ln.offset - predicted)).offset
    shift = detected - first["lateral_offset_px"]
    expected_shift = predicted - d0
    assert abs(expected_shift) > 3.0  # the test moves the line visibly
    assert math.copysign(1.0, shift) == math.copysign(1.0, expected_shift)
    assert shift == pytest.approx(expected_shift, abs=2.5)
    if forward_m > 0.0:
        assert centre1[2] < centre0[2] and shift > 0.0  # up the wall: the seams go down the image
    assert second.value["coherence"] > 0.8  # a few centimetres in 0.1 s is a plausible move


# -- confidence ------------------------------------------------------------------------------------

def forward(distance, ntu, faults=(), t=0.0):
    """A free-swimming vehicle facing the wall at ``distance``, the camera along body x."""
    env = Environment(hull=HULL)
    cam = build_sensors([Camera(CameraParams(texture=HullTexture(seam_spacing_m=0.4, butt_spacing_m=0.0,
                                                                  welds=False, fouling_fraction=0.05),
                                             turbidity_ntu=ntu))], {}, list(faults), np.random.default_rng(7))[0]
    s = BODY.state(t, initial_state((PLATE_X - distance, 0.3, 5.0), (0.0, 0.0, 0.0)), env, {})
    return cam, s, env


def confidence(distance, ntu):
    cam, s, env = forward(distance, ntu)
    return EdgePipeline().process(cam.sample(s, env))


def test_confidence_high_on_a_clean_plate_and_lower_with_turbidity_and_distance():
    clean = confidence(1.0, 0.2)
    assert clean.valid and clean.confidence > 0.9
    assert clean.factors["lighting"] == 1.0 and clean.factors["parallel"] > 0.99
    turbid = confidence(1.0, 4.0)
    far = confidence(3.0, 1.0)
    for worse in (turbid, far):
        assert worse.valid and worse.value["count"] > 0  # the seams are still found ...
        assert worse.value["contrast"] < 0.5 * clean.value["contrast"]  # ... through the veil of backscatter
        assert worse.confidence < clean.confidence - 0.1
    assert far.confidence < confidence(2.0, 1.0).confidence < confidence(1.0, 1.0).confidence
    lost = confidence(2.0, 8.0)  # the seams drown in the veil
    assert not lost.valid and lost.reason == "no lines" and lost.confidence == 0.0


def test_dark_fault_gives_zero_confidence_and_too_dark():
    cam, s, env = forward(1.5, 1.0, [Fault("camera", "dark", 1.0, 2.0)])
    pipe = EdgePipeline()
    results = []
    for t in (0.0, 0.5, 1.0, 1.5, 2.0, 2.5):
        s.t = t
        results.append(pipe.process(cam.sample(s, env)))
    lit, dark, relit = results[1], results[2:4], results[4:]
    assert lit.valid and lit.confidence > 0.9 and lit.value["coherence"] > 0.9
    for r in dark:
        assert not r.valid and r.reason == "too dark"
        assert r.confidence < 0.01 and r.value["brightness"] < 12.0
        assert r.value["lines"] == [] and r.value["dominant_angle"] is None
    assert relit[0].valid and relit[0].value["coherence"] is None  # nothing to compare with after a blackout
    assert relit[1].confidence > 0.9


def test_lamps_commanded_off_lower_the_lighting_factor():
    pipe = EdgePipeline()
    cam, s, env = forward(1.0, 0.2)
    frame = cam.sample(s, env)
    full = pipe.process(frame)
    pipe.reset()
    dim = pipe.process(frame.model_copy(update={"lights_level": 0.1}))
    pipe.reset()
    off = pipe.process(frame.model_copy(update={"lights_level": 0.0}))
    assert full.factors["lighting"] == 1.0
    assert 0.0 < dim.factors["lighting"] < 1.0 and dim.confidence < full.confidence
    assert not off.valid and off.reason == "too dark" and off.confidence == 0.0


def test_clutter_and_crossing_lines_lower_confidence():
    cam = camera()
    s, env = on_wall()
    img = cam.render(s, env)
    clean = EdgePipeline().evaluate(img, 0.0, 159.5, 119.5)
    rng = np.random.default_rng(3)
    cluttered = img.copy()
    for _ in range(150):  # scratches in every direction
        x1, x2 = rng.integers(0, 320, 2)
        y1, y2 = rng.integers(0, 240, 2)
        cv2.line(cluttered, (int(x1), int(y1)), (int(x2), int(y2)), 20, 2)
    messy = EdgePipeline().evaluate(cluttered, 0.0, 159.5, 119.5)
    assert messy.segments > CameraEdgesParams().max_segments
    assert messy.factors["count"] < 0.7 and messy.factors["parallel"] < 0.7
    assert messy.confidence < 0.5 * clean.confidence
    blank = EdgePipeline().evaluate(camera(texture=HullTexture(seam_spacing_m=0.0, butt_spacing_m=0.0,
                                                               welds=False)).render(s, env), 0.0, 159.5, 119.5)
    assert not blank.valid and blank.reason == "no lines" and blank.confidence == 0.0


# -- temporal coherence ---------------------------------------------------------------------------

def test_coherence_high_when_moving_slowly_low_for_an_inconsistent_jump():
    cam = camera()
    pipe = EdgePipeline()
    out = []
    for k in range(12):  # climbing at 5 cm/s, 10 Hz
        s, env = on_wall(z=6.0 - 0.005 * k, t=0.1 * k)
        out.append(pipe.process(cam.sample(s, env)))
    assert out[0].value["coherence"] is None and "coherence" not in out[0].factors
    steady = [r.value["coherence"] for r in out[1:]]
    assert min(steady) > 0.9
    assert min(r.confidence for r in out) > 0.85
    # 0.1 s later the seams are turned by 25 deg: no crawler turns at 4 rad/s
    s, env = on_wall(z=6.0 - 0.005 * 12, heading_deg=25.0, t=1.2)
    jump = pipe.process(cam.sample(s, env))
    assert jump.valid and jump.value["coherence"] < 0.05
    assert jump.confidence < 0.1
    # the same change over 1.5 s is a plausible turn
    pipe2 = EdgePipeline()
    s_a, _ = on_wall(z=6.0, t=0.0)
    pipe2.process(cam.sample(s_a, env))
    s_b, _ = on_wall(z=6.0, heading_deg=25.0, t=1.5)
    slow_turn = pipe2.process(cam.sample(s_b, env))
    assert slow_turn.value["coherence"] > 0.5


def test_a_vertical_butt_stays_coherent_across_the_angle_fold():
    """A butt straight ahead is vertical: its angle flips between -pi/2 and pi/2, its offset's sign with it."""
    cam = camera(texture=HullTexture(seam_spacing_m=0.0, butt_spacing_m=4.0, welds=False, fouling_fraction=0.05))
    pipe = EdgePipeline()
    out = []
    for k in range(20):
        s, env = on_wall(y=0.0, z=6.0 - 0.01 * k, t=0.1 * k)
        out.append(pipe.process(cam.sample(s, env)).value)
    angles = [v["dominant_angle"] for v in out]
    assert all(abs(abs(a) - math.pi / 2) < math.radians(2.0) for a in angles)
    assert min(angles) < 0.0 < max(angles)  # the fold was crossed
    assert all(abs(v["lateral_offset_px"]) < 4.0 for v in out)  # the butt at y = 0 runs through the centre
    assert min(v["coherence"] for v in out[1:]) > 0.9


# -- the value, the parameters, the plug-in -----------------------------------------------------

def test_value_is_json_with_the_documented_keys():
    cam = camera()
    s, env = on_wall()
    r = EdgePipeline().process(cam.sample(s, env))
    v = json.loads(json.dumps(r.value))
    assert set(v) == {"lines", "angles", "count", "dominant_angle", "lateral_offset_px", "contrast", "brightness",
                      "coherence"}
    assert v["count"] == len(v["lines"]) == len(v["angles"]) <= CameraEdgesParams().max_lines
    assert all(len(seg) == 4 for seg in v["lines"])
    assert all(-math.pi / 2 <= a < math.pi / 2 for a in v["angles"])
    assert v["dominant_angle"] == v["angles"][0] and 0.0 < v["brightness"] < 255.0


def test_parameters_are_checked():
    with pytest.raises(ValidationError):
        CameraEdgesParams(canny_k=0.0)
    with pytest.raises(ValidationError):
        CameraEdgesParams(cany_k=3.0)  # a typo is an error
    with pytest.raises(ValidationError, match="unknown confidence factors"):
        CameraEdgesParams(weights={"lighting": 1.0, "sharpness": 1.0})
    with pytest.raises(ValidationError, match="dark_dn < lit_dn"):
        CameraEdgesParams(dark_dn=50.0, lit_dn=40.0)
    # weight 0 leaves a factor out
    cam = camera()
    s, env = on_wall()
    img = cam.render(s, env)
    cluttered = img.copy()
    cluttered[:, ::6] = 0  # a comb of vertical lines crossing the seams
    full = EdgePipeline().evaluate(cluttered, 0.0, 159.5, 119.5)
    blind = EdgePipeline(CameraEdgesParams(weights={"lighting": 1.0, "contrast": 1.0, "count": 0.0,
                                                    "parallel": 0.0})).evaluate(cluttered, 0.0, 159.5, 119.5)
    assert blind.confidence >= full.confidence


def test_registered_as_a_perception_plugin(registry):
    plug = registry.get("agents", "camera-edges")
    assert plug is not None and plug.obj is CameraEdges
    assert CameraEdges.kinds == ("hull_edges",) and CameraEdges.sensor == "camera"
    assert 1e-4 < CameraEdges.cost_s < 5e-3


# -- on the real runtime --------------------------------------------------------------------------

class EdgeCollector(Agent):
    """Keeps the hull_edges representations, the truth and the process reports."""

    loop = "event"
    reps: ClassVar[list[Representation]] = []
    truth: ClassVar[list[Truth]] = []
    reports: ClassVar[list[ProcessReport]] = []

    async def setup(self) -> None:
        self.sub = self.ctx.subscribe("rep/hull_edges/camera-edges", Representation, maxlen=1000)
        self.ctx.subscribe("truth", Truth, callback=lambda _k, m: EdgeCollector.truth.append(m))
        self.ctx.subscribe("process/camera-edges", ProcessReport,
                           callback=lambda _k, m: EdgeCollector.reports.append(m))

    async def run(self) -> None:
        async for _key, rep in self.sub:
            EdgeCollector.reps.append(rep)


def climb_mission(until: float) -> Mission:
    return Mission.model_validate({
        "name": "hull-edges",
        "vehicle": {
            "type": "searazor", "name": "crawler1",
            "params": {"initial": {"position": [PLATE_X, 0.6, 6.0]}, "thrust": 0.0,
                       "sensors": {"camera": {"rate_hz": 10.0, "texture": SEAMS.model_dump()}}},
            "faults": [{"sensor": "camera", "type": "dark", "start": 4.0, "end": 4.5}],
        },
        "environment": {"seed": 3, "hull": {"inclination_deg": 90, "origin": [PLATE_X, 0.0, 0.0]}},
        "clock": {"until": until},
        "agents": [
            {"type": "constant-commands", "params": {
                "commands": {"wheel_left_torque_nm": 0.0, "wheel_right_torque_nm": 0.0, "thruster_angle_rad": 0.0},
                "steps": [{"at": 1.0, "commands": {"wheel_left_torque_nm": 0.2, "wheel_right_torque_nm": 0.2}}]}},
            {"type": "depth-from-pressure"},
            {"type": "camera-edges"},
            {"type": "edge-collector"},
        ],
    })


@pytest.mark.mission
def test_hull_edges_on_the_runtime_follow_the_climb():
    reg = Registry.from_entry_points()
    reg.register("agents", "edge-collector", EdgeCollector)
    EdgeCollector.reps, EdgeCollector.truth, EdgeCollector.reports = [], [], []
    until = 6.0
    result = asyncio.run(Runtime(climb_mission(until), reg, listen=["tcp/127.0.0.1:0"]).run())
    assert result.status == "succeeded", result.reasons
    reps, truth = EdgeCollector.reps, {round(m.t, 6): m for m in EdgeCollector.truth}
    assert len(reps) >= 10 * until - 1  # every 10 Hz frame became a representation
    assert all(r.kind == "hull_edges" and r.source == "camera-edges" for r in reps)

    cam = camera()  # the same camera, to project the seams from the true pose
    frame_like = type("F", (), {})()
    frame_like.fx = frame_like.fy = 0.5 * 320 / math.tan(math.radians(35.0))
    frame_like.cx, frame_like.cy, frame_like.height = 159.5, 119.5, 240
    env = Environment(hull=HULL)
    checked = 0
    for r in reps:
        dark = 4.0 <= r.stamp < 4.5
        if dark:
            assert not r.valid and r.reason == "too dark" and r.confidence < 0.01
            continue
        assert r.valid, (r.stamp, r.reason)
        assert r.context.stamp == r.stamp and r.context.depth is not None
        tr = truth[round(r.stamp, 6)]
        assert r.context.depth == pytest.approx(tr.eta[2], abs=0.2)
        s = BODY.state(r.stamp, initial_state(tr.eta[0:3], tr.eta[3:6]), env, {})
        seams = expected_seams(cam, s, frame_like)
        v = r.value
        a_e, d_e = nearest(seams, v["lateral_offset_px"])
        assert math.degrees(abs(axial(v["dominant_angle"] - a_e))) < 2.0, r.stamp
        assert v["lateral_offset_px"] == pytest.approx(d_e, abs=5.0), r.stamp
        checked += 1
    assert checked >= 50
    lit = [r for r in reps if r.valid]
    assert np.median([r.confidence for r in lit]) > 0.85
    coherent = [r.value["coherence"] for r in lit if r.value["coherence"] is not None]
    assert len(coherent) >= 45 and np.median(coherent) > 0.85
    # it climbed: the depth fell and the seams went down the image (offsets of the tracked lines grew)
    assert EdgeCollector.truth[-1].eta[2] < 5.2
    report = EdgeCollector.reports[-1]
    assert report.cost_s == CameraEdges.cost_s and report.processed == 10
    assert report.load == pytest.approx(10 * CameraEdges.cost_s, rel=0.01)
