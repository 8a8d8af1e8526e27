"""Benchmark of the web operator console: plant truth to the page, the page's keys to the
actuators, and a soak of the vehicle process with the console attached.

Everything on loopback: a vehicle process (``python -m eaauvs run MISSION --realtime``, pinned to one core),
and, on the other core, this process, a real console process (``python -m eaauvs console``) and Debian's
Chromium driven by Playwright (``executable_path=/usr/bin/chromium``, the flags of tests/test_console.py).
All clocks compared are the machine's wall clock: this process's ``time.time()`` when a sample reaches its
own Zenoh subscriber (an independent one, beside the console's), and the page's ``performance.timeOrigin +
performance.now()`` (epoch ms; checked against ``time.time()`` by round trips through ``page.evaluate``
in each session, and corrected by the offset found, reported).

1. **Plant truth to the page** (openrov-station-keeping, held for as long as needed; truth at the plant's
   10 Hz). Per truth sample the page draws, the time from its arrival at this process's subscriber to the
   end of the page's render that first draws it (a MutationObserver on the plan canvas, whose data
   attributes ``renderPlan`` rewrites at every render: the track point in ``truthS``, or the newest truth,
   whose heading it draws), and to its publication on the vehicle (``t`` is seconds since the mission's
   start on the wall clock; the start's epoch is the minimum over samples of arrival - t, so this figure
   is from the publication minus the fastest transit). Also the arrival in the page (the hidden truth
   track table's rows are added when the WebSocket frame is read). The console pushes a frame to each page
   as soon as truth or telemetry arrives (``server.PUSHED``, at most one every ``server.MIN_FRAME_GAP_S``).
   The figures pool several console processes (sessions), each started afresh, and give each session's
   median. A first session of 30 s is a warm-up, not counted (the mission and the browser start up: most
   outliers were there). The baseline, in the same run (``tick``: the console process of this script's
   ``--serve-tick``, with nothing in ``server.PUSHED``), sends frames only on the 10 Hz tick
   (``server.FRAME_HZ``); truth and frames are then both at 10 Hz on their own monotonic clocks, so within
   one console process the latency is nearly a constant set by the console's start.
2. **The page's key to the actuator** (the same mission): the page takes control (button, confirmed), then
   this process holds and releases W (surge 0.6 at the default gain, 0) at random intervals of 0.15 to
   0.3 s. Latency from the key event's time stamp in the page to (a) the page's WebSocket send of the axes
   that carry it, (b) the ``setpoint/speed`` with the new value, published by the interface agent, and (c)
   the first ``actuator/thruster_port_n`` that moved by more than 1 N the way the axis did (the step is
   about 3 N or more), each received here. The page sends the axes as soon as a key changes them, and on
   its 20 Hz tick (console.js ``teleopTick``).
3. **Soak** (torpedo-survey with its depth-sensor fault removed, so that it runs the whole survey rather
   than surfacing at about 300 s; on the wall clock for 600 s, 60 s with ``--quick``): the same mission
   without, then with, a console attached (a commanding console, its page open in Chromium, at the
   default rates). Per agent: deadline misses (the run's summary); the interface agent's steps' share of a
   core (``step_wall_mean_s`` x steps / t from its last health message; its command callbacks are outside
   the steps, and nothing commands during the soak); the whole vehicle process's CPU time
   (``/proc/<pid>/stat`` utime + stime, from the mission's start line to its last second) per second.

Usage::

    python bench/bench_console.py [--quick] [--json FILE] [--part all|latency|soak]
"""

from __future__ import annotations

import json
import os
import queue
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Callable

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (bench_parser, free_port, machine, median, pin, quantile, table,  # noqa: E402
                     write_json, zenoh_config)

REPO = Path(__file__).resolve().parent.parent
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
SIGNER = "pilot"
WAIT_MS = 30_000
CLK_TCK = os.sysconf("SC_CLK_TCK")
GAIN = 0.6  # the page's default teleoperation gain (index.html)


# -- processes --------------------------------------------------------------------------------------

