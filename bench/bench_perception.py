"""Benchmark of the perception: the camera-edges pipeline per frame, the estimation filters' kernels per call.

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

The filters (:mod:`agents.perception.filter_kernels`): one ``ahrs_sample``
call per IMU sample and one ``nav_tick`` per navigation tick, as the Ahrs and
Navigation agents make them, over a synthetic run (a rolling, pitching,
turning vehicle at 50 Hz; DVL at 5 Hz, depth at 10 Hz, odometry at 12.5 Hz). Figures: the median per call (µs) over rounds of 2000 calls. With
``--tree DIR`` the kernels of another checkout run the same inputs in the
same rounds, alternating: their outputs must be identical to the bit, and the
ratio of the medians is the comparison.

Usage::

    python bench/bench_perception.py [--quick] [--json FILE] [--core N] [--filters] [--tree DIR]
"""

from __future__ import annotations

import atexit
import gc
import importlib.util
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, machine, median, pin, quantile, table, write_json  # noqa: E402

from agents.perception import filter_kernels  # noqa: E402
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


FILTER_CALLS = 2000  # per round
IMU_DT = 0.02  # s: 50 Hz


def kernels_of(tree: Path) -> Any:
    """The filter kernels of another checkout (a module, or a package in newer trees), loaded from its files
    under a name of their own, so that both trees' kernels are in this process at once.

    Their numba caches go to a temporary directory, removed at exit, not beside the tree's files: a cache
    written there under this other module name would be found by the tree's own agents, which could not load it.
    """
    base = tree / "agents" / "perception"
    package = base / "filter_kernels" / "__init__.py"
    name = "tree_filter_kernels"
    if package.exists():
        spec = importlib.util.spec_from_file_location(name, package, submodule_search_locations=[str(package.parent)])
    else:
        spec = importlib.util.spec_from_file_location(name, base / "filter_kernels.py")
    if spec is None or spec.loader is None:
        raise SystemExit(f"no filter kernels in {tree}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    cache = tempfile.mkdtemp(prefix="bench-perception-numba-")
    atexit.register(shutil.rmtree, cache, True)
    previous, numba.config.CACHE_DIR = numba.config.CACHE_DIR, cache  # read as each kernel is decorated
    try:
        spec.loader.exec_module(module)
    finally:
        numba.config.CACHE_DIR = previous
    return module


def filter_inputs(n: int) -> tuple[list[tuple[float, ...]], list[tuple[Any, ...]]]:
    """n IMU samples (phi, theta, psi, gyro, specific force) and n navigation ticks' measurements of a vehicle
    rolling, pitching and turning at 10 m, with its sensors' noise, at 50 Hz."""
    rng = np.random.default_rng(7)
    imu, nav = [], []
    depth = 10.0
    for k in range(n):
        t = k * IMU_DT
        phi, theta, psi = 0.2 * math.sin(0.7 * t), 0.1 * math.sin(0.4 * t), math.remainder(0.05 * t, math.tau)
        p, q, r = 0.14 * math.cos(0.7 * t), 0.04 * math.cos(0.4 * t), 0.05
        noise = rng.normal(0.0, 1e-3, 9)
        imu.append((phi + noise[0], theta + noise[1], psi + noise[2], p + noise[3], q + noise[4], r + noise[5],
                    9.81 * math.sin(theta) + noise[6], -9.81 * math.sin(phi) + noise[7], -9.81 + noise[8]))
        u, v, w = 1.2 + 0.1 * math.sin(0.1 * t), 0.0, 0.0
        vn = rng.normal(0.0, 0.01, 3)
        nav.append((phi, theta, psi, k % 10 == 0, u + vn[0], v + vn[1], w + vn[2], 0.9, k % 4 == 0, u, 0.8,
                    k % 5 == 0, depth + rng.normal(0.0, 0.02), 0.05, 0.95))
        depth -= math.sin(theta) * u * IMU_DT  # the vertical speed of a surge along the pitched body
    return imu, nav


class FilterRun:
    """One tree's kernels on the inputs: the AHRS and the navigation filter, started as the agents start them."""

    def __init__(self, fk: Any) -> None:
        self.fk = fk
        self.ahrs_c = fk.ahrs_config(np.array((3e-4, 3e-4, 3e-3)), 1e-6, 14.16, 1e-3, 1e-4, 0.01, 0.05, 0.5, 9.81,
                                     5.0, 2.0, 5.0, 60.0, 10, 4 * 14.16)
        self.nav_c = fk.nav_config(0.1, 0.02, 9.0, 14.16, 0.01, 0.05, 0.02, 0.05, 2.0, None)
        self.restart()

    def restart(self) -> None:
        fk = self.fk
        self.ahrs_s, self.ahrs_w = np.zeros(fk.AHRS_STATE), np.zeros(fk.WORK)
        self.ahrs_s[fk.A_Q] = 1.0
        self.ahrs_s[fk.A_P:fk.A_P + 36] = np.eye(6).reshape(36)
        self.nav_s, self.nav_w = np.zeros(fk.NAV_STATE), np.zeros(fk.WORK)
        self.nav_s[fk.N_X + 2] = 10.0  # the depth's start
        self.nav_s[fk.N_P:fk.N_P + 36] = (0.25 * np.eye(6)).reshape(36)
        self.start, self.consecutive, self.nis_mean = True, 0, 3.0

    def ahrs(self, samples: list[tuple[float, ...]]) -> tuple[float, list[tuple[float, ...]]]:
        """The samples through ahrs_sample: (the time per call, s; the outputs)."""
        sample, s, c, w = self.fk.ahrs_sample, self.ahrs_s, self.ahrs_c, self.ahrs_w
        outs = []
        t0 = time.perf_counter()
        for x in samples:
            out = sample(s, c, w, self.start, 0.0 if self.start else IMU_DT, self.consecutive, *x, self.nis_mean)
            self.start, self.nis_mean = False, out[8]
            self.consecutive = self.consecutive + 1 if out[9] == 1 else 0
            outs.append(out)
        return (time.perf_counter() - t0) / len(samples), outs

    def nav(self, ticks: list[tuple[Any, ...]]) -> tuple[float, list[tuple[float, ...]]]:
        """The ticks through nav_tick: (the time per call, s; the outputs)."""
        tick, s, c, w = self.fk.nav_tick, self.nav_s, self.nav_c, self.nav_w
        outs = []
        t0 = time.perf_counter()
        for x in ticks:
            outs.append(tick(s, c, w, IMU_DT, *x))
        return (time.perf_counter() - t0) / len(ticks), outs


def time_filters(rounds: int, tree: Path | None) -> dict[str, Any]:
    """Per call medians (µs) of ahrs_sample and nav_tick over ``rounds`` rounds, for this tree and ``tree``."""
    runs = {"this tree": FilterRun(filter_kernels)}
    if tree is not None:
        runs[str(tree)] = FilterRun(kernels_of(tree))
    imu, nav = filter_inputs(FILTER_CALLS)
    for run in runs.values():  # compile (or load the cache), then start again
        run.ahrs(imu[:3])
        run.nav(nav[:3])
        run.restart()
    times: dict[str, dict[str, list[float]]] = {name: {"ahrs_sample": [], "nav_tick": []} for name in runs}
    outputs: dict[str, dict[str, list[Any]]] = {name: {"ahrs_sample": [], "nav_tick": []} for name in runs}
    gc.collect()
    gc.disable()
    try:
        for _ in range(rounds):
            for name, run in runs.items():
                for kernel, call, inputs in (("ahrs_sample", run.ahrs, imu), ("nav_tick", run.nav, nav)):
                    dt, outs = call(inputs)
                    times[name][kernel].append(dt * 1e6)
                    outputs[name][kernel].extend(outs)
    finally:
        gc.enable()
    results: dict[str, Any] = {name: {k: median(v) for k, v in t.items()} for name, t in times.items()}
    for name, run in runs.items():
        results[name]["file"] = run.fk.__file__
    if tree is not None:
        mine, other = outputs["this tree"], outputs[str(tree)]
        results["identical"] = {k: mine[k] == other[k] for k in mine}
        results["identical"]["states"] = all(
            np.array_equal(getattr(runs["this tree"], a), getattr(runs[str(tree)], a))
            for a in ("ahrs_s", "nav_s"))
        results["ratio"] = {k: median([a / b for a, b in zip(times["this tree"][k], times[str(tree)][k])])
                            for k in times["this tree"]}
    return results


def print_filters(results: dict[str, Any], core: int | None) -> None:
    print(f"\nfilter kernels per call, one core (core {core}), rounds of {FILTER_CALLS} calls\n")
    names = [n for n in results if n not in ("identical", "ratio")]
    rows = [(f"{n} ({results[n]['file']})", results[n]["ahrs_sample"], results[n]["nav_tick"]) for n in names]
    if "ratio" in results:
        rows.append(("ratio (this / other, per round)", f"{results['ratio']['ahrs_sample']:.3f}",
                     f"{results['ratio']['nav_tick']:.3f}"))
    print(table(["kernels", "ahrs_sample µs", "nav_tick µs"], rows))
    if "identical" in results:
        same = results["identical"]
        print(f"\noutputs identical to the bit: {'yes' if all(same.values()) else 'NO'} ({same})")


def main(argv: list[str] | None = None) -> int:
    ap = bench_parser(__doc__, "60 frames per size instead of 300, 5 rounds of the filters instead of 30")
    ap.add_argument("--filters", action="store_true", help="time only the filters' kernels")
    ap.add_argument("--tree", type=Path, metavar="DIR", help="also time the filter kernels of the checkout in DIR, "
                    "on the same inputs, alternating, and check their outputs are the same")
    args = ap.parse_args(argv)
    core = pin(args.core)
    filters = time_filters(5 if args.quick else 30, args.tree)
    print_filters(filters, core)
    same = all(filters.get("identical", {}).values())
    if args.filters:
        write_json(args.json, {"benchmark": "perception-filters", "machine": machine(), "core": core,
                               "filters": filters})
        return 0 if same else 1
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
                           "goal_met": ok, "filters": filters})
    return 0 if ok and same else 1


if __name__ == "__main__":
    sys.exit(main())
