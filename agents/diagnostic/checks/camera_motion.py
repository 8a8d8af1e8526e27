"""The camera's image motion against the vehicle's own (seed 001: "the consistency between the movement of the
robot underwater and the temporal coherence of the performances"): the dominant line's rotation from frame to
frame against the rotation the gyro predicts (with the plane's foreshortening, ``camera_surface_normal_body``,
and the line's pivot about its vanishing point as the vehicle translates), and lines frozen while the vehicle
moves: ``camera.motion_inconsistent``, which invalidates ``hull_edges``; partial evidence lowers its trust.

:class:`CameraMotionCheck` is the geometry, frame to frame; :class:`ImageMotionCheck` is the check the agent
runs: it feeds it each ``hull_edges`` sample with the vehicle's motion and the camera's mount, and drives the
alarm.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from eaauvs import Cusum, Representation

from ..alarm import Alarm, Target
from ..geometry import Vec3, quaternion_of_axis, rotation_from_quaternion, unit
from ..own_motion import OwnMotion
from ..params import DiagnosticParams
from ..texts import explain_motion
from ..values import clipped, extract
from .base import Check, Evidence, Findings

__all__ = ["CameraMotionCheck", "ImageMotionCheck", "RATE_MAX_AGE"]

RATE_MAX_AGE = 0.5  # s: an older angular rate or speed does not describe the vehicle at a frame


class CameraMotionCheck:
    """The lines in the image against the vehicle's own motion (seed 001: "the consistency between the
    movement of the robot underwater and the temporal coherence of the performances").

    Geometry (pinhole, focal f px, principal point c; camera x right, y down, z the optical axis a; R_bc
    from the frames' mount). The camera films a plane of unit normal k pointing away from it (body frame;
    by default k = a, a plane facing the camera), seen at obliquity c_k = k . a. A line of the image at
    angle alpha and offset d (px, from c along n = (-sin alpha, cos alpha)) is the image of a line of the
    plane with direction l = m x k_c, m = (-sin alpha, cos alpha, -d / f) the normal of its plane of
    sight (k_c = R_bc^T k). Its family of parallel lines meets at the vanishing point V = f (l_x, l_y) / l_z
    (from c), which moves only when the camera turns. Hence, between two frames:

    - **rotation**: the vehicle turning at omega (body, rad/s) turns the plane's pattern at s = omega . k;
      foreshortened by c_k along the image direction tau of k_c, a line turns at
      d alpha / dt = -s (c_k^2 cos^2 alpha' + sin^2 alpha') / c_k, alpha' = alpha - tau - pi/2
      (c_k = 1: every line turns at -omega . a);
    - **translation** moves a line about its vanishing point: d = n . V gives
      d alpha = -d d / (u . V), u = (cos alpha, sin alpha) (0 when V is at infinity: a plane facing the
      camera, or a line parallel to it).

    The dominant line of each frame is compared with the previous frame's (dt <= ``max_gap``); a change
    beyond ``match_gate`` rad or ``match_offset_px`` is another line becoming dominant and is left out,
    as is a vanishing point closer than ``min_vanishing`` f to the line (ill-conditioned). Two tests:

    - **rotation consistency**: the residual e = d alpha - d alpha_predicted enters a two-sided CUSUM with
      allowance (``allowance`` + ``relative`` |predicted rate|) dt; above ``threshold`` (rad of image
      rotation the vehicle's motion does not explain) the image does not move with the vehicle;
    - **frozen**: the vehicle moves (|omega| >= ``moving_rate`` or speed over ground >= ``moving_speed``)
      and the lines have not moved at all: the same count, the dominant angle within ``frozen_angle_rad``
      and its offset within ``frozen_offset_px``, below the detector's jitter (about 0.003 rad and 0.3 px
      frame to frame on a real image): a frozen frame, a stuck video link.

    Without the focal length (no camera frame seen) the translation term is left out.
    """

    def __init__(self, allowance: float, relative: float, threshold: float, match_gate: float,
                 match_offset_px: float, max_gap: float, moving_rate: float, moving_speed: float,
                 frozen_angle_rad: float, frozen_offset_px: float, min_obliquity: float = 0.2,
                 min_vanishing: float = 0.5) -> None:
        self.allowance, self.relative, self.match_gate, self.max_gap = allowance, relative, match_gate, max_gap
        self.match_offset_px = match_offset_px
        self.moving_rate, self.moving_speed = moving_rate, moving_speed
        self.frozen_angle_rad, self.frozen_offset_px = frozen_angle_rad, frozen_offset_px
        self.min_obliquity, self.min_vanishing = min_obliquity, min_vanishing
        self.cusum = Cusum(k=0.0, h=threshold)
        self.previous: tuple[float, float, float | None, int] | None = None  # t, angle, offset, count
        self.residual: float | None = None
        self.predicted_rate: float | None = None
        self.observed_rate: float | None = None
        self.frozen = False
        self.inconsistent = False
        self.checked = 0

    def reset(self) -> None:
        """After a frame without lines or light: nothing to compare with."""
        self.previous = None
        self.frozen = False

    @staticmethod
    def _in_camera(v: Vec3, r_bc: tuple[Vec3, ...]) -> Vec3:
        return (sum(r_bc[i][0] * v[i] for i in range(3)), sum(r_bc[i][1] * v[i] for i in range(3)),
                sum(r_bc[i][2] * v[i] for i in range(3)))

    def _rotation_rate(self, alpha: float, omega: Vec3, k_b: Vec3, k_c: Vec3) -> float | None:
        s = sum(w * k for w, k in zip(omega, k_b))
        c = k_c[2]
        if c < self.min_obliquity:
            return None  # grazing: the image of the plane is not a rotation of it
        if math.hypot(k_c[0], k_c[1]) < 1e-6:
            return -s / c
        a1 = alpha - math.atan2(k_c[1], k_c[0]) - 0.5 * math.pi
        return -s * (c * c * math.cos(a1) ** 2 + math.sin(a1) ** 2) / c

    def _pivot(self, alpha: float, d: float, focal: float, k_c: Vec3) -> float | None:
        """u . V (px): how far along the line its vanishing point lies; inf when at infinity, None if too near."""
        m = (-math.sin(alpha), math.cos(alpha), -d / focal)
        lx, ly, lz = m[1] * k_c[2] - m[2] * k_c[1], m[2] * k_c[0] - m[0] * k_c[2], m[0] * k_c[1] - m[1] * k_c[0]
        along = math.cos(alpha) * lx + math.sin(alpha) * ly
        if abs(lz) * 1e6 <= abs(along):
            return math.inf
        uv = focal * along / lz
        return None if abs(uv) < self.min_vanishing * focal else uv

    def feed(self, t: float, count: int, dominant: float | None, offset: float | None, omega: Vec3 | None,
             speed: float | None, normal_body: Vec3, r_bc: tuple[Vec3, ...], focal_px: float | None) -> None:
        """One hull_edges sample: its line count, dominant angle (rad) and offset (px); the vehicle's angular
        rate (body, rad/s) and speed over ground (m/s) at t, when known; the plane normal (body) and the
        camera's mount and focal length."""
        prev = self.previous
        self.previous = None if dominant is None else (t, dominant, offset, count)
        self.frozen = False
        if prev is None or dominant is None or offset is None or prev[2] is None:
            return
        t0, a0, d0, n0 = prev
        dt = t - t0
        if not 0.0 < dt <= self.max_gap:
            return
        diff = dominant - a0
        k = round(diff / math.pi)
        da, dd = diff - k * math.pi, (-offset if k % 2 else offset) - d0  # folding by pi flips the offset
        moving = (omega is not None and math.sqrt(sum(w * w for w in omega)) >= self.moving_rate) or \
            (speed is not None and speed >= self.moving_speed)
        self.frozen = moving and count == n0 and abs(da) <= self.frozen_angle_rad and abs(dd) <= self.frozen_offset_px
        if omega is None:
            return
        k_c = self._in_camera(normal_body, r_bc)
        rate = self._rotation_rate(a0, omega, normal_body, k_c)
        if rate is None or abs(dd) > self.match_offset_px or abs(da - rate * dt) > self.match_gate + abs(rate) * dt:
            return  # grazing, or another line became the dominant one
        pivot = self._pivot(a0, d0, focal_px, k_c) if focal_px else math.inf
        if pivot is None:
            return
        predicted = rate * dt - (dd / pivot if math.isfinite(pivot) else 0.0)
        residual = da - predicted
        self.checked += 1
        self.residual, self.predicted_rate, self.observed_rate = residual / dt, predicted / dt, da / dt
        c = self.cusum
        c.k = (self.allowance + self.relative * abs(predicted / dt)) * dt
        self.inconsistent = clipped(c, residual)

    def fraction(self) -> float:
        return min(1.0, max(self.cusum.high, self.cusum.low) / self.cusum.h)


