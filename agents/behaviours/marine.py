"""Behaviours of free-swimming vehicles (the torpedo, the OpenROV): depth, heading, waypoints, surveys, surfacing,
station keeping.

They propose setpoints (``depth`` m, ``heading`` rad, ``speed`` m/s,
``north``/``east`` m) for the action agents (``torpedo-autopilot``,
``rov-autopilot``), from the representations ``depth``, ``heading``,
``attitude`` and ``navigation``. Where a kind may be missing, they fall back
in a stated order (depth: ``depth``, then the navigation estimate's ``z``;
heading: ``heading``, then ``attitude``, then ``navigation``), which is what
lets a torpedo surface "on the remaining estimate" when its pressure sensor is
invalidated.

Path following is Fossen's integral line-of-sight guidance (ILOS, Fossen 2021,
section 12.4): for the segment from p_k to p_k+1 with path angle pi_p and
cross-track error e,

    psi_d = pi_p - atan((e + kappa e_i) / Delta),
    de_i/dt = Delta e / (Delta^2 + (e + kappa e_i)^2),

so a steady current is crabbed into instead of leaving a cross-track offset.
A waypoint is reached within ``capture_radius`` or when the along-track
distance passes it (as MOOS-IvP's ``waypoint`` behaviour, its ``slip_radius``).
"""

from __future__ import annotations

import math
from typing import Sequence

from pydantic import Field, NonNegativeFloat, PositiveFloat, field_validator

from eaauvs import Params
from eaauvs import RUNNING, Behaviour, Dwell, PredictionSpec, Status
from eaauvs.preflight import Target

__all__ = ["HoldDepth", "HoldHeading", "GoToWaypoint", "Waypoints", "Lawnmower", "Surface", "StationKeep",
           "depth_estimate", "heading_estimate", "position_estimate", "lawnmower_points"]


# -- estimates with their fallbacks ---------------------------------------------------------


def depth_estimate(ctx) -> tuple[float, str] | None:
    d = ctx.value("depth", "depth")
    if d is not None:
        return d, "depth"
    z = ctx.value("navigation", "z")
    return (z, "navigation") if z is not None else None


def heading_estimate(ctx) -> float | None:
    for kind, fld in (("heading", "heading"), ("attitude", "psi"), ("navigation", "psi")):
        v = ctx.value(kind, fld)
        if v is not None:
            return v
    return None


def position_estimate(ctx) -> tuple[float, float] | None:
    rep = ctx.best("navigation")
    if rep is None:
        return None
    x, y = rep.value.get("x"), rep.value.get("y")
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (x, y)):
        return float(x), float(y)  # type: ignore[arg-type]
    return None


# -- depth and heading ------------------------------------------------------------------------


class HoldDepthParams(Params):
    depth: float = Field(ge=0.0, description="m")
    tolerance: PositiveFloat = Field(0.5, description="m; within it the depth counts as reached")
    complete_after: NonNegativeFloat | None = Field(
        None, description="s within tolerance after which the behaviour completes (a dive); none: hold forever")


class HoldDepth(Behaviour):
    """Holds a depth (m). With ``complete_after`` it is a dive or climb that completes once settled."""

    Params = HoldDepthParams
    uses = {"depth": 1.0, "navigation": 0.3}
    proposes = ("depth",)

    @classmethod
    def preflight_targets(cls, params: HoldDepthParams) -> list[Target]:
        return [Target(("depth",), depth=params.depth, what="the depth target")]

    def start(self) -> None:
        self.dwell = Dwell()

    @property
    def can_complete(self) -> bool:
        return self.params.complete_after is not None

    def propose(self) -> dict[str, float]:
        return {"depth": self.params.depth}

    def predict(self, horizon: float) -> list[PredictionSpec]:
        rep = self.ctx.best("depth")
        if rep is None:
            return []
        d, rate = rep.value.get("depth"), rep.value.get("rate")
        if not isinstance(d, (int, float)):
            return []
        rate = float(rate) if isinstance(rate, (int, float)) else 0.0
        return [PredictionSpec("depth", "depth", float(d) + rate * horizon, self.ctx.now() + horizon,
                               tolerance=max(0.3, 0.5 * abs(rate) * horizon + 0.2))]

    def status(self) -> Status:
        p: HoldDepthParams = self.params
        if p.complete_after is None:
            return RUNNING
        est = depth_estimate(self.ctx)
        within = est is not None and abs(est[0] - p.depth) <= p.tolerance
        if self.dwell.held(self.ctx.now(), within) >= p.complete_after and est is not None and within:
            return Status("completed", f"at {est[0]:.2f} m for {p.complete_after:g} s (target {p.depth:g} m)")
        return RUNNING


