"""The adversarial suite's missions: a vehicle's start, environment and setpoints for one manoeuvre, and the
shipped missions' agent lists, vehicle entries and clocks, as mission dicts; a scenario written out as YAML.

The scenarios themselves (the draws of faults, onsets and seeds) are :mod:`adversarial_cases`'.
"""

from __future__ import annotations

import json
import math
import random
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from adversarial_cases import Scenario


# -- manoeuvres ----------------------------------------------------------------------------------------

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


# -- the mission's parts -------------------------------------------------------------------------------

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


def write_mission(scn: Scenario, directory: Path) -> Path:
    import yaml

    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{scn.mission['name']}.yaml"
    head = ("# yaml-language-server: $schema=../docs/mission.schema.json\n"
            f"# generated by bench/adversarial.py --one {scn.key}\n# truth:\n" +
            "".join(f"#   {json.dumps(asdict(t))}\n" for t in scn.truth))
    path.write_text(head + yaml.safe_dump(scn.mission, sort_keys=False, default_flow_style=None, width=120))
    return path
