"""``eaauvs console`` in headless Chromium: a real console process, real missions on the wall clock.

Each test starts ``python -m eaauvs run MISSION --realtime --listen EP`` (a shipped mission whose
``network.commanders`` names the operator key of ``eaauvs._pki.init_keys``) and ``python -m eaauvs
console --connect EP --port N ...``, opens the page in Debian's Chromium through Playwright, and acts as
an operator would: reads the page, presses buttons, confirms dialogs, holds keys. Everything waits on
the page's own state (Playwright's waits, with timeouts) or on the processes' output, never on a sleep.

Chromium: ``/usr/bin/chromium`` (Debian's package; ``.ci/run`` installs it). Missing, the browser tests
are skipped here and fail in CI (``CI=true``).
"""

from __future__ import annotations

import json
import math
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Iterator

import pytest
import yaml

from eaauvs._recording import read_json

from conftest import MISSIONS, REPO, endpoint, run_cli

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
FIGURES = REPO / "docs" / "figures"
SIGNER = "pilot"
WAIT_MS = 60_000
#: a torpedo gathering way from rest and turning 15 deg on the wall clock, while other tests load every core
TURN_MS = 2 * WAIT_MS

# warm_kernels: the missions watched run on the wall clock, which a cold numba cache would spend compiling
# xdist_group: the wall-clock tests run one after another on one worker, not two of them side by side on two cores
pytestmark = [pytest.mark.mission, pytest.mark.slow, pytest.mark.timeout(300),
              pytest.mark.usefixtures("warm_kernels"), pytest.mark.xdist_group("wall_clock")]


# -- processes --------------------------------------------------------------------------------------

class Proc:
    """A CLI process whose standard error is read line by line, so a test can wait for a line."""

    def __init__(self, *args: str, script: Path | None = None) -> None:
        """``python -m eaauvs ARGS``, or ``python SCRIPT ARGS``."""
        self.args = args
        head = [str(script)] if script is not None else ["-m", "eaauvs"]
        self.popen = subprocess.Popen([sys.executable, *head, *args], cwd=REPO, stdin=subprocess.DEVNULL,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                      env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.lines: queue.Queue[str] = queue.Queue()
        self.err: list[str] = []
        self.out = ""
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stderr is not None
        for line in self.popen.stderr:
            self.err.append(line)
            self.lines.put(line)

    def wait_for_line(self, pattern: str, timeout: float = 60.0) -> re.Match[str]:
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or (self.popen.poll() is not None and self.lines.empty()):
                raise AssertionError(f"no line matching {pattern!r} from {' '.join(self.args)}:\n{''.join(self.err)}")
            try:
                line = self.lines.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            m = re.search(pattern, line)
            if m:
                return m

    def wait(self, timeout: float) -> int:
        try:
            out, _ = self.popen.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{' '.join(self.args)} still runs after {timeout:g} s:\n{''.join(self.err)}") from None
        self.out = out or ""
        self._reader.join(5)
        return self.popen.returncode

    def stop(self) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
        try:
            out, _ = self.popen.communicate(timeout=15)
            self.out = self.out or out or ""
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.communicate()
        except ValueError:  # already collected by wait()
            pass
        self._reader.join(5)
        for stream in (self.popen.stdout, self.popen.stderr):
            if stream is not None:
                stream.close()


def mission_file(tmp: Path, base: str, keys: Path, *, name: str | None = None, record: Path | None = None,
                 until: float | None = None, edit: Any = None) -> Path:
    """A shipped mission with ``network.commanders`` naming the operator key as ``pilot``."""
    data = yaml.safe_load((MISSIONS / f"{base}.yaml").read_text())
    network = dict(data.get("network") or {})
    network["commanders"] = [{"name": SIGNER, "role": "operator", "public_key": str(keys / "operator.sign.pub")}]
    data["network"] = network
    if name:
        data["vehicle"]["name"] = name
    if record is not None:
        data["record"] = str(record)
    else:
        data.pop("record", None)
    if until is not None:
        data["clock"]["until"] = until
    if edit is not None:
        edit(data)
    path = tmp / f"{name or base}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


class Live:
    """A mission on the wall clock and a console watching it."""

    def __init__(self, tmp: Path, keys: Path | None, base: str = "torpedo-survey", *, console_args: tuple[str, ...] = (),
                 record: bool = True, until: float | None = None, edit: Any = None, name: str | None = None,
                 run_args: tuple[str, ...] = (), console: bool = True, ep: str | None = None) -> None:
        self.ep = ep or endpoint()
        self.record = tmp / f"{name or base}.mcap" if record else None
        self.mission_path = mission_file(tmp, base, keys or tmp, record=self.record, until=until, edit=edit,
                                         name=name)
        data = yaml.safe_load(self.mission_path.read_text())
        self.vehicle = data["vehicle"]["name"]
        self.vehicle_type = data["vehicle"]["type"]
        self.mission = Proc("run", str(self.mission_path), "--realtime", "--listen", self.ep, "--no-progress",
                            *run_args)
        self.mission.wait_for_line(r"mission '.*' started")
        self.console: Proc | None = None
        if console:
            self.console = start_console("--connect", self.ep, *(("--keys", str(keys), "--as", SIGNER) if keys else ()),
                                         *console_args)

    def stop(self) -> None:
        if self.console is not None:
            self.console.stop()
        self.mission.stop()


def start_console(*args: str) -> Proc:
    proc = Proc("console", "--port", "0", "--no-browser", *args)
    m = proc.wait_for_line(r"eaauvs console: (http://127\.0\.0\.1:\d+/)")
    proc.url = m.group(1)  # type: ignore[attr-defined]
    return proc


# -- the browser ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    if not CHROMIUM.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{CHROMIUM} is missing: CI installs Debian's chromium (.ci/run); the console's tests need it")
        pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium); the console's browser tests need it")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 1600, "height": 1250})
    pg = context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda exc: errors.append(str(exc)))
    pg.errors = errors  # type: ignore[attr-defined]
    try:
        yield pg
    finally:
        context.close()
    assert not errors, f"the page raised: {errors}"


