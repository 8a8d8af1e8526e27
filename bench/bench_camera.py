"""Benchmark of the simulated camera: what one 320x240 frame costs the plant.

Rows, on one pinned core, the Searazor's camera (:class:`vehicles.sensors.camera.Camera`, default
parameters) 1.5 m off a flat painted wall (``PlateHull``), slightly rolled, pitched and turned:

- render: ``Camera.render`` (the ray-plane intersection, the texture lookup, the veil and the noise);
- frame: ``Camera.measure`` (render, JPEG and the validated ``CameraFrame`` message).

Figures: the median over rounds of the mean per frame (ms). Goal: render under 10 ms, so that a 10 Hz
camera costs the plant under 10 % of a core.

Usage::

    python bench/bench_camera.py [--quick] [--json FILE] [--core N]
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, machine, median, pin, table, write_json  # noqa: E402

from eaauvs._environment import Environment, PlateHull  # noqa: E402
from eaauvs._rigid_body import RigidBody, initial_state  # noqa: E402
from eaauvs._sensor import build_sensors  # noqa: E402
from vehicles.sensors.camera import Camera  # noqa: E402

BODY = RigidBody(50.0, (0.0, 0.0, 0.02), np.diag((1.0, 5.0, 5.0)), np.diag((5.0, 40.0, 40.0, 0.5, 5.0, 5.0)))


def per_frame_ms(f, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t0) / n * 1e3


def main() -> None:
    args = bench_parser(__doc__).parse_args()
    core = pin(args.core)
    rounds, n = (3, 30) if args.quick else (9, 100)
    env = Environment(hull=PlateHull(math.pi / 2))  # the plane x = 0, facing south
    cam = build_sensors([Camera()], {}, [], np.random.default_rng(7))[0]
    s = BODY.state(0.0, initial_state((-1.5, 0.3, 5.0), (0.05, 0.1, 0.2), (0.0,) * 6), env, {})
    cam.render(s, env)  # the texture is built once
    render, frame = [], []
    for _ in range(rounds):
        render.append(per_frame_ms(lambda: cam.render(s, env), n))
        frame.append(per_frame_ms(lambda: cam.measure(s, env), n))
    rows = [("render", median(render)), ("render + JPEG + message", median(frame))]
    print(table(["camera 320x240", "ms per frame"], rows))
    write_json(args.json, {"machine": machine(), "core": core, "ms_per_frame": dict(rows)})


if __name__ == "__main__":
    main()