class Proc:
    """A child process whose standard output and error are read by threads (error line by line)."""

    def __init__(self, argv: list[str]) -> None:
        self.argv = argv
        self.popen = subprocess.Popen(argv, cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.lines: queue.Queue[str] = queue.Queue()
        self.err: list[str] = []
        self.out: list[str] = []
        self._threads = [threading.Thread(target=self._read_err, daemon=True),
                         threading.Thread(target=self._read_out, daemon=True)]
        for t in self._threads:
            t.start()

    def _read_err(self) -> None:
        assert self.popen.stderr is not None
        for line in self.popen.stderr:
            self.err.append(line)
            self.lines.put(line)

    def _read_out(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self.out.append(line)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def wait_for_line(self, pattern: str, timeout: float = 60.0) -> re.Match[str]:
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or (self.popen.poll() is not None and self.lines.empty()):
                raise SystemExit(f"no line matching {pattern!r} from {' '.join(self.argv)}:\n{''.join(self.err)}")
            try:
                line = self.lines.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            m = re.search(pattern, line)
            if m:
                return m

    def wait(self, timeout: float) -> int:
        code = self.popen.wait(timeout)
        for t in self._threads:
            t.join(5)
        return code

    def stop(self) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(15)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        for t in self._threads:
            t.join(5)


def cpu_seconds(pid: int) -> float | None:
    """utime + stime of a process, from /proc (psutil is not installed)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # after the command name, which may hold spaces
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields 14 and 15 of proc(5)


class CpuSampler:
    """Samples a process's CPU time twice a second; ``share()`` is the CPU seconds per wall second between
    ``start()`` and the last sample taken while it ran."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.first: tuple[float, float] | None = None
        self.last: tuple[float, float] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> None:
        c = cpu_seconds(self.pid)
        if c is not None:
            self.first = self.last = (time.monotonic(), c)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.5):
            c = cpu_seconds(self.pid)
            if c is None:
                return
            self.last = (time.monotonic(), c)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)

    def share(self) -> dict[str, float]:
        if self.first is None or self.last is None or self.last[0] <= self.first[0]:
            return {"cpu_s": float("nan"), "wall_s": float("nan"), "share": float("nan")}
        cpu, wall = self.last[1] - self.first[1], self.last[0] - self.first[0]
        return {"cpu_s": cpu, "wall_s": wall, "share": cpu / wall}


def other_core(core: int | None) -> int:
    """A core for the vehicle process other than this process's (call after :func:`pin`)."""
    cores = list(range(os.cpu_count() or 1))
    rest = [c for c in cores if c != core]
    return rest[0] if rest else cores[0]


# -- missions -------------------------------------------------------------------------------------------

def mission_file(tmp: Path, base: str, keys: Path, listen: str, until: float, edit: Callable[[dict], None]) -> Path:
    """A shipped mission, with ``network.commanders`` naming the operator's key as ``pilot`` and ``listen``."""
    import yaml

    data = yaml.safe_load((REPO / "missions" / f"{base}.yaml").read_text())
    data["network"] = {**(data.get("network") or {}), "listen": [listen],
                       "commanders": [{"name": SIGNER, "role": "operator",
                                       "public_key": str(keys / "operator.sign.pub")}]}
    data.pop("record", None)
    data.pop("success", None)  # the criteria are the mission's tests, not this benchmark's
    data["clock"]["until"] = until
    edit(data)
    path = tmp / f"{base}-{free_port()}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def hold_longer(seconds: float) -> Callable[[dict], None]:
    def edit(data: dict) -> None:
        data["plan"]["tasks"][0]["until"] = {"time": seconds}
    return edit


def without_faults(data: dict) -> None:
    data["vehicle"].pop("faults", None)


def start_vehicle(path: Path, core: int) -> Proc:
    proc = Proc(["taskset", "-c", str(core), sys.executable, "-m", "eaauvs", "run", str(path), "--realtime",
                 "--no-progress", "--json"])
    proc.wait_for_line(r"mission '.*' started")
    return proc


def start_console(ep: str, keys: Path, tick: bool = False) -> tuple[Proc, str]:
    args = ["console", "--connect", ep, "--port", "0", "--no-browser", "--keys", str(keys), "--as", SIGNER]
    argv = [sys.executable, str(Path(__file__).resolve()), "--serve-tick", *args] if tick else \
        [sys.executable, "-m", "eaauvs", *args]
    proc = Proc(argv)
    m = proc.wait_for_line(r"eaauvs console: (http://127\.0\.0\.1:\d+/)")
    return proc, m.group(1)