@pytest.fixture
def live(tmp_path: Path, keys: Path) -> Iterator[Any]:
    made: list[Live] = []

    def make(*args: Any, **kwargs: Any) -> Live:
        run = Live(tmp_path, *args, **kwargs)
        made.append(run)
        return run
    try:
        yield make
    finally:
        for run in made:
            run.stop()


def vehicle_panel(page: Any, vehicle: str) -> str:
    return f'.vehicle[data-vehicle="{vehicle}"]'


def open_live(page: Any, run: Live) -> str:
    page.goto(run.console.url)  # type: ignore[attr-defined]
    panel = vehicle_panel(page, run.vehicle)
    page.wait_for_selector(f'{panel}[data-link="ok"]', timeout=WAIT_MS)
    return panel


def confirm(page: Any) -> None:
    page.wait_for_selector("#confirm[open]", timeout=WAIT_MS)
    page.click("#confirm-ok")


def number(text: str) -> float:
    m = re.search(r"-?\d+(\.\d+)?", text)
    assert m, text
    return float(m.group(0))


def page_series(page: Any, vehicle: str, name: str) -> list[dict[str, Any]]:
    return page.evaluate(f"() => window.eaauvs.vehicles[{json.dumps(vehicle)}].{name}")


# -- live ---------------------------------------------------------------------------------------------

def test_the_page_shows_the_vehicles_telemetry_plots_health_and_representations(page, live, keys):
    run = live(keys)
    panel = open_live(page, run)
    page.wait_for_function(f"() => window.eaauvs.vehicles['{run.vehicle}'].est.length >= 10", timeout=WAIT_MS)
    assert page.inner_text(f"{panel} .vtype") == "torpedo"
    assert page.get_attribute("#mode", "data-mode") == "live"
    assert page.get_attribute("#link-status", "data-state") == "ok"
    assert number(page.inner_text(f'{panel} [data-field="depth"]')) >= 0.0
    assert page.inner_text(f'{panel} [data-field="task"]').startswith("dive")
    page.wait_for_selector(f'{panel} tr[data-agent="decision"][data-state="running"]', timeout=WAIT_MS)
    page.wait_for_selector(f'{panel} .rep[data-kind="depth"]', timeout=WAIT_MS)
    assert page.get_attribute(f'{panel} [data-role="authority"]', "data-authority") == "autonomy"
    assert page.get_attribute(f'{panel} [data-role="safety"]', "data-level") == "nominal"
    assert int(page.get_attribute(f'{panel} canvas.plan', "data-est-points")) >= 10
    est = page_series(page, run.vehicle, "est")
    truth = page_series(page, run.vehicle, "truthS")
    run.stop()
    # every telemetry sample the page drew is one the vehicle published (the recording has them all)
    recorded = {round(d["t"], 4): d for topic, _, d in read_json(run.record, [f"eaauvs/{run.vehicle}/telemetry"])}
    assert recorded, "the mission recorded no telemetry"
    for s in est:
        tm = recorded[s["t"]]
        assert math.isclose(s["n"], tm["position"][0], abs_tol=1e-4) and math.isclose(s["e"], tm["position"][1], abs_tol=1e-4)
        assert math.isclose(s["d"], tm["depth"], abs_tol=1e-4)
    truths = {round(d["t"], 4): d for topic, _, d in read_json(run.record, [f"eaauvs/{run.vehicle}/truth"])}
    for s in truth:
        assert math.isclose(s["n"], truths[s["t"]]["eta"][0], abs_tol=1e-4)


