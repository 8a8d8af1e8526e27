"""A remote peer that floods a vehicle's keys: ``python tests/flood_peer.py ENDPOINT VEHICLE RATE SECONDS``.

It puts RATE messages a second for SECONDS seconds (then stops by itself), round-robin over keys a
vehicle keeps for itself (an actuator, an event, a sensor), a wildcard key, and operator commands
(garbage, and well-formed signed commands with a bad signature). It prints ``flooding`` once its
session sees the vehicle, and ``sent N in S s`` at the end.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import zenoh


def main(endpoint: str, vehicle: str, rate: float, seconds: float) -> None:
    cfg = zenoh.Config()
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", "[]")
    cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
    root = f"eaauvs/{vehicle}"
    signed = json.dumps({"vehicle": vehicle, "command": "ack", "signer": "pilot", "seq": 1, "sent_ns": time.time_ns(),
                         "body": '{"t":0.0,"by":"pilot","limits":[]}', "signature": "A" * 86 + "=="})
    act = json.dumps({"t": 1.0, "value": 0.26, "unit": "rad", "source": "autopilot"})
    traffic = [(f"{root}/actuator/rudder_rad", act), (f"{root}/operator/ack", signed),
               (f"{root}/event/danger", json.dumps({"t": 1.0, "kind": "danger.leak", "source": "diagnostic",
                                                    "text": "leak"})),
               (f"{root}/operator/ack", "{not json"), ("eaauvs/**", act),
               (f"{root}/sensor/pressure", json.dumps({"t": 1.0, "pressure": 5e5}))]
    with zenoh.open(cfg) as session:
        matched = threading.Event()
        probe = session.declare_publisher(f"{root}/operator/ack")
        probe.declare_matching_listener(lambda st: st.matching and matched.set())
        if probe.matching_status.matching:
            matched.set()
        if not matched.wait(20):
            print("no vehicle", flush=True)
            return
        print("flooding", flush=True)
        publishers = {key: session.declare_publisher(key) for key, _ in traffic}
        t0 = time.monotonic()
        sent = 0
        while True:
            elapsed = time.monotonic() - t0
            if elapsed >= seconds:
                break
            due = int(elapsed * rate) + 1
            while sent < due:
                key, payload = traffic[sent % len(traffic)]
                publishers[key].put(payload)
                sent += 1
            time.sleep(0.0005)
        print(f"sent {sent} in {time.monotonic() - t0:.2f} s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))