def serve_tick(argv: list[str]) -> int:
    """The baseline console: frames on the 10 Hz tick only, none pushed when something arrives."""
    from eaauvs._cli import main as cli_main
    from eaauvs._operator_console import server

    server.PUSHED = frozenset()  # type: ignore[misc]
    return cli_main(argv)


# -- what this process hears --------------------------------------------------------------------------------

class Listener:
    """This process's own Zenoh session: truth arrivals, the speed setpoint and the port thruster in arrival
    order, and the latest health of each agent."""

    def __init__(self, ep: str, vehicle: str) -> None:
        import zenoh

        self.session = zenoh.open(zenoh_config(connect=[ep]))
        self.truth: dict[float, float] = {}  # round(t, 4) -> time.time() at arrival
        self.truth_offsets: list[float] = []  # arrival - t
        self.stream: list[tuple[float, str, float]] = []  # (time.time(), "setpoint" | "actuator", value)
        self.cond = threading.Condition()
        self.health: dict[str, dict[str, Any]] = {}
        root = f"eaauvs/{vehicle}"
        self._subs = [
            self.session.declare_subscriber(f"{root}/truth", self._on_truth),
            self.session.declare_subscriber(f"{root}/setpoint/speed", lambda s: self._on_stream(s, "setpoint")),
            self.session.declare_subscriber(f"{root}/actuator/thruster_port_n",
                                            lambda s: self._on_stream(s, "actuator")),
            self.session.declare_subscriber(f"{root}/health/*", self._on_health),
        ]

    def _on_truth(self, sample: Any) -> None:
        at = time.time()
        t = json.loads(sample.payload.to_bytes())["t"]
        self.truth[round(t, 4)] = at
        self.truth_offsets.append(at - t)

    def _on_stream(self, sample: Any, kind: str) -> None:
        at = time.time()
        value = json.loads(sample.payload.to_bytes())["value"]
        with self.cond:
            self.stream.append((at, kind, float(value)))
            self.cond.notify_all()

    def _on_health(self, sample: Any) -> None:
        h = json.loads(sample.payload.to_bytes())
        self.health[h["agent"]] = h

    def close(self) -> None:
        self.session.close()


# -- the page ---------------------------------------------------------------------------------------------

NOW_JS = "() => performance.timeOrigin + performance.now()"

TRUTH_HOOK_JS = """(vehicle) => {
  const now = () => performance.timeOrigin + performance.now();
  const v = window.eaauvs.vehicles[vehicle];
  const panel = document.querySelector(`.vehicle[data-vehicle="${vehicle}"]`);
  const canvas = panel.querySelector("canvas.plan");
  const body = panel.querySelector('[data-role="track-table"] tbody');
  const B = window.__benchTruth = {received: [], track: [], latest: [], renders: 0};
  let lastTrack = v.truthS.length ? v.truthS[v.truthS.length - 1].t : -Infinity;
  let lastLatest = v.truth ? v.truth.t : -Infinity;
  // the hidden truth track: its rows are added as the WebSocket frame is read (applyDelta)
  new MutationObserver((records) => {
    const at = now();
    for (const r of records) for (const n of r.addedNodes) if (n.cells) B.received.push([+n.cells[0].textContent, at]);
  }).observe(body, {childList: true});
  // renderPlan rewrites the plan canvas's data attributes at every render: what it drew is drawn by now
  new MutationObserver(() => {
    const at = now();
    B.renders++;
    const arr = v.truthS;
    for (let i = arr.length - 1; i >= 0 && arr[i].t > lastTrack; i--) B.track.push([arr[i].t, at]);
    if (arr.length) lastTrack = Math.max(lastTrack, arr[arr.length - 1].t);
    if (v.truth && v.truth.t > lastLatest) { lastLatest = v.truth.t; B.latest.push([v.truth.t, at]); }
  }).observe(canvas, {attributes: true});
  return true;
}"""

