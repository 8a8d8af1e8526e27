"""The free surface: buoyant vehicles float at the draft their hull's geometry gives; what the envelope and the
built-in missions do about the surface and the depth.

The floating drafts are computed here from the geometry alone: a horizontal cylinder of diameter D floats
where the circular segment below the waterline displaces W / (rho g) per unit of the volume's length,
A(h) / (pi D^2 / 4) = W / B, with A(h) = r^2 acos((r - h) / r) - (r - h) sqrt(2 r h - h^2) the area of a
segment of height h (solved with scipy); a box of height H where h / H = W / B. The vehicles are released at
depth with no thrust, rise on their buoyancy and must settle there: the hull's centre at z = h - D/2 (NED,
z down), never leaving the water.
"""

from __future__ import annotations

import asyncio
import json
import math
from typing import Any

import numpy as np
import pytest
import yaml
from scipy.optimize import brentq

from eaauvs import Runtime
from eaauvs._mission import Mission
from eaauvs._recording import read_json

from agents.diagnostic import SENSOR_POLICIES, Alarm, StreamMonitor
from agents.safety import SafetyParams
from eaauvs._environment import Environment
from vehicles.forces.restoring import BOX, CIRCLE, FreeSurface, Restoring, submerged_fraction
from vehicles.openrov import OpenROVParams, build_openrov
from vehicles.remus100 import Remus100Params, build_remus100, fossen_environment
from vehicles.remus100_fossen import simulate as simulate_remus
from eaauvs._rigid_body import RigidBody, initial_state
from vehicles.torpedo import TorpedoParams, build_torpedo
from vehicles.torpedo import simulate as simulate_torpedo

from conftest import MISSIONS, endpoint, run_cli


def segment_draft(diameter: float, weight: float, buoyancy: float) -> float:
    """h, m: the submerged height of a floating horizontal cylinder, from the segment's area (geometry only)."""
    r = 0.5 * diameter

    def area(h: float) -> float:
        return r * r * math.acos((r - h) / r) - (r - h) * math.sqrt(2.0 * r * h - h * h)

    return brentq(lambda h: area(h) / (math.pi * r * r) - weight / buoyancy, 0.0, diameter, xtol=1e-15)


# -- the submerged fraction --------------------------------------------------------------------------------------


@pytest.mark.parametrize("section", [CIRCLE, BOX])
def test_submerged_fraction_from_emerged_to_submerged(section):
    height = 0.19
    assert submerged_fraction(0.5 * height, height, section) == 1.0  # exactly: deep results are unchanged
    assert submerged_fraction(3.0, height, section) == 1.0
    assert submerged_fraction(-0.5 * height, height, section) == 0.0
    assert submerged_fraction(-3.0, height, section) == 0.0
    assert submerged_fraction(0.0, height, section) == pytest.approx(0.5, abs=1e-15)  # centre at the surface
    zs = np.linspace(-0.5 * height, 0.5 * height, 101)
    f = np.array([submerged_fraction(z, height, section) for z in zs])
    assert np.all(np.diff(f) > 0.0)
    assert f + f[::-1] == pytest.approx(np.ones_like(f), abs=1e-14)  # a section symmetric about its centre
    if section == BOX:
        assert f == pytest.approx((zs + 0.5 * height) / height, abs=1e-15)
    else:  # the segment's area, against the quadrature of the chord width 2 sqrt(h (D - h))
        h = 0.3 * height
        chord = np.linspace(0.0, h, 20001)
        width = 2.0 * np.sqrt(np.maximum(chord * (height - chord), 0.0))
        area = float(np.sum(0.5 * (width[1:] + width[:-1]) * np.diff(chord)))
        assert submerged_fraction(h - 0.5 * height, height, section) == pytest.approx(
            area / (math.pi * height * height / 4.0), rel=1e-6)
    assert submerged_fraction(-1.0, height, 0.0) == 1.0  # no free surface


def test_restoring_below_the_radius_is_the_deep_one_exactly():
    env = Environment()
    free = Restoring(30.0, (0, 0, 0.02), (0, 0, 0), volume=0.03, surface=FreeSurface(0.19))
    deep = Restoring(30.0, (0, 0, 0.02), (0, 0, 0), volume=0.03)
    body = RigidBody(30.0, (0, 0, 0.02), np.eye(3), np.eye(6))
    for z in (0.095, 0.2, 10.0):
        s = body.state(0.0, initial_state((0, 0, z), (0.1, -0.2, 0.3)), env, {})
        assert np.array_equal(free.force(s, {}, env), deep.force(s, {}, env))
    s = body.state(0.0, initial_state((0, 0, 0.0)), env, {})
    heave = free.force(s, {}, env)[2]
    assert heave == pytest.approx(30.0 * env.g - 0.5 * env.rho * env.g * 0.03, rel=1e-12)  # half the hull out


