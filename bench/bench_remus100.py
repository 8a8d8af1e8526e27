"""Benchmark of the remus100 plant: integration steps per second on one core, against Fossen's loop.

All rows integrate 1525 rpm with 10 deg of rudder from rest at dt = 0.02 s
(Fossen's sampleTime), on one pinned core (``os.sched_setaffinity``); each
figure is the median of 5 repeats, measured round-robin in the same run.

- reference loop: a reproduction of PythonVehicleSimulator's step loop, the
  plain-numpy right-hand side of ``tests/test_remus100.py`` (matrices from
  S(a), ``m2c``, the 21 cross-flow strips in a Python loop, ``Minv @``) and
  Fossen's update (nu and the lags forward, then the Euler angles and the
  position with the new nu). It leaves out what his loop adds around the
  model (the control law, ``np.vstack`` of the log each step, the Hoerner
  table lookup inside ``crossFlowDrag``), so it is if anything faster
  than his; the 4,500 steps/s row is the figure the goal quotes for his loop.
- remus100 ...: ``body.semi_implicit_euler`` / ``body.rk4`` called as
  :meth:`eaauvs._plant.Plant.step` calls them (``integrate`` only), and
  "plant substep": the same plus ``body.state`` and every contributor's
  ``advance``, i.e. Plant.step's inner loop.
- fused: the vehicle-level numba kernel (the default); composed: the same
  body through the Python loop over contributors (``fused=False``).

Goal: remus100 at least 5x the reference loop measured here (plant
substep; and against 4,500 steps/s). Trajectories are checked: the fused and
composed paths agree to 1e-12, and the semi-implicit ones stay within
``SEMI_IMPLICIT_VS_FOSSEN_M`` of the reference loop.

Usage::

    python bench/bench_remus100.py [--quick] [--json FILE] [--core N]
"""

from __future__ import annotations

import gc
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from _common import bench_parser, machine, median, pin, table, write_json  # noqa: E402

import test_remus100 as reference  # noqa: E402  (the plain-numpy reference model)
from vehicles.remus100_fossen import SEMI_IMPLICIT_VS_FOSSEN_M  # noqa: E402
from vehicles.remus100 import (Remus100Params, build_remus100,  # noqa: E402
                               fossen_environment)

DT = 0.02
CMD = (math.radians(10.0), 0.0, 1525.0)
INPUTS = {"rudder_rad": CMD[0], "stern_plane_rad": CMD[1], "n_rpm": CMD[2]}
FOSSEN_LOOP_STEPS_PER_S = 4500.0  # the goal's figure for PythonVehicleSimulator's remus100 loop
GOAL_RATIO = 5.0


def reference_runner(n: int) -> Callable[[], np.ndarray]:
    def run() -> np.ndarray:
        eta, nu, act = np.zeros(6), np.zeros(6), np.zeros(3)
        for _ in range(n):
            eta, nu, act = reference.reference_step(eta, nu, act, CMD, DT)
        return eta
    return run


def ours_runner(n: int, integrator: str, fused: bool, substep: bool) -> Callable[[], np.ndarray]:
    env = fossen_environment()
    body, contributors = build_remus100(Remus100Params(fused=fused), env)
    step = body.rk4 if integrator == "rk4" else body.semi_implicit_euler
    inputs, internal = dict(INPUTS), {}

    def run() -> np.ndarray:
        x, t = body.initial_state(), 0.0
        for _ in range(n):
            x = step(t, x, DT, inputs, env, contributors, internal)
            t += DT
            if substep:  # Plant.step: the state after the substep, then every contributor's advance
                s = body.state(t, x, env, internal)
                for c in contributors:
                    c.advance(DT, s, inputs, env)
        return x
    return run


