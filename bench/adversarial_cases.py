"""The adversarial suite's cases: vehicles, manoeuvres and fault classes crossed, with onsets, magnitudes and
seeds drawn from a seeded generator; each scenario a mission dict and its truth table.

:func:`generate` makes one scenario from (vehicle, manoeuvre, fault class, seed); :func:`plan`,
:func:`plan_targeted` and :func:`plan_clean` the lists the suite runs. The missions' parts (the manoeuvres'
setpoints, the agent lists) are :mod:`adversarial_missions`'.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Any, Iterable

from adversarial_missions import _agents, _clock, _manoeuvre, _vehicle

VEHICLES = ("torpedo", "remus100", "openrov", "searazor")
MANOEUVRES = ("level", "diving", "pitch_reversals", "heading_reversals", "turn_in_current", "surfacing")
FAULT_CLASSES = ("stuck", "dropout", "intermittent", "drift_slow", "drift_medium", "drift_fast", "bias",
                 "noise_burst", "delay", "spike", "double")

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
    """The diagnostic goal's bound for a depth drift: detected before it has accumulated 1 m of error (s)."""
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
