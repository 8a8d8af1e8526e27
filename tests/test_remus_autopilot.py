"""Fossen's REMUS 100 depth and heading autopilots: the standard case end to end, and the laws alone.

The reference numbers are Fossen's ``depthHeadingAutopilot`` (PythonVehicleSimulator
``vehicles/remus100.py`` with ``integralSMC`` and ``refModel3``), transcribed line by line and run on
truth, noise-free, on our ``remus100`` plant with his semi-implicit Euler step at 0.02 s, z_d = 30 m,
psi_d = 50 deg, n = 1525 rpm, V_c = 0.5 m/s, beta_c = 170 deg, from rest at the surface:

- depth within 0.2 m of 30 m from 208.5 s on; at most 30.047 m (0.047 m overshoot, near 300 s);
  mean 30.042 m over [280, 300] s (the setpoint filter's 50 s time constant is still closing);
- heading within 1 deg of 50 deg from 83.1 s on (0.5 deg from 94.7 s); no overshoot (50.000 deg);
  mean 49.990 deg from 120 s;
- fins after 150 s: standard deviation 0.04 deg (stern planes), 0.00 deg (rudder).

The mission sees the vehicle through noisy sensors only (IMU 0.2 / 0.5 deg, gyro 0.005 rad/s, pressure
10 Pa); over seeds 1 to 8 its truth gave: depth settling 208.1 to 208.7 s, heading settling (1 deg)
82.2 to 84.3 s, heading overshoot 0.19 to 0.33 deg (noise), heading rms error from 120 s 0.07 to
0.10 deg, fins' standard deviation 0.5 to 0.6 deg. The bounds below sit around those.
"""

from __future__ import annotations

import asyncio
import json
import math
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from agents.action.remus_autopilot import (IntegralSMC, ReferenceModel3, RemusDepthAutopilot,
                                           RemusDepthParams, RemusHeadingAutopilot, RemusHeadingParams, ssa)
from agents.perception.attitude import AttitudeFromImu, AttitudeParams
from eaauvs._messages import SafetyState
from eaauvs._recording import read_json
from eaauvs._sensor_messages import ImuSample

from conftest import MISSIONS, REPO, endpoint

MISSION = MISSIONS / "remus100-depth-heading.yaml"
ROOT = "eaauvs/remus1"

