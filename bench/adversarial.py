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

The suite is in five modules beside this script, one concept each:
``adversarial_cases`` (the scenarios: vehicles, manoeuvres, faults, seeds;
the truth tables), ``adversarial_missions`` (their mission dicts),
``adversarial_run`` (running a mission and reading its recording back),
``adversarial_score`` (the judge and its verdicts) and ``adversarial_report``
(the tables). This module is the command line, and re-exports their names.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

from adversarial_cases import (FAULT_CLASSES, FAULTABLE, MAGNITUDES, MANOEUVRES, PA_PER_M, PERIODS, SEARAZOR_SONAR,
                               TARGETED, VEHICLES, Scenario, Truth, drift_bound, generate, plan, plan_clean,
                               plan_targeted)
from adversarial_missions import write_mission
from adversarial_report import EXCUSE_NAMES, _machine, print_tables, print_worst, summarise
from adversarial_run import DVL_RANGE, SONAR_RANGE, RunOutput, run_scenario
from adversarial_score import (ALARM_PREFIXES, KIND_SENSORS, README_BOUNDS, SENSOR_NAMES, WARNING_OR_WORSE, Alarm,
                               RowVerdict, Verdict, alarms_of, blamed_by_event, bound_of, invalid_time, judge,
                               judge_run, load_verdicts, perception_warnings, rejections_of)

__all__ = [
    # the cases
    "VEHICLES", "MANOEUVRES", "FAULT_CLASSES", "FAULTABLE", "PERIODS", "PA_PER_M", "MAGNITUDES", "SEARAZOR_SONAR",
    "TARGETED", "Truth", "Scenario", "drift_bound", "generate", "plan", "plan_targeted", "plan_clean",
    "write_mission",
    # the running
    "RunOutput", "SONAR_RANGE", "DVL_RANGE", "run_scenario",
    # the judge
    "WARNING_OR_WORSE", "ALARM_PREFIXES", "KIND_SENSORS", "SENSOR_NAMES", "README_BOUNDS", "Alarm", "RowVerdict",
    "Verdict", "alarms_of", "blamed_by_event", "rejections_of", "perception_warnings", "bound_of", "judge",
    "judge_run", "invalid_time", "load_verdicts",
    # the report
    "EXCUSE_NAMES", "summarise", "print_tables", "print_worst",
    "main",
]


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
