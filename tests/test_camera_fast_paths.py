"""The camera's and the camera-edges agent's compiled passes give what the plain numpy and OpenCV code gives, to the bit.

The camera's per-pixel passes (``vehicles.sensors.camera``: ``_ranges``, ``_lit``,
``_expose``) are checked against numpy's float32 sequence of the same
operations; the edge pipeline's (``agents.perception.edge_pipeline``) gradient
level, edge contrast and brightness against the OpenCV and numpy expressions
they replace, on frames rendered by the Searazor's camera: lit, turbid, dark; the
agent's acquisition context (built by ``make_context``) against pydantic's.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from agents.perception.camera_edges import CameraEdges
from agents.perception.edge_pipeline import EPS_DN, EdgePipeline, _edge_contrasts, _gradient_level
from eaauvs import AcquisitionContext
from eaauvs._environment import Environment, PlateHull
from eaauvs._rigid_body import RigidBody
from vehicles.searazor import SearazorParams, searazor_initial_state
from eaauvs._sensor import build_sensors
from vehicles.sensors.camera import Camera, CameraParams, _expose, _lit, _ranges

F = np.float32
BODY = RigidBody(12.0, (0.15, 0.0, 0.0), np.diag((0.15, 0.17, 0.3)), np.diag((2.0, 5.0, 10.0, 0.05, 0.3, 0.1)))
HULL = PlateHull(math.pi / 2, (2.0, 0.0, 0.0))


def test_ranges_lit_and_expose_equal_numpys_float32_sequence() -> None:
    rng = np.random.default_rng(3)
    h, w = 48, 64
    x = rng.uniform(-0.7, 0.7, (1, w)).astype(F)
    y = rng.uniform(-0.5, 0.5, (h, 1)).astype(F)
    norm = np.sqrt(x**2 + y**2 + F(1.0)).astype(F)
    a, b, d0, eps, height, max_range, far, m2c = F(0.3), F(-0.9), F(0.05), F(1e-6), F(0.21), F(3.0), F(1e6), F(-0.6)
    r, two_way = np.empty((h, w), F), np.empty((h, w), F)
    _ranges(x, y, norm, a, b, d0, eps, height, max_range, far, m2c, r, two_way)
    den = np.maximum(x * a + y * b + d0, eps)
    r_np = norm * height / den
    r_np[r_np > max_range] = far
    assert (r_np == far).any() and (den == eps).any()  # both clamps are exercised
    assert np.array_equal(r, r_np) and np.array_equal(two_way, r_np * m2c)

    e = np.exp(two_way)
    albedo = rng.integers(0, 256, (h, w), dtype=np.uint8)
    spot = rng.uniform(0.2, 1.0, (h, w)).astype(F)
    h255, neg_b, back, lamp = F(0.21 / 255.0), F(-0.02), F(0.02), F(0.8)
    light = np.empty((h, w), F)
    _lit(albedo, r, e, h255, neg_b, back, spot, lamp, light)
    light_np = (albedo.astype(F) * (h255 / (r * r * r) * e) + (e * neg_b + back)) * spot * lamp
    assert np.array_equal(light, light_np)

    noise = (4.0 * rng.standard_normal((h, w))).astype(F)
    gain, shot, floor2, add = F(900.0), F(0.1), F(4.0), F(0.5)
    img = np.empty((h, w), np.uint8)
    _expose(light, gain, shot, floor2, noise, add, img)
    sg = light * gain
    dn = np.sqrt(sg * shot + floor2) * noise + sg + add
    assert np.array_equal(img, np.clip(dn, F(0.0), F(255.0)).astype(np.uint8))
    assert img.min() == 0 and img.max() == 255  # both clips are exercised


def frames() -> list[np.ndarray]:
    """The Searazor's camera on hull-inspection's wall (its weld at east 2 m, a seam at 5 m deep): clean water,
    turbid water, lamps off; the JPEG round trip, as sent."""
    env = Environment(hull=HULL)
    out = []
    for k, params in enumerate(({}, {"turbidity_ntu": 8.0}, {"lights": 0.0})):
        cam = build_sensors([Camera(CameraParams(position_body_m=(0.2, 0.0, -0.12), direction_body=(1.0, 0.0, 1.0),
                                                 **params))], {}, [], np.random.default_rng(k))[0]
        for i, (y, z, heading) in enumerate(((2.04, 6.0, 4.0), (1.98, 5.3, -20.0), (2.1, 5.1, 35.0))):
            p = SearazorParams(initial={"position": (2.0, y, z)}, initial_heading_deg=heading)  # near the weld
            s = BODY.state(0.1 * i, searazor_initial_state(p, env), env, {})
            out.append(cam.measure(s, env).decode())
    return out


@pytest.fixture(scope="module")
def images() -> list[np.ndarray]:
    return frames()


def test_gradient_level_is_the_median_of_the_saturated_gradient_sum(images: list[np.ndarray]) -> None:
    rng = np.random.default_rng(5)
    extreme = rng.integers(-32768, 32768, (2, 40, 50)).astype(np.int16)  # the saturations at 255, |-32768|
    pairs = [(cv2.Sobel(im, cv2.CV_16S, 1, 0, ksize=3), cv2.Sobel(im, cv2.CV_16S, 0, 1, ksize=3)) for im in images]
    for dx, dy in [*pairs, (extreme[0], extreme[1]), (extreme[0][:1, :1], extreme[1][:1, :1])]:
        a = cv2.add(cv2.convertScaleAbs(dx), cv2.convertScaleAbs(dy))
        hist = cv2.calcHist([a], [0], None, [256], [0, 256]).ravel()
        expected = float(np.searchsorted(np.cumsum(hist), 0.5 * a.size))
        assert _gradient_level(dx, dy, np.empty(dx.size, np.uint8)) == expected


def test_edge_contrast_and_brightness_are_numpys(images: list[np.ndarray]) -> None:
    pipe = EdgePipeline()
    for img in images:
        blur = cv2.GaussianBlur(img, (7, 7), 1.2)
        edges = cv2.Canny(blur, 20, 50)
        pts = cv2.findNonZero(edges[1:-1, 1:-1])
        out = np.empty(img.size, np.float32)
        n = _edge_contrasts(edges, blur, np.float32(EPS_DN), out)
        if pts is None:
            assert n == 0
        else:
            pts = pts.reshape(-1, 2) + 1
            xs, ys = pts[:, 0], pts[:, 1]
            gx = blur[ys, xs + 1].astype(np.float32) - blur[ys, xs - 1]
            gy = blur[ys + 1, xs].astype(np.float32) - blur[ys - 1, xs]
            values = 0.5 * np.hypot(gx, gy) / (blur[ys, xs] + np.float32(EPS_DN))
            assert np.array_equal(out[:n], values)
            assert float(np.mean(out[:n])) == float(np.mean(values))
        r = pipe.evaluate(img, 0.0, 159.5, 119.5)
        assert r.value["brightness"] == round(float(img.mean()), 2)
        assert r.factors["lighting"] == pipe.lighting(float(img.mean()), 1.0)
    assert any(pipe.evaluate(img, 0.0, 159.5, 119.5).valid for img in images)
    assert not pipe.evaluate(images[-1], 0.0, 159.5, 119.5).valid  # the dark frames


def contrasts_reference(edges: np.ndarray, blur: np.ndarray) -> np.ndarray:
    """The edge contrasts as plain numpy computes them: findNonZero's pixels off the border, in its order."""
    pts = cv2.findNonZero(edges[1:-1, 1:-1]) if min(edges.shape) > 2 else None
    if pts is None:
        return np.empty(0, np.float32)
    pts = pts.reshape(-1, 2) + 1
    xs, ys = pts[:, 0], pts[:, 1]
    gx = blur[ys, xs + 1].astype(np.float32) - blur[ys, xs - 1]
    gy = blur[ys + 1, xs].astype(np.float32) - blur[ys - 1, xs]
    return 0.5 * np.hypot(gx, gy) / (blur[ys, xs] + np.float32(EPS_DN))


