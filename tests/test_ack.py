"""``eaauvs ack``: a real CLI process acknowledges a running mission's latched response over Zenoh.

The mission runs here on the wall clock (real runtime, real Zenoh on loopback); the acknowledgements come
from ``eaauvs ack`` processes, signed with keys made by ``eaauvs keys init``. Everything waits on events:
the envelope's own events, and a depth that rises only once the envelope has refused the first
acknowledgement.
"""

from __future__ import annotations

import asyncio
import threading
from typing import Any

from eaauvs import Agent, Event, Mission, Registry, Runtime
from eaauvs._recording import read_json

from conftest import endpoint, run_cli


class RisesAfterRefusal(Agent):
    """A depth of 3.5 m (past a 3 m limit) until the envelope refuses an acknowledgement, then 1 m."""

    loop = 10.0

    async def setup(self) -> None:
        self.depth = 3.5
        self.ctx.subscribe("event/safety", Event, callback=self._on_event)

    def _on_event(self, key: str, ev: Event) -> None:
        if ev.kind == "safety.ack_refused":
            self.depth = 1.0

    def step(self) -> None:
        self.ctx.represent("depth", {"depth": self.depth, "rate": 0.0}, 0.9)


def test_eaauvs_ack_is_refused_while_the_condition_holds_and_releases_the_latch_after(tmp_path, keys):
    registry = Registry.from_entry_points()
    registry.register("agents", "test-rises-after-refusal", RisesAfterRefusal)
    listen = endpoint()
    mission = Mission.model_validate({
        "name": "ack", "vehicle": {"type": "idle", "name": "rov1"}, "clock": {"until": 60},
        "agents": [{"type": "test-rises-after-refusal"}],
        "safety": {"max_depth": {"limit_m": 3.0, "persist_s": 0.0, "lost_s": None}},
        "network": {"listen": [listen], "commanders": [
            {"name": "tester", "role": "operator", "public_key": str(keys / "operator.sign.pub")}]},
        "record": str(tmp_path / "ack.mcap")})
    seen: dict[str, threading.Event] = {k: threading.Event() for k in ("safety.max_depth", "safety.cleared")}
    events: list[Event] = []

    def started(rt: Runtime) -> None:
        def on_event(key: str, ev: Event) -> None:
            events.append(ev)
            if ev.kind in seen:
                seen[ev.kind].set()
        rt.bus.subscribe("eaauvs/rov1/event/safety", Event, callback=on_event)

    runtime = Runtime(mission, registry, realtime=True, on_started=started, handle_signals=False)
    box: dict[str, Any] = {}

    def run() -> None:
        async def main() -> Any:
            box["loop"] = asyncio.get_running_loop()
            return await runtime.run()
        box["result"] = asyncio.run(main())

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        assert seen["safety.max_depth"].wait(30), "no hold"
        refused = run_cli("ack", "rov1", "--connect", listen, "--limit", "max_depth", "--keys", str(keys),
                          "--as", "tester", "--timeout", "20")
        assert refused.returncode == 1, refused.stdout + refused.stderr
        assert "acknowledgement by tester refused: max_depth: the condition still holds" in refused.stderr
        assert "Traceback" not in refused.stderr
        assert seen["safety.cleared"].wait(30), "the condition never cleared"
        done = run_cli("ack", "rov1", "--connect", listen, "--keys", str(keys), "--as", "tester",
                       "--text", "checked the gauge", "--timeout", "20")
        assert done.returncode == 0, done.stdout + done.stderr
        assert done.stdout.strip() == "tester acknowledged max_depth"
    finally:
        box["loop"].call_soon_threadsafe(runtime.request_stop, "the test is done", None)
        thread.join(20)
    assert box["result"].status == "succeeded", box["result"].reasons
    kinds = [e.kind for e in events]
    assert kinds.index("safety.max_depth") < kinds.index("safety.ack_refused") < kinds.index("safety.cleared") \
        < kinds.index("safety.acknowledged")
    ack = next(e for e in events if e.kind == "safety.acknowledged")
    assert ack.data["by"] == "tester" and ack.data["note"] == "checked the gauge"
    # in the recording's order: the states published between the condition clearing and the acknowledgement
    stream = [(topic, d) for topic, _, d in read_json(tmp_path / "ack.mcap")
              if topic in ("eaauvs/rov1/safety/state", "eaauvs/rov1/event/safety")]
    kinds_at = [d.get("kind") for _, d in stream]
    i, j = kinds_at.index("safety.cleared"), kinds_at.index("safety.acknowledged")
    between = {d["level"] for topic, d in stream[i:j] if topic.endswith("/state")}
    assert between == {"hold"}, between  # cleared, but latched until the acknowledgement
    states = [d["level"] for topic, d in stream if topic.endswith("/state")]
    transitions = [level for i, level in enumerate(states) if i == 0 or states[i - 1] != level]
    assert transitions == ["nominal", "hold", "nominal"], transitions  # held until acknowledged, then released


def test_eaauvs_ack_without_a_mission_says_so(keys):
    proc = run_cli("ack", "rov1", "--connect", endpoint(), "--keys", str(keys), "--timeout", "1")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "nothing answers at tcp/127.0.0.1:" in proc.stderr and "is the mission running?" in proc.stderr


def test_eaauvs_ack_refuses_bad_arguments_in_a_sentence(keys, tmp_path):
    k = ("--keys", str(keys))
    for args, message in [(("bad name", "--connect", "tcp/127.0.0.1:7447", *k), "is not a vehicle name"),
                          (("rov1", "--connect", "nonsense", *k), "'nonsense' is not a Zenoh endpoint"),
                          (("rov1", "--connect", "tcp/127.0.0.1:7447", *k, "--as", "bad name"), "is not a signer name"),
                          (("rov1", "--connect", "tcp/127.0.0.1:7447", *k, "--timeout", "-1"), "positive"),
                          (("rov1", "--connect", "tcp/127.0.0.1:7447", "--keys", str(tmp_path)),
                           "operator.sign.key"),
                          (("rov1", "--connect", "tcp/127.0.0.1:7447", "--keys", str(keys), "--role", "nobody"),
                           "nobody.sign.key")]:
        proc = run_cli("ack", *args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
