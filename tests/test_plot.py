"""``eaauvs plot``: figures people read, drawn from real recordings.

The overview is checked on what it draws, against the recording read independently: one unit per axis,
named in the axis label and in every legend entry; angles in degrees, unwrapped, equal to the recorded
truth; depth increasing downwards; the track in plan view (north up, east right) over the truth's extent,
with the plan's waypoints and the safety region from the mission the recording holds; the events as
markers on the time axis, warnings and criticals apart. The Searazor presets still redraw the paper's
figures, and bad input gets one sentence.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import matplotlib
import matplotlib.image
import numpy as np
import pytest

from pydantic import BaseModel, ConfigDict

from eaauvs._plot import chart_of, faults_of, lag, load_signals, mission_of, settling_time
from eaauvs._plot_overview import overview_figure
from eaauvs._recording import Recorder, iter_messages, read_json, read_metadata

from conftest import MISSIONS, REPO, endpoint, run_cli

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

pytestmark = pytest.mark.mission


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """Short recordings, run at once: the three Searazor missions (4 s), a torpedo turning circle through
    north (60 s), the start of the torpedo survey (40 s), the OpenROV running at a wall (30 s: a warning,
    then a critical) and the OpenROV whose pressure sensor sticks at 40 s (45 s)."""
    base = tmp_path_factory.mktemp("rec")
    until = {"searazor-attitude": 4, "searazor-steering": 4, "searazor-stabilisation": 4, "torpedo-turn": 60,
             "torpedo-survey": 40, "diagnostics-obstacle-wall": 30, "diagnostics-depth-faults": 45}
    procs = {name: subprocess.Popen([sys.executable, "-m", "eaauvs", "run", str(MISSIONS / f"{name}.yaml"),
                                     "--until", str(s), "--listen", endpoint(), "--record", str(base / f"{name}.mcap"),
                                     "--no-progress"], cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True)
             for name, s in until.items()}
    try:
        for name, proc in procs.items():
            _, stderr = proc.communicate(timeout=100)
            assert (base / f"{name}.mcap").exists(), f"{name}: {stderr}"
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return {name: base / f"{name}.mcap" for name in until}


@pytest.fixture
def overview(registry):
    """The overview figure of a recording, as ``eaauvs plot`` draws it; its axes by name."""
    figures = []

    def draw(path, mission=None):
        sig = load_signals(path)
        m, _ = mission_of(sig, mission, registry)
        fig = overview_figure(sig, chart_of(sig, m, registry), faults=faults_of(m))
        figures.append(fig)
        return {ax.get_label(): ax for ax in fig.axes}
    yield draw
    for fig in figures:
        plt.close(fig)


def truth(path, index: int) -> tuple[np.ndarray, np.ndarray]:
    """The recorded truth's eta/nu element ``index`` (0-5 eta, 6-11 nu), read without eaauvs._plot."""
    rows = [(d["t"], (d["eta"] + d["nu"])[index]) for topic, _, d in read_json(path) if topic.endswith("/truth")]
    a = np.array(rows)
    return a[:, 0], a[:, 1]


def state(path, name: str) -> np.ndarray:
    return np.array([d["state"][name] for topic, _, d in read_json(path) if topic.endswith("/truth")])


def line(ax, label: str):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(found) == 1, [ln.get_label() for ln in ax.get_lines()]
    return found[0]


def units_of(ax) -> set[str]:
    """The units the legend entries of a time axis name, '(...)' at their end."""
    return {m.group(1) for ln in ax.get_lines() if not ln.get_label().startswith("_")
            if (m := re.search(r"\(([^()]*)\)$", ln.get_label()))}


def assert_a_real_figure(path):
    assert path.exists() and path.stat().st_size > 10_000
    img = matplotlib.image.imread(path)
    assert img.shape[0] >= 300 and img.shape[1] >= 700
    gray = img[..., :3].mean(axis=2)
    assert gray.std() > 0.05  # not blank: lines and text on the white background
    assert (gray < 0.5).mean() > 0.005  # dark ink covers part of it


TIME_AXES = ("depth", "heading", "attitude", "speed", "position", "wheels")