# Fossen's run on truth (module docstring)
FOSSEN_DEPTH_SETTLE_S = 208.5  # |z - 30| <= 0.2 m from here on
FOSSEN_HEADING_SETTLE_S = 83.1  # |psi - 50 deg| <= 1 deg from here on
FOSSEN_DEPTH_MEAN_END_M = 30.042  # mean over [280, 300] s


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float) -> float:
    """The first time after which |y - target| stays within band (inf if it never does)."""
    outside = np.nonzero(np.abs(y - target) > band)[0]
    if len(outside) == 0:
        return float(t[0])
    return float(t[outside[-1] + 1]) if outside[-1] + 1 < len(t) else math.inf


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    record = tmp_path_factory.mktemp("remus") / "run.mcap"
    proc = subprocess.run([sys.executable, "-m", "eaauvs", "run", str(MISSION), "--listen", endpoint(),
                           "--record", str(record), "--json", "--no-progress"],
                          capture_output=True, text=True, timeout=120, cwd=REPO, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = json.loads(proc.stdout)
    truth = [d for _, _, d in read_json(record, [f"{ROOT}/truth"])]
    reps = [d for _, _, d in read_json(record, [f"{ROOT}/rep/depth/depth-from-pressure"])]
    att = [d for _, _, d in read_json(record, [f"{ROOT}/rep/attitude/attitude-from-imu"])]
    cmds = {name: [d for _, _, d in read_json(record, [f"{ROOT}/actuator/{name}"]) if d["source"] == source]
            for name, source in (("stern_plane_rad", "remus-depth-autopilot"),
                                 ("rudder_rad", "remus-heading-autopilot"))}
    return SimpleNamespace(
        result=result,
        t=np.array([d["t"] for d in truth]),
        z=np.array([d["eta"][2] for d in truth]),
        psi_deg=np.degrees(np.unwrap([d["eta"][5] for d in truth])),
        fins={name: np.array([d["state"][name] for d in truth]) for name in ("stern_plane_rad", "rudder_rad")},
        rep_t=np.array([d["stamp"] for d in reps]), rep_z=np.array([d["value"]["depth"] for d in reps]),
        att_t=np.array([d["stamp"] for d in att]), att_conf=np.array([d["confidence"] for d in att]),
        cmds=cmds,
    )


@pytest.mark.mission
def test_mission_succeeds_with_every_criterion(run):
    assert run.result["status"] == "succeeded"
    assert [c["passed"] for c in run.result["criteria"]] == [True, True, True]
    assert run.t[-1] == pytest.approx(300.0)


@pytest.mark.mission
def test_depth_settles_as_fossen_with_small_overshoot_and_steady_error(run):
    t, z = run.t, run.z
    assert settling_time(t, z, 30.0, 0.2) == pytest.approx(FOSSEN_DEPTH_SETTLE_S, abs=3.0)
    assert settling_time(t, z, 30.0, 1.0) == pytest.approx(154.9, abs=3.0)  # Fossen: 154.9 s
    assert z.max() - 30.0 < 0.1  # Fossen: 0.047 m
    end = t >= 280.0
    assert np.mean(z[end]) == pytest.approx(FOSSEN_DEPTH_MEAN_END_M, abs=0.03)
    assert np.max(np.abs(z[t >= 250.0] - 30.0)) < 0.1


@pytest.mark.mission
def test_heading_settles_as_fossen_without_overshoot_beyond_the_noise(run):
    t, psi = run.t, run.psi_deg
    assert settling_time(t, psi, 50.0, 1.0) == pytest.approx(FOSSEN_HEADING_SETTLE_S, abs=4.0)
    assert settling_time(t, psi, 50.0, 2.0) == pytest.approx(71.4, abs=3.0)  # Fossen: 71.4 s
    assert psi.max() - 50.0 < 0.6  # Fossen: none; here heading noise of 0.5 deg through the law
    after = t >= 120.0
    assert abs(np.mean(psi[after]) - 50.0) < 0.1
    assert np.sqrt(np.mean((psi[after] - 50.0) ** 2)) < 0.2


@pytest.mark.mission
def test_fins_are_quiet_after_settling(run):
    after = run.t >= 150.0
    for name, fin in run.fins.items():
        assert math.degrees(np.std(fin[after])) < 1.0, name  # a limit cycle would be several degrees
        assert np.max(np.abs(fin)) <= math.radians(15.0) + 1e-12


@pytest.mark.mission
def test_perceived_depth_agrees_with_truth(run):
    after = run.rep_t >= 250.0
    truth_at = np.interp(run.rep_t[after], run.t, run.z)
    assert np.max(np.abs(run.rep_z[after] - truth_at)) < 0.01  # rho passed in the mission: about 1 mm of noise


@pytest.mark.mission
def test_commands_every_step_and_safe_state_last(run):
    for name, cmds in run.cmds.items():
        assert len(cmds) >= 300 * 50, name  # every fast-loop step
        assert cmds[-1]["value"] == 0.0 and cmds[-1]["t"] == pytest.approx(300.0), name


@pytest.mark.mission
def test_attitude_confidence_is_earned(run):
    conf = run.att_conf[run.att_t >= 1.0]
    assert 0.8 < np.median(conf) < 0.95
    assert conf.min() > 0.5
    assert run.att_conf.std() > 0.01  # not a fixed value


# -- the laws alone -------------------------------------------------------------------------------------------


def fossen_smc(**overrides) -> IntegralSMC:
    p = RemusHeadingParams(**overrides)
    return IntegralSMC(p.t_nomoto, p.k_nomoto, p.lam, p.phi_b, p.k_d, p.k_sigma,
                       ReferenceModel3(p.wn_d, p.zeta_d, math.radians(p.r_max_deg_s)))


@pytest.mark.parametrize("plant_k, plant_t, disturbance", [(0.25, 1.0, 0.0), (0.2, 1.5, 0.005)],
                         ids=["nominal", "mismatched-and-disturbed"])
def test_ismc_converges_on_a_first_order_yaw_model(plant_k, plant_t, disturbance):
    """T r_dot + r = K (delta + d), psi_dot = r: the law's Nomoto model; the second case is 20 % off in K, 50 % in T."""
    smc = fossen_smc()
    h, psi, r = 0.02, 0.0, 0.0
    target = math.radians(50.0)
    limit = math.radians(15.0)
    deltas, errors, rates = [], [], []
    for _ in range(int(300 / h)):
        delta = max(-limit, min(limit, smc.update(psi, r, target, h)))
        r_dot = (plant_k * (delta + disturbance) - r) / plant_t
        r += h * r_dot
        psi += h * r
        deltas.append(delta)
        errors.append(psi - target)
        rates.append(smc.ref.v)
    errors_deg = np.degrees(errors)
    assert abs(errors_deg[-1]) < 0.01
    assert np.max(np.abs(errors_deg[int(150 / h):])) < 0.05  # settled and stays
    assert np.max(errors_deg) < 1.0  # little overshoot
    assert np.max(np.abs(deltas)) < limit  # bounded, never saturated
    assert np.max(np.abs(rates)) <= math.radians(5.0) + 1e-12  # the reference model's rate limit
    if disturbance:
        assert smc.e_int != 0.0  # the integral carries the disturbance
        assert deltas[-1] == pytest.approx(-disturbance, abs=1e-4)


def test_ismc_turns_the_short_way_round():
    smc = fossen_smc()
    h, psi, r = 0.02, math.radians(10.0), 0.0
    smc.ref.x = psi
    seen = []
    for _ in range(int(200 / h)):
        delta = smc.update(psi, r, math.radians(350.0), h)
        r += h * (0.25 * delta - r)
        psi += h * r
        seen.append(psi)
    assert min(seen) > math.radians(-25.0)  # through north, not through south
    assert abs(math.degrees(ssa(psi - math.radians(350.0)))) < 0.05


# -- holding, refusing, safe state ------------------------------------------------------------------------------


class FakeReps:
    def __init__(self, clock) -> None:
        self.clock = clock
        self.latest: dict[str, SimpleNamespace] = {}

    def best(self, kind, *, max_age=None):
        rep = self.latest.get(kind)
        if rep is None or (max_age is not None and self.clock.t - rep.stamp > max_age):
            return None
        return rep


class FakeCtx:
    def __init__(self) -> None:
        self.t = 0.0
        self.name = "ap"
        self.period = 0.02
        self.reps = FakeReps(self)
        self.published: list[tuple[str, float]] = []
        self.events: list[str] = []
        self.callbacks: dict[str, object] = {}
        self.bus = self  # keys are the suffixes themselves

    def now(self) -> float:
        return self.t

    def key(self, suffix) -> str:
        return suffix

    def publish(self, suffix, msg) -> None:
        self.published.append((suffix, msg.value))

    def event(self, kind, text, severity="info", **data) -> None:
        self.events.append(kind)

    def subscribe(self, suffix, model, callback=None, **options):
        self.callbacks[suffix] = callback
        return None

    def deliver(self, suffix, msg) -> None:
        self.callbacks[suffix](suffix, msg)

    def handle(self, suffix, model, handler, **options):
        return None

    def put(self, kind, stamp, **value) -> None:
        self.reps.latest[kind] = SimpleNamespace(stamp=stamp, value=value)


@pytest.mark.parametrize("cls, params, actuator", [
    (RemusDepthAutopilot, RemusDepthParams(), "actuator/stern_plane_rad"),
    (RemusHeadingAutopilot, RemusHeadingParams(), "actuator/rudder_rad"),
], ids=["depth", "heading"])
def test_autopilot_holds_when_missing_stale_or_non_finite_and_zeroes_when_safe(cls, params, actuator):
    ctx = FakeCtx()
    agent = cls(ctx, params)
    asyncio.run(agent.setup())
    agent.step()  # nothing yet: a neutral fin, published
    assert ctx.published == [(actuator, 0.0)]
    good = dict(phi=0.0, theta=0.02, psi=0.5, p=0.0, q=0.001, r=0.01)
    for k in range(10):
        ctx.t = 0.02 * (k + 1)
        ctx.put("depth", ctx.t, depth=5.0)
        ctx.put("attitude", ctx.t, **good)
        agent.step()
    held = ctx.published[-1][1]
    assert held != 0.0 and math.isfinite(held)
    for bad in ({**good, "theta": math.nan, "psi": math.inf}, {**good, "q": "x", "r": None}):
        ctx.t += 0.02
        ctx.put("attitude", ctx.t, **bad)
        agent.step()
        assert ctx.published[-1] == (actuator, held)
    ctx.put("attitude", ctx.t, **good)
    ctx.t += 1.0  # now stale
    agent.step()
    assert ctx.published[-1] == (actuator, held)
    assert ctx.events == ["autopilot.holding"]  # once, when holding began
    ctx.t += 0.02
    ctx.put("attitude", ctx.t, **good)
    ctx.put("depth", ctx.t, depth=5.0)
    agent.step()
    assert ctx.published[-1][1] != held and ctx.events[-1] == "autopilot.resumed"
    agent.safe()
    assert ctx.published[-1] == (actuator, 0.0)
    # the envelope's all-stop: the fin at zero every step, whatever the representations say
    ctx.deliver("safety/state", SafetyState(t=ctx.t, level="all_stop"))
    for _ in range(3):
        ctx.t += 0.02
        ctx.put("attitude", ctx.t, **good)
        ctx.put("depth", ctx.t, depth=5.0)
        agent.step()
        assert ctx.published[-1] == (actuator, 0.0)
    ctx.deliver("safety/state", SafetyState(t=ctx.t, level="nominal"))
    ctx.t += 0.02
    ctx.put("attitude", ctx.t, **good)
    agent.step()
    assert ctx.published[-1][1] != 0.0  # control resumes, from a law restarted at the measurements


def test_autopilot_params_refuse_non_finite():
    with pytest.raises(ValueError):
        RemusDepthParams(kp_theta=math.inf)
    with pytest.raises(ValueError):
        RemusHeadingParams(target_deg=math.nan)


def test_attitude_confidence_falls_when_the_gyro_disagrees():
    def confidences(gyro_r: float) -> list[float]:
        agent = AttitudeFromImu(FakeCtx(), AttitudeParams())
        asyncio.run(agent.setup())
        out = []
        for k in range(200):  # 2 s at 100 Hz, turning at 0.2 rad/s
            t = 0.01 * k
            psi = math.remainder(3.0 + 0.2 * t, math.tau)  # crosses +-pi
            sample = ImuSample(t=t, attitude=(0.0, 0.0, psi), angular_rate=(0.0, 0.0, gyro_r),
                               specific_force=(0.0, 0.0, -9.81))
            c = agent._confidence(sample)
            if c is not None:
                out.append(c)
        return out

    agrees, stuck = confidences(0.2), confidences(0.0)
    assert min(agrees) > 0.999  # noise-free and consistent
    assert max(stuck[-100:]) == pytest.approx(1.0 / (1.0 + 0.2 / 0.2), abs=1e-6)  # mismatch 0.2 rad/s halves it