COMMAND_HOOK_JS = """() => {
  const B = window.__benchCmd = {keys: [], sends: []};
  const wall = (ms) => performance.timeOrigin + ms;
  window.addEventListener("keydown", (ev) => {
    if (ev.code === "KeyW" && !ev.repeat) B.keys.push(["down", wall(ev.timeStamp), wall(performance.now())]);
  }, true);
  window.addEventListener("keyup", (ev) => {
    if (ev.code === "KeyW") B.keys.push(["up", wall(ev.timeStamp), wall(performance.now())]);
  }, true);
  const ws = window.eaauvs.ws, send = ws.send.bind(ws);
  ws.send = (data) => {
    if (data.includes('"command":"axes"')) {
      const m = JSON.parse(data);
      B.sends.push([wall(performance.now()), m.body.surge]);
    }
    return send(data);
  };
  return true;
}"""


PAGE_STATE_JS = """() => {
  const v = window.eaauvs.vehicles.auv1;
  const link = document.querySelector('.vehicle[data-vehicle="auv1"]').dataset.link;
  return {t: v.t, truth: v.truthS.length, est: v.est.length, link};
}"""


def clock_offset(page: Any, rounds: int = 15) -> dict[str, float]:
    """The page's wall clock minus this process's, from the tightest of ``rounds`` evaluate round trips."""
    best = None
    for _ in range(rounds):
        t0 = time.time()
        x = page.evaluate(NOW_JS) / 1000.0
        t1 = time.time()
        if best is None or t1 - t0 < best[1]:
            best = (x - (t0 + t1) / 2, t1 - t0)
    assert best is not None
    return {"offset_ms": best[0] * 1000, "rtt_ms": best[1] * 1000}


def open_page(browser: Any, url: str, vehicle: str) -> tuple[Any, Any, str]:
    context = browser.new_context(viewport={"width": 1600, "height": 1250})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.errors = errors  # type: ignore[attr-defined]
    page.goto(url)
    panel = f'.vehicle[data-vehicle="{vehicle}"]'
    page.wait_for_selector(f'{panel}[data-link="ok"]', timeout=WAIT_MS)
    return context, page, panel


def truth_session(browser: Any, url: str, vehicle: str, seconds: float, heard: Listener) -> dict[str, Any]:
    context, page, panel = open_page(browser, url, vehicle)
    try:
        page.wait_for_function(f"() => window.eaauvs.vehicles['{vehicle}'].truthS.length >= 3", timeout=WAIT_MS)
        before = clock_offset(page)
        page.evaluate(TRUTH_HOOK_JS, vehicle)
        n_truth0 = len(heard.truth_offsets)
        page.wait_for_timeout(seconds * 1000)
        data = page.evaluate("() => window.__benchTruth")
        n_truth = len(heard.truth_offsets) - n_truth0
        after = clock_offset(page)
        errors = list(page.errors)  # type: ignore[attr-defined]
    finally:
        context.close()
    offset = (before["offset_ms"] + after["offset_ms"]) / 2000.0  # s, page minus this process
    drawn: dict[float, float] = {}
    for t, at in data["track"] + data["latest"]:
        k = round(t, 4)
        drawn[k] = min(drawn.get(k, float("inf")), at / 1000.0 - offset)
    received = {round(t, 4): at / 1000.0 - offset for t, at in data["received"]}
    return {"drawn": drawn, "received": received, "track_points": len(data["track"]),
            "latest_points": len(data["latest"]), "renders": data["renders"], "truth_heard": n_truth,
            "clock": {"before": before, "after": after}, "page_errors": errors}


