"""Benchmark of the plants: integration steps per second on one core.

Each vehicle is integrated as :meth:`eaauvs._plant.Plant.step` does between
two control ticks: ``body.rk4`` at the vehicle's integration step with the
inputs held, then ``body.state`` and every contributor's ``advance``. Rows:

- torpedo: the plant as built (its fused RK4 kernel, :class:`vehicles.torpedo.TorpedoBody`);
- torpedo, composed: the same body through the hub's generic
  :meth:`RigidBody.rk4` (the Python loop over contributors);
- torpedo, numpy: a straightforward numpy right-hand side of the same
  torpedo (matrices from ``skew``, cross products as S(a) b, ``Minv @``, a
  loop over the fins, no numba) with the same RK4 and actuator lags;
- any other vehicle that imports (openrov, searazor): the plant as built;
  a vehicle that is missing is listed with a note;
- searazor, composed: the Searazor through the composed path (``fused=False``),
  for the fused/composed ratio of the same run (both on the wall, climbing
  and turning, the thruster at 0.2 rad).

Goal: the torpedo plant >= 20,000 steps/s and >= 10x the numpy version.
The figures are medians over repeats of about 2 s each, measured round-robin
in the same run on one pinned core; the numpy and plant trajectories are
compared after 10 s of simulated time.

Usage::

    python bench/bench_plants.py [--quick] [--json FILE] [--core N]
"""

from __future__ import annotations

import functools
import gc
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, machine, median, pin, table, write_json  # noqa: E402

from eaauvs._environment import Environment  # noqa: E402
from eaauvs._rigid_body import RigidBody, initial_state  # noqa: E402
from vehicles.torpedo import TorpedoParams, build_torpedo  # noqa: E402

GOAL_STEPS = 20_000.0
GOAL_RATIO = 10.0
TORPEDO_INPUTS = {"n_rpm": 1500.0, "rudder_rad": 0.1, "stern_plane_rad": -0.05}


# -- a straightforward numpy torpedo ---------------------------------------------------


def skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b = S(a) b (Fossen eq. 2.10); np.cross is several times slower on 3-vectors."""
    return skew(a) @ b


def rotation(q: np.ndarray) -> np.ndarray:
    q0, q1, q2, q3 = q
    return np.array([
        [1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q3 * q0), 2 * (q1 * q3 + q2 * q0)],
        [2 * (q1 * q2 + q3 * q0), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q1 * q0)],
        [2 * (q1 * q3 - q2 * q0), 2 * (q2 * q3 + q1 * q0), 1 - 2 * (q1 * q1 + q2 * q2)]])


class NumpyTorpedo:
    """The torpedo's equations written the obvious way in numpy, with the plant's constants."""

    def __init__(self, params: TorpedoParams, env: Environment) -> None:
        body, contributors, _ = build_torpedo(params, env)
        rest, damp, prop, rudder, stern = contributors
        self.env = env
        self.m, self.r_g, self.i_o, self.m_a = body.m, body.r_g, body.i_o, body.m_a
        self.M_inv = np.linalg.inv(body.m_rb + body.m_a)
        self.W, self.B = rest.mass * env.g, rest.buoyancy(env, 0.0)
        self.rb = rest.r_b
        self.d_lin, self.d_quad = damp.d_lin, damp.d_quad
        self.D, self.wake, self.j_max, self.prop_pos, self.roll = (prop.diameter, prop.wake, prop.j_max,
                                                                    prop.position, prop.roll_sign)
        self.ct, self.cq, self.tau_n = prop.ct, prop.cq, prop.time_constant
        self.fins = [(f.input_name, f.hinge, f.normal, f.coef, f.max_deflection, f.time_constant)
                     for f in (rudder, stern)]
        self.n_rpm = 0.0
        self.delta = {f[0]: 0.0 for f in self.fins}

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        R = rotation(x[3:7])
        nu = x[7:13]
        current = self.env.current_ned(t)
        nu_r = nu.copy()
        nu_r[0:3] = nu[0:3] - R.T @ current
        v, w = nu_r[0:3], nu_r[3:6]
        tau = np.zeros(6)
        # restoring
        down = R.T @ np.array([0.0, 0.0, 1.0])
        tau[0:3] += (self.W - self.B) * down
        tau[3:6] += cross(self.r_g, self.W * down) + cross(self.rb, -self.B * down)
        # damping
        tau += -self.d_lin @ nu_r - self.d_quad * np.abs(nu_r) * nu_r
        # propeller
        n = self.n_rpm / 60.0
        if n != 0.0:
            v0 = nu_r[0] + cross(w, self.prop_pos)[0]
            j = np.clip((1 - self.wake) * v0 / (n * self.D), 0.0, self.j_max)
            powers = np.array([1.0, j, j * j, j ** 3])
            thrust = self.env.rho * self.D ** 4 * (self.ct @ powers) * abs(n) * n
            torque = self.env.rho * self.D ** 5 * (self.cq @ powers) * abs(n) * n
            f = np.array([thrust, 0.0, 0.0])
            tau[0:3] += f
            tau[3:6] += cross(self.prop_pos, f) + np.array([-self.roll * torque, 0.0, 0.0])
        # fins
        ex = np.array([1.0, 0.0, 0.0])
        for name, hinges, normals, coefs, _, _ in self.fins:
            d = self.delta[name]
            for hinge, nrm, (area, cz_a, cx0, cx2, off) in zip(hinges, normals, coefs):
                n_d = math.cos(d) * nrm - math.sin(d) * ex
                t_d = -(math.cos(d) * ex + math.sin(d) * nrm)
                r = hinge + off * t_d
                vf = v + cross(w, r)
                wn = vf @ nrm
                v2 = vf[0] ** 2 + wn ** 2
                if v2 == 0.0:
                    continue
                a = math.atan2(-wn, abs(vf[0])) + d
                cx = (cx0 + cx2 * a * a) * (1.0 if vf[0] >= 0.0 else -1.0)
                f = 0.5 * self.env.rho * area * v2 * (cz_a * a * n_d + cx * t_d)
                tau[0:3] += f
                tau[3:6] += cross(r, f)
        # Coriolis and centripetal, rigid body (Fossen eq. 3.63) and added mass (eq. 6.43)
        m, S = self.m, skew
        c_rb = np.zeros((6, 6))
        c_rb[0:3, 0:3] = m * S(w)
        c_rb[0:3, 3:6] = -m * S(w) @ S(self.r_g)
        c_rb[3:6, 0:3] = m * S(self.r_g) @ S(w)
        c_rb[3:6, 3:6] = -S(self.i_o @ w)
        a = self.m_a @ nu_r
        c_a = np.zeros((6, 6))
        c_a[0:3, 3:6] = c_a[3:6, 0:3] = -S(a[0:3])
        c_a[3:6, 3:6] = -S(a[3:6])
        nu_dot = self.M_inv @ (tau - (c_rb + c_a) @ nu_r)
        nu_dot[0:3] += cross(nu[0:3] - nu_r[0:3], nu[3:6])  # the current, constant in NED, seen turning
        q0, q1, q2, q3 = x[3:7]
        T = 0.5 * np.array([[-q1, -q2, -q3], [q0, -q3, q2], [q3, q0, -q1], [-q2, q1, q0]])
        return np.concatenate((R @ nu[0:3], T @ nu[3:6], nu_dot))

    def step(self, t: float, x: np.ndarray, h: float, inputs: dict[str, float]) -> np.ndarray:
        k1 = self.rhs(t, x)
        k2 = self.rhs(t + h / 2, x + h / 2 * k1)
        k3 = self.rhs(t + h / 2, x + h / 2 * k2)
        k4 = self.rhs(t + h, x + h * k3)
        y = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[3:7] /= np.linalg.norm(y[3:7])
        # actuator lags, as the contributors' advance()
        self.n_rpm += (inputs["n_rpm"] - self.n_rpm) * (1 - math.exp(-h / self.tau_n))
        for name, _, _, _, lim, tc in self.fins:
            cmd = min(lim, max(-lim, inputs[name]))
            self.delta[name] += (cmd - self.delta[name]) * (1 - math.exp(-h / tc))
        return y


# -- the cases -----------------------------------------------------------------------------


@dataclass
class Case:
    name: str
    h: float
    make: Callable[[], Callable[[int], np.ndarray]]  # a fresh run; run(n) integrates n more steps
    steps_per_s: list[float] = field(default_factory=list)


def plant_run(body: RigidBody, contributors: list, env: Environment, x0: np.ndarray, inputs: dict[str, float],
              h: float, integrate: Callable | None = None) -> Callable[[int], np.ndarray]:
    """Plant.step's inner loop: RK4, then state and every contributor's advance."""
    rk4 = integrate or body.rk4
    st = {"x": x0.copy(), "t": 0.0}
    internal: dict[str, float] = {}

    def run(n: int) -> np.ndarray:
        x, t = st["x"], st["t"]
        for _ in range(n):
            x = rk4(t, x, h, inputs, env, contributors, internal)
            t += h
            s = body.state(t, x, env, internal)
            for c in contributors:
                c.advance(h, s, inputs, env)
        st["x"], st["t"] = x, t
        return x
    return run


def torpedo_x0() -> np.ndarray:
    return initial_state(position=(0.0, 0.0, 5.0), nu=(1.5, 0.0, 0.0, 0.0, 0.0, 0.0))


def torpedo_env() -> Environment:
    return Environment(current_speed=0.2, current_direction=1.0)


def torpedo_case(composed: bool = False) -> Callable[[], Callable[[int], np.ndarray]]:
    def make() -> Callable[[int], np.ndarray]:
        p = TorpedoParams()
        body, contributors, env = build_torpedo(p, torpedo_env())
        integrate = functools.partial(RigidBody.rk4, body) if composed else None
        return plant_run(body, contributors, env, torpedo_x0(), dict(TORPEDO_INPUTS), p.integration_step, integrate)
    return make


def numpy_case() -> Callable[[int], np.ndarray]:
    p = TorpedoParams()
    model = NumpyTorpedo(p, torpedo_env())
    st = {"x": torpedo_x0(), "t": 0.0}
    h = p.integration_step

    def run(n: int) -> np.ndarray:
        x, t = st["x"], st["t"]
        for _ in range(n):
            x = model.step(t, x, h, TORPEDO_INPUTS)
            t += h
        st["x"], st["t"] = x, t
        return x
    return run


def other_vehicles() -> tuple[list[Case], list[str]]:
    """The other plants, if they exist: each as built, with inputs at a fraction of their range."""
    cases: list[Case] = []
    notes: list[str] = []
    try:
        from vehicles.openrov import OpenROVParams, build_openrov

        def make_openrov() -> Callable[[int], np.ndarray]:
            p, env = OpenROVParams(), Environment()
            body, contributors = build_openrov(p, env)
            return plant_run(body, contributors, env, initial_state(), {"thrust": 8.0, "heave": 2.0, "yaw": 0.3},
                             p.integration_step)
        cases.append(Case("openrov", OpenROVParams().integration_step, make_openrov))
    except ImportError as exc:
        notes.append(f"openrov skipped: {exc}")
    try:
        from vehicles.searazor import SearazorParams  # noqa: F401

        h = SearazorParams().integration_step
        cases.append(Case("searazor", h, searazor_case(fused=True)))
        cases.append(Case("searazor, composed", h, searazor_case(fused=False)))
    except ImportError as exc:
        notes.append(f"searazor skipped: {exc}")
    return cases, notes


SEARAZOR_INPUTS = {"wheel_left_torque_nm": 0.5, "wheel_right_torque_nm": 0.3, "thruster_angle_rad": 0.2}


def searazor_case(fused: bool) -> Callable[[], Callable[[int], np.ndarray]]:
    """The Searazor on the wall as the plant builds it (``WALL``), climbing and turning with the thruster at
    0.2 rad: the fused step (the default) or the composed path (``fused=False``)."""
    def make() -> Callable[[int], np.ndarray]:
        from vehicles.searazor import WALL, SearazorParams, build_searazor, prime, searazor_initial_state

        p, env = SearazorParams(fused=fused), Environment(hull=WALL)
        body, contributors = build_searazor(p, env)
        x0 = searazor_initial_state(p, env)
        inputs = dict(SEARAZOR_INPUTS)
        prime(body, contributors, x0, inputs, env)
        return plant_run(body, contributors, env, x0, inputs, p.integration_step)
    return make


def measure(case: Case, seconds: float) -> float:
    run = case.make()
    run(50)  # warm-up: compilation, caches
    n = 200
    while True:
        t0 = time.perf_counter()
        run(n)
        dt = time.perf_counter() - t0
        if dt >= 0.2 * seconds or n >= 10_000_000:
            break
        n *= 4
    n = max(1, int(n * seconds / dt))
    gc.collect()
    t0 = time.perf_counter()
    run(n)
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = bench_parser(__doc__, "a short run")
    args = ap.parse_args()
    core = pin(args.core)
    seconds, reps = (0.3, 3) if args.quick else (2.0, 5)
    h = TorpedoParams().integration_step
    cases = [Case("torpedo", h, torpedo_case()), Case("torpedo, composed", h, torpedo_case(composed=True)),
             Case("torpedo, numpy", h, numpy_case)]
    others, notes = other_vehicles()
    cases += others

    # the same trajectory: plant and numpy after 10 s of simulated time
    steps_10s = int(round(10.0 / h))
    x_plant = torpedo_case()()(steps_10s)
    x_composed = torpedo_case(composed=True)()(steps_10s)
    x_numpy = numpy_case()(steps_10s)
    diff = float(np.max(np.abs(x_plant - x_numpy)))
    diff_composed = float(np.max(np.abs(x_plant - x_composed)))
    searazor_diff = float("nan")
    if any(c.name == "searazor" for c in cases):  # fused and composed after 10 s on the wall
        n_s = int(round(10.0 / next(c.h for c in cases if c.name == "searazor")))
        searazor_diff = float(np.max(np.abs(searazor_case(True)()(n_s) - searazor_case(False)()(n_s))))

    failed: dict[str, str] = {}
    for r in range(reps):
        k = r % len(cases)
        for case in cases[k:] + cases[:k]:  # rotate the order each round
            if case.name in failed:
                continue
            try:
                case.steps_per_s.append(measure(case, seconds))
            except Exception as exc:  # a vehicle under construction must not stop the others' figures
                failed[case.name] = f"{type(exc).__name__}: {exc}"
    med = {c.name: median(c.steps_per_s) for c in cases}
    plant, numpy_ref = med["torpedo"], med["torpedo, numpy"]
    ratio = plant / numpy_ref
    print(f"plant benchmark ({'quick' if args.quick else 'full'}): median of {reps} runs of ~{seconds:g} s,"
          f" pinned to core {core}\n")
    rows = []
    for c in cases:
        vs = c.steps_per_s
        rows.append([c.name, c.h * 1000.0, med[c.name], min(vs) if vs else float("nan"),
                     max(vs) if vs else float("nan"), med[c.name] * c.h if vs else float("nan"),
                     med[c.name] / numpy_ref if vs else float("nan")])
    print(table(["plant", "step (ms)", "steps/s", "min", "max", "x real time", "/ numpy torpedo"], rows))
    print(f"\ntorpedo: {plant:,.0f} steps/s (goal >= {GOAL_STEPS:,.0f}: {'yes' if plant >= GOAL_STEPS else 'NO'}),"
          f" {ratio:.1f}x the numpy version (goal >= {GOAL_RATIO:g}x: {'yes' if ratio >= GOAL_RATIO else 'NO'})")
    print(f"same trajectory after 10 s: max |x_plant - x_numpy| = {diff:.2e},"
          f" max |x_plant - x_composed| = {diff_composed:.2e}")
    searazor_ratio = float("nan")
    if med.get("searazor, composed"):
        searazor_ratio = med["searazor"] / med["searazor, composed"]
        print(f"searazor: fused {med['searazor']:,.0f} steps/s, composed {med['searazor, composed']:,.0f} steps/s:"
              f" {searazor_ratio:.1f}x; after 10 s on the wall max |x_fused - x_composed| = {searazor_diff:.2e}")
    for note in notes + [f"{k} failed: {v}" for k, v in failed.items()]:
        print(f"note: {note}")
    write_json(args.json, {
        "benchmark": "plants", "quick": args.quick, "machine": machine(), "core": core,
        "seconds_per_run": seconds, "repetitions": reps,
        "median_steps_per_s": med, "runs": {c.name: c.steps_per_s for c in cases},
        "integration_step_s": {c.name: c.h for c in cases},
        "torpedo_ratio_to_numpy": ratio, "goal_steps_per_s": GOAL_STEPS, "goal_ratio": GOAL_RATIO,
        "trajectory_max_abs_diff_10s": {"numpy": diff, "composed": diff_composed, "searazor_composed": searazor_diff},
        "searazor_fused_over_composed": searazor_ratio,
        "notes": notes, "failed": failed,
    })
    if not math.isfinite(diff) or diff > 1e-6:
        raise SystemExit(f"the numpy and plant trajectories differ by {diff:.3g} after 10 s")


if __name__ == "__main__":
    main()