class ImageMotionCheck(Check):
    """The lines of ``hull_edges`` against the vehicle's own motion (:class:`CameraMotionCheck`)."""

    kinds = frozenset({"hull_edges"})
    roles = frozenset({"camera"})

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm],
                 targets: Callable[[str], Callable[[], tuple[Target, ...]]], motion: OwnMotion) -> None:
        self.p = p
        self.own = motion
        self.motion = CameraMotionCheck(p.motion_allowance, p.motion_relative, p.motion_threshold,
                                        p.motion_match_gate, p.motion_match_offset_px, p.motion_max_gap,
                                        p.moving_rate, p.moving_speed, p.frozen_angle_rad, p.frozen_offset_px)
        self.alarm = make_alarm("camera.motion_inconsistent", "camera image motion", p.motion_persist, 5.0,
                                targets=targets("camera"), explain=explain_motion)
        self.mount: tuple[Vec3, ...] | None = None  # R_bc from the camera frames
        self.focal_px: float | None = None

    def on_sample(self, role: str, name: str, arrival: float, sample: Any) -> Findings:
        self.mount = rotation_from_quaternion(sample.mount_quaternion)
        self.focal_px = sample.fx
        return ()

    def on_rep(self, t: float, arrival: float, rep: Representation) -> Findings:
        p: DiagnosticParams = self.p
        value = rep.value
        b = extract(value, "brightness")
        brightness = None if b is None else b / p.full_scale_dn
        dominant = extract(value, "dominant_angle") if rep.valid else None
        lit = brightness is not None and brightness >= p.dark_level
        if not lit or dominant is None:
            self.motion.reset()
        else:
            own = self.own
            omega = own.omega[1] if own.omega is not None and abs(t - own.omega[0]) <= RATE_MAX_AGE else None
            speed = own.speed[1] if own.speed is not None and abs(t - own.speed[0]) <= RATE_MAX_AGE else None
            if p.camera_axis_body is not None:
                mount = rotation_from_quaternion(quaternion_of_axis(p.camera_axis_body))
            else:
                mount = self.mount or rotation_from_quaternion(quaternion_of_axis((1.0, 0.0, 0.0)))
            axis = (mount[0][2], mount[1][2], mount[2][2])
            normal = unit(p.camera_surface_normal_body) if p.camera_surface_normal_body is not None else axis
            self.motion.feed(t, int(extract(value, "count") or 0), dominant, extract(value, "lateral_offset_px"),
                             omega, speed, normal, mount, self.focal_px)
        m = self.motion
        detail = {"frozen": m.frozen, "speed_m_s": speed if lit and dominant is not None else None,
                  "observed_rate_rad_s": m.observed_rate, "predicted_rate_rad_s": m.predicted_rate,
                  "unexplained_rad": max(m.cusum.high, m.cusum.low)}
        yield Evidence(self.alarm, t, m.frozen or m.inconsistent, detail)

    def trust(self, kind: str, source: str, sensor: str | None) -> float:
        return 1.0 - 0.5 * self.motion.fraction() if kind == "hull_edges" else 1.0
