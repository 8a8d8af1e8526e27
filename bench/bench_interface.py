"""Benchmark of the interface agent: operator command to actuator command, and its own cost.

A vehicle process (an OpenROV holding station on the wall clock, on one pinned core) and this process (the
operator, an :class:`~eaauvs._operator_client.OperatorClient`, on the other core) on loopback TCP. The
operator takes control, then alternates the surge axis between 0 and 1 at 5 Hz; each change is signed,
put on ``operator/axes``, verified by the interface agent, turned into a speed setpoint at once, and
tracked by the ROV autopilot at the fast loop (50 Hz), which publishes new thruster commands. The
latency is from the put to the first ``actuator/thruster_port_n`` sample (received here) whose value
moved the way the axis did. Goal: under 50 ms p99.

The interface agent's cost is its steps' wall time per second of mission time, from the mission's
health reports (``step_wall_mean_s`` x steps / t), during the same run at the default rates (telemetry
5 Hz, setpoints 20 Hz while in control); its command handling runs in callbacks, outside the steps: 25
signed commands a second (axes at 5 Hz here, heartbeats at 5 Hz) at the check's cost measured by
bench_security.py. Goal: under 5 % of a core. Deadline misses are counted over the run.

Usage::

    python bench/bench_interface.py [--quick] [--json FILE]
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, free_port, latency_summary_us, machine, pin, table, write_json  # noqa: E402

import zenoh  # noqa: E402

from eaauvs._messages import ActuatorCommand, Health  # noqa: E402
from eaauvs._operator_client import OperatorClient  # noqa: E402
from eaauvs.operator_messages import Axes, ControlRequest  # noqa: E402
from eaauvs._pki import init_keys  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def mission(path: Path, listen: str, keys: Path, until: float) -> None:
    path.write_text(json.dumps({
        "name": "bench-interface", "clock": {"mode": "realtime", "until": until},
        "vehicle": {"type": "openrov", "name": "rov1",
                    "params": {"thruster_inputs": True, "initial": {"position": [0.0, 0.0, 3.0]},
                               "sensors": {"dvl": {"enabled": True}}}},
        "environment": {"seed": 2, "bottom_depth": 20},
        "agents": [{"type": "depth-from-pressure"}, {"type": "ahrs"}, {"type": "velocity-from-dvl"},
                   {"type": "navigation"}, {"type": "rov-autopilot"}],
        "plan": {"tasks": [{"name": "hold", "behaviours": [
            {"type": "station-keep", "params": {"position": [0.0, 0.0], "depth": 3.0}}], "until": {"time": until}}],
            "always_needed": ["depth", "attitude", "heading", "velocity", "navigation"]},
        "safety": {"max_depth": {"limit_m": 15.0}},
        "network": {"listen": [listen], "commanders": [
            {"name": "pilot", "role": "operator", "public_key": str(keys / "operator.sign.pub")}]}}))


def main() -> None:
    args = bench_parser(__doc__).parse_args()
    changes = 60 if args.quick else 600
    pin(0)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        keys = tmp / "keys"
        init_keys(keys)
        listen = f"tcp/127.0.0.1:{free_port()}"
        until = changes / 5.0 + 20.0
        path = tmp / "m.json"
        mission(path, listen, keys, until)
        vehicle = subprocess.Popen(["taskset", "-c", "1", sys.executable, "-m", "eaauvs", "run", str(path),
                                    "--no-progress", "--json"], cwd=REPO, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
        try:
            line = vehicle.stderr.readline()
            if "started" not in line:
                raise SystemExit(f"the vehicle did not start: {line}{vehicle.stderr.read()}")
            latencies, health = run_operator(listen, keys, changes)
            out, _ = vehicle.communicate(timeout=until + 30)
            summary = json.loads(out)
        finally:
            if vehicle.poll() is None:
                vehicle.kill()
                vehicle.wait()
    lat = latency_summary_us(latencies)
    cpu = health.get("interface", 0.0)
    print(table(["measure", "value"], [
        ["operator axes to actuator command, median (ms)", f"{lat['median_us'] / 1000:.1f}"],
        ["p99 (ms)", f"{lat['p99_us'] / 1000:.1f}"],
        ["samples", lat["n"]],
        ["interface agent, share of a core (%)", f"{100 * cpu:.2f}"],
        ["deadline misses in the run", summary["deadline_misses"]],
    ]))
    write_json(args.json, {"machine": machine(), "latency": lat, "interface_core_share": cpu,
                           "deadline_misses": summary["deadline_misses"], "agents": summary["agents"]})


def run_operator(listen: str, keys: Path, changes: int) -> tuple[list[int], dict[str, float]]:
    seen = threading.Condition()
    port: list[tuple[int, float]] = []  # (arrival ns, value)
    walls: dict[str, tuple[int, float, float]] = {}

    with OperatorClient("rov1", [listen], keys, signer="pilot") as op:
        def on_port(sample: zenoh.Sample) -> None:
            msg = ActuatorCommand.model_validate_json(sample.payload.to_bytes())
            with seen:
                port.append((time.perf_counter_ns(), msg.value))
                seen.notify_all()

        def on_health(sample: zenoh.Sample) -> None:
            h = Health.model_validate_json(sample.payload.to_bytes())
            if h.step_wall_mean_s is not None and h.t > 0:
                walls[h.agent] = (h.steps, h.step_wall_mean_s, h.t)

        op.session.declare_subscriber("eaauvs/rov1/actuator/thruster_port_n", on_port)
        op.session.declare_subscriber("eaauvs/rov1/health/*", on_health)
        op.wait_for(lambda c: c.telemetry is not None, what="telemetry")
        assert op.send("control", ControlRequest(t=0.0, action="request")).accepted
        beats = op.keep_alive()
        latencies: list[int] = []
        t_start = time.monotonic()
        try:
            for k in range(changes):
                surge = 1.0 if k % 2 == 0 else 0.0
                with seen:
                    base = port[-1][1] if port else 0.0
                    n0 = len(port)
                t0 = time.perf_counter_ns()
                op.post("axes", Axes(t=0.0, surge=surge))
                with seen:
                    # the first command after the put that moved the way the axis did
                    ok = seen.wait_for(lambda: any((v > base + 0.05) if surge else (v < base - 0.05)
                                                   for _, v in port[n0:]), 1.0)
                    if ok:
                        t1 = next(t for t, v in port[n0:] if ((v > base + 0.05) if surge else (v < base - 0.05)))
                        latencies.append(t1 - t0)
                time.sleep(max(0.0, t_start + (k + 1) * 0.2 - time.monotonic()))
        finally:
            beats.set()
    share = {agent: steps * mean / t for agent, (steps, mean, t) in walls.items()}
    return latencies, share


if __name__ == "__main__":
    main()