# -- the fused kernels at the surface ------------------------------------------------------------------------------


def surface_states(rng: np.random.Generator, n: int, diameter: float):
    for _ in range(n):
        yield initial_state(position=(rng.normal(0, 5), rng.normal(0, 5), rng.uniform(-0.6, 0.6) * diameter),
                            euler=rng.uniform(-0.5, 0.5, 3), nu=np.r_[rng.uniform(-0.5, 2.0), rng.normal(0, 0.3, 5)])


def test_torpedo_fused_step_equals_the_contributors_through_the_surface():
    env = Environment(current_speed=0.3, current_direction=0.7)
    p = TorpedoParams()
    body, contributors, _ = build_torpedo(p, env)
    body.propeller.n_rpm = 1000.0
    assert body.fused(contributors)
    restoring = contributors[0]
    emerged = 0
    for x in surface_states(np.random.default_rng(5), 60, p.diameter):
        emerged += restoring.fraction(x[2]) < 1.0
        fast = body.rk4(1.0, x, 0.01, {}, env, contributors, {})
        slow = RigidBody.rk4(body, 1.0, x, 0.01, {}, env, contributors, {})
        np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)  # as tests/test_torpedo.py's deep states
    assert emerged > 30


def test_remus100_fused_path_equals_the_contributors_through_the_surface():
    env = fossen_environment(0.3, 1.0)
    p = dict(buoyancy_n=320.0)
    (bf, cf), (bc, cc) = (build_remus100(Remus100Params(fused=f, **p), env) for f in (True, False))
    assert bf._fusable(cf)
    lags = np.zeros(3)
    for x13 in surface_states(np.random.default_rng(6), 40, 0.19):
        x = np.concatenate((x13, lags))
        u = {"rudder_rad": 0.1, "stern_plane_rad": -0.05, "n_rpm": 1200.0}
        d_f, d_c = bf.fused_derivative(2.0, x, u, env), bf.composed_derivative(2.0, x, u, env, cf, {})
        np.testing.assert_allclose(d_f, d_c, rtol=1e-12, atol=1e-12 * (1.0 + np.max(np.abs(d_c))))
        for step in ("rk4", "semi_implicit_euler"):
            y_f = getattr(bf, step)(2.0, x, 0.02, u, env, cf, {})
            y_c = getattr(bc, step)(2.0, x, 0.02, u, env, cc, {})
            np.testing.assert_allclose(y_f, y_c, rtol=1e-12, atol=1e-12)


# -- floating drafts from the geometry -----------------------------------------------------------------------------


def test_buoyant_torpedo_released_at_depth_floats_at_its_segment_draft():
    p = TorpedoParams()  # Prestero's B = 308 N > W = 299 N, D = 19.1 cm
    env = Environment()
    body, _, _ = build_torpedo(p, env)
    weight, buoyancy = p.mass * env.g, body.restoring.buoyancy(env, 0.0)
    h = segment_draft(p.diameter, weight, buoyancy)
    z_float = h - 0.5 * p.diameter
    assert h == pytest.approx(0.1781, abs=1e-4) and z_float == pytest.approx(0.0826, abs=1e-4)
    t, X = simulate_torpedo(p, {}, 150.0, x0=initial_state((0.0, 0.0, 3.0)), env=env, every=10)
    z = X[:, 2]
    assert z[np.searchsorted(t, 20.0)] < 0.2  # it rose on its 9 N (at about 0.19 m/s)
    assert z.min() > -0.5 * p.diameter and z.min() > z_float - 0.05  # never out of the water: 3 cm of overshoot
    late = t >= 120.0
    assert np.max(np.abs(z[late] - z_float)) < 1e-6  # settled where B(z) = W
    assert np.max(np.abs(X[late, 9])) < 1e-5  # no heave