def summarize_truth(sessions: list[dict[str, Any]], heard: Listener) -> dict[str, Any]:
    start_epoch = min(heard.truth_offsets)  # the mission's start on the wall clock, plus the fastest transit
    drawn_rx, drawn_pub, page_rx, draw_after_rx, per_session, raw = [], [], [], [], [], []
    for i, s in enumerate(sessions):
        lat = []
        for t, at in s["drawn"].items():
            rx = heard.truth.get(t)
            if rx is None:
                continue
            lat.append(at - rx)
            drawn_rx.append(at - rx)
            drawn_pub.append(at - (start_epoch + t))
            page = s["received"].get(t)
            raw.append([i, t, round((at - rx) * 1000, 3), None if page is None else round((page - rx) * 1000, 3)])
        for t, at in s["received"].items():
            rx = heard.truth.get(t)
            if rx is not None:
                page_rx.append(at - rx)
                if t in s["drawn"]:
                    draw_after_rx.append(s["drawn"][t] - at)
        per_session.append(median(lat) * 1000 if lat else float("nan"))
    heard_n = max(1, sum(s["truth_heard"] for s in sessions))
    ms = lambda xs: {"n": len(xs), "median_ms": median(xs) * 1000, "p99_ms": quantile(xs, 0.99) * 1000,  # noqa: E731
                     "min_ms": min(xs) * 1000 if xs else float("nan"), "max_ms": max(xs) * 1000 if xs else float("nan")}
    return {"drawn_minus_received": ms(drawn_rx), "drawn_minus_published": ms(drawn_pub),
            "page_frame_minus_received": ms(page_rx), "render_after_frame": ms(draw_after_rx),
            "session_medians_ms": per_session,
            "drawn_per_truth_heard": sum(len(s["drawn"]) for s in sessions) / heard_n,
            "track_points_per_truth_heard": sum(s["track_points"] for s in sessions) / heard_n,
            "clock_offsets_ms": [s["clock"][w]["offset_ms"] for s in sessions for w in ("before", "after")],
            "clock_rtts_ms": [s["clock"][w]["rtt_ms"] for s in sessions for w in ("before", "after")],
            "page_errors": [e for s in sessions for e in s["page_errors"]],
            "samples": {"fields": ["session", "t", "drawn_minus_received_ms", "page_frame_minus_received_ms"],
                        "rows": raw}}


def command_session(browser: Any, url: str, vehicle: str, blocks: int, per_block: int, heard: Listener,
                    rng: random.Random) -> dict[str, Any]:
    context, page, panel = open_page(browser, url, vehicle)
    try:
        page.click(f'{panel} button[data-cmd="control-request"]')
        page.wait_for_selector("#confirm[open]", timeout=WAIT_MS)
        page.click("#confirm-ok")
        page.wait_for_selector(f'{panel} [data-role="authority"][data-authority="operator"]', timeout=WAIT_MS)
        page.wait_for_selector(f'{panel} [data-role="teleop"][data-active="true"]', timeout=WAIT_MS)
        page.evaluate(COMMAND_HOOK_JS)
        page.focus("body")
        page.wait_for_timeout(500)
        before = clock_offset(page)
        changes: list[dict[str, Any]] = []
        held = False
        for _ in range(blocks * per_block):
            with heard.cond:
                n0 = len(heard.stream)
            held = not held
            if held:
                page.keyboard.down("w")
            else:
                page.keyboard.up("w")
            target = GAIN if held else 0.0
            hit = wait_for_effect(heard, n0, target, up=held, timeout=2.0)
            changes.append({"held": held, "target": target, **hit})
            page.wait_for_timeout(rng.uniform(150, 300))
        if held:
            page.keyboard.up("w")
        data = page.evaluate("() => window.__benchCmd")
        after = clock_offset(page)
        page.click(f'{panel} button[data-cmd="control-release"]')
        page.wait_for_selector(f'{panel} [data-role="authority"][data-authority="autonomy"]', timeout=WAIT_MS)
        errors = list(page.errors)  # type: ignore[attr-defined]
    finally:
        context.close()
    offset = (before["offset_ms"] + after["offset_ms"]) / 2000.0
    keys = data["keys"]
    sends = [(at / 1000.0 - offset, surge) for at, surge in data["sends"]]
    if len(keys) < len(changes):
        raise SystemExit(f"the page saw {len(keys)} key events for {len(changes)} changes")
    for c, (kind, stamp, handler) in zip(changes, keys):
        key_t = stamp / 1000.0 - offset
        c["key_t"] = key_t
        c["handler_after_stamp_ms"] = handler - stamp
        c["send_t"] = next((t for t, surge in sends if t >= key_t - 1e-3 and abs(surge - c["target"]) < 1e-6), None)
    return {"changes": changes, "clock": {"before": before, "after": after}, "page_errors": errors,
            "axes_sent": len(data["sends"])}


STEP_N = 1.0  # N: a surge step of 0.6 m/s moves the port thruster by about 3 N or more (speed_kp 10 N per m/s)