@pytest.mark.parametrize("shape", [(240, 320), (5, 7), (13, 11), (3, 3), (2, 9), (1, 1), (9, 8), (7, 17)])
def test_edge_contrasts_word_scan_on_any_shape(shape: tuple[int, int]) -> None:
    """The 8-pixel word scan: sizes not a multiple of 8 (a tail), words wrapping from one row to the next, edge
    pixels on every border (left out), dense and sparse edges."""
    rng = np.random.default_rng(sum(shape))
    for density in (0.0, 0.02, 0.3, 1.0):
        edges = np.where(rng.random(shape) < density, 255, 0).astype(np.uint8)
        blur = rng.integers(0, 256, shape, dtype=np.uint8)
        out = np.full(edges.size + 1, np.nan, np.float32)
        n = _edge_contrasts(edges, blur, np.float32(EPS_DN), out)
        expected = contrasts_reference(edges, blur)
        assert n == expected.size and np.array_equal(out[:n], expected)
        assert np.isnan(out[n:]).all()  # nothing written beyond


def test_context_is_pydantics() -> None:
    """CameraEdges._context builds with make_context what AcquisitionContext(...) validates, for each source of
    position, attitude and depth (and none)."""
    from types import SimpleNamespace

    def rep(value: dict, stamp: float = 1.0, **context: object) -> SimpleNamespace:
        return SimpleNamespace(value=value, stamp=stamp, context=AcquisitionContext(stamp=stamp, **context))

    cases = [  # (the latest representations by kind, the context expected)
        ({}, {}),
        ({"navigation": rep({"position": [1.0, 2.0, 3.0]})}, {"position": (1.0, 2.0, 3.0), "depth": 3.0}),
        ({"navigation": rep({}, position=(1.0, 2.0, 3.5), attitude=(0.1, 0.2, 0.3), depth=3.4)},
         {"position": (1.0, 2.0, 3.5), "attitude": (0.1, 0.2, 0.3), "depth": 3.4}),
        ({"navigation": rep({"position": [1.0, 2.0, 3.0]}), "attitude": rep({"phi": 0.1, "theta": 0.2, "psi": 0.3}),
          "depth": rep({"depth": 4.25})}, {"position": (1.0, 2.0, 3.0), "attitude": (0.1, 0.2, 0.3), "depth": 4.25}),
        ({"attitude": rep({"phi": 0.1}, attitude=(0.0, 0.1, 0.2)), "depth": rep({"depth": None}, depth=2.0)},
         {"attitude": (0.0, 0.1, 0.2), "depth": 2.0}),
        ({"navigation": rep({"position": [1.0, 2.0, 3.0]}, stamp=-5.0)}, {}),  # too old: not attached
    ]
    agent = CameraEdges.__new__(CameraEdges)
    agent.params = CameraEdges.Params()
    for latest, expected in cases:
        reps = SimpleNamespace(latest=lambda kind, valid_only, latest=latest: latest.get(kind))
        agent.ctx = SimpleNamespace(reps=reps)  # type: ignore[assignment]
        ctx = agent._context(1.25)
        validated = AcquisitionContext(stamp=1.25, **expected)
        assert type(ctx) is AcquisitionContext and ctx == validated
        assert ctx.model_dump_json() == validated.model_dump_json()