def test_buoyant_remus100_floats_at_its_segment_draft():
    p = Remus100Params(buoyancy_n=1.02 * 31.0294 * 9.81)  # 2 % buoyant (Fossen's is neutral)
    env = fossen_environment()
    start = np.zeros(16)
    start[2], start[3] = 2.0, 1.0
    # Fossen's heave damping is light (D33 = M33 / 20, no cross-flow drag in heave, and no wave-making here):
    # the heave at the surface decays by e in about 40 s, so it settles to the micrometre in about 400 s
    tr = simulate_remus({}, 450.0, 0.02, params=p, initial=start, every=25)
    body, _ = build_remus100(p, env)
    h = segment_draft(p.diameter_m, body.m * env.g, p.buoyancy_n)
    z = tr.eta[:, 2]
    assert z.min() > -0.5 * p.diameter_m
    assert np.max(np.abs(z[tr.t >= 400.0] - (h - 0.5 * p.diameter_m))) < 1e-6


@pytest.mark.parametrize("surplus", [1.05, 1.25])
def test_buoyant_openrov_released_at_depth_floats_at_its_box_draft(surplus):
    env = Environment()
    base = OpenROVParams()
    p = OpenROVParams(buoyancy=surplus * base.mass * env.g)
    body, contributors = build_openrov(p, env)
    x, t, h = initial_state(position=(0.0, 0.0, 2.0)), 0.0, p.integration_step
    zs = []
    for _ in range(round(40.0 / h)):
        x = body.rk4(t, x, h, {}, env, contributors, {})
        t += h
        s = body.state(t, x, env, {})
        for c in contributors:
            c.advance(h, s, {}, env)
        zs.append(x[2])
    draft = p.height_m / surplus  # h / H = W / B
    assert min(zs) > -0.5 * p.height_m
    assert x[2] == pytest.approx(draft - 0.5 * p.height_m, abs=1e-6) and abs(x[9]) < 1e-5


def test_neutral_openrov_at_the_surface_sinks_until_awash():
    """Neutral, released with its centre at the surface: half out of the water, it sinks until submerged."""
    env = Environment()
    p = OpenROVParams()
    body, contributors = build_openrov(p, env)
    x, t, h = initial_state(), 0.0, p.integration_step
    for _ in range(round(5.0 / h)):
        x = body.rk4(t, x, h, {}, env, contributors, {})
        t += h
    assert x[2] > 0.5 * p.height_m  # fully submerged, and neutral from there


# -- the safety envelope's defaults come from the vehicle -----------------------------------------------------------


def test_every_vehicle_declares_valid_envelope_defaults(registry):
    for name in ("torpedo", "remus100", "openrov"):
        declared = registry.get("vehicles", name).obj.safety_defaults
        params = SafetyParams.model_validate(declared)
        way_on = name != "openrov"
        assert (params.hold_speed_m_s > 0.0, params.surface_speed_m_s > 0.0, params.hold_position) == \
            (way_on, way_on, not way_on), name


@pytest.mark.mission
@pytest.mark.parametrize("listed", [False, True])
def test_the_envelope_takes_the_torpedos_hold_speed_where_the_mission_gives_none(tmp_path, registry, listed):
    """At 3.5 m beyond a 3 m limit: hold. The torpedo's speed (1.0 m/s) and no station, unless the mission says."""
    record = tmp_path / "hold.mcap"
    limits: dict[str, Any] = {"max_depth": {"limit_m": 3.0}}
    spec: dict[str, Any] = {
        "name": "hold", "network": {"listen": [endpoint()]}, "record": str(record),
        "vehicle": {"type": "torpedo", "name": "auv1", "rate_hz": 20,
                    "params": {"initial": {"position": [0, 0, 3.5]}, "sensors": {"imu": {"rate_hz": 20}}}},
        "clock": {"until": 3.0, "fast_hz": 20}, "agents": [{"type": "depth-from-pressure"}, {"type": "ahrs"}]}
    if listed:  # listed as an agent, with one speed of the mission's own
        spec["agents"].append({"type": "safety-envelope", "params": {**limits, "hold_speed_m_s": 0.7}})
    else:
        spec["safety"] = limits
    result = asyncio.run(Runtime(Mission.model_validate(spec), registry).run())
    assert result.status == "succeeded", result.reasons
    states = [d for _, _, d in read_json(record, ["eaauvs/auv1/safety/state"])]
    hold = next(s for s in states if s["level"] == "hold")
    assert hold["override"]["speed"] == (0.7 if listed else 1.0)
    assert "north" not in hold["override"] and hold["override"]["depth"] == 3.0 - 2 * 0.5