def wait_for_effect(heard: Listener, n0: int, target: float, up: bool, timeout: float) -> dict[str, Any]:
    """After index ``n0`` (taken just before the key): the first speed setpoint at ``target``, and the first
    port thruster command that moved by more than :data:`STEP_N` the way the axis did from the last one
    before the key. Not "the first after the setpoint": the two keys' samples may reach this process in
    either order (an actuator moved by the new setpoint was seen here before that setpoint itself)."""
    def find() -> dict[str, Any] | None:
        s = heard.stream
        i_sp = next((i for i in range(n0, len(s)) if s[i][1] == "setpoint" and abs(s[i][2] - target) < 1e-6), None)
        base = next((s[i][2] for i in range(n0 - 1, -1, -1) if s[i][1] == "actuator"), None)
        if i_sp is None or base is None:
            return None
        for i in range(n0, len(s)):
            at, kind, v = s[i]
            if kind == "actuator" and ((v > base + STEP_N) if up else (v < base - STEP_N)):
                return {"setpoint_t": s[i_sp][0], "actuator_t": at}
        return None

    with heard.cond:
        heard.cond.wait_for(lambda: find() is not None, timeout)
        hit = find()
    return hit or {"setpoint_t": None, "actuator_t": None}


def summarize_commands(session: dict[str, Any]) -> dict[str, Any]:
    cs = session["changes"]
    ok = [c for c in cs if c["actuator_t"] is not None]
    out: dict[str, Any] = {"changes": len(cs), "measured": len(ok)}
    for name, field in (("key_to_page_send", "send_t"), ("key_to_setpoint", "setpoint_t"),
                        ("key_to_actuator", "actuator_t")):
        xs = [c[field] - c["key_t"] for c in ok if c[field] is not None]
        out[name] = {"n": len(xs), "median_ms": median(xs) * 1000, "p99_ms": quantile(xs, 0.99) * 1000,
                     "max_ms": max(xs) * 1000 if xs else float("nan")}
    rel = lambda c, f: None if c[f] is None else round((c[f] - c["key_t"]) * 1000, 3)  # noqa: E731
    out["samples"] = {"fields": ["held", "key_handler_ms", "page_send_ms", "setpoint_ms", "actuator_ms"],
                      "rows": [[c["held"], round(c["handler_after_stamp_ms"], 3), rel(c, "send_t"),
                                rel(c, "setpoint_t"), rel(c, "actuator_t")] for c in session["changes"]]}
    hs = [c["handler_after_stamp_ms"] for c in session["changes"]]
    out["key_handler_after_event_stamp_ms"] = {"median": median(hs), "max": max(hs) if hs else float("nan")}
    out["clock"] = session["clock"]
    out["page_errors"] = session["page_errors"]
    return out


# -- soak -------------------------------------------------------------------------------------------------

def soak(tmp: Path, keys: Path, seconds: float, console: bool, browser: Any, core: int) -> dict[str, Any]:
    ep = f"tcp/127.0.0.1:{free_port()}"
    path = mission_file(tmp, "torpedo-survey", keys, ep, seconds, without_faults)
    vehicle = start_vehicle(path, core)
    cpu = CpuSampler(vehicle.pid)
    cpu.start()
    heard = Listener(ep, "auv1")
    con: Proc | None = None
    context = page = None
    con_cpu: CpuSampler | None = None
    page_state: dict[str, Any] = {}
    try:
        if console:
            con, url = start_console(ep, keys)
            con_cpu = CpuSampler(con.pid)
            con_cpu.start()
            context, page, panel = open_page(browser, url, "auv1")
        # the mission ends by itself at `seconds`; the page keeps reading frames meanwhile
        deadline = time.monotonic() + seconds + 120
        while vehicle.popen.poll() is None:
            if time.monotonic() > deadline:
                raise SystemExit("the soak's vehicle did not end")
            if page is not None:
                state = page.evaluate(PAGE_STATE_JS)
                if state.get("link") == "ok":
                    page_state = state
                page.wait_for_timeout(1000)
            else:
                time.sleep(1.0)
        vehicle.wait(30)
        cpu.stop()
        if con_cpu is not None:
            con_cpu.stop()
        if page is not None:
            page_state["errors"] = list(page.errors)  # type: ignore[attr-defined]
    finally:
        if context is not None:
            context.close()
        if con is not None:
            con.stop()
        heard.close()
        vehicle.stop()
    summary = json.loads("".join(vehicle.out))
    shares = {}
    for agent, h in heard.health.items():
        if h.get("step_wall_mean_s") is not None and h["t"] > 0:
            shares[agent] = h["steps"] * h["step_wall_mean_s"] / h["t"]
    return {"console": console, "sim_time_s": summary["sim_time_s"], "status": summary["status"],
            "deadline_misses": summary["deadline_misses"],
            "agents": {a["name"]: {"steps": a["steps"], "deadline_misses": a["deadline_misses"],
                                   "restarts": a["restarts"], "state": a["state"]} for a in summary["agents"]},
            "step_core_share": shares, "vehicle_cpu": cpu.share(),
            "console_cpu": con_cpu.share() if con_cpu is not None else None, "page": page_state}


