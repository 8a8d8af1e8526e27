"""The overview figure of a recording: where the vehicle went, and how, on axes a person can read.

Left, the track: in plan view (north up, east right; NED x is north, y is east) with the plan's
waypoints, the safety envelope's region and the declared obstacles, from the mission's chart
(:func:`mission_chart`); for a hull crawler (a recording with ``state.theta_surface_rad``), in elevation
(depth down), since it climbs the hull. Below it, the warnings and worse, as sentences.

Right, time series on one shared time axis, one axis per unit and never two units on one axis:

- depth (m), increasing downwards, with the perceived depth, the setpoint and the limits in view;
- heading (deg), unwrapped: a turn through north is a continuous line, and the setpoint and perceived
  heading are drawn on the truth's branch; attitude (deg); for a hull crawler the angle to the hull and
  the heading on it instead of Euler angles, which are singular on a wall;
- speed (m/s), the position setpoints (m), the wheels (rad/s) where the recording has them;
- the actuators, grouped by unit (the unit the command names, else the unit in its name): rpm, deg (the
  fins or the thruster angle, commanded and achieved), N, N m;
- any other setpoints, one axis per unit;
- the events: a strip with info, warning, and error or critical events as distinct markers, the sensor
  faults the mission injects as spans, and every warning or worse as a vertical line across the time
  axes.

Every axis is named (``Axes.get_label()``: ``track``, ``depth``, ``heading``, ``attitude``, ``speed``,
``position``, ``wheels``, ``actuators <unit>``, ``setpoints <unit>``, ``events``, ``event list``), so
that tests and scripts find what they look for.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

if TYPE_CHECKING:
    from ._plot import Signals

__all__ = ["ACTUATOR_UNITS", "SETPOINT_UNITS", "Panel", "actuator_unit", "overview_figure", "panels"]

# As eaauvs._messages.Setpoint documents them.
SETPOINT_UNITS = {"depth": "m", "heading": "rad", "speed": "m/s", "pitch": "rad", "north": "m", "east": "m",
                  "theta_surface": "rad", "hull_speed": "m/s", "turn_rate": "rad/s", "wheel_left_speed": "rad/s",
                  "wheel_right_speed": "rad/s"}
# Actuators whose names carry no unit: the OpenROV's surge and heave forces and yaw moment.
ACTUATOR_UNITS = {"thrust": "N", "heave": "N", "yaw": "N m"}
SUFFIX_UNITS = (("_rad_s", "rad/s"), ("_rad", "rad"), ("_deg", "deg"), ("_rpm", "rpm"), ("_nm", "N m"),
                ("_n", "N"), ("_m_s", "m/s"), ("_m", "m"))
# Where a plant reports what an actuator achieved under another name than the command's.
ACHIEVED = {"n_rpm": ("state.n_rpm", "state.propeller_rpm")}
SEVERITIES = ("info", "warning", "error", "critical")
EVENT_STYLE = {"info": ("0.55", "|", 0), "warning": ("tab:orange", "v", 1), "error": ("tab:red", "s", 2),
               "critical": ("darkred", "X", 2)}
EVENT_LINE = {"warning": ("tab:orange", ":"), "error": ("tab:red", "--"), "critical": ("darkred", "--")}
MAX_LISTED = 14  # warnings and worse written out in the event list; the rest are counted
MAX_NUMBERED = 40  # waypoints numbered in the plan view; beyond, the numbers would hide the track
ROUTE_COLOURS = ("tab:purple", "tab:olive", "tab:pink", "tab:cyan")
PAIR_COLOURS = ("tab:blue", "tab:green", "tab:purple", "tab:brown")  # an actuator's commanded and achieved
SETPOINT = {"ls": "--", "color": "k", "lw": 1.0, "drawstyle": "steps-post"}
PERCEIVED = {"lw": 0.9, "alpha": 0.8}
COMMANDED = {"lw": 0.9, "drawstyle": "steps-post", "alpha": 0.7}


def actuator_unit(name: str, recorded: str = "") -> str:
    """The unit of ``actuator.<name>``: the one its commands named, else the one in its name, else ''."""
    if recorded:
        return recorded
    if name in ACTUATOR_UNITS:
        return ACTUATOR_UNITS[name]
    return next((unit for suffix, unit in SUFFIX_UNITS if name.endswith(suffix)), "")


def _shown(unit: str) -> str:
    """The unit an axis shows: angles in degrees."""
    return "deg" if unit == "rad" else unit


@dataclass
class Line:
    """One series on an axis: ``t`` (s) and ``y`` in the axis's unit."""

    t: np.ndarray
    y: np.ndarray
    label: str
    style: dict[str, Any] = field(default_factory=dict)