# -- the built-in missions' depth contingencies ---------------------------------------------------------------------

SEVERITY = ["debug", "info", "warning", "error", "critical"]


def depth_fault_kinds() -> dict[str, str]:
    """Every event kind (with its severity) the diagnostic agent raises on a depth stream: the stream monitor's
    alarms (a pressure sensor's and a depth representation's alike) and the depth-against-DVL-heave check's."""
    alarms: list[Alarm] = []

    def make(event: str, subject: str, on: float, off: float, **kw: Any) -> Alarm:
        alarms.append(Alarm(event, subject, on, off, **kw))
        return alarms[-1]

    StreamMonitor("pressure", SENSOR_POLICIES["pressure"], make, lambda: ())
    kinds = {a.event: a.severity for a in alarms}
    kinds["sensor.drift"] = Alarm("sensor.drift", "depth/x vs DVL heave", 0.0, 5.0).severity  # the vertical cross check's
    return kinds


def covers(contingency: dict[str, Any], kind: str, severity: str) -> bool:
    """The decision agent's rule: a kind, or a prefix ending in '.', at or above min_severity."""
    kinds = contingency["events"]
    named = any(kind == k or (k.endswith(".") and kind.startswith(k)) for k in kinds)
    return named and SEVERITY.index(severity) >= SEVERITY.index(contingency.get("min_severity", "warning"))


def test_every_depth_contingency_of_the_built_in_missions_covers_every_depth_fault():
    kinds = depth_fault_kinds()
    assert {"sensor.stuck", "sensor.timeout", "sensor.spike", "sensor.delayed", "sensor.drift"} <= set(kinds)
    seen = 0
    for path in sorted(MISSIONS.glob("*.yaml")):
        plan = yaml.safe_load(path.read_text()).get("plan") or {}
        for c in plan.get("contingencies", []):
            if c.get("match", {}).get("targets") != "depth":
                continue
            seen += 1
            missing = [k for k, severity in kinds.items() if not covers(c, k, severity)]
            assert not missing, f"{path.name}: contingency {c['name']!r} misses {missing}"
    assert seen >= 1  # torpedo-survey's depth-sensor-lost


DRIFT_PA_S = 201.5  # 0.02 m/s at 1027 kg/m^3, as missions/diagnostics-drift.yaml
DRIFT_AT = 240.0


@pytest.mark.mission
def test_torpedo_survey_surfaces_on_a_drifting_depth_sensor(tmp_path):
    """torpedo-survey with its pressure sensor drifting instead of sticking: caught, re-planned, surfaced."""
    spec = yaml.safe_load((MISSIONS / "torpedo-survey.yaml").read_text())
    spec["vehicle"]["faults"] = [{"sensor": "pressure", "type": "drift", "start": DRIFT_AT, "magnitude": DRIFT_PA_S}]
    spec["success"] = [c for c in spec["success"] if c.get("event") != "sensor.stuck"]
    path = tmp_path / "torpedo-survey-drift.yaml"
    path.write_text(yaml.safe_dump(spec))
    record = tmp_path / "run.mcap"
    proc = run_cli("run", str(path), "--listen", endpoint(), "--record", str(record), "--json", "--no-progress",
                   timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert json.loads(proc.stdout)["status"] == "succeeded"
    events = [d for t, _, d in read_json(record) if t.startswith("eaauvs/auv1/event/")]
    drift = next(e for e in events if e["kind"] == "sensor.drift")
    assert DRIFT_AT < drift["t"] <= DRIFT_AT + 30.0  # 11 s measured: 0.22 m of drift
    replan = next(e for e in events if e["kind"] == "plan.contingency")
    assert replan["data"]["contingency"] == "depth-sensor-lost" and replan["t"] == drift["t"]
    kinds = [e["kind"] for e in events]
    assert kinds.count("plan.aborted") == 1 and "plan.failed" not in kinds
    truth = [d for _, _, d in read_json(record, ["eaauvs/auv1/truth"])]
    after = [d["eta"][2] for d in truth if d["t"] >= DRIFT_AT]
    assert max(after) < 10.5  # the drift reads deeper: the autopilot climbs, never dives after it
    assert 0.0 < after[-1] < 0.5  # at the surface, afloat (the hull's centre 8 cm down when at rest)
    assert min(d["eta"][2] for d in truth) > -0.5 * TorpedoParams().diameter  # never out of the water