class HoldHeadingParams(Params):
    heading_deg: float = Field(ge=-360.0, le=360.0, description="deg from north")
    speed: float | None = Field(None, ge=0.0, description="m/s; none proposes no speed")


class HoldHeading(Behaviour):
    """Holds a heading (deg) and, optionally, a speed (m/s)."""

    Params = HoldHeadingParams
    uses = {"heading": 1.0, "attitude": 0.3}
    proposes = ("heading", "speed")

    def propose(self) -> dict[str, float]:
        p: HoldHeadingParams = self.params
        out = {"heading": math.remainder(math.radians(p.heading_deg), math.tau)}
        if p.speed is not None:
            out["speed"] = p.speed
        return out


# -- waypoints -----------------------------------------------------------------------------


class WaypointsParams(Params):
    points: list[tuple[float, float]] = Field(min_length=1, description="[north, east] m, in order")
    speed: PositiveFloat = Field(1.5, description="m/s")
    capture_radius: PositiveFloat = Field(5.0, description="m")
    lookahead: PositiveFloat = Field(10.0, description="m, Delta of the line-of-sight law")
    kappa: NonNegativeFloat = Field(0.5, description="integral gain of ILOS; 0 for plain LOS")
    start_from_here: bool = Field(True, description="the first segment starts where the vehicle is")

    @field_validator("points")
    @classmethod
    def _finite(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        if not all(math.isfinite(a) and math.isfinite(b) for a, b in v):
            raise ValueError("waypoints must be finite numbers (m)")
        return v


class Waypoints(Behaviour):
    """Follows the straight segments between waypoints with integral LOS guidance; completes at the last."""

    Params = WaypointsParams
    uses = {"navigation": 1.0, "heading": 0.3}
    proposes = ("heading", "speed")

    @classmethod
    def preflight_targets(cls, params: WaypointsParams) -> list[Target]:
        n = len(params.points)
        return [Target(("points", k), position=(float(p[0]), float(p[1])), what=f"waypoint {k + 1} of {n}")
                for k, p in enumerate(params.points)]

    @classmethod
    def chart(cls, params: WaypointsParams) -> list[tuple[float, float]]:
        return [(float(n), float(e)) for n, e in params.points]

    def waypoints(self) -> list[tuple[float, float]]:
        return type(self).chart(self.params)

    def start(self) -> None:
        self.points = self.waypoints()
        here = position_estimate(self.ctx)
        # the first segment starts here, or (start_from_here: false, or no position yet) on the first point's
        # own line: previous = the first point, reached by the capture radius
        self.previous = here if (self.params.start_from_here and here is not None) else self.points[0]
        self.index = 0
        self.e_int = 0.0
        self.last_t: float | None = None
        self.reached: list[float] = []

    def _advance(self, pos: tuple[float, float]) -> None:
        p: WaypointsParams = self.params
        while self.index < len(self.points):
            a, b = self.previous, self.points[self.index]
            dn, de = b[0] - a[0], b[1] - a[1]
            length = math.hypot(dn, de)
            # passing a waypoint along the track counts only on a real segment: a zero-length first segment
            # (starting at the waypoint's own position) is reached by the capture radius alone
            passed = length > 1e-6 and ((pos[0] - a[0]) * dn + (pos[1] - a[1]) * de) / length >= length
            if math.hypot(b[0] - pos[0], b[1] - pos[1]) <= p.capture_radius or passed:
                self.reached.append(self.ctx.now())
                self.ctx.event("behaviour.waypoint", f"waypoint {self.index + 1} of {len(self.points)} "
                               f"({b[0]:g}, {b[1]:g}) reached", "info", index=self.index, north=b[0], east=b[1])
                self.previous = b
                self.index += 1
                self.e_int = 0.0
            else:
                return

    def propose(self) -> dict[str, float]:
        p: WaypointsParams = self.params
        pos = position_estimate(self.ctx)
        if pos is None:
            return {}
        self._advance(pos)
        if self.index >= len(self.points):
            return {}
        a, b = self.previous, self.points[self.index]
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-6:  # no segment yet: head straight for the point
            return {"heading": math.atan2(b[1] - pos[1], b[0] - pos[0]), "speed": p.speed}
        pi_p = math.atan2(b[1] - a[1], b[0] - a[0])
        e = -(pos[0] - a[0]) * math.sin(pi_p) + (pos[1] - a[1]) * math.cos(pi_p)
        now = self.ctx.now()
        dt = now - self.last_t if self.last_t is not None else 0.0
        self.last_t = now
        k = p.kappa
        if k > 0 and dt > 0:
            self.e_int += dt * p.lookahead * e / (p.lookahead ** 2 + (e + k * self.e_int) ** 2)
        psi_d = pi_p - math.atan((e + k * self.e_int) / p.lookahead)
        return {"heading": math.remainder(psi_d, math.tau), "speed": p.speed}

    def predict(self, horizon: float) -> list[PredictionSpec]:
        rep = self.ctx.best("navigation")
        psi = heading_estimate(self.ctx)
        if rep is None or psi is None:
            return []
        v = rep.value
        try:
            x, y, u = float(v["x"]), float(v["y"]), float(v["u"])  # type: ignore[arg-type]
        except (KeyError, TypeError, ValueError):
            return []
        t_for = self.ctx.now() + horizon
        tol = 1.0 + 0.5 * horizon
        return [PredictionSpec("navigation", "x", x + u * math.cos(psi) * horizon, t_for, tol),
                PredictionSpec("navigation", "y", y + u * math.sin(psi) * horizon, t_for, tol)]

    def status(self) -> Status:
        if self.index >= len(self.points):
            return Status("completed", f"all {len(self.points)} waypoints reached")
        return RUNNING


class GoToWaypointParams(Params):
    point: tuple[float, float] = Field(description="[north, east] m")
    speed: PositiveFloat = Field(1.5, description="m/s")
    capture_radius: PositiveFloat = Field(5.0, description="m")
    lookahead: PositiveFloat = Field(10.0, description="m")
    kappa: NonNegativeFloat = Field(0.5)
    start_from_here: bool = Field(True, description="the segment starts where the vehicle is")


class GoToWaypoint(Waypoints):
    """Goes to one waypoint along the straight line from where it starts (ILOS); completes there."""

    Params = GoToWaypointParams  # type: ignore[assignment]

    @classmethod
    def preflight_targets(cls, params: GoToWaypointParams) -> list[Target]:  # type: ignore[override]
        return [Target(("point",), position=(float(params.point[0]), float(params.point[1])), what="the waypoint")]

    @classmethod
    def chart(cls, params: GoToWaypointParams) -> list[tuple[float, float]]:  # type: ignore[override]
        return [(float(params.point[0]), float(params.point[1]))]


class LawnmowerParams(Params):
    origin: tuple[float, float] = Field(description="[north, east] m, the first corner")
    length: PositiveFloat = Field(description="m, along each lane")
    width: PositiveFloat = Field(description="m, across the lanes")
    spacing: PositiveFloat = Field(description="m between lanes")
    heading_deg: float = Field(0.0, ge=-360.0, le=360.0, description="deg from north, the direction of the first lane")
    turn: str = Field("starboard", pattern="^(port|starboard)$", description="side of the first lane the next ones lie")
    speed: PositiveFloat = Field(1.5, description="m/s")
    capture_radius: PositiveFloat = Field(5.0, description="m")
    lookahead: PositiveFloat = Field(10.0, description="m")
    kappa: NonNegativeFloat = Field(0.5)
    start_from_here: bool = True


def lawnmower_points(origin: Sequence[float], length: float, width: float, spacing: float, heading: float,
                     starboard: bool = True) -> list[tuple[float, float]]:
    """Corners of a boustrophedon survey: lanes of ``length`` along ``heading`` (rad), ``spacing`` apart."""
    n_lanes = int(math.floor(width / spacing + 1e-9)) + 1
    along = (math.cos(heading), math.sin(heading))
    side = 1.0 if starboard else -1.0
    across = (-math.sin(heading) * side, math.cos(heading) * side)
    pts: list[tuple[float, float]] = []
    for i in range(n_lanes):
        off = i * spacing
        start = (origin[0] + across[0] * off, origin[1] + across[1] * off)
        end = (start[0] + along[0] * length, start[1] + along[1] * length)
        pts += [start, end] if i % 2 == 0 else [end, start]
    return pts


class Lawnmower(Waypoints):
    """A lawnmower (boustrophedon) survey of a rectangle, lanes ``spacing`` apart; completes after the last lane."""

    Params = LawnmowerParams  # type: ignore[assignment]

    @classmethod
    def preflight_targets(cls, params: LawnmowerParams) -> list[Target]:  # type: ignore[override]
        p = params
        corners = lawnmower_points(p.origin, p.length, p.width, p.spacing, math.radians(p.heading_deg),
                                   p.turn == "starboard")
        return [Target(("origin",), position=c, what=f"the lawnmower's corner {k + 1} of {len(corners)}")
                for k, c in enumerate(corners)]

    @classmethod
    def chart(cls, params: LawnmowerParams) -> list[tuple[float, float]]:  # type: ignore[override]
        p = params
        return lawnmower_points(p.origin, p.length, p.width, p.spacing, math.radians(p.heading_deg),
                                p.turn == "starboard")


# -- surfacing -----------------------------------------------------------------------------


class SurfaceParams(Params):
    speed: float | None = Field(1.0, ge=0.0, description="m/s; a torpedo needs way on to fly up; none for a ROV")
    surfaced_depth: PositiveFloat = Field(0.5, description="m; shallower counts as surfaced")
    settle: NonNegativeFloat = Field(3.0, description="s shallower than surfaced_depth before it completes")
    max_time: PositiveFloat = Field(300.0, description="s; with no depth estimate at all it completes after this")


class Surface(Behaviour):
    """Goes to the surface on whatever depth estimate remains, holding the heading it had."""

    Params = SurfaceParams
    uses = {"depth": 0.5, "navigation": 0.5}
    proposes = ("depth", "heading", "speed")
    min_score = 0.0  # surfacing must be possible blind: with no depth estimate it still goes up

    def start(self) -> None:
        self.heading = heading_estimate(self.ctx)
        self.shallow = Dwell()

    def propose(self) -> dict[str, float]:
        p: SurfaceParams = self.params
        out = {"depth": 0.0}
        if self.heading is None:
            self.heading = heading_estimate(self.ctx)
        if self.heading is not None:
            out["heading"] = self.heading
        if p.speed is not None:
            out["speed"] = p.speed
        return out

    def status(self) -> Status:
        p: SurfaceParams = self.params
        now = self.ctx.now()
        est = depth_estimate(self.ctx)
        if est is None:
            if self.ctx.elapsed >= p.max_time:
                return Status("completed", f"no depth estimate; {p.max_time:g} s of ascent elapsed")
            return RUNNING
        if self.shallow.held(now, est[0] <= p.surfaced_depth) >= p.settle and est[0] <= p.surfaced_depth:
            return Status("completed", f"at {est[0]:.2f} m by the {est[1]} estimate")
        return RUNNING


# -- station keeping -------------------------------------------------------------------------------


class StationKeepParams(Params):
    position: tuple[float, float] | None = Field(None, description="[north, east] m; none: where it is activated")
    depth: float | None = Field(None, ge=0.0, description="m; none: the depth at activation")


class StationKeep(Behaviour):
    """Holds a position (north, east) and depth against the current; the ROV autopilot's position mode does the rest."""

    Params = StationKeepParams
    uses = {"navigation": 1.0, "depth": 0.5}
    proposes = ("north", "east", "depth")

    @classmethod
    def preflight_targets(cls, params: StationKeepParams) -> list[Target]:
        out = []
        if params.position is not None:
            out.append(Target(("position",), position=(float(params.position[0]), float(params.position[1])),
                              what="the station"))
        if params.depth is not None:
            out.append(Target(("depth",), depth=params.depth, what="the station's depth"))
        return out

    @classmethod
    def chart(cls, params: StationKeepParams) -> list[tuple[float, float]]:
        return [] if params.position is None else [(float(params.position[0]), float(params.position[1]))]

    def start(self) -> None:
        p: StationKeepParams = self.params
        self.target = p.position if p.position is not None else position_estimate(self.ctx)
        est = depth_estimate(self.ctx)
        self.depth = p.depth if p.depth is not None else (est[0] if est is not None else None)

    def propose(self) -> dict[str, float]:
        if self.target is None:
            self.start()
        out: dict[str, float] = {}
        if self.target is not None:
            out["north"], out["east"] = float(self.target[0]), float(self.target[1])
        if self.depth is not None:
            out["depth"] = float(self.depth)
        return out

    def predict(self, horizon: float) -> list[PredictionSpec]:
        pos = position_estimate(self.ctx)
        if pos is None or self.target is None:
            return []
        t_for = self.ctx.now() + horizon
        return [PredictionSpec("navigation", "x", pos[0], t_for, 1.0 + horizon),
                PredictionSpec("navigation", "y", pos[1], t_for, 1.0 + horizon)]