@pytest.mark.parametrize("name", ["torpedo-turn", "torpedo-survey", "diagnostics-obstacle-wall", "searazor-attitude"])
def test_one_unit_per_axis_named_in_its_label_and_every_legend_entry(recordings, overview, name):
    axes = overview(recordings[name])
    time_axes = [ax for label, ax in axes.items() if label in TIME_AXES or label.startswith(("actuators ", "setpoints "))]
    assert len(time_axes) >= 4
    for ax in time_axes:
        named = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        units = units_of(ax)
        assert len(units) == 1 and all(re.search(r"\([^()]*\)$", ln.get_label()) for ln in named), (
            ax.get_label(), [ln.get_label() for ln in named])
        (unit,) = units
        assert f"({unit}" in ax.get_ylabel(), (ax.get_ylabel(), unit)
        assert "rad" != unit  # angles are shown in degrees
    assert axes["depth"].get_xlim() == axes["events"].get_xlim()  # one shared time axis


def test_the_torpedo_s_rpm_and_fin_angles_are_on_axes_of_their_own_in_degrees(recordings, overview):
    path = recordings["torpedo-turn"]
    axes = overview(path)
    rpm, deg = axes["actuators rpm"], axes["actuators deg"]
    assert rpm.get_ylabel() == "actuators (rpm)" and deg.get_ylabel() == "actuators (deg)"
    assert {ln.get_label() for ln in rpm.get_lines()} == {"n_rpm commanded (rpm)", "n_rpm achieved (rpm)"}
    rudder = line(deg, "rudder_rad achieved (deg)")
    assert np.allclose(rudder.get_ydata(), np.degrees(state(path, "rudder_rad")))
    assert 9.9 < rudder.get_ydata().max() < 10.1  # the mission's 0.1745 rad of rudder: 10 deg, not flat at 0.17
    assert line(rpm, "n_rpm commanded (rpm)").get_ydata().max() == 1500.0


def test_heading_is_unwrapped_degrees_equal_to_the_truth(recordings, overview):
    path = recordings["torpedo-turn"]
    t, psi = truth(path, 5)
    assert np.abs(np.diff(psi)).max() > math.radians(300)  # the recorded psi wraps at +-180 deg in the turn
    drawn = line(overview(path)["heading"], "ψ truth (deg)")
    assert np.array_equal(drawn.get_xdata(), t)
    assert np.allclose(drawn.get_ydata(), np.degrees(np.unwrap(psi)))
    assert np.abs(np.diff(drawn.get_ydata())).max() < 5.0  # no vertical line at the wrap
    assert drawn.get_ydata()[-1] < -300.0  # past a full turn to port: beyond +-180
    assert "deg" in overview(path)["heading"].get_ylabel()


def test_depth_increases_downwards(recordings, overview):
    path = recordings["torpedo-turn"]
    depth = overview(path)["depth"]
    assert depth.yaxis_inverted()
    t, z = truth(path, 2)
    assert np.allclose(line(depth, "depth truth (m)").get_ydata(), z)
    low, high = depth.get_ylim()
    assert low > high and low >= z.max() and high <= z.min()  # deeper is lower on the page


def test_the_plan_view_is_north_up_over_the_truth_with_the_plan_and_region_the_recording_holds(recordings,
                                                                                                overview):
    path = recordings["torpedo-survey"]
    assert json.loads(read_metadata(path)["mission_json"])["name"] == "torpedo-survey"
    track = overview(path)["track"]
    assert (track.get_xlabel(), track.get_ylabel()) == ("east (m)", "north (m)")
    assert not track.yaxis_inverted() and not track.xaxis_inverted()
    t, north = truth(path, 0)
    _, east = truth(path, 1)
    drawn = line(track, "track, truth")
    assert np.allclose(drawn.get_xdata(), east) and np.allclose(drawn.get_ydata(), north)
    (x0, x1), (y0, y1) = track.get_xlim(), track.get_ylim()
    assert x0 <= east.min() and x1 >= east.max() and y0 <= north.min() and y1 >= north.max()
    lanes = line(track, "plan: survey/lawnmower, waypoints")  # origin [60, 0], 150 m lanes, 20 m apart, 60 m wide
    expected = [(0, 60), (0, 210), (20, 210), (20, 60), (40, 60), (40, 210), (60, 210), (60, 60)]
    assert list(zip(lanes.get_xdata(), lanes.get_ydata())) == expected
    (region,) = [p for p in track.patches if p.get_label() == "safety region"]
    assert (region.get_x(), region.get_y(), region.get_width(), region.get_height()) == (-50, -50, 200, 350)
    assert x0 <= -50 and x1 >= 150 and y0 <= -50 and y1 >= 300  # the region is in view