@dataclass
class Panel:
    """One time axis: its name, its label with the unit, its lines; ``invert`` for depth (down is down)."""

    name: str
    ylabel: str
    lines: list[Line]
    invert: bool = False
    marks: list[tuple[float, str]] = field(default_factory=list)  # horizontal lines: (value, label)


class _Angles:
    """Angles in degrees: unwrapped, and drawn on the branch of a reference (the truth) where there is one."""

    def __init__(self, sig: "Signals", reference: str | None) -> None:
        self.sig = sig
        self.ref = None
        if reference is not None and reference in sig:
            t, v = sig.get(reference)
            self.ref = (t, np.degrees(np.unwrap(v)))

    def of(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        t, v = self.sig.get(name)
        deg = np.degrees(np.unwrap(v))
        if self.ref is not None and len(self.ref[0]):
            r = np.interp(t, *self.ref)
            deg = np.degrees(v) + 360.0 * np.round((r - np.degrees(v)) / 360.0)
        return t, deg


def _line(sig: "Signals", name: str, label: str, transform: Callable[[np.ndarray], np.ndarray] | None = None,
          **style: Any) -> Line | None:
    if name not in sig:
        return None
    t, v = sig.get(name)
    return Line(t, transform(v) if transform is not None else v, label, style)


def _some(*lines: Line | None) -> list[Line]:
    return [ln for ln in lines if ln is not None]


def hull_crawler(sig: "Signals") -> bool:
    """A vehicle on a hull: the Searazor reports its angle to the hull."""
    return "state.theta_surface_rad" in sig


def panels(sig: "Signals", chart: dict[str, Any] | None = None) -> list[Panel]:
    """The time axes of the overview, top to bottom (the event strip apart)."""
    out: list[Panel] = []
    used: set[str] = set()
    deg = np.degrees

    depth = _some(_line(sig, "truth.z", "depth truth (m)", lw=1.4),
                  _line(sig, "rep.depth.depth", "depth perceived (m)", **PERCEIVED),
                  _line(sig, "rep.navigation.z", "depth navigation estimate (m)", ls=":", **PERCEIVED),
                  _line(sig, "setpoint.depth", "depth setpoint (m)", **SETPOINT))
    used.add("setpoint.depth")
    if depth:
        marks = []
        if chart and chart.get("max_depth_m") is not None:
            marks.append((float(chart["max_depth_m"]), "max depth of the safety envelope (m)"))
        if chart and chart.get("bottom_depth_m") is not None:
            marks.append((float(chart["bottom_depth_m"]), "sea floor (m)"))
        out.append(Panel("depth", "depth (m, down)", depth, invert=True, marks=marks))

    if hull_crawler(sig):
        theta = _Angles(sig, "state.theta_surface_rad")
        lines = _some(_line(sig, "state.theta_surface_rad", "θs truth (deg)", deg, lw=1.4))
        for name, label, style in (("rep.hull_attitude.theta_surface", "θs perceived (deg)", PERCEIVED),
                                   ("setpoint.theta_surface", "θs setpoint (deg)", SETPOINT)):
            if name in sig:
                lines.append(Line(*theta.of(name), label, dict(style)))
        used.add("setpoint.theta_surface")
        if lines:
            out.append(Panel("attitude", "θs to the hull (deg)", lines))
        heading = _Angles(sig, "state.heading_surface_rad")
        lines = []
        for name, label, style in (("state.heading_surface_rad", "heading on the hull truth (deg)", {"lw": 1.4}),
                                   ("rep.hull_attitude.heading", "heading on the hull perceived (deg)", PERCEIVED)):
            if name in sig:
                lines.append(Line(*heading.of(name), label, dict(style)))
        if lines:
            out.append(Panel("heading", "heading on hull (deg)", lines))
    else:
        psi = _Angles(sig, "truth.psi" if "truth.psi" in sig else None)
        lines = []
        for name, label, style in (("truth.psi", "ψ truth (deg)", {"lw": 1.4}),
                                   ("rep.heading.heading", "heading perceived (deg)", PERCEIVED),
                                   ("rep.navigation.psi", "heading navigation estimate (deg)", {"ls": ":", **PERCEIVED}),
                                   ("setpoint.heading", "heading setpoint (deg)", SETPOINT)):
            if name in sig and not (name == "rep.navigation.psi" and "rep.heading.heading" in sig):
                lines.append(Line(*psi.of(name), label, dict(style)))
        used.add("setpoint.heading")
        if lines:
            out.append(Panel("heading", "heading ψ (deg, unwrapped)", lines))
        attitude = _some(_line(sig, "truth.phi", "φ roll truth (deg)", deg, lw=1.2),
                         _line(sig, "truth.theta", "θ pitch truth (deg)", deg, lw=1.2),
                         _line(sig, "setpoint.pitch", "θ pitch setpoint (deg)", deg, **SETPOINT))
        used.add("setpoint.pitch")
        if attitude:
            out.append(Panel("attitude", "attitude (deg)", attitude))

    speed = _some(_line(sig, "truth.u", "surge u truth (m/s)", lw=1.2),
                  _line(sig, "rep.velocity.u", "surge u perceived (m/s)", **PERCEIVED),
                  _line(sig, "rep.odometry.speed", "speed on the hull, odometry (m/s)", **PERCEIVED),
                  _line(sig, "setpoint.speed", "speed setpoint (m/s)", **SETPOINT),
                  _line(sig, "setpoint.hull_speed", "speed on the hull setpoint (m/s)", **SETPOINT))
    used |= {"setpoint.speed", "setpoint.hull_speed"}
    if speed:
        out.append(Panel("speed", "speed (m/s)", speed))

    if "setpoint.north" in sig or "setpoint.east" in sig:
        out.append(Panel("position", "position (m)", _some(
            _line(sig, "truth.x", "north x truth (m)", lw=1.2), _line(sig, "truth.y", "east y truth (m)", lw=1.2),
            _line(sig, "setpoint.north", "north setpoint (m)", **SETPOINT),
            _line(sig, "setpoint.east", "east setpoint (m)", **{**SETPOINT, "color": "0.4"}))))
        used |= {"setpoint.north", "setpoint.east"}

    wheels = _some(_line(sig, "state.wheel_left_speed_rad_s", "left wheel (rad/s)", lw=1.2),
                   _line(sig, "state.wheel_right_speed_rad_s", "right wheel (rad/s)", lw=1.2),
                   _line(sig, "setpoint.wheel_left_speed", "left wheel setpoint (rad/s)", **SETPOINT),
                   _line(sig, "setpoint.wheel_right_speed", "right wheel setpoint (rad/s)",
                         **{**SETPOINT, "color": "0.4"}))
    used |= {"setpoint.wheel_left_speed", "setpoint.wheel_right_speed"}
    if wheels:
        out.append(Panel("wheels", "wheel speed (rad/s)", wheels))

    out += _actuator_panels(sig)
    out += _setpoint_panels(sig, used)
    return out


def _actuator_panels(sig: "Signals") -> list[Panel]:
    """One axis per unit; each actuator in its own colour, commanded (thin, steps) and achieved (thick)."""
    by_unit: dict[str, list[Line]] = {}
    for name in sig.names("actuator."):
        short = name.removeprefix("actuator.")
        unit = actuator_unit(short, sig.units.get(name, ""))
        factor = np.degrees if unit == "rad" else None
        shown = _shown(unit) or "unit unknown"
        lines = by_unit.setdefault(unit, [])
        color = PAIR_COLOURS[sum("commanded" in ln.label for ln in lines) % len(PAIR_COLOURS)]
        achieved = next((n for n in (f"state.{short}", *ACHIEVED.get(short, ())) if n in sig), None)
        cmd = _line(sig, name, f"{short} commanded ({shown})", factor,
                    **{**COMMANDED, "color": color, "alpha": 0.45 if achieved else 0.9})
        assert cmd is not None
        lines.append(cmd)
        if achieved is not None:
            line = _line(sig, achieved, f"{short} achieved ({shown})", factor, lw=1.4, color=color)
            if line is not None:
                lines.append(line)
    return [Panel(f"actuators {_shown(u) or 'unit unknown'}",
                  f"actuators ({_shown(u)})" if u else "actuators (unit unknown)", lines)
            for u, lines in sorted(by_unit.items(), key=lambda kv: _shown(kv[0]))]


def _setpoint_panels(sig: "Signals", used: set[str]) -> list[Panel]:
    by_unit: dict[str, list[Line]] = {}
    for name in sig.names("setpoint."):
        if name in used:
            continue
        variable = name.removeprefix("setpoint.")
        unit = SETPOINT_UNITS.get(variable, "")
        factor = np.degrees if unit == "rad" else None
        shown = _shown(unit) or "SI"
        line = _line(sig, name, f"{variable} setpoint ({shown})", factor, drawstyle="steps-post", lw=1.0)
        if line is not None:
            by_unit.setdefault(unit, []).append(line)
    return [Panel(f"setpoints {_shown(u) or 'SI'}", f"setpoints ({_shown(u) or 'SI unit'})", lines)
            for u, lines in sorted(by_unit.items())]


# -- drawing -----------------------------------------------------------------------------


def _draw_panel(ax: Any, p: Panel) -> None:
    ax.set_label(p.name)
    for ln in p.lines:
        ax.plot(ln.t, ln.y, label=ln.label, **ln.style)
    lo, hi = ax.get_ylim()
    span = max(hi - lo, 1e-9)
    for value, label in p.marks:  # only limits near the data: a far one would squash it
        if lo - 0.5 * span <= value <= hi + 0.5 * span:
            ax.axhline(value, color="tab:red" if "safety" in label else "saddlebrown", lw=1.0, ls="-.",
                       label=label)
    ax.set_ylabel(p.ylabel, fontsize=8)
    if p.invert:
        ax.invert_yaxis()


def _event_lines(ax: Any, events: list[Any]) -> None:
    for e in events:
        if e.severity in EVENT_LINE:
            color, ls = EVENT_LINE[e.severity]
            ax.axvline(e.t, color=color, ls=ls, lw=0.8, alpha=0.7)


def _draw_faults(ax: Any, faults: Sequence[tuple[str, str, float, float | None]], end: float) -> None:
    """The sensor faults the mission injects, as spans on their own row of the event strip."""
    for sensor, kind, start, stop in faults:
        if start >= end:  # after the recording's end: it never happened
            continue
        stop = min(stop, end) if stop is not None else end
        ax.broken_barh([(start, max(stop - start, 1e-3))], (2.6, 0.8), color="tab:red", alpha=0.25,
                       gid=f"fault {sensor} {kind}")
        ax.annotate(f"{sensor} {kind}", (start, 3.0), xytext=(2, 0), textcoords="offset points", fontsize=7,
                    color="darkred", va="center")


def _draw_events(ax: Any, events: list[Any], faults: bool) -> None:
    """Info, warning, and error or critical events on rows of their own, each its marker and colour; the rows
    name their counts."""
    ax.set_label("events")
    counts = {sev: sum(e.severity == sev for e in events) for sev in SEVERITIES}
    for sev in SEVERITIES:
        these = [e for e in events if e.severity == sev]
        if not these:
            continue
        color, marker, row = EVENT_STYLE[sev]
        ax.plot([e.t for e in these], [row] * len(these), ls="none", marker=marker, color=color,
                markersize=9 if sev != "info" else 12, label=f"{sev} ({len(these)})", gid=f"events {sev}")
    for e in events:
        if e.kind == "task.started" and e.data.get("task"):
            ax.annotate(str(e.data["task"]), (e.t, 0), xytext=(2, 6), textcoords="offset points", fontsize=7,
                        color="0.3")
    rows = [f"info ({counts['info']})", f"warning ({counts['warning']})",
            f"error ({counts['error']}),\ncritical ({counts['critical']})"]
    ax.set_yticks(range(len(rows) + faults), rows + ["faults"] * faults, fontsize=7)
    ax.set_ylim(-0.7, 3.5 if faults else 2.7)
    if not events:
        ax.text(0.5, 0.5, "no events", transform=ax.transAxes, ha="center", va="center", fontsize=8, color="0.4")


def _region_patch(ax: Any, region: dict[str, Any]) -> None:
    from matplotlib.patches import Circle, Rectangle

    style = {"fill": False, "ec": "tab:red", "ls": "--", "lw": 1.2, "label": "safety region"}
    if region.get("centre_m") is not None and region.get("radius_m") is not None:
        n, e = region["centre_m"]
        ax.add_patch(Circle((e, n), region["radius_m"], **style))
        return
    north, east = region.get("north_m"), region.get("east_m")
    if north is not None and east is not None:
        ax.add_patch(Rectangle((east[0], north[0]), east[1] - east[0], north[1] - north[0], **style))
    elif north is not None:
        for i, v in enumerate(north):
            ax.axhline(v, color="tab:red", ls="--", lw=1.2, label="safety region" if i == 0 else None)
    elif east is not None:
        for i, v in enumerate(east):
            ax.axvline(v, color="tab:red", ls="--", lw=1.2, label="safety region" if i == 0 else None)


def _draw_track(ax: Any, sig: "Signals", chart: dict[str, Any] | None) -> None:
    """Plan view (x: east, y: north) or, for a hull crawler, elevation (x: east or north, y: depth down)."""
    ax.set_label("track")
    elevation = hull_crawler(sig)
    have_truth = "truth.x" in sig and "truth.y" in sig
    if have_truth:
        t, north = sig.get("truth.x")
        east = sig.get("truth.y")[1]
        z = sig.get("truth.z")[1] if "truth.z" in sig else np.zeros_like(north)
    elif "rep.navigation.x" in sig and "rep.navigation.y" in sig:
        t, north = sig.get("rep.navigation.x")
        east = np.interp(t, *sig.get("rep.navigation.y"))
        z = np.interp(t, *sig.get("rep.navigation.z")) if "rep.navigation.z" in sig else np.zeros_like(north)
    else:
        ax.text(0.5, 0.5, "no position in this recording", transform=ax.transAxes, ha="center", va="center")
        ax.set_axis_off()
        return
    across = "north" if elevation and np.ptp(north) > np.ptp(east) else "east"
    h = north if across == "north" else east
    v = z if elevation else north
    label = "track, truth" if have_truth else "track, navigation estimate"
    ax.plot(h, v, color="tab:blue", lw=1.5, label=label)
    if have_truth and "rep.navigation.x" in sig and "rep.navigation.y" in sig and not elevation:
        tn, nx = sig.get("rep.navigation.x")
        ax.plot(np.interp(tn, *sig.get("rep.navigation.y")), nx, color="tab:cyan", lw=0.9, ls=":",
                label="navigation estimate")
    ax.plot(h[:1], v[:1], "o", color="tab:green", markersize=7, label=f"start (t = {t[0]:.0f} s)")
    ax.plot(h[-1:], v[-1:], "s", color="k", markersize=6, label=f"end (t = {t[-1]:.0f} s)")
    for e in sig.events:
        if e.severity in EVENT_LINE and t[0] <= e.t <= t[-1]:
            ax.plot(np.interp(e.t, t, h), np.interp(e.t, t, v), EVENT_STYLE[e.severity][1],
                    color=EVENT_STYLE[e.severity][0], markersize=8, ls="none")
    if chart and not elevation:
        routes = [(r, np.asarray(r.get("points") or [], dtype=float).reshape(-1, 2)) for r in chart.get("routes", [])]
        numbered = sum(len(pts) for r, pts in routes if not r.get("contingency")) <= MAX_NUMBERED
        k = 0
        for route, pts in routes:
            if not len(pts):
                continue
            contingency = bool(route.get("contingency"))
            color = "0.45" if contingency else ROUTE_COLOURS[k % len(ROUTE_COLOURS)]
            k += not contingency
            ax.plot(pts[:, 1], pts[:, 0], ls=":" if contingency else "--", marker="x", color=color, lw=1.0,
                    markersize=8, markeredgewidth=1.6, zorder=4, label=f"plan: {route.get('task')}/{route.get('behaviour')}"
                    + (" (contingency)" if contingency else "") + (", waypoints" if len(pts) > 1 else ", waypoint"))
            if numbered and not contingency and len(pts) > 1:
                for i, (n, e) in enumerate(pts, 1):
                    ax.annotate(str(i), (e, n), xytext=(3, 3), textcoords="offset points", fontsize=7, color=color)
        if chart.get("region"):
            _region_patch(ax, chart["region"])
        from matplotlib.patches import Circle

        for o in chart.get("obstacles", []):
            if o.get("type") == "wall" and o.get("start") and o.get("end"):
                (n0, e0), (n1, e1) = o["start"], o["end"]
                ax.plot([e0, e1], [n0, n1], color="0.2", lw=3, solid_capstyle="butt", label="wall (obstacle)")
            elif o.get("centre") and o.get("radius"):
                n, e = o["centre"]
                ax.add_patch(Circle((e, n), o["radius"], color="0.3", alpha=0.6, label=f"{o['type']} (obstacle)"))
    ax.set_xlabel(f"{across} (m)", fontsize=8)
    if elevation:
        ax.set_ylabel("depth (m, down)", fontsize=8)
        ax.invert_yaxis()
        ax.set_title("track on the hull, elevation", fontsize=9)
    else:
        ax.set_ylabel("north (m)", fontsize=8)
        ax.set_title("plan view (north up)", fontsize=9)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax.legend(unique.values(), unique.keys(), loc="best", fontsize=7, framealpha=0.85)


def _draw_event_list(ax: Any, events: list[Any]) -> None:
    ax.set_label("event list")
    ax.set_axis_off()
    bad = [e for e in events if e.severity in EVENT_LINE]
    rows = [f"{e.t:7.1f} s  {e.severity.upper():8s} {e.kind}: {e.text}" for e in bad[:MAX_LISTED]]
    rows = [r if len(r) <= 88 else r[:87] + "…" for r in rows]
    if len(bad) > MAX_LISTED:
        rows.append(f"... and {len(bad) - MAX_LISTED} more")
    title = "warnings and worse" if bad else "no warnings, errors or critical events"
    ax.text(0.0, 1.0, title, transform=ax.transAxes, va="top", fontsize=9, fontweight="bold")
    for i, r in enumerate(rows):
        sev = bad[i].severity if i < len(bad) and i < MAX_LISTED else "info"
        ax.text(0.0, 0.93 - i * 0.062, r, transform=ax.transAxes, va="top", fontsize=7, family="monospace",
                color=EVENT_STYLE[sev][0] if sev != "info" else "0.3")


def overview_figure(sig: "Signals", chart: dict[str, Any] | None = None, title: str = "",
                    faults: Sequence[tuple[str, str, float, float | None]] = ()) -> Any:
    """The overview as a matplotlib Figure (not saved); ``faults``: the mission's injected sensor faults as
    (sensor, type, start s, end s or None)."""
    from ._plot import _pyplot

    plt = _pyplot()
    rows = panels(sig, chart)
    n = len(rows) + 1
    fig = plt.figure(figsize=(15.0, max(8.0, 1.45 * n + 1.4)))
    grid = fig.add_gridspec(n, 2, width_ratios=[1.0, 1.55], height_ratios=[1.0] * (n - 1) + [0.7],
                            hspace=0.12, wspace=0.16, left=0.05, right=0.985, top=0.955, bottom=0.05)
    left = grid[:, 0].subgridspec(2, 1, height_ratios=[3.0, 1.0], hspace=0.12)
    _draw_track(fig.add_subplot(left[0]), sig, chart)
    _draw_event_list(fig.add_subplot(left[1]), sig.events)
    first = None
    for i, p in enumerate(rows):
        ax = fig.add_subplot(grid[i, 1], sharex=first)
        first = first or ax
        _draw_panel(ax, p)
        _event_lines(ax, sig.events)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelbottom=False, labelsize=7)
        ax.legend(loc="best", fontsize=7, framealpha=0.8, ncol=2 if len(ax.get_legend_handles_labels()[0]) > 3 else 1)
    ev = fig.add_subplot(grid[n - 1, 1], sharex=first)
    _draw_events(ev, sig.events, bool(faults))
    _draw_faults(ev, faults, max((t[-1] for t, _ in sig.series.values() if len(t)), default=0.0))
    _event_lines(ev, sig.events)
    ev.grid(True, axis="x", alpha=0.3)
    ev.tick_params(labelsize=7)
    ev.set_xlabel("time (s)", fontsize=8)
    fig.suptitle(title or sig.path.stem, fontsize=11)
    return fig