def test_the_plan_view_draws_the_plans_waypoints_the_region_and_the_declared_obstacles(page, live, keys):
    from agents.behaviours.marine import lawnmower_points

    def obstacles(data: dict[str, Any]) -> None:
        data.setdefault("environment", {})["obstacles"] = [
            {"type": "sphere", "center": [120.0, 40.0, 10.0], "radius": 3.0},
            {"type": "wall", "start": [250.0, -20.0], "end": [250.0, 80.0], "top": 0.0, "bottom": 40.0}]
    run = live(keys, record=False, edit=obstacles)
    panel = open_live(page, run)
    canvas = f"{panel} canvas.plan"
    page.wait_for_selector(f'{canvas}[data-region="box"]', timeout=WAIT_MS)
    survey = yaml.safe_load(run.mission_path.read_text())["plan"]["tasks"]
    lawn = next(b["params"] for t in survey for b in t["behaviours"] if b["type"] == "lawnmower")
    expected = lawnmower_points(lawn["origin"], lawn["length"], lawn["width"], lawn["spacing"],
                                math.radians(lawn.get("heading_deg", 0.0)), lawn.get("turn", "starboard") == "starboard")
    chart = page.evaluate(f"() => window.eaauvs.vehicles['{run.vehicle}'].chart")
    routes = [r for r in chart["routes"] if r["behaviour"] == "lawnmower"]
    assert len(routes) == 1 and routes[0]["task"] == "survey" and not routes[0]["contingency"]
    assert [tuple(p) for p in routes[0]["points"]] == [tuple(p) for p in expected]
    assert int(page.get_attribute(canvas, "data-route-points")) == sum(len(r["points"]) for r in chart["routes"])
    assert float(page.get_attribute(canvas, "data-max-depth")) == 30.0
    assert page.get_attribute(f'{panel} [data-role="plot-depth"]', "data-limits") == "max depth=30,sea floor=40"
    assert chart["region"]["north_m"] == [-50.0, 300.0] and chart["region"]["east_m"] == [-50.0, 150.0]
    assert page.get_attribute(canvas, "data-obstacles") == "2"
    assert chart["obstacles"][0] == {"type": "sphere", "centre": [120.0, 40.0], "radius": 3.0, "start": None, "end": None}
    assert chart["obstacles"][1]["start"] == [250.0, -20.0] and chart["obstacles"][1]["end"] == [250.0, 80.0]


