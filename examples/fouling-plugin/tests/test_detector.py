"""The fouling pipeline on synthetic frames: a lamp-lit plate, a weld, a grainy patch, a dark frame, noise.

The frames are made here with numpy and OpenCV, so the expected coverage is
known exactly: the patch's pixels over the lit pixels.
"""

from __future__ import annotations

import numpy as np
import pytest

from fouling_plugin import FoulingDetector, FoulingDetectorParams, FoulingPipeline

W, H = 320, 240
rng = np.random.default_rng(3)


def plate(noise_dn: float = 2.0, weld: bool = False, patch: tuple[float, float, float] | None = None,
          lamp: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(image, patch mask): paint of albedo 0.6 under a spotlight, plus a weld's crest and shadow and a
    disc of fouling (albedo 0.3, grain 35 %) centred at (x, y) px of radius r px."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    spot = np.exp(-np.log(2.0) * (((x - W / 2) ** 2 + (y - H / 2) ** 2) / (0.6 * W) ** 2))
    albedo = np.full((H, W), 0.6, np.float32)
    if weld:
        albedo[:, 150:156] *= 1.7
        albedo[:, 156:162] *= 0.35
    inside = np.zeros((H, W), bool)
    if patch is not None:
        cx, cy, r = patch
        inside = (x - cx) ** 2 + (y - cy) ** 2 <= r * r
        grain = rng.standard_normal((H // 3 + 1, W // 3 + 1)).repeat(3, 0).repeat(3, 1)[:H, :W]
        albedo[inside] = (0.3 * (1.0 + 0.35 * grain))[inside]
    signal = 255.0 * 0.75 * lamp * spot * albedo
    img = np.clip(signal + rng.normal(0.0, 1.0, (H, W)) * np.sqrt(noise_dn**2 + 0.1 * signal) + 3.5, 0, 255)
    return img.astype(np.uint8), inside


def test_a_clean_plate_has_no_fouling_and_a_confident_verdict():
    pipe = FoulingPipeline()
    img, _ = plate()
    pipe.evaluate(img)
    r = pipe.evaluate(img)
    assert r.value["coverage"] == 0.0 and r.value["patches"] == 0
    assert r.value["lit_frac"] > 0.9 and r.confidence > 0.8


def test_a_weld_is_a_line_not_fouling():
    r = FoulingPipeline().evaluate(plate(weld=True)[0])
    assert r.value["coverage"] == 0.0 and r.value["c_clean"] > 0.8


def test_a_patch_is_found_where_it_is_with_its_area():
    img, inside = plate(weld=True, patch=(220.0, 110.0, 45.0))
    pipe = FoulingPipeline()
    pipe.evaluate(img)
    r = pipe.evaluate(img)
    v = r.value
    assert v["patches"] == 1
    lit = 1.0  # every pixel of this frame is lit
    assert v["coverage"] == pytest.approx(inside.mean() / lit, rel=0.15)
    assert v["centroid_x_frac"] == pytest.approx(220.0 / W, abs=0.02)
    assert v["centroid_y_frac"] == pytest.approx(110.0 / H, abs=0.02)
    overlap = (r.mask > 0) & inside
    assert overlap.sum() / inside.sum() > 0.85 and overlap.sum() / (r.mask > 0).sum() > 0.85
    assert r.confidence > 0.5


def test_a_dark_frame_says_nothing_and_earns_no_confidence():
    r = FoulingPipeline().evaluate(plate(lamp=0.0, patch=(160.0, 120.0, 50.0))[0])
    assert r.value["lit_frac"] == 0.0 and r.value["coverage"] == 0.0 and r.confidence == 0.0


def test_noise_that_nears_the_threshold_lowers_the_confidence():
    quiet, noisy = FoulingPipeline(), FoulingPipeline()
    for _ in range(2):
        rq = quiet.evaluate(plate(noise_dn=2.0)[0])
        rn = noisy.evaluate(plate(noise_dn=9.0)[0])
    assert rn.value["c_clean"] < 0.5 * rq.value["c_clean"] and rn.confidence < 0.5 * rq.confidence


def test_a_coverage_that_jumps_between_frames_is_not_yet_trusted():
    pipe = FoulingPipeline()
    first = pipe.evaluate(plate()[0])
    assert first.value["c_track"] == 0.5  # no previous frame
    jump = pipe.evaluate(plate(patch=(160.0, 120.0, 80.0))[0])
    assert jump.value["coverage"] > 0.2 and jump.value["c_track"] < 0.05
    again = pipe.evaluate(plate(patch=(160.0, 120.0, 80.0))[0])
    assert again.value["c_track"] > 0.9 and again.confidence > 10 * jump.confidence


def test_the_agent_declares_what_it_reads_and_writes():
    assert FoulingDetector.kinds == ("fouling",) and FoulingDetector.sensor == "camera"
    assert FoulingDetectorParams().model_config["extra"] == "forbid"
