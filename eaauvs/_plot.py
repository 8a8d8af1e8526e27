"""``eaauvs plot``: PNG figures from a recording, and presets that redraw the Searazor paper's Figures 13-16.

:func:`load_signals` turns a recording into named time series:

- ``truth.<x|y|z|phi|theta|psi|u|v|w|p|q|r>`` and ``state.<name>`` from ``truth``;
- ``actuator.<name>`` from ``actuator/<name>`` (what the controllers commanded), with the unit each
  command names;
- ``setpoint.<variable>`` from ``setpoint/<variable>``;
- ``rep.<kind>.<field>`` from every numeric field of ``rep/<kind>/<source>``;

and keeps the events (``event/...``), the mission's chart (``telemetry/chart``, when an interface agent
published one) and the recording's metadata (the mission itself, ``mission_json``).

:func:`plot_recording` draws the overview (:mod:`eaauvs._plot_overview`: the track in plan view beside
depth, attitude, speed and the actuators, one axis per unit, angles in degrees and unwrapped, depth
downwards, the events on the time axis) and, for a recording that has them, the Searazor's thruster,
wheel and moment figures. :func:`plot_preset` draws one of :data:`PRESETS`, which reproduce seed 000's
figures from ``missions/searazor-*.yaml``, in the paper's sign for theta, the thruster angle and the
moments (minus ours, see ``vehicles/searazor.py``). The figures are drawn with matplotlib's Agg backend:
no display is needed.

:func:`settling_time` and :func:`lag` are the measures the README and the tests quote.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from ._errors import PlotError
from ._recording import RecordingError, iter_messages, read_metadata, summarize

__all__ = ["EventMark", "PRESETS", "PlotError", "Signals", "chart_of", "faults_of", "lag", "load_signals",
           "mission_of", "plot_preset", "plot_recording", "prepare_output", "settling_time"]

TRUTH_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
PAPER_THETA_DEG = -23.0  # seed 000: theta held at -23 deg
PAPER_BAND_DEG = (-28.0, -16.0)  # seed 000, Figure 15
SETTLE_BAND = 0.02  # the 2 % settling band


@dataclass(frozen=True)
class EventMark:
    """One recorded event: its time (s), severity, kind, sentence and data."""

    t: float
    severity: str
    kind: str
    text: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class Signals:
    """Named time series (t in s since mission start, values in the unit of the name), the units the
    actuator commands named, the events, the latest ``telemetry/chart`` and the recording's metadata."""

    path: Path
    vehicle: str = ""
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    events: list[EventMark] = field(default_factory=list)
    chart: dict[str, Any] | None = None
    metadata: dict[str, str] = field(default_factory=dict)

    def __contains__(self, name: str) -> bool:
        return name in self.series

    def get(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        return self.series[name]

    def names(self, prefix: str = "") -> list[str]:
        return sorted(n for n in self.series if n.startswith(prefix))


def _plotted(topic: str) -> bool:
    parts = topic.split("/")
    return len(parts) >= 3 and parts[0] == "eaauvs" and (
        parts[2] in ("truth", "actuator", "setpoint", "rep", "event") or parts[2:] == ["telemetry", "chart"])


def load_signals(path: str | Path) -> Signals:
    """Read a recording into :class:`Signals` (RecordingError when it is missing or not MCAP)."""
    p = Path(path)
    if p.is_dir():
        raise RecordingError(f"{p} is a directory, not a recording")
    rows: dict[str, list[tuple[float, float]]] = defaultdict(list)
    units: dict[str, str] = {}
    events: list[EventMark] = []
    chart: dict[str, Any] | None = None
    topics = sorted({c.topic for c in summarize(p).channels if _plotted(c.topic)})
    # one vehicle: the one with the truth, else the first named
    vehicle = next((t.split("/")[1] for t in topics if t.split("/")[2] == "truth"),
                   topics[0].split("/")[1] if topics else "")
    wanted = [t for t in topics if t.split("/")[1] == vehicle]
    for m in iter_messages(p, wanted, log_time_order=False):  # each series is sorted below
        parts = m.topic.split("/")
        kind = parts[2]
        try:
            d = json.loads(m.data)
        except ValueError as exc:
            raise RecordingError(f"{p}: message {m.sequence} on {m.topic} is not valid JSON") from exc
        if kind == "truth":
            t = float(d["t"])
            for name, value in zip(TRUTH_NAMES, list(d["eta"]) + list(d["nu"])):
                rows[f"truth.{name}"].append((t, float(value)))
            for name, value in d.get("state", {}).items():
                rows[f"state.{name}"].append((t, float(value)))
        elif kind == "actuator" and len(parts) == 4:
            rows[f"actuator.{parts[3]}"].append((float(d["t"]), float(d["value"])))
            if d.get("unit"):
                units[f"actuator.{parts[3]}"] = str(d["unit"])
        elif kind == "event":
            events.append(EventMark(float(d["t"]), str(d.get("severity", "info")), str(d.get("kind", "")),
                                    str(d.get("text", "")), dict(d.get("data") or {})))
        elif kind == "telemetry" and (chart is None or float(d.get("t", 0.0)) >= float(chart.get("t", 0.0))):
            chart = d
        elif kind == "setpoint" and len(parts) == 4:
            value = d["value"]
            if isinstance(value, (int, float)) and math.isfinite(value):
                rows[f"setpoint.{parts[3]}"].append((float(d["t"]), float(value)))
        elif kind == "rep" and len(parts) == 5 and d.get("valid", True):
            for name, value in (d.get("value") or {}).items():
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    rows[f"rep.{parts[3]}.{name}"].append((float(d["stamp"]), float(value)))
    series = {}
    for name, pairs in rows.items():
        pairs.sort(key=lambda tv: tv[0])
        a = np.array(pairs, dtype=float)
        series[name] = (a[:, 0], a[:, 1])
    events.sort(key=lambda e: e.t)
    return Signals(p, vehicle, series, units, events, chart, read_metadata(p))


# -- measures -----------------------------------------------------------------------------


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float) -> float:
    """The time after which ``y`` stays within ``target +- band`` to the end (t[0] if it always does,
    inf if it ends outside)."""
    out = np.nonzero(np.abs(np.asarray(y) - target) > band)[0]
    if out.size == 0:
        return float(t[0])
    if out[-1] == len(t) - 1:
        return math.inf
    return float(t[out[-1] + 1])