def test_one_console_through_a_zenoh_router_shows_two_vehicles_each_in_its_tab(page, live, keys, tmp_path):
    router_ep = endpoint()
    router = Proc(router_ep, script=REPO / "tests" / "zenoh_router.py")
    try:
        router.wait_for_line(r"router on ")
        a = live(keys, record=False, name="auv-a", run_args=("--connect", router_ep), console=False)
        b = live(keys, "openrov-station-keeping", record=False, name="rov-b", run_args=("--connect", router_ep),
                 console=False)
        console = start_console("--connect", router_ep, "--keys", str(keys), "--as", SIGNER)
        try:
            page.goto(console.url)  # type: ignore[attr-defined]
            for run in (a, b):
                p = vehicle_panel(page, run.vehicle)
                page.wait_for_selector(f'#tabs button[data-vehicle="{run.vehicle}"]', timeout=WAIT_MS, state="attached")
                page.click(f'#tabs button[data-vehicle="{run.vehicle}"]')
                page.wait_for_selector(f'{p}[data-link="ok"]', timeout=WAIT_MS)
                assert page.inner_text(f"{p} .vtype") == run.vehicle_type
                page.wait_for_function(f"() => window.eaauvs.vehicles['{run.vehicle}'].est.length >= 5", timeout=WAIT_MS)
            assert page.is_hidden(vehicle_panel(page, a.vehicle)) and page.is_visible(vehicle_panel(page, b.vehicle))
            types = page.evaluate("() => Object.fromEntries(Object.entries(window.eaauvs.vehicles).map(([k, v]) => [k, v.vehicleType]))")
            assert types == {a.vehicle: "torpedo", b.vehicle: "openrov"}
            # commands reach the vehicle of the tab they were pressed in: abort the ROV, the torpedo goes on
            pb = vehicle_panel(page, b.vehicle)
            page.click(f'{pb} button[data-cmd="abort"]')
            confirm(page)
            assert b.mission.wait(60) in (0, 1)
            page.wait_for_selector(f'{pb}[data-link="lost"]', timeout=WAIT_MS)
            page.click(f'#tabs button[data-vehicle="{a.vehicle}"]')
            pa = vehicle_panel(page, a.vehicle)
            t_a = float(page.evaluate(f"() => window.eaauvs.vehicles['{a.vehicle}'].t"))
            page.wait_for_function(f"() => window.eaauvs.vehicles['{a.vehicle}'].t > {t_a + 1.0}", timeout=WAIT_MS)
            assert page.get_attribute(f'{pa} [data-role="plan-state"]', "data-state") == "running"
        finally:
            console.stop()
    finally:
        router.stop()


def test_the_console_watches_and_commands_a_vehicle_over_mutual_tls(page, live, keys):
    """As on a ship's network: the vehicle listens on tls/ with its certificate and takes only peers whose
    certificates its authority issued; the console connects with the operator's."""
    def secure(data: dict[str, Any]) -> None:
        data["network"]["tls"] = {"ca": str(keys / "ca.pem"), "certificate": str(keys / "vehicle.pem"),
                                  "key": str(keys / "vehicle.key")}
    run = live(keys, record=False, edit=secure, ep=f"tls/127.0.0.1:{endpoint().rsplit(':', 1)[1]}")
    panel = open_live(page, run)
    page.wait_for_function(f"() => window.eaauvs.vehicles['{run.vehicle}'].est.length >= 5", timeout=WAIT_MS)
    page.click(f'{panel} button[data-cmd="pause"]')
    page.wait_for_selector(f'{panel} .reply[data-command="mission"][data-accepted="true"]', timeout=WAIT_MS)
    page.wait_for_selector(f'{panel} [data-role="plan-state"][data-state="paused"]', timeout=WAIT_MS)


GAMEPAD_JS = """
window.__pad = {id: "Test pad (STANDARD GAMEPAD)", index: 0, connected: true, mapping: "standard",
                axes: [0, 0, 0, 0], buttons: [], timestamp: 0};
navigator.getGamepads = () => [window.__pad];
"""


def test_a_gamepad_drives_the_vehicle_the_way_its_sticks_say(page, live, keys):
    """The Gamepad API's standard mapping (a gamepad here is hardware: its state is given to the page through
    ``navigator.getGamepads``): right stick up is surge, left stick right is yaw to starboard."""
    page.add_init_script(GAMEPAD_JS)
    run = live(keys, record=False)
    panel = open_live(page, run)
    take_control(page, panel)
    assert "Test pad" in page.inner_text(f'{panel} [data-role="gamepad"]')
    heading0 = float(page.get_attribute(f"{panel} canvas.plan", "data-truth-heading-deg"))
    page.evaluate("() => { window.__pad.axes = [0.8, 0, 0, -1.0]; }")  # right stick up, left stick right
    try:
        page.wait_for_function(
            f"() => {{ const h = +document.querySelector('{panel} canvas.plan').dataset.truthHeadingDeg; "
            f"return ((h - {heading0} + 540) % 360) - 180 > 15; }}", timeout=TURN_MS)
        axes = page.evaluate("() => window.eaauvs.axes")
        gain = float(page.input_value(f'{panel} [data-role="gain"]'))
        assert axes["surge"] == pytest.approx(gain) and axes["yaw"] == pytest.approx(0.8 * gain) and axes["heave"] == 0
    finally:
        page.evaluate("() => { window.__pad.axes = [0.05, 0, 0, -0.1]; }")  # inside the dead zone
    page.wait_for_function("() => window.eaauvs.axes.surge === 0 && window.eaauvs.axes.yaw === 0", timeout=WAIT_MS)
    page.click(f'{panel} button[data-cmd="control-release"]')
    page.wait_for_selector(f'{panel} [data-role="authority"][data-authority="autonomy"]', timeout=WAIT_MS)