def main() -> None:
    ap = bench_parser(__doc__, "fewer steps per repeat (a smoke run)")
    args = ap.parse_args()
    core = pin(args.core)
    scale = 0.1 if args.quick else 1.0
    n_ref, n_fused, n_composed = (max(50, int(scale * k)) for k in (2_000, 50_000, 5_000))
    rows: list[tuple[str, int, Callable[[], np.ndarray]]] = [("reference loop (numpy, Fossen's step)", n_ref,
                                                             reference_runner(n_ref))]
    for integ in ("semi_implicit_euler", "rk4"):
        rows.append((f"remus100 fused, {integ}", n_fused, ours_runner(n_fused, integ, True, False)))
        rows.append((f"remus100 fused, {integ}, plant substep", n_fused, ours_runner(n_fused, integ, True, True)))
        rows.append((f"remus100 composed, {integ}", n_composed, ours_runner(n_composed, integ, False, False)))
    for _, _, run in rows:  # warm-up: numba compilation or cache load
        run()
    samples: dict[str, list[float]] = {name: [] for name, _, _ in rows}
    for _ in range(5):
        for name, n, run in rows:
            gc.collect()
            t0 = time.perf_counter()
            run()
            samples[name].append(n / (time.perf_counter() - t0))
    rate = {name: median(v) for name, v in samples.items()}
    ref_rate = rate[rows[0][0]]

    # correctness beside the speed: fused == composed, semi-implicit ~ the reference loop
    n_check = 500
    xf = ours_runner(n_check, "rk4", True, False)()
    xc = ours_runner(n_check, "rk4", False, False)()
    eta_ref = reference_runner(n_check)()
    xs = ours_runner(n_check, "semi_implicit_euler", True, False)()
    fused_vs_composed = float(np.max(np.abs(xf - xc)))
    sie_vs_reference = float(np.max(np.abs(xs[0:3] - eta_ref[0:3])))

    table_rows = [[name, rate[name], rate[name] / ref_rate, rate[name] / FOSSEN_LOOP_STEPS_PER_S]
                  for name, _, _ in rows]
    print(f"remus100 steps per second, dt = {DT} s, core {core}, median of 5 ({'quick' if args.quick else 'full'})\n")
    print(table(["row", "steps/s", "x reference", "x 4,500"], table_rows))
    headline = min(rate["remus100 fused, semi_implicit_euler, plant substep"],
                   rate["remus100 fused, rk4, plant substep"])
    ok = headline >= GOAL_RATIO * ref_rate and headline >= GOAL_RATIO * FOSSEN_LOOP_STEPS_PER_S
    print(f"\nfused vs composed after {n_check} RK4 steps: {fused_vs_composed:.1e} (goal 1e-12)")
    print(f"semi-implicit vs reference loop after {n_check} steps: {sie_vs_reference:.1e} m "
          f"(bound {SEMI_IMPLICIT_VS_FOSSEN_M:g} m)")
    print(f"goal: plant substep >= {GOAL_RATIO:g}x the reference loop ({GOAL_RATIO * ref_rate:,.0f} steps/s) and "
          f">= {GOAL_RATIO * FOSSEN_LOOP_STEPS_PER_S:,.0f} steps/s: {'met' if ok else 'NOT met'} "
          f"(slowest plant substep {headline:,.0f} steps/s, {headline / ref_rate:.1f}x)")
    data: dict[str, Any] = {
        "benchmark": "remus100", "machine": machine(), "core": core, "quick": args.quick, "dt_s": DT,
        "steps_per_s": rate, "samples_steps_per_s": samples, "reference_steps_per_s": ref_rate,
        "fossen_loop_steps_per_s_brief": FOSSEN_LOOP_STEPS_PER_S, "goal_ratio": GOAL_RATIO, "goal_met": ok,
        "fused_vs_composed": fused_vs_composed, "semi_implicit_vs_reference_m": sie_vs_reference,
    }
    write_json(args.json, data)
    if not (fused_vs_composed < 1e-12 and sie_vs_reference < SEMI_IMPLICIT_VS_FOSSEN_M):
        sys.exit("the trajectories disagree: see above")


if __name__ == "__main__":
    main()