# -- main -------------------------------------------------------------------------------------------------

def main() -> None:
    ap = bench_parser(__doc__)
    ap.add_argument("--part", choices=("all", "latency", "soak"), default="all",
                    help="the latencies (1 and 2), the soak (3), or both (default)")
    args = ap.parse_args()
    quick = args.quick
    n_sessions, session_s, n_tick = (3, 6.0, 1) if quick else (12, 6.0, 3)
    blocks, per_block = (2, 10) if quick else (10, 20)
    soak_s = 60.0 if quick else 600.0
    if not CHROMIUM.exists():
        raise SystemExit(f"{CHROMIUM} is missing (apt-get install chromium)")
    core = pin(args.core)
    vcore = other_core(core)
    rng = random.Random(13)
    from playwright.sync_api import sync_playwright

    from eaauvs._pki import init_keys

    info = machine()
    info["loadavg_start"] = os.getloadavg()
    results: dict[str, Any] = {"machine": info, "cores": {"vehicle": vcore, "bench_console_browser": core}}
    with tempfile.TemporaryDirectory() as tmp_name, sync_playwright() as pw:
        tmp = Path(tmp_name)
        keys = tmp / "keys"
        init_keys(keys)
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            if args.part != "soak":
                latency_part(results, browser, tmp, keys, vcore, rng, n_sessions, session_s, n_tick, blocks, per_block,
                             5.0 if quick else 30.0)
            if args.part != "latency":
                results["soak"] = {}
                for with_console in (False, True):
                    name = "with_console" if with_console else "without_console"
                    print(f"soak {name}: {soak_s:g} s", file=sys.stderr)
                    results["soak"][name] = soak(tmp, keys, soak_s, with_console, browser, vcore)
        finally:
            browser.close()
    info["loadavg_end"] = os.getloadavg()
    report(results)
    write_json(args.json, results)


def latency_part(results: dict[str, Any], browser: Any, tmp: Path, keys: Path, vcore: int, rng: random.Random,
                 n_sessions: int, session_s: float, n_tick: int, blocks: int, per_block: int,
                 warmup_s: float) -> None:
    # 1 and 2: one ROV holding station on the wall clock, consoles started and stopped against it
    ep = f"tcp/127.0.0.1:{free_port()}"
    path = mission_file(tmp, "openrov-station-keeping", keys, ep, 3600.0, hold_longer(3600.0))
    vehicle = start_vehicle(path, vcore)
    heard = Listener(ep, "rov1")
    try:
        # warm-up, not counted: the first tens of seconds of the mission and of the browser had most of the
        # outliers (both start up: the ROV dives, Chromium loads its components)
        con, url = start_console(ep, keys)
        try:
            truth_session(browser, url, "rov1", warmup_s, heard)
        finally:
            con.stop()
        sessions: dict[str, list[dict[str, Any]]] = {"shipped": [], "tick": []}
        plan = ["shipped"] * n_sessions + ["tick"] * n_tick
        rng.shuffle(plan)
        for variant in plan:
            con, url = start_console(ep, keys, tick=variant == "tick")
            try:
                sessions[variant].append(truth_session(browser, url, "rov1", session_s, heard))
            finally:
                con.stop()
            print(f"truth session ({variant}): median "
                  f"{summarize_truth(sessions[variant][-1:], heard)['drawn_minus_received']['median_ms']:.1f} ms",
                  file=sys.stderr)
        results["truth"] = {k: summarize_truth(v, heard) for k, v in sessions.items()}
        con, url = start_console(ep, keys)
        try:
            cmd = command_session(browser, url, "rov1", blocks, per_block, heard, rng)
        finally:
            con.stop()
        results["commands"] = summarize_commands(cmd)
    finally:
        heard.close()
        vehicle.stop()