def test_abort_on_the_page_after_confirming_ends_the_mission(page, live, keys):
    run = live(keys, record=False)
    panel = open_live(page, run)
    page.click(f'{panel} button[data-cmd="abort"]')
    page.wait_for_selector("#confirm[open]", timeout=WAIT_MS)
    page.click("#confirm-cancel")  # cancelling sends nothing
    assert run.mission.popen.poll() is None
    page.click(f'{panel} button[data-cmd="abort"]')
    confirm(page)
    page.wait_for_selector(f'{panel} .reply[data-command="mission"][data-accepted="true"]', timeout=WAIT_MS)
    code = run.mission.wait(30)
    assert code == 1, run.mission.out + "".join(run.mission.err)
    assert "aborted" in (run.mission.out + "".join(run.mission.err)).lower()
    # the page notices the vehicle is gone
    page.wait_for_selector(f'{panel}[data-link="lost"]', timeout=WAIT_MS)


def test_a_refused_command_shows_its_reason_on_the_page(page, live, keys):
    run = live(keys, record=False)
    panel = open_live(page, run)
    page.fill(f'{panel} [data-role="skip-task"]', "nosuch")
    page.click(f'{panel} button[data-cmd="skip"]')
    reply = page.wait_for_selector(f'{panel} .reply[data-command="skip"][data-accepted="false"]', timeout=WAIT_MS)
    assert "no plan task 'nosuch'" in reply.inner_text()
    assert "dive" in reply.inner_text() and "survey" in reply.inner_text()  # the tasks there are
    # a body the command's model refuses is not sent, and the page says why
    page.fill(f'{panel} [data-role="skip-task"]', "")
    page.click(f'{panel} button[data-cmd="skip"]')
    local = page.wait_for_selector(f'{panel} .reply[data-origin="console"][data-command="skip"]', timeout=WAIT_MS)
    assert "not sent: task:" in local.inner_text()
    # releasing control one does not hold
    page.click(f'{panel} button[data-cmd="control-release"]')
    reply = page.wait_for_selector(f'{panel} .reply[data-command="control"][data-accepted="false"]', timeout=WAIT_MS)
    assert f"'{SIGNER}' does not hold control" in reply.inner_text()
    # the refusals are the vehicle's: its events say so too
    page.wait_for_selector(f'{panel} .event[data-kind="operator.command_refused"]', timeout=WAIT_MS)


def test_a_parameter_out_of_its_bounds_is_refused_with_the_bounds_and_one_within_is_taken(page, live, keys):
    run = live(keys, "default", record=False)  # the OpenROV's depth-hold declares target tunable in [0, 100] m
    panel = open_live(page, run)
    page.wait_for_selector(f'{panel} tr[data-agent="depth-hold"]', timeout=WAIT_MS)
    page.select_option(f'{panel} [data-role="param-agent"]', "depth-hold")
    page.fill(f'{panel} [data-role="param-name"]', "target")
    page.fill(f'{panel} [data-role="param-value"]', "150")
    page.click(f'{panel} button[data-cmd="param"]')
    reply = page.wait_for_selector(f'{panel} .reply[data-command="param"][data-accepted="false"]', timeout=WAIT_MS)
    assert "depth-hold.target = 150 is outside its bounds [0, 100]" in reply.inner_text()
    depth = f"(() => {{ const s = window.eaauvs.vehicles['{run.vehicle}'].truthS; return s.length ? s[s.length - 1].d : NaN; }})()"
    page.wait_for_function(f"() => {depth} > 4.5", timeout=60_000)  # at the mission's 5 m
    page.fill(f'{panel} [data-role="param-value"]', "3")
    page.click(f'{panel} button[data-cmd="param"]')
    page.wait_for_selector(f'{panel} .reply[data-command="param"][data-accepted="true"]', timeout=WAIT_MS)
    # the vehicle goes to the new depth: the truth the page draws rises from the mission's 5 m towards 3 m
    page.wait_for_function(f"() => {depth} < 3.5", timeout=60_000)