def test_events_are_markers_on_the_time_axis_warnings_and_criticals_apart(recordings, overview):
    path = recordings["diagnostics-obstacle-wall"]
    recorded = {}
    for topic, _, d in read_json(path):
        if "/event/" in topic:
            recorded.setdefault(d["severity"], []).append(d["t"])
    assert recorded.get("warning") and recorded.get("critical")
    axes = overview(path)
    events = axes["events"]
    marks = {ln.get_gid(): ln for ln in events.get_lines() if ln.get_gid()}
    warning, critical = marks["events warning"], marks["events critical"]
    assert list(warning.get_xdata()) == sorted(recorded["warning"])
    assert list(critical.get_xdata()) == sorted(recorded["critical"])
    assert warning.get_marker() != critical.get_marker() and warning.get_color() != critical.get_color()
    assert list(marks["events info"].get_xdata()) == sorted(recorded["info"])
    vertical = {round(ln.get_xdata()[0], 6) for ln in axes["depth"].get_lines()
                if len(ln.get_xdata()) == 2 and ln.get_xdata()[0] == ln.get_xdata()[1]}
    assert vertical == {round(t, 6) for t in recorded["warning"] + recorded.get("error", []) + recorded["critical"]}
    listed = " ".join(t.get_text() for t in axes["event list"].texts)
    assert "WARNING" in listed and "CRITICAL" in listed and "danger.obstacle" in listed
    assert any(ln.get_label() == "wall (obstacle)" for ln in axes["track"].get_lines())


def test_the_injected_faults_are_spans_before_the_events_they_cause(recordings, overview):
    path = recordings["diagnostics-depth-faults"]
    events = overview(path)["events"]
    spans = {c.get_gid(): c.get_paths()[0].get_extents() for c in events.collections if c.get_gid()}
    assert set(spans) == {"fault pressure stuck"}  # the mission's later faults come after the recording's end
    t_end = truth(path, 2)[0][-1]
    assert (spans["fault pressure stuck"].x0, spans["fault pressure stuck"].x1) == pytest.approx((40.0, t_end))
    assert events.get_xlim()[1] < t_end + 5.0  # a fault after the end does not stretch the time axis
    stuck = [d["t"] for topic, _, d in read_json(path) if "/event/" in topic and d["kind"] == "sensor.stuck"]
    assert stuck and all(40.0 < t < 42.0 for t in stuck)
    warnings = {ln.get_gid(): ln for ln in events.get_lines()}["events warning"]
    assert set(stuck) <= set(warnings.get_xdata())