def report(r: dict[str, Any]) -> None:
    if "truth" in r:
        report_latency(r)
    if "soak" in r:
        report_soak(r)


def report_latency(r: dict[str, Any]) -> None:
    t = r["truth"]
    print("\nPlant truth to the page (ms; per truth sample the page drew)")
    rows = []
    for variant, label in (("shipped", "shipped (frames pushed on arrival)"), ("tick", "baseline (frames every 0.1 s)")):
        x = t[variant]
        rows.append([label, x["drawn_minus_received"]["n"], x["drawn_minus_received"]["median_ms"],
                     x["drawn_minus_received"]["p99_ms"], x["drawn_minus_published"]["median_ms"],
                     x["drawn_minus_published"]["p99_ms"], x["page_frame_minus_received"]["median_ms"],
                     x["render_after_frame"]["median_ms"]])
    print(table(["console", "samples", "drawn-rx med", "p99", "drawn-pub med", "p99", "page rx-rx med",
                 "render med"], rows))
    print("session medians (shipped):", ", ".join(f"{x:.1f}" for x in t["shipped"]["session_medians_ms"]))
    print(f"drawn per truth published: {t['shipped']['drawn_per_truth_heard']:.2f}; "
          f"track points per truth: {t['shipped']['track_points_per_truth_heard']:.2f}")
    offs = t["shipped"]["clock_offsets_ms"]
    print(f"page clock minus this process's: {min(offs):+.2f} to {max(offs):+.2f} ms "
          f"(round trips {min(t['shipped']['clock_rtts_ms']):.2f} ms and up)")
    c = r["commands"]
    print("\nThe page's key to the actuator (ms)")
    rows = [[f"{c['measured']}/{c['changes']}", c["key_to_page_send"]["median_ms"], c["key_to_page_send"]["p99_ms"],
             c["key_to_setpoint"]["median_ms"], c["key_to_setpoint"]["p99_ms"], c["key_to_actuator"]["median_ms"],
             c["key_to_actuator"]["p99_ms"], c["key_to_actuator"]["max_ms"]]]
    print(table(["measured", "to send med", "p99", "to setpoint med", "p99", "to actuator med", "p99", "max"], rows))
    k = c["key_handler_after_event_stamp_ms"]
    print(f"the page's key handler ran {k['median']:.1f} ms after the key event's stamp (median), "
          f"{k['max']:.1f} ms at most")


def report_soak(r: dict[str, Any]) -> None:
    s = r["soak"]
    print("\nSoak (without, then with the console)")
    agents = sorted(set(s["without_console"]["agents"]) | set(s["with_console"]["agents"]))
    rows = []
    for a in agents:
        w0, w1 = s["without_console"]["agents"].get(a, {}), s["with_console"]["agents"].get(a, {})
        rows.append([a, w0.get("steps", "-"), w0.get("deadline_misses", "-"), w1.get("deadline_misses", "-")])
    rows.append(["all", "", s["without_console"]["deadline_misses"], s["with_console"]["deadline_misses"]])
    print(table(["agent", "steps", "misses without", "misses with"], rows))
    share = {k: 100 * v["step_core_share"].get("interface", float("nan")) for k, v in s.items()}
    print(table(["measure", "without console", "with console"], [
        ["interface agent's steps, % of a core", share["without_console"], share["with_console"]],
        ["vehicle process CPU, % of a core", 100 * s["without_console"]["vehicle_cpu"]["share"],
         100 * s["with_console"]["vehicle_cpu"]["share"]],
        ["console process CPU, % of a core", "", 100 * s["with_console"]["console_cpu"]["share"]],
    ]))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--serve-tick":
        sys.exit(serve_tick(sys.argv[2:]))
    main()