def test_a_console_without_keys_watches_and_says_why_it_cannot_command(page, live, keys, tmp_path):
    run = live(keys, record=False)
    watcher = start_console("--connect", run.ep)
    try:
        page.goto(watcher.url)  # type: ignore[attr-defined]
        panel = vehicle_panel(page, run.vehicle)
        page.wait_for_selector(f'{panel}[data-link="ok"]', timeout=WAIT_MS)
        assert page.is_disabled(f'{panel} button[data-cmd="abort"]')
        assert "no keys" in page.get_attribute(f'{panel} button[data-cmd="abort"]', "title")
        assert "--keys" in page.inner_text(f'{panel} [data-role="cannot"]')
        assert page.inner_text("#who") == "watching only"
    finally:
        watcher.stop()


def test_the_page_says_link_lost_when_the_vehicle_goes_quiet(page, live, keys):
    run = live(keys, record=False)
    panel = open_live(page, run)
    run.mission.popen.send_signal(signal.SIGKILL)  # no goodbye: the vehicle just stops
    page.wait_for_selector(f'{panel}[data-link="lost"]', timeout=WAIT_MS)
    assert "LINK LOST" in page.inner_text(f'{panel} [data-role="link"]')
    page.wait_for_selector('#link-status[data-state="nopeer"]', timeout=WAIT_MS)


def test_the_websocket_takes_only_the_consoles_own_page(live, keys):
    import base64
    import http.client

    run = live(keys, record=False)
    port = int(run.console.url.rsplit(":", 1)[1].strip("/"))  # type: ignore[attr-defined]

    def handshake(origin: str) -> int:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        try:
            conn.request("GET", "/ws", headers={
                "Origin": origin, "Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Version": "13",
                "Sec-WebSocket-Key": base64.b64encode(os.urandom(16)).decode()})
            return conn.getresponse().status
        finally:
            conn.close()

    # another web site open in the operator's browser cannot reach the console's commands
    assert handshake("http://evil.example") == 403
    assert handshake(f"http://127.0.0.1:{port}") == 101


# -- vehicle side: pause, teleoperation, authority, failsafe ------------------------------------------

def test_pause_holds_the_vehicle_and_resume_continues_the_plan(page, live, keys):
    run = live(keys, "openrov-station-keeping", record=False)
    panel = open_live(page, run)
    page.wait_for_selector(f'{panel} [data-role="plan-state"][data-state="running"]', timeout=WAIT_MS)
    page.click(f'{panel} button[data-cmd="pause"]')
    page.wait_for_selector(f'{panel} .reply[data-command="mission"][data-accepted="true"]', timeout=WAIT_MS)
    page.wait_for_selector(f'{panel} [data-role="plan-state"][data-state="paused"]', timeout=WAIT_MS)
    page.click(f'{panel} button[data-cmd="resume"]')
    page.wait_for_selector(f'{panel} [data-role="plan-state"][data-state="running"]', timeout=WAIT_MS)
    assert page.locator(f'{panel} .reply[data-command="mission"][data-accepted="true"]').count() == 2


def take_control(page: Any, panel: str) -> None:
    page.click(f'{panel} button[data-cmd="control-request"]')
    confirm(page)
    page.wait_for_selector(f'{panel} [data-role="authority"][data-authority="operator"]', timeout=WAIT_MS)
    page.wait_for_selector(f'{panel} [data-role="teleop"][data-active="true"]', timeout=WAIT_MS)


def test_taking_control_and_driving_with_the_keyboard_turns_the_vehicle_and_releasing_returns_to_the_plan(page, live, keys):
    run = live(keys, record=False)
    panel = open_live(page, run)
    take_control(page, panel)
    heading0 = float(page.get_attribute(f"{panel} canvas.plan", "data-truth-heading-deg"))  # the plant's own
    page.focus("body")
    page.keyboard.down("w")  # surge: the torpedo needs way on to steer
    page.keyboard.down("e")  # yaw to starboard: the heading rate goes positive
    try:
        page.wait_for_function(
            f"() => {{ const h = +document.querySelector('{panel} canvas.plan').dataset.truthHeadingDeg; "
            f"return ((h - {heading0} + 540) % 360) - 180 > 15; }}", timeout=TURN_MS)
        assert page.get_attribute(f'{panel} [data-role="authority"]', "data-authority") == "operator"
        assert page.evaluate("() => window.eaauvs.axes.surge") > 0
    finally:
        page.keyboard.up("e")
        page.keyboard.up("w")
    page.wait_for_function("() => window.eaauvs.axes.surge === 0 && window.eaauvs.axes.yaw === 0", timeout=WAIT_MS)
    assert page.evaluate("() => window.eaauvs.sent.axes") > 20
    page.click(f'{panel} button[data-cmd="control-release"]')
    page.wait_for_selector(f'{panel} [data-role="authority"][data-authority="autonomy"]', timeout=WAIT_MS)