def test_a_recording_without_its_mission_takes_it_from_mission(recordings, overview, tmp_path):
    """A recording made elsewhere, of the vehicle's own messages (no mission in its metadata, no console
    telemetry): the track alone, with a note saying how to add the plan; with --mission, the plan and the
    region."""
    bare = tmp_path / "bare.mcap"

    class Copied(BaseModel):
        model_config = ConfigDict(extra="allow")

    with Recorder(bare) as rec:
        for m in iter_messages(recordings["torpedo-survey"]):
            if "/telemetry/" not in m.topic:
                rec.write(m.topic, Copied, m.data, m.log_time_ns)
    assert read_metadata(bare) == {}
    proc = run_cli("plot", str(bare), "-o", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == ("eaauvs: note: the plan view shows the track only: the recording does not hold "
                                   "its mission; give the mission with --mission FILE for its waypoints and region")
    assert_a_real_figure(tmp_path / "bare-overview.png")
    track = overview(bare)["track"]
    assert not [ln for ln in track.get_lines() if ln.get_label().startswith("plan:")] and not track.patches
    track = overview(bare, MISSIONS / "torpedo-survey.yaml")["track"]
    line(track, "plan: survey/lawnmower, waypoints")
    proc = run_cli("plot", str(bare), "--mission", str(MISSIONS / "torpedo-survey.yaml"), "-o", str(tmp_path))
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


def test_a_hull_crawler_s_track_is_drawn_on_the_hull_with_depth_down(recordings, overview):
    path = recordings["searazor-attitude"]
    axes = overview(path)
    track = axes["track"]
    assert track.get_ylabel() == "depth (m, down)" and track.yaxis_inverted()
    _, z = truth(path, 2)
    assert np.allclose(line(track, "track, truth").get_ydata(), z)
    assert axes["attitude"].get_ylabel() == "θs to the hull (deg)"
    theta = line(axes["attitude"], "θs truth (deg)")
    assert np.allclose(theta.get_ydata(), np.degrees(state(path, "theta_surface_rad")))


@pytest.mark.parametrize("preset, mission", [("figure13", "searazor-attitude"), ("figure14", "searazor-steering"),
                                             ("figure15", "searazor-stabilisation"),
                                             ("figure16", "searazor-stabilisation")])
def test_each_preset_renders_a_non_empty_png(recordings, tmp_path, preset, mission):
    proc = run_cli("plot", str(recordings[mission]), "--preset", preset, "-o", str(tmp_path / "figs"))
    assert proc.returncode == 0, proc.stderr
    (out,) = proc.stdout.splitlines()
    assert out.endswith(f"{mission}-{preset}.png")
    assert_a_real_figure(tmp_path / "figs" / f"{mission}-{preset}.png")


def test_without_a_preset_the_overview_and_the_searazor_s_details(recordings, tmp_path):
    proc = run_cli("plot", str(recordings["searazor-attitude"]), "-o", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == [f"searazor-attitude-{part}.png" for part in ("moments", "overview", "thruster", "wheels")]
    assert proc.stdout.splitlines() == [str(tmp_path / f"searazor-attitude-{part}.png")
                                        for part in ("overview", "thruster", "wheels", "moments")]
    assert proc.stderr == ""  # the recording holds its mission: nothing to say
    for p in tmp_path.glob("*.png"):
        assert_a_real_figure(p)


def test_an_openrov_recording_gets_its_overview_and_no_searazor_figure(recordings, tmp_path):
    rec = recordings["diagnostics-obstacle-wall"]
    proc = run_cli("plot", str(rec), "-o", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["diagnostics-obstacle-wall-overview.png"]
    proc = run_cli("plot", str(rec), "--preset", "figure14", "-o", str(tmp_path))
    assert proc.returncode == 2 and "which preset figure14 needs" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


@pytest.mark.parametrize("args, says", [
    (["nosuch.mcap"], "nosuch.mcap does not exist"),
    (["README.md"], "README.md is not an MCAP file"),
    (["missions"], "missions is a directory, not a recording"),
    (["RECORDING", "--preset", "figure99"], "there is no preset 'figure99'; the presets are: figure13, figure14, "
                                            "figure15, figure16"),
    (["RECORDING", "-o", "README.md"], "-o README.md is a file; give a directory for the figures"),
])
def test_bad_input_gets_one_sentence_and_exit_code_2(recordings, tmp_path, args, says):
    args = [str(recordings["searazor-attitude"]) if a == "RECORDING" else a for a in args]
    proc = run_cli("plot", *args, "-o", str(tmp_path)) if "-o" not in args else run_cli("plot", *args)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"eaauvs: {says}" and proc.stdout == ""


def test_a_bad_mission_file_is_positioned_sentences(recordings, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nvehicle: {type: torpedo}\nplan: [{name: a, behaviours: [{type: lawnmower}]}]\n")
    proc = run_cli("plot", str(recordings["torpedo-survey"]), "--mission", str(bad), "-o", str(tmp_path))
    assert proc.returncode == 2 and proc.stdout == "" and "Traceback" not in proc.stderr
    first, last = proc.stderr.strip().splitlines()[0], proc.stderr.strip().splitlines()[-1]
    assert first.startswith(f"{bad}:3:") and "required field is missing" in first
    assert last == f"eaauvs: cannot draw the plan from {bad}: the mission file is invalid"


def test_the_measures():
    t = np.arange(0.0, 10.0, 0.01)
    y = 1.0 - np.exp(-t)
    assert settling_time(t, y, 1.0, 0.02) == pytest.approx(-np.log(0.02), abs=0.011)
    assert settling_time(t, np.ones_like(t), 1.0, 0.02) == 0.0
    assert settling_time(t, t, 1.0, 0.02) == float("inf")
    x = np.sin(t)
    assert lag(t, x, np.sin(t - 0.07)) == pytest.approx(0.07, abs=1e-9)