def lag(t: np.ndarray, reference: np.ndarray, follower: np.ndarray, max_lag: float = 0.5) -> float:
    """The delay (s) that best aligns ``follower`` with ``reference``: argmin over tau of the mean squared
    difference follower(t) - reference(t - tau), on the grid of t (uniform samples assumed)."""
    dt = float(np.median(np.diff(t)))
    best, best_k = math.inf, 0
    for k in range(int(max_lag / dt) + 1):
        a = follower[k:]
        b = reference[: len(reference) - k]
        err = float(np.mean((a - b) ** 2))
        if err < best:
            best, best_k = err, k
    return best_k * dt


# -- drawing -----------------------------------------------------------------------------


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise PlotError("plotting needs matplotlib: pip install 'matplotlib>=3.8'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _figure(rows: int, title: str) -> tuple[Any, list[Any]]:
    plt = _pyplot()
    fig, axes = plt.subplots(rows, 1, figsize=(8.0, max(3.6, 2.4 * rows + 0.6)), sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=11)
    return fig, [a[0] for a in axes]


def _save(fig: Any, path: Path) -> Path:
    plt = _pyplot()
    fig.axes[-1].set_xlabel("time (s)")
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _deg(x: np.ndarray) -> np.ndarray:
    return np.degrees(x)


def _need(sig: Signals, names: Iterable[str], what: str) -> None:
    missing = [n for n in names if n not in sig]
    if missing:
        raise PlotError(f"{sig.path} has no {', '.join(missing)}, which {what} needs; record a "
                        f"Searazor mission from missions/ with --record")


def mission_of(sig: Signals, mission_path: Path | None = None, registry: Any = None) -> tuple[Any, str]:
    """The mission behind a recording and where it came from: ``mission_path`` when given (checked as
    ``eaauvs validate`` checks it: MissionError), else the mission the recording holds (``mission_json``
    in its metadata), else (None, why not)."""
    from ._mission import Mission, load_mission

    if mission_path is not None:
        return load_mission(mission_path, registry), str(mission_path)
    text = sig.metadata.get("mission_json")
    if not text:
        return None, "the recording does not hold its mission"
    try:
        return Mission.model_validate_json(text), "the recording"
    except ValueError:
        return None, "the mission the recording holds is not one this version reads"


def faults_of(mission: Any) -> list[tuple[str, str, float, float | None]]:
    """The sensor faults a mission injects: (sensor, type, start s, end s or None)."""
    return [] if mission is None else [(f.sensor, f.type, f.start, f.end) for f in mission.vehicle.faults]


def chart_of(sig: Signals, mission: Any = None, registry: Any = None) -> dict[str, Any] | None:
    """What the plan view draws besides the track: the mission's chart (waypoints, region, limits,
    obstacles) from ``mission``, else the ``telemetry/chart`` the recording holds, else None."""
    if mission is not None:
        from ._chart import mission_chart

        return mission_chart(mission, registry).model_dump(exclude={"t"})
    return sig.chart


def plot_recording(sig: Signals, out: Path, chart: dict[str, Any] | None = None, title: str = "",
                   faults: Any = ()) -> list[Path]:
    """The overview, and the Searazor's detail figures where the recording has them; returns the files written.
    ``faults``: the mission's injected sensor faults, (sensor, type, start s, end s or None)."""
    from ._plot_overview import overview_figure

    if not any(n.startswith(("truth.", "actuator.", "setpoint.", "rep.")) for n in sig.series):
        raise PlotError(f"{sig.path} has no truth, actuator, setpoint or representation messages to plot")
    stem = sig.path.stem
    written = [_save_figure(overview_figure(sig, chart, title, faults), out / f"{stem}-overview.png")]
    details: list[tuple[str, str, list[tuple[str, str, Callable[[np.ndarray], np.ndarray]]]]] = []
    thr = [(n, label, _deg) for n, label in (("state.thruster_angle_rad", "thruster angle achieved (deg)"),
                                              ("actuator.thruster_angle_rad", "controller output (deg)"))
           if n in sig]
    details.append(("thruster", "thruster angle (deg)", thr))
    wheels = [(n, label, lambda v: v) for n, label in (("state.wheel_left_speed_rad_s", "left wheel (rad/s)"),
                                                       ("state.wheel_right_speed_rad_s", "right wheel (rad/s)"),
                                                       ("setpoint.wheel_left_speed", "left wheel setpoint (rad/s)"),
                                                       ("setpoint.wheel_right_speed",
                                                        "right wheel setpoint (rad/s)"))
              if n in sig]
    details.append(("wheels", "wheel speed (rad/s)", wheels))
    moments = [(n, n.removeprefix("state.").removesuffix("_nm").replace("_", " ") + " (N m)", lambda v: v)
               for n in sig.names("state.") if n.endswith("_moment_nm") and not n.startswith("state.wheel_")]
    details.append(("moments", "moment about y (N m)", moments))
    for name, ylabel, lines in details:
        if not lines:
            continue
        fig, (ax,) = _figure(1, f"{title or stem}: {name}")
        ax.set_label(name)
        for key, label, f in lines:
            t, v = sig.get(key)
            ax.plot(t, f(v), label=label, lw=1.2, ls="--" if key.startswith("setpoint.") else "-")
        ax.set_ylabel(ylabel)
        written.append(_save(fig, out / f"{stem}-{name}.png"))
    return written


def _save_figure(fig: Any, path: Path) -> Path:
    plt = _pyplot()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def _figure13(sig: Signals, out: Path) -> Path:
    _need(sig, ("state.theta_surface_rad", "state.thruster_angle_rad", "actuator.thruster_angle_rad"),
          "preset figure13")
    fig, (ax1, ax2) = _figure(2, "Figure 13: the attitude follows the predefined profile (paper sign)")
    t, th = sig.get("state.theta_surface_rad")
    ax1.plot(t, -_deg(th), label="theta (vehicle)", lw=1.5)
    if "setpoint.theta_surface" in sig:
        ts, sp = sig.get("setpoint.theta_surface")
        ax1.plot(ts, -_deg(sp), "--", label="theta profile (setpoint)", lw=1.0)
    target = float(sig.get("setpoint.theta_surface")[1][-1]) if "setpoint.theta_surface" in sig else float(th[-1])
    settle = settling_time(t, th, target, SETTLE_BAND * abs(target) or 1e-3)
    ax1.axvline(settle, color="0.5", lw=0.8, ls=":")
    ax1.annotate(f"within 2 % of {-math.degrees(target):.0f} deg from {settle:.2f} s", (settle, -_deg(target)),
                 textcoords="offset points", xytext=(5, 12), fontsize=8)
    ax1.set_ylabel("theta (deg)")
    tc, cmd = sig.get("actuator.thruster_angle_rad")
    ta, alpha = sig.get("state.thruster_angle_rad")
    ax2.step(tc, -_deg(cmd), where="post", label="controller output", lw=1.0)
    if len(ta) > 2 and len(tc) > 2:
        grid = ta[(ta >= tc[0]) & (ta <= tc[-1])]
        delay = lag(grid, np.interp(grid, tc, cmd), np.interp(grid, ta, alpha))
        ax2.annotate(f"servo lag {1000 * delay:.0f} ms", (0.01, 0.05), xycoords="axes fraction", fontsize=8)
    ax2.plot(ta, -_deg(alpha), label="thruster orientation (servo)", lw=1.5)
    ax2.axhline(0.0, color="k", lw=0.6)
    ax2.set_ylabel("thruster angle (deg)")
    return _save(fig, out / f"{sig.path.stem}-figure13.png")


def _figure14(sig: Signals, out: Path) -> Path:
    _need(sig, ("state.wheel_left_speed_rad_s", "state.wheel_right_speed_rad_s", "state.heading_surface_rad"),
          "preset figure14")
    fig, (ax1, ax2) = _figure(2, "Figure 14: steering by differential wheel motion, one PID per wheel")
    for side in ("left", "right"):
        t, w = sig.get(f"state.wheel_{side}_speed_rad_s")
        ax1.plot(t, w, label=f"{side} wheel", lw=1.5)
        if f"setpoint.wheel_{side}_speed" in sig:
            ts, sp = sig.get(f"setpoint.wheel_{side}_speed")
            ax1.plot(ts, sp, "--", lw=0.9, label=f"{side} wheel setpoint")
    ax1.set_ylabel("wheel speed (rad/s)")
    t, h = sig.get("state.heading_surface_rad")
    ax2.plot(t, h, label="heading on the hull", lw=1.5)
    ax2.axhline(0.6, color="0.5", lw=0.8, ls=":", label="paper: 0.6 rad (34 deg)")
    ax2.annotate(f"turned {h[-1]:.3f} rad ({math.degrees(h[-1]):.1f} deg)", (t[-1], h[-1]),
                 textcoords="offset points", xytext=(-150, -20), fontsize=8)
    ax2.set_ylabel("heading (rad)")
    return _save(fig, out / f"{sig.path.stem}-figure14.png")


def _figure15(sig: Signals, out: Path) -> Path:
    _need(sig, ("state.theta_surface_rad", "state.thruster_angle_rad", "state.disturbance_moment_nm"),
          "preset figure15")
    fig, (ax1, ax2, ax3) = _figure(3, "Figure 15: the attitude under wave disturbance moment (paper sign)")
    t, th = sig.get("state.theta_surface_rad")
    ax1.axhspan(*PAPER_BAND_DEG, color="tab:green", alpha=0.12, label="paper: [-28, -16] deg")
    ax1.plot(t, -_deg(th), label="theta", lw=1.3)
    ax1.axhline(PAPER_THETA_DEG, color="0.5", lw=0.8, ls=":", label="setpoint -23 deg")
    ax1.set_ylabel("theta (deg)")
    t, m = sig.get("state.disturbance_moment_nm")
    ax2.plot(t, -m, label="disturbance moment", lw=1.0, color="tab:red")
    ax2.set_ylabel("moment (N m)")
    t, a = sig.get("state.thruster_angle_rad")
    ax3.plot(t, -_deg(a), label="thruster orientation", lw=1.2, color="tab:purple")
    ax3.set_ylabel("thruster angle (deg)")
    return _save(fig, out / f"{sig.path.stem}-figure15.png")


def _figure16(sig: Signals, out: Path) -> Path:
    _need(sig, ("state.thruster_moment_nm", "state.wheels_moment_nm", "state.disturbance_moment_nm"),
          "preset figure16")
    fig, (ax,) = _figure(1, "Figure 16: balancing moments of thruster and wheels against the disturbance "
                            "(paper sign)")
    for key, label, color in (("state.disturbance_moment_nm", "disturbance", "tab:red"),
                              ("state.thruster_moment_nm", "thruster", "tab:purple"),
                              ("state.wheels_moment_nm", "wheels", "tab:green")):
        t, m = sig.get(key)
        ax.plot(t, -m, label=f"{label} (std {np.std(m):.2f} N m)", lw=1.2, color=color)
    ax.set_ylabel("moment about the wheel axis (N m)")
    return _save(fig, out / f"{sig.path.stem}-figure16.png")


PRESETS: dict[str, Callable[[Signals, Path], Path]] = {
    "figure13": _figure13, "figure14": _figure14, "figure15": _figure15, "figure16": _figure16,
}


def plot_preset(sig: Signals, name: str, out: Path) -> Path:
    """Draw preset ``name`` (one of :data:`PRESETS`) into ``out``; returns the file written."""
    try:
        draw = PRESETS[name]
    except KeyError:
        raise PlotError(f"there is no preset {name!r}; the presets are: {', '.join(PRESETS)}") from None
    return draw(sig, out)


def prepare_output(out: Path) -> Path:
    """The output directory, created if needed (PlotError when it cannot be)."""
    if out.exists() and not out.is_dir():
        raise PlotError(f"-o {out} is a file; give a directory for the figures")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlotError(f"cannot create the output directory {out}: {exc.strerror}") from exc
    return out
