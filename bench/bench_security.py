"""Benchmark of the security layer: what signing and checking a command costs, and what TLS adds.

1. In this process, per operation (median over interleaved rounds, CPU on one pinned core):
   - the anchor: pydantic reading the command's body (an ``Acknowledge``) from JSON;
   - ``Signer.sign`` (Ed25519 signature and the ``SignedCommand``);
   - ``CommandVerifier.check`` (signature, role, sequence, window, the body read strictly);
   and each as a multiple of the anchor.
2. Operator to vehicle and back, on loopback: two vehicle processes run the same mission on the wall
   clock, one listening on plain TCP, one on mutual TLS with access control (keys from
   ``eaauvs keys init``). This process signs an acknowledgement, puts it on ``operator/ack`` and waits for
   the interface agent's ``operator/reply``, which it sends once the command is verified and just before
   it hands the command on (``command/ack``). Blocks of commands alternate between the two vehicles, so
   both see the same machine; the one-way figure is half the round trip.

3. A flood against the fast loop: torpedo-survey on the wall clock for 10 s as its own process, alone and
   while ``tests/flood_peer.py`` floods it with 10,000 messages a second for 5 s (forged actuators, events,
   sensors, a wildcard key, garbage and badly signed commands), in alternating pairs. Per run: the deadline
   misses per 1000 agent steps and the plant's truth messages between 2 s and 6 s (10 Hz: 40 when on
   time); the medians of the flooded runs against the clean ones.

Usage::

    python bench/bench_security.py [--quick] [--json FILE]
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, free_port, latency_summary_us, machine, pin, table, write_json  # noqa: E402

import zenoh  # noqa: E402

from eaauvs._ack import operator_network  # noqa: E402
from eaauvs.commands import Commander, CommandVerifier, Signer  # noqa: E402
from eaauvs._messages import Acknowledge, OperatorReply  # noqa: E402
from eaauvs._network import open_session  # noqa: E402
from eaauvs._pki import init_keys, load_signing_key, load_verify_key  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
ACK = Acknowledge(t=0.0, by="pilot", limits=["max_depth"], text="checked")


def crypto_costs(keys: Path, rounds: int, per_round: int) -> dict[str, dict[str, float]]:
    key = load_signing_key(keys / "operator.sign.key")
    signer = Signer("pilot", key)
    body = ACK.model_dump_json()
    verifier = CommandVerifier("rov1", [Commander("pilot", "operator", load_verify_key(keys / "operator.sign.pub"))],
                               window_s=3600.0)
    results: dict[str, list[float]] = {"anchor": [], "sign": [], "check": []}
    for _ in range(rounds):
        t0 = time.process_time_ns()
        for _ in range(per_round):
            Acknowledge.model_validate_json(body, strict=True)
        t1 = time.process_time_ns()
        cmds = [signer.sign("rov1", "ack", ACK) for _ in range(per_round)]
        t2 = time.process_time_ns()
        for cmd in cmds:
            verifier.check(cmd, "ack")
        t3 = time.process_time_ns()
        results["anchor"].append((t1 - t0) / per_round / 1000)
        results["sign"].append((t2 - t1) / per_round / 1000)
        results["check"].append((t3 - t2) / per_round / 1000)
    anchor = statistics.median(results["anchor"])
    return {name: {"median_us": statistics.median(v), "x_anchor": statistics.median(v) / anchor}
            for name, v in results.items()}


def vehicle_mission(path: Path, listen: str, keys: Path, tls: bool) -> None:
    network = {"listen": [listen], "commanders": [
        {"name": "pilot", "role": "operator", "public_key": str(keys / "operator.sign.pub")}],
        "limits": {"commands_per_s": 100000, "command_burst": 100000}, "command_window_s": 60}
    if tls:
        network["tls"] = {"ca": str(keys / "ca.pem"), "certificate": str(keys / "vehicle.pem"),
                          "key": str(keys / "vehicle.key")}
    path.write_text(json.dumps({"name": path.stem, "vehicle": {"type": "idle", "name": "rov1"},
                                "clock": {"mode": "realtime", "until": 3600},
                                "safety": {"max_depth": {"limit_m": 30.0}}, "network": network}))


class Operator:
    def __init__(self, connect: str, keys: Path) -> None:
        self.session = open_session(operator_network([connect], keys, "operator"))
        self.signer = Signer("pilot", load_signing_key(keys / "operator.sign.key"))
        self.reply = threading.Event()
        self.session.declare_subscriber("eaauvs/rov1/operator/reply", lambda s: self.reply.set())
        self.publisher = self.session.declare_publisher("eaauvs/rov1/operator/ack",
                                                        congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + 30
        while not self.publisher.matching_status.matching:  # a start-up wait, outside every measurement
            if time.monotonic() > deadline:
                raise SystemExit(f"no vehicle at {connect}")
            time.sleep(0.05)
        for _ in range(5):  # warm up, and wait until the vehicle knows our reply subscription
            self.round_trip(5.0)

    def round_trip(self, timeout: float = 2.0) -> int | None:
        payload = self.signer.sign("rov1", "ack", ACK).model_dump_json()
        self.reply.clear()
        t0 = time.perf_counter_ns()
        self.publisher.put(payload)
        if not self.reply.wait(timeout):
            return None
        return time.perf_counter_ns() - t0


def transport_latency(keys: Path, blocks: int, per_block: int, tmp: Path) -> dict[str, dict[str, float]]:
    procs = {}
    ops = {}
    try:
        for name, tls in (("tcp", False), ("tls", True)):
            port = free_port()
            listen = f"{'tls' if tls else 'tcp'}/127.0.0.1:{port}"
            mission = tmp / f"{name}.json"
            vehicle_mission(mission, listen, keys, tls)
            procs[name] = subprocess.Popen([sys.executable, "-m", "eaauvs", "run", str(mission), "--no-progress"],
                                           cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            line = procs[name].stderr.readline()
            if "started" not in line:
                raise SystemExit(f"the {name} vehicle did not start: {line}{procs[name].stderr.read()}")
            ops[name] = Operator(listen.replace("127.0.0.1", "localhost") if tls else listen, keys)
        samples: dict[str, list[int]] = {"tcp": [], "tls": []}
        lost = {"tcp": 0, "tls": 0}
        for b in range(blocks):
            for name in (("tcp", "tls") if b % 2 == 0 else ("tls", "tcp")):
                for _ in range(per_block):
                    rtt = ops[name].round_trip()
                    if rtt is None:
                        lost[name] += 1
                    else:
                        samples[name].append(rtt)
                    time.sleep(0.002)  # commands at an operator's pace, not back to back
        out = {}
        for name, xs in samples.items():
            s = latency_summary_us(xs)
            out[name] = {"rtt_median_us": s["median_us"], "rtt_p99_us": s["p99_us"],
                         "one_way_median_us": s["median_us"] / 2, "n": s["n"], "lost": lost[name]}
        out["tls"]["x_tcp_median"] = out["tls"]["rtt_median_us"] / out["tcp"]["rtt_median_us"]
        return out
    finally:
        for op in ops.values():
            op.session.close()
        for proc in procs.values():
            proc.terminate()
            proc.wait(10)


def realtime_run(tmp: Path, name: str, flood_rate: float | None) -> dict[str, float]:
    """One 10 s wall-clock run of torpedo-survey, flooded from 1 s on for 5 s when ``flood_rate`` is given."""
    from eaauvs._recording import read_json

    record = tmp / f"{name}.mcap"
    listen = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen([sys.executable, "-m", "eaauvs", "run", "missions/torpedo-survey.yaml", "--realtime",
                             "--until", "10", "--listen", listen, "--record", str(record), "--json",
                             "--no-progress"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    flooder = None
    try:
        line = proc.stderr.readline()
        if "started" not in line:
            raise SystemExit(f"the vehicle did not start: {line}{proc.stderr.read()}")
        if flood_rate is not None:
            flooder = subprocess.Popen([sys.executable, str(REPO / "tests" / "flood_peer.py"), listen, "auv1",
                                        str(flood_rate), "5"], stdout=subprocess.PIPE, text=True)
        out, err = proc.communicate(timeout=120)
        if proc.returncode not in (0, 1):
            raise SystemExit(f"the vehicle failed: {err}")
        sent = 0
        if flooder is not None:
            said = flooder.communicate(timeout=60)[0]
            sent = int(said.split("sent ")[1].split()[0]) if "sent " in said else 0
    finally:
        for p in (proc, flooder):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    summary = json.loads(out)
    steps = sum(a["steps"] for a in summary["agents"])
    truth = sum(1 for topic, t, _ in read_json(record, ["eaauvs/auv1/truth"]) if 2.0 <= t / 1e9 < 6.0)
    return {"misses_per_1000_steps": 1000.0 * summary["deadline_misses"] / max(steps, 1), "truth_2_6_s": truth,
            "sent": sent}


def flood_effect(pairs: int, tmp: Path) -> dict[str, dict[str, float]]:
    runs: dict[str, list[dict[str, float]]] = {"clean": [], "flooded": []}
    for i in range(pairs):
        for name in (("clean", "flooded") if i % 2 == 0 else ("flooded", "clean")):
            runs[name].append(realtime_run(tmp, f"{name}-{i}", 10_000.0 if name == "flooded" else None))
    out = {name: {key: statistics.median(r[key] for r in rs) for key in rs[0]} for name, rs in runs.items()}
    out["flooded"]["x_clean_misses"] = (out["flooded"]["misses_per_1000_steps"]
                                        / max(out["clean"]["misses_per_1000_steps"], 1e-9))
    return out


def main() -> None:
    parser = bench_parser(__doc__)
    args = parser.parse_args()
    pin(0)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        keys = tmp / "keys"
        init_keys(keys)
        crypto = crypto_costs(keys, rounds=5 if args.quick else 21, per_round=200 if args.quick else 500)
        print(table(["operation", "median (us, CPU)", "x anchor"],
                    [[n, f"{v['median_us']:.1f}", f"{v['x_anchor']:.2f}"] for n, v in crypto.items()]))
        latency = transport_latency(keys, blocks=4 if args.quick else 20, per_block=25 if args.quick else 50, tmp=tmp)
        print()
        print(table(["transport", "round trip median (us)", "p99 (us)", "one way median (us)", "n", "lost"],
                    [[n, f"{v['rtt_median_us']:.0f}", f"{v['rtt_p99_us']:.0f}", f"{v['one_way_median_us']:.0f}",
                      v["n"], v["lost"]] for n, v in latency.items()]))
        print(f"\nTLS / TCP round trip (medians, same run): {latency['tls']['x_tcp_median']:.2f}")
        flood = flood_effect(pairs=1 if args.quick else 5, tmp=tmp)
        print()
        print(table(["run", "deadline misses per 1000 steps (median)", "truth 2-6 s (of 40)", "flood sent"],
                    [[n, f"{v['misses_per_1000_steps']:.1f}", f"{v['truth_2_6_s']:.0f}", f"{v['sent']:.0f}"]
                     for n, v in flood.items()]))
    write_json(args.json, {"machine": machine(), "crypto": crypto, "latency": latency, "flood": flood})


if __name__ == "__main__":
    main()