def test_killing_the_console_that_holds_control_triggers_the_latched_failsafe(page, browser, live, keys):
    run = live(keys, record=False)
    panel = open_live(page, run)
    take_control(page, panel)
    watcher = start_console("--connect", run.ep, "--keys", str(keys), "--as", "pilot2")
    try:
        other = browser.new_page()
        other.goto(watcher.url)  # type: ignore[attr-defined]
        other.wait_for_selector(f'{panel}[data-link="ok"]', timeout=WAIT_MS)
        run.console.popen.send_signal(signal.SIGKILL)
        other.wait_for_selector(f'{panel} [data-role="authority"][data-authority="failsafe"]', timeout=WAIT_MS)
        # the console's liveliness token went with it: the failsafe at once, not after the heartbeat lease
        assert "liveliness token" in other.inner_text(f'{panel} [data-role="authority-detail"]')
        other.wait_for_selector('#alarm[data-severity="critical"]', timeout=WAIT_MS)
        other.close()
    finally:
        watcher.stop()


def test_silent_heartbeats_trigger_the_failsafe_and_it_stays_latched_until_acknowledged(browser, live, keys):
    run = live(keys, record=False)
    first = browser.new_page()
    panel = open_live(first, run)
    take_control(first, panel)
    first.close()  # the window that drives goes: no axes, no heartbeats, but the console (its liveliness) lives on
    second = browser.new_page()  # another window of the same console: it watches, and does not drive
    try:
        second.goto(run.console.url)  # type: ignore[attr-defined]
        second.wait_for_selector(f'{panel} [data-role="authority"][data-authority="failsafe"]', timeout=WAIT_MS)
        assert "no heartbeat" in second.inner_text(f'{panel} [data-role="authority-detail"]')
        second.wait_for_selector('#alarm[data-severity="critical"]', timeout=WAIT_MS)
        second.click(f'{panel} button[data-cmd="control-request"]')
        confirm(second)
        reply = second.wait_for_selector(f'{panel} .reply[data-command="control"][data-accepted="false"]',
                                         timeout=WAIT_MS)
        assert "failsafe is in force" in reply.inner_text()
        assert second.get_attribute(f'{panel} [data-role="authority"]', "data-authority") == "failsafe"
        second.click(f'{panel} button[data-cmd="ack"]')
        second.wait_for_selector(f'{panel} [data-role="authority"][data-authority="autonomy"]', timeout=WAIT_MS)
    finally:
        second.close()


# -- replay -------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """The default mission (OpenROV), 30 s on the simulated clock, recorded."""
    path = tmp_path_factory.mktemp("replay") / "default.mcap"
    proc = run_cli("run", str(MISSIONS / "default.yaml"), "--until", "30", "--listen", endpoint(), "--record", str(path),
                   "--no-progress")
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr
    return path


