"""Behaviours of the Searazor on a hull: attitude, differential steering, seam following by camera or by sonar.

They propose the setpoints of the ``searazor-attitude`` and ``searazor-wheels``
action agents: ``theta_surface`` (rad, the chassis-to-hull angle, nose off the
hull positive), ``hull_speed`` (m/s along the hull) and ``turn_rate`` (rad/s,
positive turning right, i.e. clockwise seen from the water). They read
``hull_attitude`` (``theta_surface``, ``heading`` on the hull: 0 up the slope,
positive to the right), ``odometry`` (``distance``, the odometer, m) and
``hull_edges`` (the camera's lines, pixels) or ``range`` (the hull-range sonar).

Seam following from the image. The camera looks ahead and down onto the hull
(45 deg below the chassis axis on the Searazor, less by the chassis' lift
theta_surface, which the geometry takes from ``hull_attitude``) with the
image's x to starboard, so a seam along
the direction of travel is a near-vertical line converging to the vanishing
point of the chassis axis. Through the camera's geometry each line gives the
seam's heading error psi_e (rad, > 0: the seam runs to the right of the
chassis axis) and its lateral error e at the wheel axis (m, > 0: the seam
lies to the right) -- see :func:`seam_geometry`. The law is

    turn_rate = k_offset e + k_heading psi_e        (saturated)

For a crawler at speed v this gives the lateral error
e'' + k_heading e' + v k_offset e = 0, critically damped at
k_offset = k_heading^2 / (4 v): with the defaults (0.5 1/s, 0.6 rad/(s m))
and 0.1 m/s, a 4 s time constant. While it follows, it remembers the seam's
direction on the hull (the hull heading, low-pass filtered), which the sonar
fallback then holds.

Sonar fallback. ``follow-hull-range`` keeps to the hull by its range sonar
(eligible while the hull range is valid: a chassis detached from the hull
has no business following anything) and holds the last seam heading learned
by ``follow-seam`` (or its own ``heading_deg``), by dead reckoning on the IMU
heading and the odometer: the seam goes straight, so does the crawler.
Both complete at the same odometer reading (``until_distance``), so the seam
is finished whichever one runs at the end.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import Params
from eaauvs import RUNNING, Behaviour, Dwell, PredictionSpec, Status

__all__ = ["ClimbToAttitude", "SteerDifferential", "FollowSeam", "FollowHullRange", "seam_geometry"]

SEAM_HEADING = "seam_heading"  # in the task's shared dict: the seam heading learned by follow-seam (rad)


def _hull_heading(ctx) -> float | None:
    return ctx.value("hull_attitude", "heading")


def _odometer(ctx) -> float | None:
    return ctx.value("odometry", "distance")


class ClimbParams(Params):
    theta_surface_deg: float = Field(ge=-60.0, le=60.0, description="deg, chassis to hull; the paper's theta "
                                     "with the sign flipped (its -23 deg is +23 here)")
    hull_speed: float | None = Field(None, ge=-0.5, le=0.5, description="m/s while climbing; none proposes none")
    tolerance_deg: PositiveFloat = Field(2.0, description="deg")
    complete_after: NonNegativeFloat | None = Field(None, description="s within tolerance before it completes; "
                                                    "none: hold for ever")


class ClimbToAttitude(Behaviour):
    """Brings the chassis to a theta_surface through the vectored thruster, and holds it."""

    Params = ClimbParams
    uses = {"hull_attitude": 1.0}
    proposes = ("theta_surface", "hull_speed")

    def start(self) -> None:
        self.dwell = Dwell()

    @property
    def can_complete(self) -> bool:
        return self.params.complete_after is not None

    def propose(self) -> dict[str, float]:
        p: ClimbParams = self.params
        out = {"theta_surface": math.radians(p.theta_surface_deg)}
        if p.hull_speed is not None:
            out["hull_speed"] = p.hull_speed
        return out

    def predict(self, horizon: float) -> list[PredictionSpec]:
        rep = self.ctx.best("hull_attitude")
        if rep is None:
            return []
        th, rate = rep.value.get("theta_surface"), rep.value.get("theta_surface_rate")
        if not isinstance(th, (int, float)) or not isinstance(rate, (int, float)):
            return []
        return [PredictionSpec("hull_attitude", "theta_surface", float(th) + float(rate) * horizon,
                               self.ctx.now() + horizon, math.radians(4.0) + abs(float(rate)) * horizon)]

    def status(self) -> Status:
        p: ClimbParams = self.params
        if p.complete_after is None:
            return RUNNING
        th = self.ctx.value("hull_attitude", "theta_surface")
        within = th is not None and abs(math.degrees(th) - p.theta_surface_deg) <= p.tolerance_deg
        if self.dwell.held(self.ctx.now(), within) >= p.complete_after and th is not None and within:
            return Status("completed", f"theta_surface {math.degrees(th):.1f} deg for {p.complete_after:g} s")
        return RUNNING


class SteerParams(Params):
    turn_deg: float = Field(ge=-180.0, le=180.0, description="deg of hull-heading change, positive to the right")
    hull_speed: float = Field(0.1, ge=0.0, le=0.5, description="m/s")
    turn_rate: PositiveFloat = Field(0.3, le=2.0, description="rad/s, the largest proposed")
    gain: PositiveFloat = Field(1.5, description="1/s, turn rate per rad of heading still to turn")
    tolerance_deg: PositiveFloat = Field(2.0, description="deg")


class SteerDifferential(Behaviour):
    """Turns by ``turn_deg`` on the hull with the two wheels at different speeds, then completes."""

    Params = SteerParams
    uses = {"hull_attitude": 1.0, "odometry": 0.5}
    proposes = ("hull_speed", "turn_rate")

    def start(self) -> None:
        h = _hull_heading(self.ctx)
        self.target = None if h is None else h + math.radians(self.params.turn_deg)

    def propose(self) -> dict[str, float]:
        p: SteerParams = self.params
        h = _hull_heading(self.ctx)
        if h is None:
            return {"hull_speed": 0.0, "turn_rate": 0.0}
        if self.target is None:
            self.target = h + math.radians(p.turn_deg)
        err = math.remainder(self.target - h, math.tau)
        return {"hull_speed": p.hull_speed, "turn_rate": max(-p.turn_rate, min(p.turn_rate, p.gain * err))}

    def status(self) -> Status:
        h = _hull_heading(self.ctx)
        if h is None or self.target is None:
            return RUNNING
        err = math.remainder(self.target - h, math.tau)
        if abs(err) <= math.radians(self.params.tolerance_deg):
            return Status("completed", f"turned to hull heading {math.degrees(h):.1f} deg")
        return RUNNING


def seam_geometry(value: dict[str, Any], cam: "CameraGeometry", max_tilt: float) -> tuple[float, float] | None:
    """(lateral error at the axle, m; heading error, rad) of the seam among the lines of a hull_edges value.

    With the optical axis at ``tilt`` to the plate, the image of a direction on the plate at angle psi_e
    from the chassis axis (> 0 to the right) has its vanishing point on the row cy - f tan(tilt), at
    x = cx + f tan(psi_e) / cos(tilt); a point of the plate at lateral offset e on the row of the
    principal ray's foot is seen at x = cx + f e sin(tilt) / h, h the camera's height over the plate.
    Of the lines, the one nearest the chassis axis (small |e|, small |psi_e|) within ``max_tilt`` is the
    seam. None when no line qualifies.
    """
    lines = value.get("lines")
    if not isinstance(lines, list):
        return None
    w, hgt = cam.width_px, cam.height_px
    cx, cy = 0.5 * w, 0.5 * hgt
    f = 0.5 * w / math.tan(0.5 * cam.hfov)
    st, ct = math.sin(cam.tilt), math.cos(cam.tilt)
    if st < 0.05 or ct < 0.05:
        return None  # the optical axis (nearly) along the plate or normal to it: no usable geometry
    y_vp = cy - f * st / ct
    best: tuple[float, float, float] | None = None
    for line in lines:
        if not (isinstance(line, list) and len(line) == 4 and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in line)):
            continue  # a malformed line is no line
        x1, y1, x2, y2 = (float(c) for c in line)
        if abs(y2 - y1) <= 1.0:
            continue
        slope = (x2 - x1) / (y2 - y1)  # dx per dy
        x_vp = x1 + slope * (y_vp - y1)
        psi_e = math.atan((x_vp - cx) * ct / f)
        if abs(psi_e) > max_tilt:
            continue
        x_c = x1 + slope * (cy - y1)
        e_look = (x_c - cx) * cam.height_m / (f * st)
        lookahead = cam.forward_m + cam.height_m * ct / st
        e_axle = e_look - lookahead * math.sin(psi_e)
        cost = abs(e_axle) + 0.3 * abs(psi_e)
        if best is None or cost < best[0]:
            best = (cost, e_axle, psi_e)
    return None if best is None else (best[1], best[2])


class CameraGeometry:
    """The hull camera over the plate: image size, field of view, tilt to the plate (rad), height (m) and
    forward offset of the camera from the wheel axis along the plate (m)."""

    def __init__(self, width_px: float, height_px: float, hfov_deg: float, tilt_deg: float, height_m: float,
                 forward_m: float) -> None:
        self.width_px, self.height_px = width_px, height_px
        self.hfov, self.tilt = math.radians(hfov_deg), math.radians(tilt_deg)
        self.height_m, self.forward_m = height_m, forward_m

    @classmethod
    def on_chassis(cls, width_px: float, height_px: float, hfov_deg: float, down_deg: float,
                   position_body: tuple[float, float, float], axle_height: float,
                   theta_surface: float) -> "CameraGeometry":
        """The camera at ``position_body`` (m, from the wheel axis), looking ``down_deg`` below the chassis
        axis, with the chassis lifted by ``theta_surface`` (rad) about the wheel axis at ``axle_height``."""
        st, ct = math.sin(theta_surface), math.cos(theta_surface)
        x, _, z = position_body
        height = axle_height + x * st - z * ct  # the outward normal in the body is (sin th, 0, -cos th)
        forward = x * ct + z * st
        return cls(width_px, height_px, hfov_deg, down_deg - math.degrees(theta_surface), height, forward)


class FollowSeamParams(Params):
    hull_speed: float = Field(0.1, ge=0.0, le=0.5, description="m/s along the seam")
    until_distance: PositiveFloat = Field(description="m on the odometer at which the seam is finished")
    k_heading: NonNegativeFloat = Field(0.5, description="rad/s of turn per rad of heading error (1/s)")
    k_offset: NonNegativeFloat = Field(0.6, description="rad/s of turn per m of lateral error; critical damping "
                                       "with k_heading is k_heading^2 / (4 hull_speed)")
    max_turn_rate: PositiveFloat = Field(0.3, description="rad/s")
    max_angle_deg: PositiveFloat = Field(35.0, description="deg; a line further off the chassis axis is not the seam")
    image_width_px: PositiveFloat = Field(320.0, description="px, the camera's image")
    image_height_px: PositiveFloat = Field(240.0, description="px")
    hfov_deg: PositiveFloat = Field(70.0, description="deg, the camera's horizontal field of view")
    camera_down_deg: PositiveFloat = Field(45.0, lt=90.0, description="deg of the optical axis below the chassis "
                                           "axis (the Searazor's camera looks along body (1, 0, 1))")
    camera_position_m: tuple[float, float, float] = Field((0.2, 0.0, -0.12), description="m, body frame, from "
                                                          "the wheel axis (the Searazor's camera)")
    axle_height_m: PositiveFloat = Field(0.048, description="m of the wheel axis over the hull: the wheel radius")
    heading_filter_s: PositiveFloat = Field(2.0, description="s, the low-pass of the learned seam heading")


class FollowSeam(Behaviour):
    """Follows a weld seam or butt seen by the camera (hull_edges) to an odometer reading."""

    Params = FollowSeamParams
    uses = {"hull_edges": 1.0, "hull_attitude": 0.2, "odometry": 0.2}
    proposes = ("hull_speed", "turn_rate")

    def start(self) -> None:
        self.turn = 0.0
        self.lateral_error: float | None = None
        self.last_t: float | None = None

    def propose(self) -> dict[str, float]:
        p: FollowSeamParams = self.params
        rep = self.ctx.best("hull_edges")
        theta = self.ctx.value("hull_attitude", "theta_surface") or 0.0
        camera = CameraGeometry.on_chassis(p.image_width_px, p.image_height_px, p.hfov_deg, p.camera_down_deg,
                                           p.camera_position_m, p.axle_height_m, theta)
        seam = None if rep is None else seam_geometry(rep.value, camera, math.radians(p.max_angle_deg))
        if seam is None:
            self.turn = 0.0  # no seam in this frame: go straight on the last heading
        else:
            offset, angle = seam
            self.lateral_error = offset
            self.turn = max(-p.max_turn_rate, min(p.max_turn_rate, p.k_offset * offset + p.k_heading * angle))
            self._learn(angle)
        return {"hull_speed": p.hull_speed, "turn_rate": self.turn}

    def _learn(self, angle: float) -> None:
        h = _hull_heading(self.ctx)
        now = self.ctx.now()
        if h is None:
            return
        seam_heading = h + angle
        if not math.isfinite(seam_heading):
            return
        dt = now - self.last_t if self.last_t is not None else None
        self.last_t = now
        shared = self.ctx.shared
        old = shared.get(SEAM_HEADING)
        if old is None or dt is None:
            shared[SEAM_HEADING] = seam_heading
        else:
            a = min(1.0, dt / self.params.heading_filter_s)
            shared[SEAM_HEADING] = old + a * math.remainder(seam_heading - old, math.tau)

    def predict(self, horizon: float) -> list[PredictionSpec]:
        h = _hull_heading(self.ctx)
        if h is None:
            return []
        return [PredictionSpec("hull_attitude", "heading", math.remainder(h + self.turn * horizon, math.tau),
                               self.ctx.now() + horizon, math.radians(8.0) + 0.5 * abs(self.turn) * horizon)]

    def status(self) -> Status:
        d = _odometer(self.ctx)
        if d is not None and d >= self.params.until_distance:
            return Status("completed", f"seam finished at {d:.2f} m on the odometer")
        return RUNNING


class FollowRangeParams(Params):
    hull_speed: float = Field(0.1, ge=0.0, le=0.5, description="m/s")
    until_distance: PositiveFloat = Field(description="m on the odometer at which the seam is finished")
    heading_deg: float | None = Field(None, ge=-360.0, le=360.0, description="deg on the hull; none: the seam "
                                      "heading learned by follow-seam in this task, else the heading at activation")
    gain: PositiveFloat = Field(1.0, description="1/s, turn rate per rad of heading error")
    max_turn_rate: PositiveFloat = Field(0.2, description="rad/s")
    max_range_m: PositiveFloat = Field(0.3, description="m; a longer hull range means off the hull: it fails")


class FollowHullRange(Behaviour):
    """The fallback of seam following: holds the seam's heading on odometry and IMU while the sonar sees the hull."""

    Params = FollowRangeParams
    uses = {"range": 0.6, "hull_attitude": 0.3, "odometry": 0.3}
    proposes = ("hull_speed", "turn_rate")

    def start(self) -> None:
        p: FollowRangeParams = self.params
        if p.heading_deg is not None:
            self.heading: float | None = math.radians(p.heading_deg)
        else:
            self.heading = self.ctx.shared.get(SEAM_HEADING, _hull_heading(self.ctx))
        self.turn = 0.0

    def propose(self) -> dict[str, float]:
        p: FollowRangeParams = self.params
        h = _hull_heading(self.ctx)
        if self.heading is None:
            self.heading = h
        if h is None or self.heading is None:
            self.turn = 0.0
        else:
            err = math.remainder(self.heading - h, math.tau)
            self.turn = max(-p.max_turn_rate, min(p.max_turn_rate, p.gain * err))
        return {"hull_speed": p.hull_speed, "turn_rate": self.turn}

    def predict(self, horizon: float) -> list[PredictionSpec]:
        h = _hull_heading(self.ctx)
        if h is None:
            return []
        return [PredictionSpec("hull_attitude", "heading", math.remainder(h + self.turn * horizon, math.tau),
                               self.ctx.now() + horizon, math.radians(8.0))]

    def status(self) -> Status:
        p: FollowRangeParams = self.params
        r = self.ctx.value("range", "range")
        if r is not None and r > p.max_range_m:
            return Status("failed", f"hull range {r:.2f} m > {p.max_range_m:g} m: not on the hull")
        d = _odometer(self.ctx)
        if d is not None and d >= p.until_distance:
            return Status("completed", f"seam finished at {d:.2f} m on the odometer (by sonar and odometry)")
        return RUNNING
