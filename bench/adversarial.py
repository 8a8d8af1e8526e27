"""Adversarial scenario suite for the diagnostic agent.

A generator crosses vehicles (torpedo, remus100, openrov, searazor), manoeuvres
(level, diving, pitch reversals, heading reversals, turns in a current,
surfacing) and fault classes (stuck, dropout, intermittent dropout, drift at
three rates, bias on one channel, noise burst, delay, spike, two faults at
once), with onsets, magnitudes and seeds drawn from a seeded generator. Each
scenario is a mission dict (the shipped missions' agent lists per vehicle)
and a truth table: which sensor is faulty, from when to when.

Each mission runs on the simulated clock, in this process, one at a time,
with a recording. The judge reads the recording's events and validity
changes and compares the diagnostic agent's alarms with the truth table:

- an **alarm** is an event of the diagnostic agent of severity warning or
  worse about a sensor (kind ``sensor.*``, ``camera.*``, ``dvl.*``), or an
  invalidation it published on ``validity`` (one with no such event at the
  same instant naming the same representation);
- an alarm **blames** the sensors that its ``targets``, ``subject`` and
  ``stream`` name, either directly (``sensor pressure``) or through the
  representation kinds they produce (``depth/depth-from-pressure`` ->
  pressure; a fused kind, ``navigation``, blames every sensor it fuses);
- a fault is **detected** when an alarm falls in its window [onset, end +
  grace]; its **latency** is the first alarm blaming its sensor minus the
  onset; its **blame is right** when every alarm in its window blames a
  sensor faulty at that time, and at least one blames this one;
- a **false alarm** is an alarm outside every fault window (+ grace) or one
  that blames only healthy sensors.

A single spike is a special case: the README's table expects it rejected
with no alarm (an info ``sensor.spike`` or ``perception.rejected``). Its row
counts the info-level rejections as its detections and also counts warnings.

Usage (from the repository root, on a shared machine at low priority):

    nice -n 19 .venv/bin/python bench/adversarial.py [--quick] [--hours H] [--seed S] [--json FILE]
        [--only VEHICLE] [--runs N] [--classes a,b] [--one VEHICLE:MANOEUVRE:CLASS:SEED] [--write DIR]

``--one`` runs one scenario and prints its truth table, its alarms and the
verdict; with ``--write DIR`` the mission is written there as YAML too, to be
run again with ``eaauvs run``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import platform
import random
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable

REPO = Path(__file__).resolve().parent.parent

VEHICLES = ("torpedo", "remus100", "openrov", "searazor")
MANOEUVRES = ("level", "diving", "pitch_reversals", "heading_reversals", "turn_in_current", "surfacing")
FAULT_CLASSES = ("stuck", "dropout", "intermittent", "drift_slow", "drift_medium", "drift_fast", "bias",
                 "noise_burst", "delay", "spike", "double")
WARNING_OR_WORSE = frozenset({"warning", "error", "critical"})
ALARM_PREFIXES = ("sensor.", "camera.", "dvl.")
SLOW_PERIOD = 0.5  # s, the diagnostic's default slow loop (2 Hz)

# -- what each vehicle carries -----------------------------------------------------------------------

# The sensors a fault may be injected into, with a weight (how often it is chosen), per vehicle. The power
# sensors (battery, leak, housing pressure) raise dangers rather than sensor faults, the forward sonar sees
# nothing without obstacles, and the cameras are off (their rendering costs real time): none is drawn.
FAULTABLE: dict[str, dict[str, float]] = {
    "torpedo": {"pressure": 3.0, "imu": 2.0, "dvl": 2.0, "sonar": 1.0},
    "remus100": {"pressure": 3.0, "imu": 2.0, "dvl": 2.0, "sonar": 1.0},
    "openrov": {"pressure": 3.0, "imu": 2.0, "dvl": 2.0},
    "searazor": {"imu": 2.0, "encoders": 2.0, "sonar": 2.0, "pressure": 1.0},
}

# The representation kinds each sensor's faults show in (what the judge accepts as blaming that sensor).
# Fused kinds name every sensor they fuse: blaming one of them for a fault of any is not a wrong blame.
KIND_SENSORS: dict[str, frozenset[str]] = {
    "depth": frozenset({"pressure"}),
    "attitude": frozenset({"imu"}),
    "heading": frozenset({"imu"}),
    "velocity": frozenset({"dvl"}),
    "altitude": frozenset({"sonar"}),
    "range": frozenset({"sonar"}),
    "odometry": frozenset({"encoders"}),
    "hull_attitude": frozenset({"imu", "sonar"}),
    "hull_edges": frozenset({"camera"}),
    "obstacle": frozenset({"sonar_forward"}),
    "navigation": frozenset({"imu", "dvl", "pressure", "encoders"}),
}
SENSOR_NAMES = ("pressure", "imu", "dvl", "sonar_forward", "sonar", "encoders", "camera", "battery", "leak",
                "internal_pressure", "ins")

# Sample periods (s) as the generated missions run them: a single spike's window is one sample long.
PERIODS = {"pressure": 0.1, "imu": 0.02, "dvl": 0.2, "sonar": 0.1, "encoders": 0.02}

# Realistic magnitudes, per sensor and channel: (channel or None, unit, {class: (low, high)}). A drawn
# magnitude gets a random sign for offsets. Pressure: 1 m of sea water is about 10 070 Pa.
PA_PER_M = 10070.0
MAGNITUDES: dict[str, list[tuple[str | None, dict[str, tuple[float, float]]]]] = {
    "pressure": [(None, {
        "bias": (0.3 * PA_PER_M, 3.0 * PA_PER_M),
        "drift_slow": (0.005 * PA_PER_M, 0.01 * PA_PER_M),  # m/s: the diagnostic goal starts at 0.005
        "drift_medium": (0.01 * PA_PER_M, 0.03 * PA_PER_M),
        "drift_fast": (0.05 * PA_PER_M, 0.2 * PA_PER_M),
        "noise_burst": (0.05 * PA_PER_M, 0.5 * PA_PER_M),
        "spike": (2.0 * PA_PER_M, 20.0 * PA_PER_M),
    })],
    "imu": [
        ("attitude[0]", {"bias": (0.02, 0.15), "drift_slow": (2e-4, 1e-3), "drift_medium": (1e-3, 5e-3),
                         "drift_fast": (0.01, 0.05), "noise_burst": (0.02, 0.2), "spike": (0.3, 1.5)}),
        ("attitude[1]", {"bias": (0.02, 0.15), "drift_slow": (2e-4, 1e-3), "drift_medium": (1e-3, 5e-3),
                         "drift_fast": (0.01, 0.05), "noise_burst": (0.02, 0.2), "spike": (0.3, 1.5)}),
        ("attitude[2]", {"bias": (0.02, 0.3), "drift_slow": (2e-4, 1e-3), "drift_medium": (1e-3, 5e-3),
                         "drift_fast": (0.01, 0.05), "noise_burst": (0.02, 0.3), "spike": (0.3, 2.0)}),
        ("angular_rate[1]", {"bias": (0.01, 0.05), "drift_slow": (2e-5, 1e-4), "drift_medium": (1e-4, 5e-4),
                             "drift_fast": (1e-3, 5e-3), "noise_burst": (0.02, 0.2), "spike": (0.5, 2.0)}),
        ("angular_rate[2]", {"bias": (0.01, 0.05), "drift_slow": (2e-5, 1e-4), "drift_medium": (1e-4, 5e-4),
                             "drift_fast": (1e-3, 5e-3), "noise_burst": (0.02, 0.2), "spike": (0.5, 2.0)}),
    ],
    "dvl": [
        (f"velocity[{i}]", {"bias": (0.05, 0.3), "drift_slow": (5e-4, 2e-3), "drift_medium": (2e-3, 1e-2),
                            "drift_fast": (0.02, 0.05), "noise_burst": (0.05, 0.3), "spike": (1.0, 3.0)})
        for i in range(3)
    ],
    "sonar": [(None, {"bias": (1.0, 5.0), "drift_slow": (0.005, 0.02), "drift_medium": (0.02, 0.1),
                      "drift_fast": (0.2, 0.5), "noise_burst": (0.3, 2.0), "spike": (5.0, 15.0)})],
    "encoders": [
        (ch, {"bias": (0.3, 1.5), "drift_slow": (2e-3, 1e-2), "drift_medium": (1e-2, 5e-2),
              "drift_fast": (0.1, 0.3), "noise_burst": (0.3, 1.0), "spike": (3.0, 10.0)})
        for ch in ("left_speed", "right_speed")
    ],
}
# The Searazor's sonar measures a few centimetres to the hull, not tens of metres to the bottom.
SEARAZOR_SONAR = [(None, {"bias": (0.02, 0.1), "drift_slow": (5e-4, 2e-3), "drift_medium": (2e-3, 1e-2),
                          "drift_fast": (0.02, 0.05), "noise_burst": (0.01, 0.05), "spike": (0.1, 0.5)})]


# -- scenarios ---------------------------------------------------------------------------------------

@dataclass
class Truth:
    """One row of the truth table: this sensor is faulty from start to end (None: to the mission's end)."""

    sensor: str
    fault_class: str  # the class drawn (for 'double', each row has its own underlying class)
    type: str  # the fault type injected ('dropout' for an intermittent dropout)
    start: float
    end: float | None
    magnitude: float = 0.0
    channel: str | None = None
    segments: list[tuple[float, float]] = field(default_factory=list)  # intermittent: the dropout spells

    def window_end(self, until: float) -> float:
        return until if self.end is None else min(self.end, until)


@dataclass
class Scenario:
    vehicle: str
    manoeuvre: str
    fault_class: str  # 'none' for a no-fault run
    seed: int
    mission: dict[str, Any]
    truth: list[Truth]
    sensor: str | None = None  # the faulty sensor when forced (generate's ``sensor``)

    @property
    def key(self) -> str:
        key = f"{self.vehicle}:{self.manoeuvre}:{self.fault_class}:{self.seed}"
        return key if self.sensor is None else f"{key}:{self.sensor}"

    @property
    def until(self) -> float:
        return float(self.mission["clock"]["until"])


def _rng(*parts: Any) -> random.Random:
    return random.Random(":".join(str(p) for p in parts))


def _alternating(t0: float, t1: float, period_lo: float, period_hi: float, values: tuple[float, float],
                 rng: random.Random, first: float | None = None) -> list[list[float]]:
    """Steps that alternate between two values, each held for a random time in [period_lo, period_hi]."""
    values = (round(values[0], 4), round(values[1], 4))
    steps = [[0.0, first if first is not None else values[0]]] if t0 > 0.0 else []
    t, i = t0, 0
    while t < t1:
        steps.append([round(t, 2), values[i % 2]])
        t += rng.uniform(period_lo, period_hi)
        i += 1
    return steps


def _manoeuvre(vehicle: str, manoeuvre: str, until: float, rng: random.Random) -> dict[str, Any]:
    """The vehicle's start, environment and the setpoints (or fin commands) of one manoeuvre.

    Returns {initial, current, bottom_depth, disturbance, profile, stern_steps (REMUS pitch reversals),
    depth0, heading0_deg}.
    """
    out: dict[str, Any] = {"current": None, "disturbance": None, "stern_steps": None}
    heading0 = rng.uniform(-180.0, 180.0)
    hrad = math.radians(heading0)
    if vehicle in ("torpedo", "remus100", "openrov"):
        # The bottom first, then the depths within the altimeter's reach of it (30 m, less a margin) and the
        # DVL's (0.5-80 m): a healthy sensor out of its range is no fault to inject by accident.
        if vehicle == "openrov":
            bottom, speed = rng.uniform(8.0, 20.0), rng.uniform(0.2, 0.5)
            dmin, dmax = 2.0, bottom - 3.0
        else:
            bottom, speed = rng.uniform(20.0, 45.0), (1.2 if vehicle == "torpedo" else None)  # REMUS: n_d
            dmin, dmax = max(3.0, bottom - 26.0), bottom - 8.0
        depth0 = rng.uniform(dmin + 1.0, dmax - 2.0)
        depth0 = round(depth0, 3)
        u0 = {"torpedo": 1.2, "remus100": 2.4, "openrov": 0.0}[vehicle]
        prof: dict[str, Any] = {}
        if speed is not None:
            prof["speed"] = speed
        if manoeuvre == "level":
            prof["depth"], prof["heading"] = depth0, _wrap(hrad)
        elif manoeuvre == "diving":
            # to the far end of the water column, then back most of the way
            mid = (dmin + dmax) / 2.0
            d1 = rng.uniform(dmax - 2.0, dmax) if depth0 < mid else rng.uniform(dmin, dmin + 2.0)
            d2 = rng.uniform(dmin, dmin + 3.0) if depth0 < mid else rng.uniform(dmax - 3.0, dmax)
            t1, t2 = rng.uniform(10.0, 30.0), rng.uniform(0.45, 0.6) * until
            prof["depth"] = {"points": [[0.0, depth0], [round(t1, 2), depth0], [round(t2, 2), round(d1, 3)],
                                        [until, round(d2, 3)]]}
            prof["heading"] = _wrap(hrad)
        elif manoeuvre == "pitch_reversals":
            if vehicle == "torpedo":  # depth steps of a few metres every few seconds: the pitch loop saturates
                amp = rng.uniform(1.5, 4.0)  # (+-20 deg) one way, then the other
                mid = min(max(depth0, dmin + amp), dmax - amp)
                prof["depth"] = {"steps": _alternating(0.0, until, 3.0, 7.0, (mid + amp, mid - amp), rng)}
                prof["heading"] = _wrap(hrad)
            elif vehicle == "remus100":  # no pitch setpoint: the stern planes reversed open loop, the manoeuvre that once raised false drifts
                amp = rng.uniform(0.03, 0.08)  # rad of stern plane: pitch about +-0.2 rad at 2.4 m/s
                out["stern_steps"] = _alternating(0.0, until, 3.0, 7.0, (amp, -amp), rng)
                prof["heading"] = _wrap(hrad)
            else:  # the OpenROV is passively stable in pitch: heave reversals instead
                amp = rng.uniform(0.5, 1.5)
                mid = min(max(depth0, dmin + amp), dmax - amp)
                prof["depth"] = {"steps": _alternating(0.0, until, 4.0, 8.0, (mid + amp, mid - amp), rng)}
                prof["heading"] = _wrap(hrad)
        elif manoeuvre == "heading_reversals":
            prof["depth"] = depth0
            swing = math.radians(rng.uniform(90.0, 180.0))
            a, b = _wrap(hrad), _wrap(hrad + swing)
            prof["heading"] = {"steps": _alternating(0.0, until, 15.0, 30.0, (a, b), rng)}
        elif manoeuvre == "turn_in_current":
            prof["depth"] = depth0
            turn_time = rng.uniform(60.0, 150.0)  # s per full circle
            sign = rng.choice((-1.0, 1.0))
            pts, t = [], 0.0
            while t <= until:
                # a slow continuous turn, as a sequence of heading steps 5 s apart (wrapped)
                pts.append([round(t, 2), _wrap(hrad + sign * 2.0 * math.pi * t / turn_time)])
                t += 5.0
            prof["heading"] = {"steps": pts}
            out["current"] = {"speed": rng.uniform(0.2, 0.5) if vehicle != "openrov" else rng.uniform(0.1, 0.25),
                              "direction_deg": rng.uniform(0.0, 360.0)}
        elif manoeuvre == "surfacing":
            t_up = rng.uniform(0.35, 0.6) * until
            prof["depth"] = {"steps": [[0.0, depth0], [round(t_up, 2), 0.0]]}
            prof["heading"] = _wrap(hrad)
        else:
            raise ValueError(manoeuvre)
        if out["current"] is None and rng.random() < 0.6:
            out["current"] = {"speed": rng.uniform(0.02, 0.2), "direction_deg": rng.uniform(0.0, 360.0)}
        out["bottom_depth"] = round(bottom, 1)
        out["initial"] = {"position": [0.0, 0.0, round(depth0, 2)], "euler_deg": [0.0, 0.0, round(heading0, 1)],
                          "nu": [u0, 0.0, 0.0, 0.0, 0.0, 0.0]}
        out["profile"] = prof
        out["depth0"] = depth0
        out["heading0_deg"] = heading0
        return out
    # the Searazor on a vertical hull (a ship's side): climbs, crawls down, lifts its nose, turns on the plate
    z0 = rng.uniform(8.0, 14.0)
    # up and back at most to 2 m under the waterline: speed x half the run within z0 - 2 m
    speed = min(rng.uniform(0.05, 0.15), (z0 - 2.0) / (until / 2.0))
    theta = rng.uniform(0.1, 0.3)
    prof = {"theta_surface": {"points": [[0.0, 0.0], [0.9, theta]]}}
    if manoeuvre == "level":  # a straight climb, then down again, at a steady attitude
        half = until / 2.0
        prof["hull_speed"] = {"steps": [[0.0, 0.0], [2.0, speed], [half, -speed]]}
        prof["turn_rate"] = 0.0
    elif manoeuvre == "diving":  # crawls down the hull, then back up
        half = until / 2.0
        prof["hull_speed"] = {"steps": [[0.0, 0.0], [2.0, -speed], [half, speed]]}
        prof["turn_rate"] = 0.0
    elif manoeuvre == "pitch_reversals":  # lifts and lowers its nose every few seconds
        lo, hi = rng.uniform(0.05, 0.12), rng.uniform(0.3, 0.45)
        prof["theta_surface"] = {"steps": _alternating(0.0, until, 3.0, 7.0, (hi, lo), rng)}
        prof["hull_speed"] = {"steps": [[0.0, 0.0], [2.0, speed], [until / 2.0, -speed]]}
        prof["turn_rate"] = 0.0
    elif manoeuvre == "heading_reversals":  # zig-zags on the plate
        rate = rng.uniform(0.1, 0.3)
        prof["turn_rate"] = {"steps": _alternating(2.0, until, 4.0, 8.0, (rate, -rate), rng, first=0.0)}
        prof["hull_speed"] = {"steps": [[0.0, 0.0], [2.0, speed]]}
    elif manoeuvre == "turn_in_current":  # a circle on the plate in a swell (the plant's disturbance force)
        rate = rng.choice((-1.0, 1.0)) * rng.uniform(0.03, 0.08)
        prof["turn_rate"] = {"steps": [[0.0, 0.0], [2.0, rate]]}
        prof["hull_speed"] = {"steps": [[0.0, 0.0], [2.0, speed]]}
        out["disturbance"] = {"amplitude": rng.uniform(1.0, 4.0), "frequency_hz": rng.uniform(0.05, 0.3),
                              "noise_std": rng.uniform(0.0, 1.0), "noise_hz": 10.0}
    elif manoeuvre == "surfacing":  # climbs to just under the waterline and stops there
        z0 = rng.uniform(4.0, 8.0)
        climb = (z0 - 1.0) / speed
        prof["hull_speed"] = {"steps": [[0.0, 0.0], [2.0, speed], [round(2.0 + min(climb, until - 5.0), 2), 0.0]]}
        prof["turn_rate"] = 0.0
    else:
        raise ValueError(manoeuvre)
    out["initial"] = {"position": [2.0, 0.0, round(z0, 2)]}
    out["profile"] = prof
    out["depth0"] = z0
    out["heading0_deg"] = 0.0
    out["bottom_depth"] = None
    return out


def _wrap(a: float) -> float:
    return round(math.remainder(a, math.tau), 5)


def _agents(vehicle: str, man: dict[str, Any]) -> list[dict[str, Any]]:
    """The shipped missions' agent lists (torpedo-survey, remus100-depth-heading, openrov-station-keeping,
    hull-inspection), with the altimeter where the vehicle has one, and a setpoint profile for the manoeuvre."""
    profile = {"type": "setpoint-profile", "params": {"profile": man["profile"]}}
    if vehicle == "torpedo":
        return [{"type": "depth-from-pressure"}, {"type": "ahrs"}, {"type": "velocity-from-dvl"},
                {"type": "altitude-from-sonar"}, {"type": "navigation", "rate_hz": 10}, {"type": "diagnostic"},
                {"type": "torpedo-autopilot"}, profile]
    if vehicle == "remus100":
        agents: list[dict[str, Any]] = [
            {"type": "remus-speed-autopilot", "params": {"n_rpm": 1525}}, {"type": "depth-from-pressure"},
            {"type": "attitude-from-imu"}, {"type": "velocity-from-dvl"}, {"type": "altitude-from-sonar"},
            {"type": "diagnostic"},
            {"type": "remus-heading-autopilot", "params": {"target_deg": round(man["heading0_deg"], 2)}}]
        if man["stern_steps"] is not None:
            agents.append({"type": "constant-commands",
                           "params": {"commands": {"stern_plane_rad": man["stern_steps"][0][1]},
                                      "steps": [{"at": t, "commands": {"stern_plane_rad": v}}
                                                for t, v in man["stern_steps"][1:]]}})
        else:
            agents.append({"type": "remus-depth-autopilot", "params": {"target": round(man["depth0"], 2)}})
        return agents + [profile]
    if vehicle == "openrov":
        return [{"type": "depth-from-pressure"}, {"type": "ahrs"}, {"type": "velocity-from-dvl"},
                {"type": "navigation"}, {"type": "diagnostic"}, {"type": "rov-autopilot"}, profile]
    return [{"type": "hull-attitude", "params": {"hull_inclination_deg": 90}}, {"type": "wheel-odometry"},
            {"type": "altitude-from-sonar",
             "params": {"kind": "range", "min_range_m": 0.02, "max_range_m": 5.0, "near_margin_m": 0.05}},
            {"type": "diagnostic", "params": {"keep_kinds": ["hull_attitude", "odometry", "range"]}},
            {"type": "searazor-attitude", "params": {"kp": 4.0, "ki": 1.5, "kd": 0.8}},
            {"type": "searazor-wheels"}, profile]


def _vehicle(vehicle: str, man: dict[str, Any]) -> dict[str, Any]:
    if vehicle == "torpedo":  # torpedo-survey's rates and step
        return {"type": "torpedo", "name": "auv1", "rate_hz": 50,
                "params": {"integration_step": 0.01, "initial": man["initial"], "sensors": {"imu": {"rate_hz": 50}}}}
    if vehicle == "remus100":
        return {"type": "remus100", "name": "remus1", "params": {"initial": man["initial"]}}
    if vehicle == "openrov":
        return {"type": "openrov", "name": "rov1",
                "params": {"thruster_inputs": True, "initial": man["initial"], "sensors": {"dvl": {"enabled": True}}}}
    return {"type": "searazor", "name": "crawler1", "rate_hz": 50,
            "params": {"initial": man["initial"], "thrust": 6.0, "ballast_n": 5.5, "r_b": [0.163, 0.0, 0.0],
                       "sensors": {"camera": {"enabled": False}, "imu": {"rate_hz": 50}}}}


def _clock(vehicle: str, until: float) -> dict[str, Any]:
    if vehicle == "torpedo":
        return {"until": until, "fast_hz": 20, "slow_hz": 2}
    if vehicle == "remus100":
        return {"until": until, "fast_hz": 50}
    if vehicle == "searazor":
        return {"until": until, "slow_hz": 4}  # hull-inspection's
    return {"until": until}


def _pick_channel(vehicle: str, sensor: str, rng: random.Random) -> tuple[str | None, dict[str, tuple[float, float]]]:
    table = SEARAZOR_SONAR if (vehicle == "searazor" and sensor == "sonar") else MAGNITUDES[sensor]
    if vehicle == "searazor" and sensor == "imu":
        table = [row for row in table if row[0] != "attitude[2]"]  # the heading is not unique on a wall
    return rng.choice(table)


def _faults(vehicle: str, cls: str, sensor: str, onset: float, until: float, rng: random.Random,
            ) -> tuple[list[dict[str, Any]], Truth]:
    """The mission's fault entries and the truth row of one fault of class ``cls`` on ``sensor``."""
    sign = rng.choice((-1.0, 1.0))
    onset = round(onset, 2)
    if cls == "stuck":
        end = None if rng.random() < 0.5 else round(onset + rng.uniform(10.0, 40.0), 2)
        return [_spec(sensor, "stuck", onset, end)], Truth(sensor, cls, "stuck", onset, end)
    if cls == "dropout":
        end = round(onset + rng.uniform(1.0, 10.0), 2)
        return [_spec(sensor, "dropout", onset, end)], Truth(sensor, cls, "dropout", onset, end)
    if cls == "intermittent":
        segs, t = [], onset
        for _ in range(rng.randint(3, 6)):
            length = rng.uniform(0.3, 2.0)
            segs.append((round(t, 2), round(t + length, 2)))
            t += length + rng.uniform(1.0, 6.0)
        return ([_spec(sensor, "dropout", a, b) for a, b in segs],
                Truth(sensor, cls, "dropout", segs[0][0], segs[-1][1], segments=segs))
    if cls == "delay":
        end = round(onset + rng.uniform(5.0, 30.0), 2)
        mag = round(rng.uniform(0.3, 3.0), 2)
        return [_spec(sensor, "delay", onset, end, mag)], Truth(sensor, cls, "delay", onset, end, mag)
    channel, ranges = _pick_channel(vehicle, sensor, rng)
    lo, hi = ranges[cls]
    mag = rng.uniform(lo, hi) if hi / lo < 10 else math.exp(rng.uniform(math.log(lo), math.log(hi)))
    mag = float(f"{mag:.4g}")
    if cls == "noise_burst":
        end = round(onset + rng.uniform(5.0, 30.0), 2)
        return ([_spec(sensor, "noise_burst", onset, end, mag, channel)],
                Truth(sensor, cls, "noise_burst", onset, end, mag, channel))
    if cls == "spike":  # a single sample: the fault's window is that sample
        end = round(onset + 1.0, 2)
        return ([_spec(sensor, "spike", onset, end, sign * mag, channel)],
                Truth(sensor, cls, "spike", onset, round(onset + PERIODS.get(sensor, 0.1) + 1e-3, 3),
                      sign * mag, channel))
    kind = "bias" if cls == "bias" else "drift"
    if sensor == "sonar" and sign < 0 and kind == "bias" and vehicle == "searazor":
        sign = 1.0  # a negative range is refused by the sample's validation: that would be a dropout
    return ([_spec(sensor, kind, onset, None, sign * mag, channel)],
            Truth(sensor, cls, kind, onset, None, sign * mag, channel))


def _spec(sensor: str, type_: str, start: float, end: float | None, magnitude: float = 0.0,
          channel: str | None = None) -> dict[str, Any]:
    spec: dict[str, Any] = {"sensor": sensor, "type": type_, "start": start}
    if end is not None:
        spec["end"] = end
    if magnitude:
        spec["magnitude"] = magnitude
    if channel is not None:
        spec["channel"] = channel
    return spec


def _weighted(options: dict[str, float], rng: random.Random, exclude: Iterable[str] = ()) -> str:
    items = [(k, w) for k, w in options.items() if k not in set(exclude)]
    total = sum(w for _, w in items)
    x = rng.uniform(0.0, total)
    for k, w in items:
        x -= w
        if x <= 0.0:
            return k
    return items[-1][0]


def drift_bound(truth: Truth) -> float | None:
    """Issue 17's goal for a depth drift: detected before it has accumulated 1 m of error (s)."""
    if truth.sensor == "pressure" and truth.type == "drift" and truth.magnitude:
        return 1.0 / (abs(truth.magnitude) / PA_PER_M)
    return None


def generate(vehicle: str, manoeuvre: str, fault_class: str, seed: int, until: float | None = None,
             sensor: str | None = None) -> Scenario:
    """One scenario: a mission dict and its truth table, determined by (vehicle, manoeuvre, class, seed).

    ``sensor`` forces the faulty sensor (the first one of a double fault) instead of drawing it; ``until``
    the mission's length (a slow drift still lengthens it to reach 1 m of error)."""
    if vehicle not in VEHICLES:
        raise ValueError(f"unknown vehicle {vehicle!r}; known: {', '.join(VEHICLES)}")
    if manoeuvre not in MANOEUVRES:
        raise ValueError(f"unknown manoeuvre {manoeuvre!r}; known: {', '.join(MANOEUVRES)}")
    if fault_class not in FAULT_CLASSES + ("none",):
        raise ValueError(f"unknown fault class {fault_class!r}; known: none, {', '.join(FAULT_CLASSES)}")
    rng = _rng("eaauvs-adversarial", vehicle, manoeuvre, fault_class, seed)
    short = vehicle == "searazor"  # its 2 ms contact step runs far slower than the swimmers
    if until is None:
        until = rng.uniform(90.0, 150.0) if short else rng.uniform(150.0, 240.0)
    faults: list[dict[str, Any]] = []
    truth: list[Truth] = []
    drawn = None
    if fault_class != "none":
        onset = rng.uniform(25.0, 60.0) if short else rng.uniform(30.0, 90.0)
        drawn = _weighted(FAULTABLE[vehicle], rng)
        if sensor is None:
            sensor = drawn
        elif sensor not in FAULTABLE[vehicle]:
            raise ValueError(f"{vehicle} has no faultable sensor {sensor!r}; it has {', '.join(FAULTABLE[vehicle])}")
        if fault_class == "double":
            second = _weighted(FAULTABLE[vehicle], rng, exclude=[sensor])
            classes = ("stuck", "dropout", "drift_medium", "drift_fast", "bias", "noise_burst", "delay")
            for s, t0 in ((sensor, onset), (second, onset + rng.uniform(0.0, 20.0))):
                f, row = _faults(vehicle, rng.choice(classes), s, t0, until, rng)
                faults += f
                truth.append(row)
        else:
            f, row = _faults(vehicle, fault_class, sensor, onset, until, rng)
            faults, truth = f, [row]
        for row in truth:  # a slow drift needs the time to accumulate its 1 m
            bound = drift_bound(row)
            if bound is not None:
                until = max(until, row.start + 1.2 * bound + 10.0)
        until = max(until, max(r.window_end(math.inf) if r.end is not None else r.start for r in truth) + 20.0)
    until = round(until, 1)
    man = _manoeuvre(vehicle, manoeuvre, until, rng)
    env: dict[str, Any] = {"seed": rng.randrange(1, 2**31)}
    if man["current"] is not None:
        env["current"] = {k: round(v, 3) for k, v in man["current"].items()}
    if man["disturbance"] is not None:
        env["disturbance"] = {k: round(v, 3) for k, v in man["disturbance"].items()}
    if man["bottom_depth"] is not None:
        env["bottom_depth"] = man["bottom_depth"]
    if vehicle == "searazor":
        env["hull"] = {"inclination_deg": 90, "origin": [2.0, 0.0, 0.0]}
    veh = _vehicle(vehicle, man)
    if faults:
        veh["faults"] = faults
    name = f"adv-{vehicle}-{manoeuvre}-{fault_class}-{seed}{'' if sensor in (None, drawn) else '-' + sensor}"
    name = name.replace("_", "-")
    mission = {
        "name": name,
        "description": f"adversarial scenario {vehicle}:{manoeuvre}:{fault_class}:{seed} (bench/adversarial.py)",
        "vehicle": veh, "environment": env, "clock": _clock(vehicle, until),
        "agents": _agents(vehicle, man),
        "network": {"mode": "peer", "listen": ["tcp/127.0.0.1:7447"]},
    }
    forced = sensor if fault_class != "none" and sensor is not None and sensor != drawn else None
    return Scenario(vehicle, manoeuvre, fault_class, seed, mission, truth, forced)


def plan(vehicles: Iterable[str], classes: Iterable[str], runs: int, seed: int) -> list[Scenario]:
    """``runs`` scenarios per (vehicle, class), the manoeuvres taken in turn from a seeded shuffle."""
    out = []
    for vehicle in vehicles:
        for cls in classes:
            rng = _rng("plan", seed, vehicle, cls)
            order = list(MANOEUVRES)
            rng.shuffle(order)
            for i in range(runs):
                out.append(generate(vehicle, order[i % len(order)], cls, seed * 1000 + i))
    return out


# The README's latency table and the diagnostic goals name these (class, sensor) pairs: each gets runs of its own, on
# every vehicle that has the sensor, so that its bound is checked whatever the random draws give.
TARGETED = (("stuck", "pressure"), ("dropout", "pressure"), ("dropout", "imu"), ("dropout", "dvl"),
            ("drift_slow", "pressure"), ("drift_medium", "pressure"), ("bias", "imu"))


def plan_targeted(vehicles: Iterable[str], runs: int, seed: int, classes: Iterable[str] = FAULT_CLASSES,
                  ) -> list[Scenario]:
    out = []
    for vehicle in vehicles:
        for cls, sensor in TARGETED:
            if cls not in classes or sensor not in FAULTABLE[vehicle]:
                continue
            if cls.startswith("drift") and vehicle == "searazor":
                continue  # the drift goal is for the vehicles with a DVL
            rng = _rng("targeted", seed, vehicle, cls, sensor)
            for i in range(runs):
                scn = generate(vehicle, rng.choice(MANOEUVRES), cls, seed * 1000 + 500 + i, sensor=sensor)
                if scn.sensor is None:  # drawn anyway: give it its own key all the same
                    scn.sensor = sensor
                out.append(scn)
    return out


def plan_clean(vehicles: Iterable[str], hours: float, seed: int) -> list[Scenario]:
    """No-fault scenarios, about ``hours`` simulated hours split evenly over the vehicles, every manoeuvre in turn."""
    vehicles = list(vehicles)
    out = []
    for vehicle in vehicles:
        budget, i = hours * 3600.0 / len(vehicles), 0
        rng = _rng("clean", seed, vehicle)
        order = list(MANOEUVRES)
        rng.shuffle(order)
        while budget > 1.0:
            scn = generate(vehicle, order[i % len(order)], "none", seed * 1000 + i)
            if scn.until > budget + 30.0:
                scn = generate(vehicle, order[i % len(order)], "none", seed * 1000 + i, until=max(60.0, budget))
            out.append(scn)
            budget -= scn.until
            i += 1
    return out


# -- running -----------------------------------------------------------------------------------------

@dataclass
class RunOutput:
    """What the judge needs from one run: the diagnostic-relevant events, validity changes, the run's status."""

    status: str
    sim_time: float
    wall_s: float
    events: list[dict[str, Any]]
    validity: list[dict[str, Any]]
    error: str = ""
    # spells, from the plant's truth, in which a sensor's alarm states a real condition, not a fault: 'sonar'
    # (the altimeter) or 'dvl' beyond their range of the bottom, 'encoders' (the odometry) while a wheel slips
    excuses: dict[str, list[tuple[float, float]]] = field(default_factory=dict)


# the ranges (m) beyond which a healthy sensor sees nothing: the altimeter (vehicles/sensors/sonar.py), the DVL's
# bottom lock (vehicles/sensors/dvl.py), each less a margin for noise and the beam's tilt
SONAR_RANGE = (0.3 + 0.5, 30.0 - 1.0)
DVL_RANGE = (0.5 + 0.5, 80.0 - 1.0)


class _Spells:
    """Collects the excuse spells from the truth messages, in time order."""

    def __init__(self) -> None:
        self.open: dict[str, float] = {}
        self.spells: dict[str, list[tuple[float, float]]] = {}

    def _set(self, name: str, t: float, on: bool) -> None:
        if on and name not in self.open:
            self.open[name] = t
        elif not on and name in self.open:
            self.spells.setdefault(name, []).append((self.open.pop(name), t))

    def truth(self, msg: dict[str, Any], bottom: float | None) -> None:
        t = float(msg["t"])
        st = msg.get("state") or {}
        if "attached" in st:  # the Searazor
            self._set("encoders", t, bool(st.get("wheel_left_slipping") or st.get("wheel_right_slipping"))
                      or not st.get("attached", 1.0))
        if bottom is not None:
            eta = msg.get("eta") or [0.0] * 6
            altitude = bottom - eta[2]
            tilt = max(1e-3, math.cos(eta[3]) * math.cos(eta[4]))
            rng_ = altitude / tilt
            self._set("sonar", t, not SONAR_RANGE[0] <= rng_ <= SONAR_RANGE[1])
            self._set("dvl", t, not DVL_RANGE[0] <= altitude <= DVL_RANGE[1])

    def close(self) -> dict[str, list[tuple[float, float]]]:
        for name, t0 in self.open.items():
            self.spells.setdefault(name, []).append((t0, math.inf))
        self.open = {}
        return self.spells


def _free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


_REGISTRY = None


def run_scenario(scn: Scenario, workdir: Path, keep: bool = False) -> RunOutput:
    """Run one scenario's mission in this process on the simulated clock, recorded; read back its events."""
    global _REGISTRY
    from eaauvs import Registry
    from eaauvs._mission import Mission
    from eaauvs._recording import read_json, summarize
    from eaauvs._runtime import Runtime

    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    if _REGISTRY is None:
        _REGISTRY = Registry.from_entry_points()
    mission = Mission.model_validate(scn.mission)
    record = workdir / f"{scn.mission['name']}.mcap"
    runtime = Runtime(mission, _REGISTRY, record=record, listen=[f"tcp/127.0.0.1:{_free_port()}"],
                      handle_signals=False)
    wall0 = time.perf_counter()
    try:
        result = _run_loop(runtime.run())
        status, sim_time, error = result.status, float(result.sim_time), ""
    except Exception as exc:  # a crash of the runtime is a finding of its own; it is reported, not fatal
        status, sim_time, error = "crashed", math.nan, f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - wall0
    events: list[dict[str, Any]] = []
    validity: list[dict[str, Any]] = []
    excuses: dict[str, list[tuple[float, float]]] = {}
    if record.exists():
        try:
            topics = [c.topic for c in summarize(record).channels if "/event/" in c.topic
                      or c.topic.endswith("/validity") or c.topic.endswith("/truth")]
            spells = _Spells()
            bottom = (scn.mission.get("environment") or {}).get("bottom_depth")
            for topic, _, msg in read_json(record, topics):
                if topic.endswith("/truth"):
                    spells.truth(msg, bottom)
                    continue
                (validity if topic.endswith("/validity") else events).append(msg)
            excuses = spells.close()
        except Exception as exc:  # an unreadable recording is reported
            error = error or f"recording: {type(exc).__name__}: {exc}"
        if not keep:
            record.unlink(missing_ok=True)
    events.sort(key=lambda e: e["t"])
    validity.sort(key=lambda v: v["t"])
    return RunOutput(status, sim_time, wall, events, validity, error, excuses)


def _run_loop(coro: Any) -> Any:
    try:
        from eaauvs._loop import run
    except ImportError:  # pragma: no cover - an older tree
        run = asyncio.run
    return run(coro)


# -- judging -----------------------------------------------------------------------------------------

@dataclass
class Alarm:
    t: float
    kind: str
    severity: str
    blamed: frozenset[str]
    what: str  # for people: the event's text, or the invalidated representation

    def as_dict(self) -> dict[str, Any]:
        return {"t": self.t, "kind": self.kind, "severity": self.severity, "blamed": sorted(self.blamed),
                "what": self.what}


def _sensors_of(name: str) -> set[str]:
    """The sensors a stream, subject or target names: 'sensor pressure', 'depth/depth-from-pressure',
    'depth/depth-from-pressure vs DVL heave', 'navigation/navigation-from-ins', 'camera coherence', 'dvl'."""
    name = name.strip()
    if not name:
        return set()
    if name.startswith("sensor "):
        return {name.split()[1]}
    head = name.split(" vs ", 1)[0].strip()
    if "/" in head:
        kind, source = head.split("/", 1)
        if kind == "navigation" and source.startswith("navigation-from-ins"):
            return {"ins"}
        return set(KIND_SENSORS.get(kind, ()))
    first = head.split()[0] if head.split() else ""
    if first in SENSOR_NAMES:
        return {first}
    return set(KIND_SENSORS.get(first, ()))


def blamed_by_event(ev: dict[str, Any]) -> frozenset[str]:
    data = ev.get("data") or {}
    out: set[str] = set()
    for target in data.get("targets") or ():
        if isinstance(target, str):
            out |= _sensors_of(target)
    for key in ("subject", "stream"):
        v = data.get(key)
        if isinstance(v, str):
            out |= _sensors_of(v)
    if not out:  # no structured name: the sensor names in the text
        text = ev.get("text", "")
        out = {s for s in SENSOR_NAMES if f"sensor {s}" in text or text.startswith(f"{s}:")}
    return frozenset(out)


def alarms_of(events: list[dict[str, Any]], validity: list[dict[str, Any]]) -> list[Alarm]:
    """The diagnostic agent's alarms: its warning-or-worse sensor events, and its invalidations not already
    announced by such an event at the same instant about the same representation."""
    out: list[Alarm] = []
    named: set[tuple[float, str]] = set()
    for ev in events:
        if ev.get("source") != "diagnostic" or ev.get("severity") not in WARNING_OR_WORSE:
            continue
        if not ev.get("kind", "").startswith(ALARM_PREFIXES):
            continue
        out.append(Alarm(float(ev["t"]), ev["kind"], ev["severity"], blamed_by_event(ev), ev.get("text", "")))
        for target in (ev.get("data") or {}).get("targets") or ():
            if isinstance(target, str):
                named.add((round(float(ev["t"]), 6), target.split("/", 1)[0]))
    for v in validity:
        if v.get("valid", True) or v.get("by") != "diagnostic":
            continue
        kind, source = v.get("kind", ""), v.get("source") or "*"
        if (round(float(v["t"]), 6), kind) in named:
            continue
        out.append(Alarm(float(v["t"]), "validity.invalidated", "warning",
                         frozenset(_sensors_of(f"{kind}/{source}")), f"{kind}/{source}: {v.get('reason', '')}"))
    out.sort(key=lambda a: a.t)
    return out


def rejections_of(events: list[dict[str, Any]]) -> list[Alarm]:
    """Info-level notes that a sample was rejected: the diagnostic's sensor.spike, the perception agents'
    perception.rejected (the depth filter) and sensor.implausible (blamed through the agent's sensor)."""
    agent_sensor = {"depth-from-pressure": "pressure", "altitude-from-sonar": "sonar", "velocity-from-dvl": "dvl",
                    "ahrs": "imu", "attitude-from-imu": "imu", "wheel-odometry": "encoders"}
    out = []
    for ev in events:
        kind = ev.get("kind", "")
        if kind == "sensor.spike" and ev.get("source") == "diagnostic":
            out.append(Alarm(float(ev["t"]), kind, ev.get("severity", "info"), blamed_by_event(ev), ev.get("text", "")))
        elif kind in ("perception.rejected", "sensor.implausible") and ev.get("source") in agent_sensor:
            out.append(Alarm(float(ev["t"]), kind, ev.get("severity", "info"),
                             frozenset({agent_sensor[ev["source"]]}), ev.get("text", "")))
    return out


def perception_warnings(events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Warnings of the perception agents themselves (e.g. sensor.implausible): not the diagnostic's alarms,
    but an operator sees them too."""
    return [e for e in events if e.get("source") != "diagnostic" and e.get("severity") in WARNING_OR_WORSE
            and e.get("kind", "").startswith(("sensor.", "perception."))]


@dataclass
class RowVerdict:
    sensor: str
    fault_class: str
    type: str
    channel: str | None
    magnitude: float
    start: float
    end: float | None
    detected: bool
    latency: float | None  # first alarm blaming this sensor - onset
    blame_right: bool | None  # None when not detected
    first_alarm: dict[str, Any] | None
    wrong: list[dict[str, Any]]  # alarms in the window blaming only healthy sensors
    bound: float | None  # the latency the README's table or the diagnostic goals ask for, when one does
    bound_source: str
    within_bound: bool | None
    lowered_at: float | None  # first trust < 0.5 of a stream the sensor produces (partial evidence)
    warned: bool = False  # for a spike: whether a warning (not only an info rejection) was raised
    masked: bool = False  # at the onset, a representation of the sensor was already invalid (an earlier alarm)


@dataclass
class Verdict:
    key: str
    vehicle: str
    manoeuvre: str
    fault_class: str
    seed: int
    until: float
    status: str
    error: str
    wall_s: float
    rows: list[RowVerdict]
    false_alarms: list[dict[str, Any]]
    perception_warnings: int
    explained: list[dict[str, Any]] = field(default_factory=list)  # alarms the plant's truth explains
    excuses: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    invalid_s: float | None = None  # s during which the diagnostic held some representation invalid


# bounds from the README's latency table (missions/diagnostics-*.yaml) and the diagnostic goals
README_BOUNDS = {("stuck", "pressure"): 2.0, ("dropout", "pressure"): 1.0, ("dropout", "imu"): 0.75,
                 ("dropout", "dvl"): 1.5}


def bound_of(row: Truth, vehicle: str | None = None) -> tuple[float | None, str]:
    b = README_BOUNDS.get((row.type if row.fault_class != "intermittent" else "", row.sensor))
    if b is not None:
        return b, "README"
    d = drift_bound(row)
    if d is not None and vehicle != "searazor":  # the goal is for the vehicles with a DVL
        return d, "goal: before 1 m of error"
    if row.sensor == "imu" and row.type == "bias" and abs(row.magnitude) >= 0.02:
        return 30.0, "goal: IMU bias within 30 s"
    return None, ""


def judge(truth: list[Truth], events: list[dict[str, Any]], validity: list[dict[str, Any]], until: float,
          grace: float = 2.5, excuses: dict[str, list[tuple[float, float]]] | None = None,
          vehicle: str | None = None) -> tuple[list[RowVerdict], list[dict[str, Any]], list[dict[str, Any]]]:
    """Compare the diagnostic's alarms with the truth table: one verdict per row, the false alarms, and the
    alarms the plant explains (``excuses``: a healthy sensor really beyond its range, the Searazor's odometry
    really wrong while a wheel slips); these are neither false alarms nor wrong blame, and are listed apart."""
    alarms = alarms_of(events, validity)
    excuses = excuses or {}

    def excused(a: Alarm) -> bool:
        return bool(a.blamed) and all(any(s0 - 1.0 <= a.t <= s1 + 2.0 * grace for s0, s1 in excuses.get(s, ()))
                                      for s in a.blamed)

    explained = [a for a in alarms if excused(a)]
    notes = rejections_of(events)

    def faulty_at(t: float) -> set[str]:
        return {r.sensor for r in truth if r.start <= t <= r.window_end(until) + grace}

    verdicts = []
    for row in truth:
        t0, t1 = row.start, row.window_end(until) + grace
        inside = [a for a in alarms if t0 <= a.t <= t1]
        if row.fault_class == "spike":
            inside_all = sorted(inside + [n for n in notes if t0 <= n.t <= t1], key=lambda a: a.t)
        else:
            inside_all = inside
        mine = [a for a in inside_all if row.sensor in a.blamed]
        wrong = [a for a in inside if not (a.blamed & faulty_at(a.t)) and a not in explained]
        # what this fault raised: alarms naming its sensor, or naming only healthy ones (a wrong attribution);
        # not those about the other faulty sensor of a double fault, nor those the plant explains
        relevant = [a for a in inside_all if row.sensor in a.blamed or a in wrong]
        detected = bool(relevant)
        latency = mine[0].t - row.start if mine else None
        blame_right = (bool(mine) and not wrong) if detected else None
        bound, source = bound_of(row, vehicle)
        within = None if bound is None else (latency is not None and latency <= bound)
        lowered = _lowered(events, row)
        masked = _invalid_at(validity, row.sensor, row.start)
        verdicts.append(RowVerdict(
            row.sensor, row.fault_class, row.type, row.channel, row.magnitude, row.start, row.end, detected,
            latency, blame_right, relevant[0].as_dict() if relevant else None, [a.as_dict() for a in wrong],
            bound, source, within, lowered, warned=any(a.severity in WARNING_OR_WORSE for a in mine), masked=masked))
    unexplained = [a for a in alarms if not (a.blamed & faulty_at(a.t))]
    false = [a.as_dict() for a in unexplained if a not in explained]
    return verdicts, false, [a.as_dict() for a in explained if a in unexplained]


def _invalid_at(validity: list[dict[str, Any]], sensor: str, t: float) -> bool:
    """Whether the diagnostic agent held a representation of ``sensor`` invalid at ``t`` (a fault that starts
    then raises no new alarm: it is masked, not missed)."""
    state: dict[tuple[str, str], bool] = {}
    for v in validity:
        if v["t"] > t:
            break
        if v.get("by") == "diagnostic":
            state[(v.get("kind", ""), v.get("source") or "*")] = bool(v.get("valid", True))
    return any(not ok and sensor in _sensors_of(f"{k}/{src}") for (k, src), ok in state.items())


def _lowered(events: list[dict[str, Any]], row: Truth) -> float | None:
    for ev in events:
        if ev.get("kind") != "diagnostic.trust" or ev["t"] < row.start:
            continue
        data = ev.get("data") or {}
        if row.sensor in _sensors_of(str(data.get("stream", ""))) and (data.get("trust") or 1.0) < 0.5:
            return float(ev["t"])
    return None


def judge_run(scn: Scenario, out: RunOutput, grace: float = 2.5) -> Verdict:
    until = out.sim_time if math.isfinite(out.sim_time) else scn.until
    rows, false, explained = judge(scn.truth, out.events, out.validity, until, grace, out.excuses, scn.vehicle)
    return Verdict(scn.key, scn.vehicle, scn.manoeuvre, scn.fault_class, scn.seed, until, out.status, out.error,
                   out.wall_s, rows, false, len(perception_warnings(out.events)), explained, out.excuses,
                   invalid_time(out.validity, until))


def invalid_time(validity: list[dict[str, Any]], until: float) -> float:
    """The time (s) during which the diagnostic agent held at least one representation invalid."""
    state: dict[tuple[str, str], bool] = {}
    since: float | None = None
    total = 0.0
    for v in validity:
        if v.get("by") != "diagnostic":
            continue
        state[(v.get("kind", ""), v.get("source") or "*")] = bool(v.get("valid", True))
        bad = not all(state.values())
        if bad and since is None:
            since = float(v["t"])
        elif not bad and since is not None:
            total += float(v["t"]) - since
            since = None
    if since is not None:
        total += max(0.0, until - since)
    return total


# -- tables ------------------------------------------------------------------------------------------

EXCUSE_NAMES = {"sonar": "altimeter beyond its range", "dvl": "DVL beyond its range",
                "encoders": "odometry while a wheel slipped"}


def _fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def summarise(verdicts: list[Verdict]) -> dict[str, Any]:
    """Per (fault class, vehicle): rows, detected, latency median/worst, blame accuracy, within bound, false
    alarms; per vehicle on the no-fault runs: simulated hours, false alarms, per hour."""
    cells: dict[tuple[str, str], dict[str, Any]] = {}
    clean: dict[str, dict[str, Any]] = {}
    for v in verdicts:
        if v.fault_class == "none":
            c = clean.setdefault(v.vehicle, {"runs": 0, "hours": 0.0, "false_alarms": 0, "perception_warnings": 0,
                                             "worst": [], "explained": {}, "kinds": {}})
            for a in v.explained:
                name = "+".join(a["blamed"])
                c["explained"][name] = c["explained"].get(name, 0) + 1
            for a in v.false_alarms:
                name = f"{a['kind']} on {'+'.join(a['blamed']) or '?'}"
                c["kinds"][name] = c["kinds"].get(name, 0) + 1
            c["runs"] += 1
            c["hours"] += v.until / 3600.0
            if v.invalid_s is not None:
                c["invalid_s"] = c.get("invalid_s", 0.0) + v.invalid_s
            c["false_alarms"] += len(v.false_alarms)
            c["perception_warnings"] += v.perception_warnings
            if v.false_alarms:
                c["worst"].append((len(v.false_alarms), v.key, v.false_alarms[:3]))
            continue
        for r in v.rows:
            cls = r.fault_class if v.fault_class != "double" else "double"
            c = cells.setdefault((cls, v.vehicle), {"rows": 0, "detected": 0, "latencies": [], "blame_right": 0,
                                                    "bounded": 0, "within": 0, "lowered": 0, "warned": 0,
                                                    "missed": [], "wrong": [], "slow": []})
            c["rows"] += 1
            if r.detected:
                c["detected"] += 1
                c["blame_right"] += bool(r.blame_right)
                if not r.blame_right:
                    c["wrong"].append((v.key, r.sensor, r.channel, r.magnitude, r.wrong[:2] or [r.first_alarm]))
            else:
                c["missed"].append((v.key, r.sensor, r.channel, r.magnitude))
                if r.lowered_at is not None:
                    c["lowered"] += 1
                if r.masked:
                    c["masked"] = c.get("masked", 0) + 1
            if r.latency is not None:
                c["latencies"].append((r.latency, v.key, r.sensor))
            if r.bound is not None:
                c["bounded"] += 1
                c["within"] += bool(r.within_bound)
                if not r.within_bound:
                    c["slow"].append((v.key, r.sensor, r.latency, r.bound, r.bound_source))
            c["warned"] += r.warned
        # false alarms of fault runs, counted once per run
        cls = v.fault_class
        c = cells.setdefault((cls, v.vehicle), {"rows": 0, "detected": 0, "latencies": [], "blame_right": 0,
                                                "bounded": 0, "within": 0, "lowered": 0, "warned": 0,
                                                "missed": [], "wrong": [], "slow": []})
        c.setdefault("false", 0)
        c["false"] += len(v.false_alarms)
        c["explained"] = c.get("explained", 0) + len(v.explained)
        c.setdefault("false_runs", []).extend([(v.key, fa) for fa in v.false_alarms[:2]])
    table = []
    for (cls, vehicle), c in sorted(cells.items(), key=lambda kv: (FAULT_CLASSES.index(kv[0][0]),
                                                                   VEHICLES.index(kv[0][1]))):
        lats = sorted(x[0] for x in c["latencies"])
        worst = max(c["latencies"], default=None)
        table.append({
            "class": cls, "vehicle": vehicle, "faults": c["rows"], "detected": c["detected"],
            "latency_median_s": statistics.median(lats) if lats else None,
            "latency_worst_s": worst[0] if worst else None, "latency_worst_run": worst[1] if worst else None,
            "blame_right": c["blame_right"],
            "blame_accuracy": c["blame_right"] / c["detected"] if c["detected"] else None,
            "bounded": c["bounded"], "within_bound": c["within"], "lowered_not_detected": c["lowered"],
            "masked_not_detected": c.get("masked", 0),
            "warned": c["warned"], "false_alarms": c.get("false", 0), "explained": c.get("explained", 0),
            "missed": c["missed"], "wrong_blame": c["wrong"], "over_bound": c["slow"],
            "false_alarm_examples": c.get("false_runs", [])[:5],
        })
    by_sensor: dict[tuple[str, str], dict[str, Any]] = {}
    for v in verdicts:
        for r in v.rows:
            c = by_sensor.setdefault((r.fault_class, r.sensor), {"faults": 0, "detected": 0, "blame_right": 0,
                                                                 "latencies": [], "blamed_instead": {}})
            c["faults"] += 1
            c["detected"] += r.detected
            c["blame_right"] += bool(r.blame_right)
            if r.latency is not None:
                c["latencies"].append(r.latency)
            for a in r.wrong:
                for b in a["blamed"] or ["?"]:
                    c["blamed_instead"][b] = c["blamed_instead"].get(b, 0) + 1
    sensor_table = [{"class": cls, "sensor": sensor, "faults": c["faults"], "detected": c["detected"],
                     "blame_right": c["blame_right"],
                     "latency_median_s": statistics.median(c["latencies"]) if c["latencies"] else None,
                     "latency_worst_s": max(c["latencies"], default=None), "blamed_instead": c["blamed_instead"]}
                    for (cls, sensor), c in sorted(by_sensor.items(), key=lambda kv: (
                        FAULT_CLASSES.index(kv[0][0]) if kv[0][0] in FAULT_CLASSES else 99, kv[0][1]))]
    clean_table = []
    for vehicle in VEHICLES:
        c = clean.get(vehicle)
        if c is None:
            continue
        c["worst"].sort(reverse=True)
        clean_table.append({"vehicle": vehicle, "runs": c["runs"], "hours": c["hours"],
                            "false_alarms": c["false_alarms"],
                            "per_hour": c["false_alarms"] / c["hours"] if c["hours"] else None,
                            "perception_warnings": c["perception_warnings"], "explained": c["explained"],
                            "false_alarm_kinds": dict(sorted(c["kinds"].items(), key=lambda kv: -kv[1])),
                            "invalid_share": (c["invalid_s"] / (3600.0 * c["hours"])) if "invalid_s" in c else None,
                            "worst_runs": [{"run": k, "alarms": n, "first": fa} for n, k, fa in c["worst"][:5]]})
    detected = sum(r["detected"] for r in table)
    right = sum(r["blame_right"] for r in table)
    bounded = sum(r["bounded"] for r in table)
    within = sum(r["within_bound"] for r in table)
    hours = sum(c["hours"] for c in clean_table)
    fa = sum(c["false_alarms"] for c in clean_table)
    goals = {
        "no_fault_hours": hours, "no_fault_false_alarms": fa,
        "zero_false_alarms_over_10_h": (fa == 0 and hours >= 10.0 - 1e-6) if clean_table else None,
        "blame_accuracy": right / detected if detected else None,
        "blame_95": (right / detected >= 0.95) if detected else None,
        "bounded": bounded, "within_bound": within,
        "latencies_met": (within == bounded) if bounded else None,
    }
    by_source: dict[str, list[int]] = {}
    for v in verdicts:
        for r in v.rows:
            if r.bound is not None:
                entry = by_source.setdefault(r.bound_source, [0, 0, 0])
                entry[0] += bool(r.within_bound)
                entry[1] += 1
                # the slow-fault goals also accept the sensor's trust lowered below 0.5 within the bound
                entry[2] += bool(r.within_bound) or (r.lowered_at is not None and r.lowered_at - r.start <= r.bound)
    goals["bounds_by_source"] = by_source
    crashed = [{"run": v.key, "status": v.status, "error": v.error} for v in verdicts
               if v.status not in ("succeeded", "failed") or v.error]
    return {"faults": table, "by_sensor": sensor_table, "no_fault": clean_table, "goals": goals, "crashed": crashed}


def print_tables(summary: dict[str, Any], out: Any = sys.stdout) -> None:
    w = out.write
    w("\nPer fault class and vehicle (latency = first alarm blaming the faulty sensor - onset):\n\n")
    w("| class | vehicle | faults | detected | latency median (s) | worst (s) | blame right | within bound |"
      " false alarms | explained |\n|---|---|---|---|---|---|---|---|---|---|\n")
    for r in summary["faults"]:
        acc = "-" if r["blame_accuracy"] is None else \
            f"{r['blame_right']}/{r['detected']} ({100 * r['blame_accuracy']:.0f} %)"
        bound = "-" if not r["bounded"] else f"{r['within_bound']}/{r['bounded']}"
        det = f"{r['detected']}/{r['faults']}"
        if r["lowered_not_detected"]:
            det += f" (+{r['lowered_not_detected']} trust<0.5)"
        if r.get("masked_not_detected"):
            det += f" ({r['masked_not_detected']} masked)"
        if r["class"] == "spike":
            det += f", {r['warned']} warned"
        w(f"| {r['class']} | {r['vehicle']} | {r['faults']} | {det} | {_fmt(r['latency_median_s'])} | "
          f"{_fmt(r['latency_worst_s'])} | {acc} | {bound} | {r['false_alarms']} | {r['explained']} |\n")
    w("\nPer fault class and faulty sensor, all vehicles (a double fault's rows under their own classes):\n\n")
    w("| class | sensor | faults | detected | blame right | latency median (s) | worst (s) | wrongly blamed instead |"
      "\n|---|---|---|---|---|---|---|---|\n")
    for r in summary["by_sensor"]:
        instead = ", ".join(f"{k} x{n}" for k, n in sorted(r["blamed_instead"].items(), key=lambda kv: -kv[1])) or "-"
        w(f"| {r['class']} | {r['sensor']} | {r['faults']} | {r['detected']} | {r['blame_right']}/{r['detected']} | "
          f"{_fmt(r['latency_median_s'])} | {_fmt(r['latency_worst_s'])} | {instead} |\n")
    w("\nNo-fault runs (false alarms = every alarm of the diagnostic agent):\n\n")
    w("| vehicle | runs | simulated h | false alarms | per hour | false alarms by kind | time with a healthy "
      "representation invalid | explained by the plant (not counted) | perception agents' warnings |\n"
      "|---|---|---|---|---|---|---|---|---|\n")
    for c in summary["no_fault"]:
        kinds = ", ".join(f"{k}: {n}" for k, n in c["false_alarm_kinds"].items()) or "-"
        explained = ", ".join(f"{EXCUSE_NAMES.get(k, k)}: {n}" for k, n in c["explained"].items()) or "-"
        share = "-" if c.get("invalid_share") is None else f"{100 * c['invalid_share']:.1f} %"
        w(f"| {c['vehicle']} | {c['runs']} | {c['hours']:.2f} | {c['false_alarms']} | {_fmt(c['per_hour'])} | "
          f"{kinds} | {share} | {explained} | {c['perception_warnings']} |\n")
    g = summary["goals"]
    w("\nGoals:\n")
    if g["zero_false_alarms_over_10_h"] is not None:
        if g["no_fault_false_alarms"]:
            verdict = "NOT met"
        elif g["no_fault_hours"] < 10.0 - 1e-6:
            verdict = "not shown (too few hours run)"
        else:
            verdict = "met"
        w(f"- zero false alarms over 10 simulated hours of no-fault manoeuvring: {verdict} "
          f"({g['no_fault_false_alarms']} in {g['no_fault_hours']:.2f} h)\n")
    if g["blame_accuracy"] is not None:
        w(f"- the right sensor blamed in >= 95 % of detected faults: {'met' if g['blame_95'] else 'NOT met'} "
          f"({100 * g['blame_accuracy']:.1f} %)\n")
    for source, counts in sorted(g.get("bounds_by_source", {}).items()):
        within, n = counts[0], counts[1]
        what = "the latencies of the README's table" if source == "README" else source
        w(f"- {what}: {'met' if within == n else 'NOT met'} ({within}/{n} within")
        if source != "README" and len(counts) > 2:
            w(f"; detected or trust < 0.5 within it: {counts[2]}/{n}")
        w(")\n")
    if summary["crashed"]:
        w(f"- runs that crashed or could not be read: {len(summary['crashed'])}\n")


def print_worst(summary: dict[str, Any], out: Any = sys.stdout, n: int = 3) -> None:
    w = out.write
    w("\nWorst cases (reproduce with --one KEY [--write DIR]):\n")
    for r in summary["faults"]:
        lines = []
        for key, sensor, channel, mag in r["missed"][:n]:
            lines.append(f"    missed (or masked): {key} ({sensor}{'' if channel is None else ' ' + channel}, "
                         f"magnitude {mag:g})")
        for key, sensor, channel, mag, alarms in r["wrong_blame"][:n]:
            first = alarms[0] if alarms and alarms[0] else {}
            lines.append(f"    wrong blame: {key} ({sensor}{'' if channel is None else ' ' + channel}, magnitude "
                         f"{mag:g}): {first.get('kind')} at {first.get('t')} s blaming {first.get('blamed')}")
        for key, sensor, lat, bound, src in r["over_bound"][:n]:
            lines.append(f"    over bound: {key} ({sensor}): {_fmt(lat)} s > {bound:.1f} s ({src})")
        for key, fa in r["false_alarm_examples"][:n]:
            lines.append(f"    false alarm: {key}: {fa['kind']} at {fa['t']} s blaming {fa['blamed']}: {fa['what']}")
        if lines:
            w(f"  {r['class']} / {r['vehicle']}:\n" + "\n".join(lines) + "\n")
    for c in summary["no_fault"]:
        for wr in c["worst_runs"][:n]:
            first = wr["first"][0]
            w(f"  no fault / {c['vehicle']}: {wr['run']}: {wr['alarms']} alarms, first {first['kind']} at "
              f"{first['t']} s blaming {first['blamed']}: {first['what']}\n")
    for cr in summary["crashed"]:
        w(f"  crashed: {cr['run']}: {cr['status']} {cr['error']}\n")


def _machine() -> dict[str, Any]:
    info: dict[str, Any] = {"python": platform.python_version(), "platform": platform.platform(),
                            "cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            info["cpu"] = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "")
    except OSError:
        pass
    try:
        info["commit"] = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                                        capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        info["dirty"] = bool(dirty)
    except (OSError, subprocess.CalledProcessError):
        pass
    return info


def load_verdicts(path: Path) -> list[Verdict]:
    """The verdicts of a --json file, with each row's bound computed again (as ``judge`` does today)."""
    verdicts = []
    for d in json.loads(path.read_text())["verdicts"]:
        rows = []
        for r in d["rows"]:
            row = RowVerdict(**r)
            if row.detected and row.latency is None and not row.wrong:  # raised only by alarms that are not this
                row.detected, row.blame_right = False, None  # fault's (files written before judge() said so)
            truth = Truth(row.sensor, row.fault_class, row.type, row.start, row.end, row.magnitude, row.channel)
            row.bound, row.bound_source = bound_of(truth, d["vehicle"])
            row.within_bound = None if row.bound is None else (row.latency is not None and row.latency <= row.bound)
            rows.append(row)
        d = dict(d, rows=rows, excuses={k: [tuple(x) for x in v] for k, v in d.get("excuses", {}).items()})
        verdicts.append(Verdict(**d))
    return verdicts


def write_mission(scn: Scenario, directory: Path) -> Path:
    import yaml

    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{scn.mission['name']}.yaml"
    head = ("# yaml-language-server: $schema=../docs/mission.schema.json\n"
            f"# generated by bench/adversarial.py --one {scn.key}\n# truth:\n" +
            "".join(f"#   {json.dumps(asdict(t))}\n" for t in scn.truth))
    path.write_text(head + yaml.safe_dump(scn.mission, sort_keys=False, default_flow_style=None, width=120))
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a small sample: 1 run per (vehicle, class), 0.5 h clean")
    ap.add_argument("--hours", type=float, default=None, help="simulated hours of no-fault runs (default 10; "
                    "--quick 0.5)")
    ap.add_argument("--runs", type=int, default=None, help="runs per (vehicle, fault class) (default 6; --quick 1)")
    ap.add_argument("--targeted", type=int, default=None, help="extra runs per vehicle of each (class, sensor) "
                    "that the README's table or the diagnostic goals bound (default 2; --quick 0)")
    ap.add_argument("--seed", type=int, default=1, help="the base seed of the scenario generator")
    ap.add_argument("--json", metavar="FILE", help="write every verdict, the tables and the machine to FILE")
    ap.add_argument("--only", metavar="VEHICLE", action="append", choices=VEHICLES, help="only this vehicle "
                    "(repeatable)")
    ap.add_argument("--classes", help="comma-separated fault classes (default all); 'none' for clean runs only")
    ap.add_argument("--grace", type=float, default=2.5, help="s after a fault's end in which alarms are its own")
    ap.add_argument("--one", metavar="VEHICLE:MANOEUVRE:CLASS:SEED[:SENSOR]", help="run one scenario and show "
                    "it (SENSOR forces the faulty sensor)")
    ap.add_argument("--write", metavar="DIR", help="with --one: write its mission as YAML into DIR")
    ap.add_argument("--keep", metavar="DIR", help="keep the recordings in DIR")
    ap.add_argument("--summary-from", metavar="FILE", help="print the tables again from a --json FILE (the bounds "
                    "recomputed from its truth rows), without running anything")
    args = ap.parse_args(argv)

    if args.summary_from:
        verdicts = load_verdicts(Path(args.summary_from))
        summary = summarise(verdicts)
        print_tables(summary)
        print_worst(summary)
        return 0

    workdir = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="adversarial-"))
    workdir.mkdir(parents=True, exist_ok=True)
    if args.one:
        parts = args.one.split(":")
        if len(parts) not in (4, 5):
            ap.error("--one takes VEHICLE:MANOEUVRE:CLASS:SEED[:SENSOR]")
        scn = generate(parts[0], parts[1], parts[2], int(parts[3]), sensor=parts[4] if len(parts) == 5 else None)
        if args.write:
            print(f"wrote {write_mission(scn, Path(args.write))}")
        print(f"{scn.key}: until {scn.until} s")
        for t in scn.truth:
            print(f"  truth: {json.dumps(asdict(t))}")
        out = run_scenario(scn, workdir, keep=bool(args.keep))
        v = judge_run(scn, out, args.grace)
        print(f"  status {out.status} {out.error} in {out.wall_s:.1f} s wall")
        for a in alarms_of(out.events, out.validity):
            print(f"  alarm {a.t:8.2f} s {a.kind:24s} {a.severity:8s} blames {sorted(a.blamed)}: {a.what}")
        for r in v.rows:
            print(f"  verdict: {json.dumps(asdict(r))}")
        for fa in v.false_alarms:
            print(f"  FALSE ALARM: {json.dumps(fa)}")
        return 0

    vehicles = args.only or list(VEHICLES)
    runs = args.runs if args.runs is not None else (1 if args.quick else 6)
    hours = args.hours if args.hours is not None else (0.5 if args.quick else 10.0)
    classes = FAULT_CLASSES if not args.classes else tuple(c for c in args.classes.split(",") if c != "none")
    for c in classes:
        if c not in FAULT_CLASSES:
            ap.error(f"unknown class {c!r}; known: {', '.join(FAULT_CLASSES)}")
    if args.classes and "none" not in args.classes.split(","):
        hours = 0.0 if args.hours is None else hours
    targeted = args.targeted if args.targeted is not None else (0 if args.quick else 2)
    scenarios = (plan(vehicles, classes, runs, args.seed) + plan_targeted(vehicles, targeted, args.seed, classes)
                 + (plan_clean(vehicles, hours, args.seed) if hours else []))
    print(f"{len(scenarios)} scenarios ({sum(s.until for s in scenarios) / 3600:.2f} simulated h); "
          f"recordings in {workdir}", flush=True)
    machine = _machine()  # the commit the runs are made on
    verdicts: list[Verdict] = []
    wall0 = time.perf_counter()
    for i, scn in enumerate(scenarios, 1):
        out = run_scenario(scn, workdir, keep=bool(args.keep))
        v = judge_run(scn, out, args.grace)
        verdicts.append(v)
        flag = ""
        if v.false_alarms:
            flag += f" {len(v.false_alarms)} false"
        if any(not r.detected for r in v.rows):
            flag += " missed"
        if any(r.blame_right is False for r in v.rows):
            flag += " wrong-blame"
        if out.error or out.status not in ("succeeded", "failed"):
            flag += f" {out.status} {out.error}"
        print(f"[{i}/{len(scenarios)}] {scn.key} {scn.until:.0f} s sim in {out.wall_s:.1f} s{flag}", flush=True)
    summary = summarise(verdicts)
    wall = time.perf_counter() - wall0
    hours_run = sum(v.until for v in verdicts) / 3600
    print(f"\n{len(verdicts)} runs, {hours_run:.2f} simulated h in {wall / 60:.1f} min wall")
    print_tables(summary)
    print_worst(summary)
    if args.json:
        Path(args.json).write_text(json.dumps({
            "machine": machine, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "argv": sys.argv[1:],
            "wall_s": wall,
            "grace_s": args.grace, "summary": summary,
            "verdicts": [asdict(v) for v in verdicts],
        }, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