def test_replay_shows_the_same_trajectory_as_the_recordings_truth(page, recording):
    console = start_console("--replay", str(recording))
    try:
        page.goto(console.url)  # type: ignore[attr-defined]
        page.wait_for_selector('body[data-mode="replay"]', timeout=WAIT_MS)
        assert page.is_disabled('button[data-cmd="abort"]')
        assert "replay" in page.get_attribute('button[data-cmd="abort"]', "title")
        duration = float(page.get_attribute("#replay-slider", "max"))
        assert 29.0 < duration <= 30.5
        # play at 10x for a moment, then pause: the play head moves
        page.select_option("#replay-speed", "10")
        page.click("#replay-play")
        page.wait_for_function("() => +document.body.dataset.replayPosition > 3", timeout=WAIT_MS)
        page.click("#replay-play")
        page.wait_for_selector('body[data-replay-playing="false"]', timeout=WAIT_MS)
        # jump to the end with the slider
        page.eval_on_selector("#replay-slider", "(s) => { s.value = s.max; s.dispatchEvent(new Event('change')); }")
        page.wait_for_function(f"() => +document.body.dataset.replayPosition >= {duration - 1e-3}", timeout=WAIT_MS)
        vehicle = page.evaluate("() => Object.keys(window.eaauvs.vehicles)[0]")
        page.wait_for_function(f"() => window.eaauvs.vehicles['{vehicle}'].truthS.length > 250", timeout=WAIT_MS)
        rows = page.eval_on_selector_all(f'.vehicle[data-vehicle="{vehicle}"] .track-table tbody tr',
                                         "(rows) => rows.map((r) => [...r.cells].map((c) => +c.textContent))")
        # back to the start: the page is rebuilt, and shows the first seconds only
        page.eval_on_selector("#replay-slider", "(s) => { s.value = 2; s.dispatchEvent(new Event('change')); }")
        page.wait_for_function(f"() => window.eaauvs.vehicles['{vehicle}'].truthS.length < 40", timeout=WAIT_MS)
    finally:
        console.stop()
    truth = [(d["t"], d["eta"]) for _, _, d in read_json(recording, [f"eaauvs/{vehicle}/truth"])]
    by_t = {round(t, 4): eta for t, eta in truth}
    assert len(rows) >= 0.9 * truth[-1][0] / 0.1  # a point every 0.1 s of the recording
    for t, n, e in rows:
        eta = by_t[round(t, 4)]
        assert math.isclose(n, eta[0], abs_tol=1e-4) and math.isclose(e, eta[1], abs_tol=1e-4), (t, n, e, eta)
    assert math.isclose(rows[-1][0], truth[-1][0], abs_tol=0.1)  # to the end


def test_replay_of_a_file_that_is_not_a_recording_is_a_sentence(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_text("nope")
    proc = run_cli("console", "--replay", str(bad), "--no-browser", "--port", "0")
    assert proc.returncode == 2 and "is not an MCAP file" in proc.stderr and "Traceback" not in proc.stderr


# -- screenshots --------------------------------------------------------------------------------------

SCREENSHOT_MISSIONS = {"torpedo": "torpedo-survey", "remus100": "remus100-depth-heading",
                       "searazor": "hull-inspection", "openrov": "openrov-station-keeping"}


def make_console_screenshots(browser: Any, tmp: Path, keys: Path, out: Path = FIGURES) -> list[Path]:
    """``docs/figures/console-<type>.png``: the page watching each vehicle type's mission, 12 s in."""
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for vtype, base in SCREENSHOT_MISSIONS.items():
        where = tmp / vtype
        where.mkdir(exist_ok=True)
        run = Live(where, keys, base, record=False)
        try:
            pg = browser.new_page(viewport={"width": 1600, "height": 1250})
            pg.goto(run.console.url)  # type: ignore[attr-defined]
            panel = vehicle_panel(pg, run.vehicle)
            pg.wait_for_selector(f'{panel}[data-link="ok"]', timeout=WAIT_MS)
            # 12 s of a wall-clock mission, on a machine whose every core may be running other tests
            pg.wait_for_function(f"() => (window.eaauvs.vehicles['{run.vehicle}'].t || 0) > 12", timeout=2 * WAIT_MS)
            pg.wait_for_selector(f'{panel} tr[data-agent="interface"]', timeout=WAIT_MS)
            assert pg.inner_text(f"{panel} .vtype") == vtype
            path = out / f"console-{vtype}.png"
            pg.screenshot(path=str(path), full_page=True)
            files.append(path)
            pg.close()
        finally:
            run.stop()
    return files


@pytest.mark.timeout(600)  # a wall-clock mission per vehicle type
def test_screenshots_of_the_console_for_each_vehicle_type(browser, tmp_path, keys):
    """The README's figures: written to docs/figures with EAAUVS_UPDATE_FIGURES=1, else to a temporary folder
    (a test run leaves the repository as it found it)."""
    import os

    out = FIGURES if os.environ.get("EAAUVS_UPDATE_FIGURES") == "1" else tmp_path / "figures"
    out.mkdir(parents=True, exist_ok=True)
    files = make_console_screenshots(browser, tmp_path, keys, out)
    assert [f.name for f in files] == [f"console-{t}.png" for t in SCREENSHOT_MISSIONS]
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 20_000
