"""The INS (``vehicles/sensors/ins.py``) and ``navigation-from-ins`` (``agents/perception/ins.py``).

- the sensor on a real torpedo's trajectory (Prestero's plant, integrated as
  the runtime does, turning so that the heading crosses +-pi): its errors'
  statistics against its parameters, its position error a random walk whose
  variance grows as walk^2 t (over many seeds, and step by step over a long
  run), the ``position_std`` it reports;
- every sample, with every fault type, one its model validates, the same for
  the same seed; and what the faults do to it;
- the perception agent in the real runtime on the simulated clock, an
  INS-only torpedo, read back from the recording;
- an INS left off changes nothing: the other sensors keep their seeds, and
  nothing is published on ``sensor/ins``.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from eaauvs import Mission, Registry, Runtime
from eaauvs._recording import read_json
from eaauvs._sensor_messages import InsSample
from eaauvs._environment import Environment
from eaauvs._rigid_body import initial_state
from eaauvs._sensor import build_sensors
from vehicles.sensors.ins import Ins, InsParams
from vehicles.torpedo import Torpedo, TorpedoParams, build_torpedo, simulate

from agents.perception.ins import NavigationFromIns, ins_confidence

from conftest import Fault, bits

LISTEN = ["tcp/127.0.0.1:0"]
FIELDS = ("position", "velocity", "attitude", "angular_rate")


def wrap(a: float) -> float:
    return math.remainder(a, math.tau)


def seeded(sensor: Ins, faults: list[Fault] | tuple = (), seed: int = 7) -> Ins:
    return build_sensors([sensor], {}, list(faults), np.random.default_rng(seed))[0]  # type: ignore[return-value]


# -- the torpedo's trajectory ------------------------------------------------------------------------------

DT = 0.05  # the INS at 20 Hz


@pytest.fixture(scope="module")
def track() -> tuple[list[Any], Environment]:
    """Prestero's torpedo from 1500 rpm, straight for 20 s, then a 10 deg rudder turn: 300 s at 20 Hz, every
    heading (psi crosses +-pi), roll and pitch in the turn; each state as the plant hands it to its sensors."""
    env = Environment()
    p = TorpedoParams()
    x0 = initial_state((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), (1.2, 0.0, 0.0, 0.0, 0.0, 0.0))
    t1, x1 = simulate(p, {"n_rpm": 1500.0}, 20.0, dt=DT, x0=x0, env=env, settled=True)
    t2, x2 = simulate(p, {"n_rpm": 1500.0, "rudder_rad": 0.1745}, 280.0, dt=DT, x0=x1[-1], env=env, settled=True)
    body, _, _ = build_torpedo(p, env)
    ts = np.concatenate((t1, 20.0 + t2[1:]))
    xs = np.concatenate((x1, x2[1:]))
    return [body.state(float(t), x, env, {}) for t, x in zip(ts, xs)], env


def truth(s: Any) -> dict[str, tuple[float, ...]]:
    return {"position": tuple(s.position.tolist()), "velocity": tuple(s.nu[0:3].tolist()),
            "attitude": tuple(s.euler().tolist()), "angular_rate": tuple(s.nu[3:6].tolist())}


# -- the sensor's errors ---------------------------------------------------------------------------------------

def errors(sensor: Ins, states: list[Any], env: Environment) -> tuple[list[InsSample], np.ndarray]:
    """The samples and their errors against the truth, (n, 12): position, velocity, attitude (psi wrapped),
    rates."""
    out, err = [], []
    for s in states:
        m = sensor.sample(s, env)
        assert m is not None
        out.append(m)
        tr = truth(s)
        e = [a - b for name in FIELDS for a, b in zip(getattr(m, name), tr[name])]
        e[8] = wrap(e[8])
        err.append(e)
    return out, np.array(err)


def test_the_errors_have_the_params_spread(track) -> None:
    states, env = track
    p = InsParams(enabled=True)
    samples, err = errors(seeded(Ins(p)), states, env)
    n = len(states)
    assert n == 6001
    rp, hd = math.radians(p.roll_pitch_noise_deg), math.radians(p.heading_noise_deg)
    expected = {3: p.velocity_noise_m_s, 4: p.velocity_noise_m_s, 5: p.velocity_noise_m_s, 2: p.depth_noise_m,
                6: rp, 7: rp, 8: hd, 9: p.rate_noise_rad_s, 10: p.rate_noise_rad_s, 11: p.rate_noise_rad_s}
    for k, sigma in expected.items():
        s = float(np.std(err[:, k], ddof=1))
        assert abs(s - sigma) <= 0.04 * sigma, (k, s, sigma)  # 4 %: 4.4 standard errors of a std over 6001
        assert abs(float(np.mean(err[:, k]))) <= 4.0 * sigma / math.sqrt(n), k
    # the components are independent of one another
    corr = np.corrcoef(err[:, list(expected)].T)
    assert np.max(np.abs(corr - np.eye(len(expected)))) < 0.06
    psi = np.array([m.attitude[2] for m in samples])
    assert np.all((-math.pi <= psi) & (psi < math.pi)) and psi.min() < -3.0 and psi.max() > 3.0  # every heading


def test_without_noise_the_ins_gives_the_truth(track) -> None:
    states, env = track
    quiet = InsParams(enabled=True, roll_pitch_noise_deg=0.0, heading_noise_deg=0.0, rate_noise_rad_s=0.0,
                      velocity_noise_m_s=0.0, depth_noise_m=0.0, position_walk_m_per_sqrt_s=0.0)
    sensor = seeded(Ins(quiet))
    state0 = sensor.rng.bit_generator.state
    for s in states[::50]:
        m = sensor.sample(s, env)
        tr = truth(s)
        for name in ("position", "velocity", "angular_rate"):
            assert getattr(m, name) == tr[name]
        phi, theta, psi = m.attitude
        assert (phi, theta) == tr["attitude"][:2] and psi == wrap(tr["attitude"][2]) and -math.pi <= psi < math.pi
        assert m.position_std == 0.0
    assert sensor.rng.bit_generator.state == state0  # nothing drawn


def test_the_position_error_variance_grows_as_walk_squared_t_over_many_seeds(track) -> None:
    states, env = track
    p = InsParams(enabled=True, position_initial_std_m=0.5)
    s0, sw = p.position_initial_std_m, p.position_walk_m_per_sqrt_s
    every = 20  # 1 Hz: the walk's steps scale with sqrt(dt), so the law holds at any rate
    picked = states[::every]
    times = np.array([s.t for s in picked])
    seeds = 800
    truth_ne = np.array([s.x[0:2] for s in picked])
    err = np.empty((seeds, len(picked), 2))
    std = np.empty((seeds, len(picked)))
    for seed in range(seeds):
        sensor = seeded(Ins(p), seed=1000 + seed)
        for k, s in enumerate(picked):
            m = sensor.sample(s, env)
            err[seed, k] = m.position[:2]
            std[seed, k] = m.position_std
        assert err[seed, -1] - truth_ne[-1] == pytest.approx(sensor.position_error, abs=1e-9)
    err -= truth_ne
    model = s0 * s0 + sw * sw * times
    assert np.allclose(std, np.sqrt(model), rtol=1e-12, atol=0.0)  # what it reports, every sample
    var = err.var(axis=0, ddof=1).mean(axis=1)  # over the seeds, both axes pooled
    for k in (0, 50, 100, 200, 300):
        assert abs(var[k] - model[k]) <= 0.15 * model[k], (times[k], var[k], model[k])  # 1600 values: 4 sigma
    # the walk alone, e(t) - e(0), independent of the initial error: variance walk^2 t, linear in t
    walked = (err - err[:, :1]).var(axis=0, ddof=1).mean(axis=1)
    for k in (50, 100, 200, 300):
        assert abs(walked[k] - sw * sw * times[k]) <= 0.15 * sw * sw * times[k], (times[k], walked[k])
    slope, intercept = np.polyfit(times, walked, 1)
    assert slope == pytest.approx(sw * sw, rel=0.12) and abs(intercept) < 0.05 * sw * sw * times[-1]


def test_the_position_error_steps_like_a_random_walk_over_a_long_run(track) -> None:
    states, env = track
    p = InsParams(enabled=True)
    sensor = seeded(Ins(p), seed=3)
    e = np.array([(m.position[0] - float(s.x[0]), m.position[1] - float(s.x[1]))
                  for s in states for m in [sensor.sample(s, env)]])
    steps = np.diff(e, axis=0)
    sigma = p.position_walk_m_per_sqrt_s * math.sqrt(DT)
    assert float(np.std(steps, ddof=1)) == pytest.approx(sigma, rel=0.04)  # 12000 steps
    lag1 = np.corrcoef(steps[1:, 0], steps[:-1, 0])[0, 1]
    assert abs(lag1) < 0.06  # independent steps (a walk), not white noise on the position (-0.5)
    # 0.1 % of distance travelled at 1.2 m/s over 10 minutes, as the params say
    assert p.position_walk_m_per_sqrt_s * math.sqrt(600.0) / (1.2 * 600.0) == pytest.approx(0.001, rel=0.03)


def test_a_repeated_time_adds_no_walk_step(track) -> None:
    states, env = track
    sensor = seeded(Ins(InsParams(enabled=True)))
    sensor.sample(states[0], env)
    a = sensor.sample(states[10], env)
    b = sensor.sample(states[10], env)
    assert a.position[:2] == b.position[:2] and a.position_std == b.position_std


# -- every sample is one its model validates, and a seed repeats it, with every fault ---------------------------

PARAMS = [InsParams(enabled=True), InsParams(enabled=True, position_initial_std_m=2.0, heading_noise_deg=0.0),
          InsParams(enabled=True, roll_pitch_noise_deg=0.0, heading_noise_deg=0.0, depth_noise_m=0.0,
                    position_walk_m_per_sqrt_s=0.0)]
FAULTS = [
    [], [("stuck", 1.0, 3.0, 0.0)], [("dropout", 1.0, 2.0, 0.0)], [("bias", 1.0, 4.0, 0.5)],
    [("drift", 2.0, None, 0.1)], [("spike", 1.5, None, 3.0)], [("noise_burst", 1.0, 5.0, 0.2)],
    [("delay", 1.0, 6.0, 0.3)],
    [("bias", 1.0, 8.0, -1e3), ("noise_burst", 2.0, 6.0, 0.05), ("delay", 3.0, 7.0, 0.2), ("stuck", 5.0, 5.5, 0.0)],
    [("bias", 1.0, 2.0, math.inf)], [("bias", 1.0, 2.0, math.nan)], [("noise_burst", 1.0, 2.0, math.nan)],
]


def wandering(env: Environment, n: int = 300, seed: int = 8) -> list[Any]:
    """Any attitude, any rates, repeated times (dt = 0)."""
    rng = np.random.default_rng(seed)
    body, _, _ = build_torpedo(TorpedoParams(), env)
    out, t = [], 0.0
    for k in range(n):
        t = t if k % 37 == 5 else round(t + DT, 9)
        euler = tuple(rng.uniform(-3.2, 3.2, 3)) if k % 5 == 0 else (0.1 * math.sin(0.1 * k), -0.0, 0.3 * k)
        nu = tuple(rng.normal(0.0, 0.5, 6)) if k % 7 else (0.0, -0.0, 0.0, 0.0, 0.0, 0.0)
        out.append(body.state(t, initial_state((-3.0 + 0.01 * k, 2.0, 20.0 + math.sin(0.01 * k)), euler, nu),
                              env, {}))
    return out


def outcomes(params: InsParams, faults: list[tuple], seed: int) -> tuple[list[Any], Ins]:
    env = Environment()
    sensor = seeded(Ins(params), [Fault("ins", *f) for f in faults], seed=seed)
    return [sensor.sample(s, env) for s in wandering(env)], sensor


@pytest.mark.parametrize("faults", FAULTS, ids=["+".join(f[0] for f in fs) or "none" for fs in FAULTS])
@pytest.mark.parametrize("params", range(len(PARAMS)))
def test_every_ins_sample_is_what_its_model_validates_and_its_seed_repeats_it(params: int,
                                                                             faults: list[tuple]) -> None:
    out, sensor = outcomes(PARAMS[params], faults, seed=17)
    again, _ = outcomes(PARAMS[params], faults, seed=17)
    published = 0
    for k, (m, r) in enumerate(zip(out, again)):
        assert (m is None) == (r is None), k
        if m is not None:
            published += 1
            assert bits(dict(m)) == bits(dict(r)), k  # the same seed, the same samples to the bit
            assert bits(dict(InsSample.model_validate(dict(m)))) == bits(dict(m)), k
            assert -math.pi <= m.attitude[2] < math.pi or faults, k
    assert published > 0
    non_finite = bool(faults) and not math.isfinite(faults[0][3])
    assert (sensor.fault_refused > 0) == non_finite


def test_another_seed_gives_other_samples() -> None:
    a, _ = outcomes(PARAMS[0], [], seed=17)
    b, _ = outcomes(PARAMS[0], [], seed=18)
    assert all(bits(dict(m)) != bits(dict(r)) for m, r in zip(a[1:], b[1:]))


# -- what the faults do ----------------------------------------------------------------------------------------

def numbers(m: InsSample) -> list[float]:
    return [a for name in FIELDS for a in getattr(m, name)]


def twins(fault: Fault, track, n: int = 100) -> list[tuple[InsSample | None, InsSample]]:
    states, env = track
    faulty = seeded(Ins(InsParams(enabled=True)), [fault], seed=11)
    clean = seeded(Ins(InsParams(enabled=True)), seed=11)
    return [(faulty.sample(s, env), clean.sample(s, env)) for s in states[:n]]


def test_a_bias_acts_on_every_axis_of_every_field_and_not_on_the_reported_std(track) -> None:
    for f, c in twins(Fault("ins", "bias", 1.0, 2.0, 0.25), track):
        assert f is not None
        if 1.0 <= c.t < 2.0:
            assert np.allclose(np.subtract(numbers(f), numbers(c)), 0.25, atol=1e-12)
            assert f.position_std == c.position_std
        else:
            assert bits(f.__dict__) == bits(c.__dict__)


def test_stuck_repeats_the_last_good_solution_with_new_times(track) -> None:
    out = twins(Fault("ins", "stuck", 1.0, 2.0), track)
    last_good = max((c for _, c in out if c.t < 1.0), key=lambda c: c.t)
    stuck = [f for f, c in out if 1.0 <= c.t < 2.0]
    assert len(stuck) == 20
    for f, t in zip(stuck, np.arange(1.0, 2.0, DT)):
        assert f.t == pytest.approx(t) and numbers(f) == numbers(last_good)
        assert f.position_std == last_good.position_std
    after = [(f, c) for f, c in out if c.t >= 2.0]
    assert all(bits(f.__dict__) == bits(c.__dict__) for f, c in after)


def test_drift_dropout_and_delay(track) -> None:
    for f, c in twins(Fault("ins", "drift", 1.0, None, 0.1), track):
        if c.t >= 1.0:
            assert np.allclose(np.subtract(numbers(f), numbers(c)), 0.1 * (c.t - 1.0), atol=1e-9)
    out = twins(Fault("ins", "dropout", 1.0, 2.0), track)
    assert all((f is None) == (1.0 <= c.t < 2.0) for f, c in out)
    out = twins(Fault("ins", "delay", 1.0, 3.0, 0.5), track)
    clean = {round(c.t, 6): c for _, c in out}
    for f, c in out:
        if 1.5 <= c.t < 3.0:
            assert f is not None and f.t == pytest.approx(c.t - 0.5)  # the sample of 0.5 s ago, with its own time
            assert bits(f.__dict__) == bits(clean[round(f.t, 6)].__dict__)


# -- off by default: nothing changes -----------------------------------------------------------------------------

def test_the_torpedo_lists_the_ins_last_and_off_so_the_other_sensors_keep_their_seeds() -> None:
    models = Torpedo.sensor_models(None)  # type: ignore[arg-type]  # the method reads nothing of the plant
    assert models[-1].name == "ins" and isinstance(models[-1], Ins) and not models[-1].params.enabled
    without = build_sensors(models[:-1], {}, [], np.random.default_rng(5))
    models = Torpedo.sensor_models(None)  # type: ignore[arg-type]
    with_ins = build_sensors(models, {}, [], np.random.default_rng(5))
    assert [s.name for s in with_ins[:-1]] == [s.name for s in without]
    for a, b in zip(with_ins, without):
        assert a.rng.bit_generator.state == b.rng.bit_generator.state, a.name
    assert not with_ins[-1].due(0.0)  # off: never sampled


# -- the perception agent in the runtime ------------------------------------------------------------------------

def run_in_code(spec: dict[str, Any], path: Path) -> tuple[str, dict[str, list[dict[str, Any]]]]:
    mission = Mission.model_validate({"network": {"listen": LISTEN}, **spec})
    runtime = Runtime(mission, Registry.from_entry_points(), listen=LISTEN, record=path)
    result = asyncio.run(runtime.run())
    messages: dict[str, list[dict[str, Any]]] = {}
    prefix = f"eaauvs/{mission.vehicle.name}/"
    for topic, _, msg in read_json(path):
        messages.setdefault(topic.removeprefix(prefix), []).append(msg)
    return result.status, messages


INS_ONLY = {"imu": {"enabled": False}, "pressure": {"enabled": False}, "dvl": {"enabled": False},
            "sonar": {"enabled": False}, "sonar_forward": {"enabled": False},
            "ins": {"enabled": True, "rate_hz": 20, "position_initial_std_m": 3.0,
                    "position_walk_m_per_sqrt_s": 0.5}}


@pytest.fixture(scope="module")
def ins_only(tmp_path_factory) -> dict[str, list[dict[str, Any]]]:
    """An INS-only torpedo heading 175 deg; the INS's solution is biased by 1e6 (impossible) over [10, 11) s and
    by 0.2 (the heading pushed over +pi) over [20, 22) s."""
    status, messages = run_in_code({
        "name": "ins-only",
        "vehicle": {"type": "torpedo", "rate_hz": 20,
                    "params": {"integration_step": 0.05, "sensors": INS_ONLY,
                               "initial": {"position": [0, 0, 10], "euler_deg": [0, 0, 175]}},
                    "faults": [{"sensor": "ins", "type": "bias", "start": 10, "end": 11, "magnitude": 1e6},
                               {"sensor": "ins", "type": "bias", "start": 20, "end": 22, "magnitude": 0.2}]},
        "environment": {"seed": 2},
        "clock": {"until": 30, "fast_hz": 20},
        "agents": [{"type": "constant-commands", "params": {"commands": {"n_rpm": 1500, "rudder_rad": 0.0,
                                                                        "stern_plane_rad": 0.0}}},
                   {"type": "navigation-from-ins"}],
    }, tmp_path_factory.mktemp("ins") / "run.mcap")
    assert status != "failed"
    return messages


@pytest.mark.mission
def test_each_ins_sample_becomes_one_navigation_representation_of_its_values(ins_only) -> None:
    samples, reps = ins_only["sensor/ins"], ins_only["rep/navigation/navigation-from-ins"]
    assert not any(k.startswith(("sensor/imu", "sensor/pressure", "sensor/dvl")) for k in ins_only)
    assert len(samples) == len(reps) == 601  # 20 Hz over [0, 30] s
    for s, r in zip(samples, reps):
        assert r["context"]["stamp"] == s["t"] and r["kind"] == "navigation"
        if 10.0 <= s["t"] < 11.0 or 20.0 <= s["t"] < 22.0:
            continue
        v = r["value"]
        assert r["valid"] and (v["x"], v["y"], v["z"]) == tuple(s["position"])
        assert (v["u"], v["v"], v["w"]) == tuple(s["velocity"])
        assert (v["phi"], v["theta"], v["psi"]) == tuple(s["attitude"])
        assert (v["p"], v["q"], v["r"]) == tuple(s["angular_rate"])
        assert v["sigma_x"] == v["sigma_y"] == s["position_std"] and v["sigma_z"] == 0.02
        assert r["confidence"] == ins_confidence(s["position_std"], 5.0)
        assert r["context"]["position"] == s["position"] and r["context"]["depth"] == s["position"][2]
        assert r["context"]["attitude"] == s["attitude"]


@pytest.mark.mission
def test_the_confidence_falls_as_the_ins_trusts_its_position_less(ins_only) -> None:
    reps = [r for r in ins_only["rep/navigation/navigation-from-ins"] if r["valid"]]
    std = np.array([r["value"]["sigma_x"] for r in reps])
    t = np.array([r["context"]["stamp"] for r in reps])
    assert std == pytest.approx(np.sqrt(3.0 ** 2 + 0.5 ** 2 * t), rel=1e-12)
    c = np.array([r["confidence"] for r in reps])
    assert c[0] == pytest.approx(1.0 / (1.0 + 0.36)) and np.all(np.diff(c) < 0.0)
    assert c[-1] == pytest.approx(1.0 / (1.0 + (9.0 + 0.25 * 30.0) / 25.0))
    assert ins_confidence(5.0, 5.0) == 0.5 and ins_confidence(0.0, 5.0) == 1.0


@pytest.mark.mission
def test_an_implausible_solution_is_refused_counted_and_published_invalid(ins_only) -> None:
    bad = [r for r in ins_only["rep/navigation/navigation-from-ins"] if 10.0 <= r["context"]["stamp"] < 11.0]
    assert len(bad) == 20
    for r in bad:
        assert not r["valid"] and r["confidence"] == 0.0 and r["reason"] == "implausible x"
        assert all(v is None for v in r["value"].values()) and r["context"]["position"] is None
    assert [r["stamp"] for r in ins_only["rep/navigation/navigation-from-ins"] if not r["valid"]] == \
        [r["stamp"] for r in bad]
    events = [e for key, msgs in ins_only.items() if key.startswith("event/") for e in msgs
              if e["kind"] == "sensor.implausible"]
    assert events and "discarded a sample with x = 99999" in events[0]["text"] and events[0]["data"]["field"] == "x"
    assert sum(m["discarded"] for m in ins_only["process/navigation-from-ins"]) == 20


@pytest.mark.mission
def test_a_heading_pushed_over_pi_is_wrapped_not_refused(ins_only) -> None:
    pairs = [(s, r) for s, r in zip(ins_only["sensor/ins"], ins_only["rep/navigation/navigation-from-ins"])
             if 20.0 <= s["t"] < 22.0]
    assert len(pairs) == 40 and all(s["attitude"][2] >= math.pi for s, _ in pairs)  # the bias pushed it over
    for s, r in pairs:
        assert r["valid"] and r["value"]["psi"] == pytest.approx(s["attitude"][2] - 2.0 * math.pi, abs=1e-12)
        assert -math.pi <= r["value"]["psi"] < math.pi
        assert (r["value"]["phi"], r["value"]["theta"]) == tuple(s["attitude"][:2])


@pytest.mark.mission
def test_a_torpedo_without_the_ins_publishes_nothing_on_its_topic(tmp_path) -> None:
    status, messages = run_in_code({
        "name": "no-ins", "vehicle": {"type": "torpedo"}, "clock": {"until": 2},
        "agents": [{"type": "constant-commands", "params": {"commands": {"n_rpm": 1000}}}],
    }, tmp_path / "run.mcap")
    assert "sensor/imu" in messages and "sensor/ins" not in messages


def test_the_agent_is_registered() -> None:
    plugin = Registry.from_entry_points().get("agents", "navigation-from-ins")
    assert plugin is not None and plugin.obj is NavigationFromIns


@pytest.mark.mission
def test_the_diagnostic_agent_catches_a_stuck_ins_and_invalidates_its_navigation_only(tmp_path) -> None:
    """The INS beside the IMU, pressure sensor and DVL and the navigation filter: the INS sticks at 10 s; the
    diagnostic agent says so and invalidates navigation-from-ins's representations, not the filter's."""
    status, m = run_in_code({
        "name": "ins-stuck",
        "vehicle": {"type": "torpedo", "rate_hz": 20,
                    "params": {"integration_step": 0.05,
                               "sensors": {"ins": {"enabled": True, "rate_hz": 20}, "sonar_forward": {"enabled": False}},
                               "initial": {"position": [0, 0, 10], "nu": [1.2, 0, 0, 0, 0, 0]}},
                    "faults": [{"sensor": "ins", "type": "stuck", "start": 10}]},
        "environment": {"seed": 3, "bottom_depth": 40},
        "clock": {"until": 20, "fast_hz": 20},
        "agents": [{"type": "constant-commands", "params": {"commands": {"n_rpm": 1200, "rudder_rad": 0.02,
                                                                        "stern_plane_rad": -0.05}}},
                   {"type": "navigation-from-ins"}, {"type": "attitude-from-imu"}, {"type": "depth-from-pressure"},
                   {"type": "velocity-from-dvl"}, {"type": "navigation"}, {"type": "diagnostic"}],
    }, tmp_path / "run.mcap")
    assert status != "failed"
    events = [e for k, v in m.items() if k.startswith("event/") for e in v]
    faults = [e for e in events if e["kind"].startswith("sensor.") and e["data"].get("subject") == "sensor ins"]
    assert faults and faults[0]["kind"] == "sensor.stuck", faults
    assert 10.0 < faults[0]["t"] <= 12.0  # the bound on a stuck depth sensor, for the same detector
    assert faults[0]["data"]["targets"] == ["navigation/navigation-from-ins"]
    assert not [e for e in faults if e["t"] < 10.0]  # no false alarm on the clean INS
    off = [v for v in m["validity"] if not v["valid"]]
    assert off and {(v["kind"], v["source"]) for v in off} == {("navigation", "navigation-from-ins")}, off
    assert 10.0 < off[0]["t"] <= 12.0
    filtered = [r for r in m["rep/navigation/navigation"] if r["context"]["stamp"] > 13.0]
    assert filtered and all(r["valid"] for r in filtered)  # the filter's own estimate is not touched
