"""The OpenROV's autopilot: depth, heading, speed and station keeping, allocated over its three thrusters.

An :class:`~eaauvs._action.ActionAgent` (fast loop) for the ``openrov`` plant:
two horizontal thrusters (port, starboard, at y = -+0.09 m) and one
vertical. Sway, roll and pitch are not actuated. The loops compute a
generalised force (X surge N, Z heave N positive down, N yaw N m), which the
agent allocates over the thrusters itself.

**Loops** (each a :class:`~agents.action.torpedo_autopilot.RateLoop`:
saturated, conditional integration, the derivative from a measured rate):

- **depth -> Z**: Z = Z_0 + Kp_z e_z + Ki_z int e_z - Kd_z z_dot, e_z =
  z_d - z, with Z_0 = -(net buoyancy) as feed-forward (``net_buoyancy_n``,
  0 for the neutral plant), z_dot the ``depth`` representation's rate;
- **heading -> N**: N = Kp_psi e_psi + Ki_psi int e_psi - Kr r, e_psi =
  ssa(psi_d - psi), the yaw rate r from the gyro (``attitude``);
- **speed -> X**: X = X_u u_d + X_uu u_d |u_d| (the plant's linear and
  quadratic surge damping: the steady thrust at u_d) + Kp_u (u_d - u) +
  Ki_u int (u_d - u), u the measured surge (``velocity``, a DVL over the
  ground, else ``navigation``); without one, the feed-forward alone, said
  once in an ``autopilot.feedforward_only`` event.

**Position mode** (when both ``north`` and ``east`` setpoints are given),
from the ``navigation`` representation (x, y, psi, and u, v: the body
velocity over the ground, from the DVL), for an under-actuated vehicle that
cannot push sideways: it weathervanes. With the target at distance d and
bearing beta from the vehicle, (dn, de) = target - (x, y):

- *transit*, farther than ``capture_radius_m`` R: point at the target and
  drive, psi_d = beta, u_d = min(U, k_d d) max(0, cos(beta - psi)): it turns
  before it goes, slows as it arrives; U is the ``speed`` setpoint when one
  is given, else ``transit_speed``. This is DUNE's go-to-station leg.
- *hold*, inside R (left again beyond ``release_radius_m``, the hysteresis
  that keeps the modes from chattering): a weathervane heading psi_w, the
  learned up-current direction (psi_w = psi at capture), and in its frame

      e_c = -dn sin psi_w + de cos psi_w            (cross error, + to starboard)
      v_c = u sin(psi - psi_w) + v cos(psi - psi_w)  (sideways drift over ground)
      psi_d = psi_w + sat(atan((e_c - T_c v_c) / Delta), phi_max)
      d psi_w / dt = k_w e_c                         (the ILOS integral)

  and along the body, where the thrust acts,

      e_a = dn cos psi + de sin psi,
      X = max(0, cos(psi_d - psi)) (Kp_a e_a + Ki_a int e_a - Kd_a u).

  Why it settles nose into the current: held still in a current V_c at an
  angle phi off up-current, the thrust X balances the along-body drag and
  the sway drag Y_v V_c sin(phi) (Y_v = 8 N s/m on the plant) pushes the
  vehicle sideways towards the side the nose is turned to; so turning the
  nose towards the target (atan term, the LOS law of Fossen 2021 ch. 12
  with lookahead Delta = ``lookahead_m``; the drift term -T_c v_c, T_c =
  ``cross_damping_s``, is its damping) moves the vehicle across, and the
  only steady state (e_c = 0, v_c = 0, d psi_w / dt = 0) has no sway drag:
  phi = 0, the nose into the (unknown) current and the thrust against it,
  the integral Ki_a int e_a carrying the current's drag. The integral k_w
  (``weathervane_gain``, the integral of Fossen's ILOS) is what
  learns the current's direction, and follows it when it turns. The cross
  loop is linearly d s^2 + (G/Delta) s + G k_w = 0 with G = Y_v V_c and d
  the sway damping; Delta = 0.5 m and k_w = 0.05 rad/(m s) keep it damped
  (zeta >= 0.7) down to 0.05 m/s of current. If the target falls more than
  ``reaim_distance_m`` behind psi_w (dn cos psi_w + de sin psi_w < -that),
  the current is from behind: psi_w is re-aimed at the target (psi_w =
  beta), which then points up-current; this is a rare reset (the start
  facing down-current), not a cycle. Near the target e_c and v_c are small
  and smooth, so the heading does not chatter; there is no re-aiming at the
  bearing of a near target, which is ill-defined.

DUNE's StationKeeping idles inside its radius and drives back when it
drifts out, which for a hovering ROV in a current makes a saw-tooth of
radius R; ArduSub's position hold assumes a lateral thruster; Fossen 2021
ch. 13's weathervaning DP turns the heading to the environmental force,
which this law learns through e_c instead of a force estimate. In position
mode a ``heading`` setpoint is ignored (an event says so once): the
position law owns the heading.

**Thrust allocation.** tau = (X, Z, N) = B f, f = (port, starboard,
vertical), B = [[1, 1, 0], [0, 0, 1], [d, -d, 0]]. Unsaturated, f = B^+ tau
(B is square here: exactly B^-1, so the thrusters reproduce the wrench);
when a thruster would pass its limits, bounded least squares on the
weighted error W (B f - tau), W = diag(1, 1, 1/d) (a yaw error counts as the
thruster force that would make it, so heading authority is kept and surge
gives way), via :class:`eaauvs.ThrustAllocator`. An
``allocation.saturated`` warning says when a saturation episode starts
(demanded and achieved wrench) and an ``allocation.recovered`` event when
it has been clear for ``saturation_clear_s``. With ``outputs: thrusters``
(the default) the agent commands ``thruster_port_n``,
``thruster_starboard_n`` and ``thruster_vertical_n`` (the plant's
``thruster_inputs: true``); with ``outputs: wrench`` it commands ``thrust``,
``heave`` and ``yaw`` and the plant allocates (the same B and limits).

A loop without its setpoint (never given or stale) or without a fresh
measurement gives zero force and resets its integral (events as for the
torpedo's autopilot); the safe state is every thruster at zero.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import ConfigDict, Field, NonNegativeFloat, PositiveFloat, model_validator

from eaauvs import ActionAgent, ActionParams, Allocation, RateLoop, SetpointRange, ThrustAllocator
from eaauvs.preflight import Command


__all__ = ["RovAutopilot", "RovAutopilotParams", "WrenchAllocator", "PositionLaw"]

THRUSTERS = ("thruster_port_n", "thruster_starboard_n", "thruster_vertical_n")
WRENCH = ("thrust", "heave", "yaw")


def ssa(angle: float) -> float:
    return math.remainder(angle, math.tau)


class WrenchAllocator:
    """(X, Z, N) -> (port, starboard, vertical) N for the OpenROV layout; weighted when saturated (module doc)."""

    def __init__(self, half_spacing_m: float, max_n: float, reverse_ratio: float) -> None:
        d = half_spacing_m
        self.B = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0], [d, -d, 0.0]])
        self.W = np.diag((1.0, 1.0, 1.0 / d))
        self.f_min = np.full(3, -max_n * reverse_ratio)
        self.f_max = np.full(3, max_n)
        self._allocator = ThrustAllocator(self.W @ self.B, self.f_min, self.f_max)

    def allocate(self, tau: tuple[float, float, float]) -> Allocation:
        a = self._allocator.allocate(self.W @ np.asarray(tau, dtype=float))
        f = np.clip(a.forces, self.f_min, self.f_max)
        return Allocation(f, self.B @ f, a.saturated)


class PositionLaw:
    """The transit / weathervaning hold law of the module doc: pure arithmetic, one ``update`` per tick."""

    def __init__(self, capture_radius: float, release_radius: float, approach_gain: float, lookahead: float,
                 cross_damping: float, weathervane_gain: float, max_offset: float, reaim_distance: float) -> None:
        self.capture, self.release, self.approach_gain = capture_radius, release_radius, approach_gain
        self.lookahead, self.cross_damping = lookahead, cross_damping
        self.weathervane_gain, self.max_offset, self.reaim = weathervane_gain, max_offset, reaim_distance
        self.reaims = 0  # times psi_w was re-aimed at the target (it had the current from behind)
        self.mode: Literal["transit", "hold"] = "transit"
        self.psi_w = 0.0  # rad, the weathervane heading: the learned up-current direction (hold)
        self.cross = 0.0  # m, the last cross-heading error e_c (hold)

    def update(self, north: float, east: float, x: float, y: float, psi: float, u: float, v: float,
               transit_speed: float, dt: float) -> tuple[str, float, float | None, float]:
        """(mode, psi_d, u_d in transit else None, e_a the along-heading error in hold else 0)."""
        dn, de = north - x, east - y
        d = math.hypot(dn, de)
        beta = math.atan2(de, dn)
        if self.mode == "transit" and d < self.capture:
            self.mode, self.psi_w = "hold", psi
        elif self.mode == "hold" and d > self.release:
            self.mode = "transit"
        if self.mode == "transit":
            u_d = min(transit_speed, self.approach_gain * d) * max(0.0, math.cos(ssa(beta - psi)))
            return self.mode, beta, u_d, 0.0
        c, s = math.cos(self.psi_w), math.sin(self.psi_w)
        if dn * c + de * s < -self.reaim:  # pushed past the target along psi_w: the current is from behind
            self.psi_w, self.reaims = beta, self.reaims + 1
            c, s = math.cos(beta), math.sin(beta)
        self.cross = -dn * s + de * c
        delta = psi - self.psi_w
        v_c = u * math.sin(delta) + v * math.cos(delta)  # ground velocity across psi_w
        offset = math.atan((self.cross - self.cross_damping * v_c) / self.lookahead)
        offset = max(-self.max_offset, min(self.max_offset, offset))
        self.psi_w = ssa(self.psi_w + self.weathervane_gain * self.cross * dt)
        along = dn * math.cos(psi) + de * math.sin(psi)
        return self.mode, ssa(self.psi_w + offset), None, along


class RovAutopilotParams(ActionParams):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    outputs: Literal["thrusters", "wrench"] = Field(
        "thrusters", description="thrusters: the three thruster forces (the plant's thruster_inputs: true); "
                                 "wrench: thrust, heave, yaw, allocated by the plant")
    # depth -> Z
    depth_kp: NonNegativeFloat = Field(12.0, description="N per m of depth error")
    depth_ki: NonNegativeFloat = Field(1.0, description="N per m s")
    depth_kd: NonNegativeFloat = Field(10.0, description="N per m/s of depth rate")
    net_buoyancy_n: float = Field(0.0, description="N, buoyancy minus weight (feed-forward; the plant is neutral)")
    # heading -> N
    heading_kp: NonNegativeFloat = Field(1.0, description="N m per rad of heading error")
    heading_ki: NonNegativeFloat = Field(0.05, description="N m per rad s")
    heading_kr: NonNegativeFloat = Field(0.3, description="N m per rad/s of yaw rate")
    # speed -> X
    surge_linear_damping: NonNegativeFloat = Field(4.0, description="N s/m, the plant's X_u (feed-forward)")
    surge_quadratic_damping: NonNegativeFloat = Field(14.0, description="N s^2/m^2, the plant's X_uu (feed-forward)")
    speed_kp: NonNegativeFloat = Field(10.0, description="N per m/s of surge error")
    speed_ki: NonNegativeFloat = Field(2.0, description="N per m of integrated surge error")
    max_speed: PositiveFloat = Field(1.0, description="m/s, the largest speed setpoint accepted (either way)")
    # position
    capture_radius_m: PositiveFloat = Field(1.0, description="m; inside it the vehicle holds (module doc)")
    release_radius_m: PositiveFloat = Field(2.0, description="m; beyond it a holding vehicle transits again")
    lookahead_m: PositiveFloat = Field(0.5, description="m, Delta: the heading offset is atan((e_c - T_c v_c) / "
                                                         "Delta) (hold)")
    cross_damping_s: NonNegativeFloat = Field(3.0, description="s, T_c: the weight of the sideways drift v_c (hold)")
    weathervane_gain: NonNegativeFloat = Field(0.05, description="rad per m s, k_w: the rate at which the cross "
                                                                 "error turns the weathervane heading (hold)")
    reaim_distance_m: PositiveFloat = Field(1.0, description="m the target may fall behind the weathervane "
                                            "heading before that heading is re-aimed at the target (hold)")
    max_heading_offset: float = Field(1.0, gt=0.0, le=math.pi / 2, description="rad, the largest offset of the "
                                      "heading from the weathervane heading (hold)")
    transit_speed: PositiveFloat = Field(0.5, description="m/s, the transit speed without a speed setpoint")
    approach_gain: PositiveFloat = Field(0.4, description="1/s: the transit speed is at most this x distance")
    along_kp: NonNegativeFloat = Field(8.0, description="N per m of along-heading error (hold)")
    along_ki: NonNegativeFloat = Field(1.0, description="N per m s (hold)")
    along_kd: NonNegativeFloat = Field(10.0, description="N per m/s of surge (hold)")
    position_limit_m: PositiveFloat = Field(1.0e4, description="m, the largest |north|, |east| setpoint accepted")
    # thrusters (the plant's)
    thruster_max_n: PositiveFloat = Field(9.0, description="N forward per thruster (the plant's)")
    thruster_reverse_ratio: float = Field(0.6, gt=0.0, le=1.0, description="reverse thrust / forward (the plant's)")
    thruster_half_spacing: PositiveFloat = Field(0.09, description="m, horizontal thrusters at y = +-this")
    saturation_clear_s: PositiveFloat = Field(1.0, description="s unsaturated that end a saturation episode")
    max_depth: PositiveFloat = Field(100.0, description="m, the deepest depth setpoint accepted")
    # freshness
    max_age_depth: PositiveFloat = Field(0.5, description="s; older depth is stale")
    max_age_attitude: PositiveFloat = Field(0.2, description="s; older attitude is stale")
    max_age_velocity: PositiveFloat = Field(1.0, description="s; older surge is stale (DVL at 5 Hz)")
    max_age_navigation: PositiveFloat = Field(0.5, description="s; older navigation is stale")

    @model_validator(mode="after")
    def _radii(self) -> "RovAutopilotParams":
        if self.release_radius_m <= self.capture_radius_m:
            raise ValueError("release_radius_m must exceed capture_radius_m (hysteresis)")
        return self


class RovAutopilot(ActionAgent[RovAutopilotParams]):
    """Depth, heading, speed and station keeping for the OpenROV, allocated over its three thrusters."""

    Params = RovAutopilotParams
    actuators = {name: 0.0 for name in THRUSTERS}

    @classmethod
    def preflight_targets(cls, params: RovAutopilotParams) -> list[Command]:
        return [Command(("outputs",), name) for name in (THRUSTERS if params.outputs == "thrusters" else WRENCH)]

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        p = self.params
        return {"depth": SetpointRange(0.0, p.max_depth, "m"),
                "heading": SetpointRange(-math.pi, math.pi, "rad", wrap=True),
                "speed": SetpointRange(-p.max_speed, p.max_speed, "m/s"),
                "north": SetpointRange(-p.position_limit_m, p.position_limit_m, "m"),
                "east": SetpointRange(-p.position_limit_m, p.position_limit_m, "m")}

    async def prepare(self) -> None:
        p = self.params
        self.names = THRUSTERS if p.outputs == "thrusters" else WRENCH
        self.actuators = {name: 0.0 for name in self.names}
        f_max, f_min = p.thruster_max_n, -p.thruster_max_n * p.thruster_reverse_ratio
        x_max, x_min = 2 * f_max, 2 * f_min
        n_max = p.thruster_half_spacing * (f_max - f_min)
        self.allocator = WrenchAllocator(p.thruster_half_spacing, p.thruster_max_n, p.thruster_reverse_ratio)
        self.depth_loop = RateLoop(p.depth_kp, p.depth_ki, p.depth_kd, f_min, f_max)
        self.heading_loop = RateLoop(p.heading_kp, p.heading_ki, p.heading_kr, -n_max, n_max, wrap=True,
                                     integral_zone=math.radians(10.0))
        self.speed_loop = RateLoop(p.speed_kp, p.speed_ki, 0.0, x_min, x_max)
        self.along_loop = RateLoop(p.along_kp, p.along_ki, p.along_kd, x_min, x_max)
        self.position = PositionLaw(p.capture_radius_m, p.release_radius_m, p.approach_gain, p.lookahead_m,
                                    p.cross_damping_s, p.weathervane_gain, p.max_heading_offset,
                                    p.reaim_distance_m)
        self.feedforward_only = False
        self.heading_ignored = False
        self.saturated_since: float | None = None  # start of the current saturation episode
        self.clear_since: float | None = None
        self.wrench = (0.0, 0.0, 0.0)  # the last demanded (X, Z, N)
        self.allocation: Allocation | None = None

    def on_all_stop(self) -> None:
        """No integral winds up while the envelope holds the vehicle stopped."""
        self.depth_loop.reset()
        self.heading_loop.reset()
        self.speed_loop.reset()
        self.along_loop.reset()

    # -- the loops ---------------------------------------------------------------------------------------------

    def control(self, now: float, dt: float) -> dict[str, float]:
        z_force = self._depth(dt)
        north, east = self.setpoints.get("north"), self.setpoints.get("east")
        if north is not None and east is not None:
            x_force, n_moment = self._position(north, east, dt)
        else:
            self.position.mode = "transit"
            self.along_loop.reset()
            psi_d = self.setpoints.get("heading")
            n_moment = self._heading(psi_d, dt)
            x_force = self._speed(self.setpoints.get("speed"), dt)
        self.wrench = (x_force, z_force, n_moment)
        return self._allocate(now)

    def _depth(self, dt: float) -> float:
        p = self.params
        z_d = self.setpoints.get("depth")
        if z_d is None:
            self.depth_loop.reset()
            return 0.0
        depth = self._read("depth", ("depth", "rate"), p.max_age_depth)
        if not self._measured("depth", depth, "depth"):
            self.depth_loop.reset()
            return 0.0
        z, z_rate = depth  # type: ignore[misc]
        return self.depth_loop.update(z_d, z, z_rate, dt, ff=-p.net_buoyancy_n)

    def _heading(self, psi_d: float | None, dt: float) -> float:
        p = self.params
        if psi_d is None:
            self.heading_loop.reset()
            return 0.0
        attitude = self._read("attitude", ("psi", "r"), p.max_age_attitude)
        if not self._measured("heading", attitude, "attitude"):
            self.heading_loop.reset()
            return 0.0
        psi, r = attitude  # type: ignore[misc]
        return self.heading_loop.update(psi_d, psi, r, dt)

    def _speed(self, u_d: float | None, dt: float) -> float:
        p = self.params
        if u_d is None:
            self.speed_loop.reset()
            return 0.0
        ff = p.surge_linear_damping * u_d + p.surge_quadratic_damping * u_d * abs(u_d)
        u = self._surge(p.max_age_velocity)
        if u is None:
            if not self.feedforward_only:
                self.ctx.event("autopilot.feedforward_only", f"{self.ctx.name}: no surge measurement (velocity or "
                               f"navigation); speed by the damping feed-forward alone", "warning", loop="speed")
            self.feedforward_only = True
            self.speed_loop.reset()
            return max(self.speed_loop.out_min, min(self.speed_loop.out_max, ff))
        if self.feedforward_only:
            self.feedforward_only = False
            self.ctx.event("autopilot.resumed", f"{self.ctx.name}: surge measured again; speed PI resumes", "info",
                           loop="speed")
        return self.speed_loop.update(u_d, u, 0.0, dt, ff=ff)

    def _position(self, north: float, east: float, dt: float) -> tuple[float, float]:
        p = self.params
        if self.setpoints.get("heading") is not None and not self.heading_ignored:
            self.heading_ignored = True
            self.ctx.event("autopilot.heading_ignored", f"{self.ctx.name}: position mode owns the heading of this "
                           f"under-actuated vehicle; the heading setpoint is ignored", "info")
        nav = self._read("navigation", ("x", "y", "u", "v"), p.max_age_navigation)
        attitude = self._read("attitude", ("psi",), p.max_age_attitude)
        if not self._measured("position", nav if attitude is not None else None, "navigation and attitude"):
            self.along_loop.reset()
            self.speed_loop.reset()
            self.heading_loop.reset()
            return 0.0, 0.0
        x, y, u, v = nav  # type: ignore[misc]
        psi = attitude[0]  # type: ignore[index]
        speed_sp = self.setpoints.get("speed")
        transit = abs(speed_sp) if speed_sp else p.transit_speed
        was = self.position.mode
        mode, psi_d, u_d, along = self.position.update(north, east, x, y, psi, u, v, transit, dt)
        if mode != was:
            self.ctx.event("autopilot.position_mode", f"{self.ctx.name}: {mode} (target N {north:.2f} m, "
                           f"E {east:.2f} m)", "info", mode=mode)
            self.along_loop.reset()
            self.speed_loop.reset()
        n_moment = self._heading(psi_d, dt)
        if mode == "transit":
            return self._speed(u_d, dt), n_moment
        # push along the held heading only as far as the vehicle points along it (none while turning across)
        alignment = max(0.0, math.cos(ssa(psi_d - psi)))
        return alignment * self.along_loop.update(along, 0.0, u, dt), n_moment

    # -- allocation --------------------------------------------------------------------------------------------

    def _allocate(self, now: float) -> dict[str, float]:
        p = self.params
        a = self.allocator.allocate(self.wrench)
        self.allocation = a
        if a.saturated:
            self.clear_since = None
            if self.saturated_since is None:
                self.saturated_since = now
                x, z, n = self.wrench
                ax, az, an = (float(v) for v in a.achieved)
                self.ctx.event("allocation.saturated", f"{self.ctx.name}: thrusters saturated: demanded X {x:.2f} N, "
                               f"Z {z:.2f} N, N {n:.3f} N m; achieved X {ax:.2f} N, Z {az:.2f} N, N {an:.3f} N m",
                               "warning", demanded=list(self.wrench), achieved=[ax, az, an])
        elif self.saturated_since is not None:
            if self.clear_since is None:
                self.clear_since = now
            elif now - self.clear_since >= p.saturation_clear_s:
                self.ctx.event("allocation.recovered", f"{self.ctx.name}: thrusters within their limits again after "
                               f"{self.clear_since - self.saturated_since:.2f} s of saturation", "info",
                               duration=self.clear_since - self.saturated_since)
                self.saturated_since = self.clear_since = None
        if p.outputs == "wrench":
            return dict(zip(WRENCH, self.wrench))
        return {name: float(f) for name, f in zip(THRUSTERS, a.forces)}
