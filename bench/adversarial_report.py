"""The adversarial suite's report: the verdicts summed per fault class and vehicle, per faulty sensor and on
the no-fault runs, against the goals; the tables and the worst cases printed; the machine the runs were made on.
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from adversarial_cases import FAULT_CLASSES, VEHICLES

if TYPE_CHECKING:
    from adversarial_score import Verdict

REPO = Path(__file__).resolve().parent.parent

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
