"""Benchmark of the camera-edges perception pipeline: processing time per frame on one core.

Frames are rendered beforehand by :class:`vehicles.sensors.camera.Camera`
(the Searazor's camera, JPEG as the plant publishes them) from a moving pose:
the crawler climbs a vertical plate with seams, butts and welds at 0.2 m/s,
weaving +-15 deg about the plate normal, 10 Hz. Each frame is then timed
through what :class:`agents.perception.camera_edges.CameraEdges` (through :class:`agents.perception.edge_pipeline.EdgePipeline`) does per
sample:

- decode: ``CameraFrame.decode`` (base64 + JPEG);
- detect + build value: blur, variance-stabilising LUT, Sobel, Canny with
  adaptive thresholds, ``HoughLinesP``, merging, the evaluation factors, the
  value dict and the validated ``Representation`` message (not its publication).

Figures: median and p90 per frame (ms) at 320x240 and 640x480, and the load
of a 10 Hz camera (median x 10 Hz, in % of one core). Goal: under 5 ms per
320x240 frame, i.e. a 10 Hz camera under 5 % of a core. The process is pinned
to one core (``os.sched_setaffinity(0, {0})``).

Usage::

    python bench/bench_perception.py [--quick] [--json FILE] [--core N]
"""

from __future__ import annotations

import gc
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, machine, median, pin, quantile, table, write_json  # noqa: E402

from agents.perception.camera_edges import CameraEdges  # noqa: E402
from agents.perception.edge_pipeline import EdgePipeline  # noqa: E402
from eaauvs import AcquisitionContext, Representation  # noqa: E402
from eaauvs._environment import Environment, PlateHull  # noqa: E402
from eaauvs._rigid_body import RigidBody  # noqa: E402
from vehicles.searazor import SearazorParams, searazor_initial_state  # noqa: E402
from eaauvs._sensor import build_sensors  # noqa: E402
from vehicles.sensors.camera import Camera, CameraParams, HullTexture  # noqa: E402

GOAL_MS = 5.0  # per 320x240 frame, one core
CAMERA_HZ = 10.0
SIZES = ((320, 240), (640, 480))
PLATE = PlateHull(math.pi / 2, (2.0, 0.0, 0.0))
TEXTURE = HullTexture(seam_spacing_m=0.3, butt_spacing_m=1.2, welds=True, fouling_fraction=0.1)
BODY = RigidBody(50.0, (0.0, 0.0, 0.02), np.diag((1.0, 5.0, 5.0)), np.diag((5.0, 40.0, 40.0, 0.5, 5.0, 5.0)))


def render_frames(width: int, height: int, n: int) -> list[Any]:
    """n CameraFrames of the crawler climbing and weaving at 10 Hz."""
    env = Environment(hull=PLATE)
    cam = build_sensors([Camera(CameraParams(width=width, height=height, position_body_m=(0.2, 0.0, -0.12),
                                             direction_body=(1.0, 0.0, 1.0), texture=TEXTURE))],
                        {}, [], np.random.default_rng(1))[0]
    frames = []
    for k in range(n):
        t = k / CAMERA_HZ
        heading = 15.0 * math.sin(2.0 * math.pi * t / 8.0)
        p = SearazorParams(initial={"position": (2.0, 0.3 + 0.02 * t, 8.0 - 0.2 * t)}, initial_heading_deg=heading)
        frames.append(cam.sample(BODY.state(t, searazor_initial_state(p, env), env, {}), env))
    return frames


def time_frames(frames: list[Any]) -> dict[str, Any]:
    pipe = EdgePipeline()
    for f in frames[:10]:  # warm up OpenCV's buffers and the LUT
        pipe.process(f)
    pipe.reset()
    total, decode, valid, lines = [], [], 0, 0
    gc.collect()
    gc.disable()
    try:
        for f in frames:
            t0 = time.perf_counter()
            img = f.decode()
            t1 = time.perf_counter()
            r = pipe.evaluate(img, f.t, f.cx, f.cy, f.lights_level)
            Representation(kind="hull_edges", source="camera-edges", stamp=f.t, seq=0, value=r.value,
                           confidence=r.confidence, context=AcquisitionContext(stamp=f.t), valid=r.valid,
                           reason=r.reason)
            t2 = time.perf_counter()
            total.append((t2 - t0) * 1e3)
            decode.append((t1 - t0) * 1e3)
            valid += r.valid
            lines += r.value["count"]
    finally:
        gc.enable()
    med = median(total)
    return {"frames": len(frames), "median_ms": med, "p90_ms": quantile(total, 0.9), "max_ms": max(total),
            "decode_median_ms": median(decode), "load_10hz_percent": med * 1e-3 * CAMERA_HZ * 100.0,
            "load_10hz_p90_percent": quantile(total, 0.9) * 1e-3 * CAMERA_HZ * 100.0,
            "valid_fraction": valid / len(frames), "mean_lines": lines / len(frames)}


def main(argv: list[str] | None = None) -> int:
    ap = bench_parser(__doc__, "60 frames per size instead of 300")
    args = ap.parse_args(argv)
    core = pin(args.core)
    n = 60 if args.quick else 300
    results: dict[str, Any] = {}
    rows = []
    for w, h in SIZES:
        t0 = time.perf_counter()
        frames = render_frames(w, h, n)
        render_s = time.perf_counter() - t0
        r = time_frames(frames)
        r["render_s"] = render_s
        results[f"{w}x{h}"] = r
        rows.append((f"{w}x{h}", r["frames"], r["median_ms"], r["p90_ms"], r["decode_median_ms"],
                     r["load_10hz_percent"], r["valid_fraction"], r["mean_lines"]))
    print(f"camera-edges pipeline per frame, one core (core {core}), declared cost_s = "
          f"{CameraEdges.cost_s * 1e3:.2f} ms\n")
    print(table(["size", "frames", "median ms", "p90 ms", "decode ms", "load @10 Hz %", "valid", "lines"], rows))
    small = results["320x240"]
    ok = small["median_ms"] < GOAL_MS
    print(f"\ngoal: < {GOAL_MS:g} ms per 320x240 frame (< {GOAL_MS * CAMERA_HZ / 10:g} % of a core at 10 Hz): "
          f"{'met' if ok else 'NOT met'} ({small['median_ms']:.2f} ms, {small['load_10hz_percent']:.1f} %)")
    write_json(args.json, {"benchmark": "perception", "machine": machine(), "core": core, "goal_ms": GOAL_MS,
                           "camera_hz": CAMERA_HZ, "declared_cost_s": CameraEdges.cost_s, "results": results,
                           "goal_met": ok})
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
