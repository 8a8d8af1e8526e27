"""``eaauvs log RECORDING``: the mission's story from a recording, for a person.

One line per thing that explains what the vehicle did and why, in time
order: the decision agent's decisions (the active behaviours, the reason, and
every candidate's score), the plan's and tasks' progress, the safety
envelope's level changes, and every event of severity warning or above (the
diagnostic agent's faults, refused setpoints, crashes), plus the opportunity
events. ``--all-events`` adds the info events too.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

from ._recording import read_json

__all__ = ["mission_log", "format_entry"]

ALWAYS = ("task.", "plan.", "behaviour.completed", "opportunity.", "safety.")
RANK = {"debug": 0, "info": 1, "warning": 2, "error": 3, "critical": 4}


def mission_log(path: Path, all_events: bool = False) -> Iterator[dict[str, Any]]:
    """The entries of the log, each ``{t, what, vehicle, ...}``, in recording order."""
    level: dict[str, str] = {}
    for topic, _ns, d in read_json(path):
        parts = topic.split("/")
        if len(parts) < 3:
            continue
        vehicle, rest = parts[1], "/".join(parts[2:])
        if rest == "behaviour/decision":
            yield {"t": d["t"], "what": "decision", "vehicle": vehicle, "task": d["task"], "active": d["active"],
                   "reason": d["reason"], "scores": d.get("scores", [])}
        elif rest == "safety/state":
            if level.get(vehicle, "nominal") != d["level"]:
                level[vehicle] = d["level"]
                yield {"t": d["t"], "what": "safety", "vehicle": vehicle, "level": d["level"],
                       "reasons": d.get("reasons", []), "latched": d.get("latched", [])}
        elif parts[2] == "event":
            kind = d.get("kind", "")
            if kind == "decision.switch":
                continue  # the decision itself is logged, with its scores
            if all_events or RANK.get(d.get("severity", "info"), 1) >= 2 or kind.startswith(ALWAYS):
                yield {"t": d["t"], "what": "event", "vehicle": vehicle, "kind": kind, "severity": d["severity"],
                       "source": d.get("source", ""), "text": d.get("text", "")}


def format_entry(e: dict[str, Any], vehicles: int = 1) -> str:
    who = f"{e['vehicle']} " if vehicles > 1 else ""
    head = f"{e['t']:9.2f} s  {who}"
    if e["what"] == "decision":
        scores = ", ".join(f"{s['behaviour']} {s['score']:.2f}{'' if s['eligible'] else ' (not eligible)'}"
                           for s in e["scores"])
        active = ", ".join(e["active"]) or "nothing"
        return f"{head}DECISION  task {e['task']}: running {active} -- {e['reason']}" + (
            f"\n{'':13}{'':{len(who)}}scores: {scores}" if scores else "")
    if e["what"] == "safety":
        latched = f" (latched: {', '.join(e['latched'])})" if e["latched"] else ""
        return f"{head}SAFETY    {e['level'].upper()}: {'; '.join(e['reasons']) or 'all limits clear'}{latched}"
    sev = e["severity"].upper()
    return f"{head}{sev:<9} {e['kind']} [{e['source']}] {e['text']}"


def print_log(path: Path, as_json: bool = False, all_events: bool = False) -> int:
    entries = list(mission_log(path, all_events))
    if as_json:
        print(json.dumps(entries, indent=1))
        return 0
    vehicles = len({e["vehicle"] for e in entries})
    for e in entries:
        print(format_entry(e, vehicles))
    if not entries:
        print(f"{path}: nothing to tell: no decision, safety change, warning or plan event was recorded")
    return 0
