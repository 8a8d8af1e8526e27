"""The torpedo's autopilot: speed by propeller rpm, depth and pitch by the stern planes, heading by the rudder.

An :class:`~eaauvs._action.ActionAgent` (fast loop) for the ``torpedo`` plant
(REMUS class, Prestero 2001). It tracks the setpoints ``speed`` (m/s),
``depth`` (m), ``pitch`` (rad) and ``heading`` (rad) from the best
representations, never from truth, with three decoupled loops in the manner
of MOOS-IvP's ``pMarinePID`` and of Fossen's successive loop closure
(*Handbook of Marine Craft Hydrodynamics and Motion Control*, 2021, section
16.3):

- **speed -> n_rpm**: a feed-forward from the plant's steady surge-vs-rpm
  relation plus a PI on the measured surge,
  n = n_per_u u_d + Kp_u (u_d - u) + Ki_u int (u_d - u).
  With the propeller's K_T(J) law and quadratic drag (X_u = 0), thrust equals
  drag at one advance ratio J whatever the speed, so the steady speed is
  proportional to the rpm: u = n / 1000.5 (rpm per m/s) on this plant, from
  1.5 m/s at 1500 rpm (Prestero's cruise) to 0.2 m/s at 200 rpm. The surge is
  the ``velocity`` representation's u (a DVL with bottom lock: over the
  ground) or else the ``navigation`` estimate's; as in ``pMarinePID``, with
  a current the PI tracks the speed over the ground, the feed-forward the
  speed through the water. Without either, the feed-forward alone, said once
  in an ``autopilot.feedforward_only`` event.
- **depth -> pitch -> stern_plane_rad**, two loops: the outer PID turns the
  depth error into a pitch command, theta_d = -sat(Kp_z e_z + Ki_z int e_z -
  Kd_z z_dot, theta_max) with e_z = z_d - z (nose down to go deeper), using
  the ``depth`` representation's rate for z_dot; the inner PID turns the
  pitch error into the stern planes, delta_s = Kp_th (theta - theta_d) +
  Kq q + Ki_th int (theta - theta_d) (a positive stern plane lifts the tail
  and pitches the nose down on this plant). The outer integral takes up the
  positive buoyancy (9 N) and the inner one the trim. With a ``pitch``
  setpoint and no ``depth`` one, theta_d is the pitch setpoint. The depth is
  the ``depth`` representation's, else the ``navigation`` estimate's z (its
  rate from the body velocity and the pitch), said in an
  ``autopilot.depth_source`` event: when the diagnostic agent invalidates a
  stuck pressure sensor, the vehicle still surfaces on the remaining
  estimate. With no depth estimate at all it flies level (theta_d = 0).
- **attitude**: the pitch, heading and their rates (theta, q, psi, r) are the
  ``attitude`` representation's (an IMU), else the ``navigation``
  representation's when it carries them (an INS's full solution,
  ``navigation-from-ins``; the navigation filter's estimate does not).
- **heading -> rudder_rad**: delta_r = -(Kp_psi e_psi + Ki_psi int e_psi -
  Kr r), e_psi = ssa(psi_d - psi), the short way round. The minus sign is
  Prestero's: on this plant a positive rudder turns the bow to port.

Every loop saturates its output and integrates conditionally (the integral
does not move when the output is saturated in the direction of the error,
:class:`RateLoop`); its derivative is the measured rate (gyro q and r, the
depth filter's rate), never a difference of noisy samples. Each loop goes
to its safe output (fins 0, rpm 0) and resets its integral when its
setpoint is absent (never given, or stale: the base drops it) or when a
measurement it needs is missing or stale; an ``autopilot.measurement_stale``
event says so once, an ``autopilot.resumed`` event when it is back. At the
envelope's ``surface`` the base gives the depth override (0 m); at
``all_stop`` it commands the safe state.

**Tuning** (the defaults), on this plant at 1.5 m/s, measured in
``tests/test_torpedo_autopilot.py`` from truth with noisy sensors: a 10 m
depth step settles within 0.2 m in about 40 s with about 0.1 m of
overshoot; a 90 deg heading change settles within 2 deg in about 25 s with
under 2 deg of overshoot. The fin effectiveness grows with u^2, so at much
lower speeds the fin loops are slower (no gain scheduling yet).
"""

from __future__ import annotations

import math

from pydantic import ConfigDict, Field, NonNegativeFloat, PositiveFloat

from eaauvs import ActionAgent, ActionParams, RateLoop, SetpointRange

__all__ = ["TorpedoAutopilot", "TorpedoAutopilotParams", "STEADY_RPM_PER_MPS"]

STEADY_RPM_PER_MPS = 1000.5  # the torpedo plant: thrust = drag at J = 0.667 for every speed (module doc)


class TorpedoAutopilotParams(ActionParams):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    # speed -> rpm
    rpm_per_mps: PositiveFloat = Field(STEADY_RPM_PER_MPS, description="rpm per m/s, the feed-forward: the "
                                       "torpedo plant's steady surge-vs-rpm slope (1500 rpm -> 1.5 m/s)")
    speed_kp: NonNegativeFloat = Field(1000.0, description="rpm per m/s of surge error")
    speed_ki: NonNegativeFloat = Field(100.0, description="rpm per m of integrated surge error")
    speed_integral_limit_rpm: NonNegativeFloat = Field(300.0, description="rpm, bound on the integral term")
    speed_feedback: bool = Field(True, description="use the measured surge (false: feed-forward only)")
    max_rpm: PositiveFloat = Field(1525.0, description="rpm, the propeller's limit")
    # depth -> pitch
    depth_kp: NonNegativeFloat = Field(0.5, description="rad of pitch command per m of depth error")
    depth_ki: NonNegativeFloat = Field(0.02, description="rad per m s")
    depth_kd: NonNegativeFloat = Field(0.6, description="rad per m/s of depth rate")
    depth_integral_limit_deg: NonNegativeFloat = Field(10.0, description="deg, bound on the integral term")
    max_pitch_deg: PositiveFloat = Field(20.0, le=45.0, description="deg, the pitch command's limit")
    # pitch -> stern planes
    pitch_kp: NonNegativeFloat = Field(2.0, description="rad of stern plane per rad of pitch error")
    pitch_ki: NonNegativeFloat = Field(0.2, description="rad per rad s")
    pitch_kq: NonNegativeFloat = Field(2.0, description="s: rad of stern plane per rad/s of pitch rate q")
    # heading -> rudder
    heading_kp: NonNegativeFloat = Field(1.2, description="rad of rudder per rad of heading error")
    heading_ki: NonNegativeFloat = Field(0.1, description="rad per rad s")
    heading_kr: NonNegativeFloat = Field(3.0, description="s: rad of rudder per rad/s of yaw rate r")
    heading_integral_limit_deg: NonNegativeFloat = Field(5.0, description="deg of rudder, bound on the integral")
    heading_integral_zone_deg: PositiveFloat = Field(5.0, description="deg; the integral moves only within it")
    fin_limit_deg: PositiveFloat = Field(15.0, le=45.0, description="deg, the rudder and stern-plane limit")
    max_depth: PositiveFloat = Field(100.0, description="m, the deepest depth setpoint accepted")
    # freshness of the measurements
    max_age_depth: PositiveFloat = Field(0.5, description="s; older depth is stale (pressure at 10 Hz)")
    max_age_attitude: PositiveFloat = Field(0.2, description="s; older attitude is stale (IMU at 50-100 Hz)")
    max_age_velocity: PositiveFloat = Field(1.0, description="s; older surge is stale (DVL at 5 Hz)")


class TorpedoAutopilot(ActionAgent[TorpedoAutopilotParams]):
    """Speed by rpm, depth and pitch by the stern planes, heading by the rudder, for the torpedo."""

    Params = TorpedoAutopilotParams
    actuators = {"n_rpm": 0.0, "rudder_rad": 0.0, "stern_plane_rad": 0.0}

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        p = self.params
        max_pitch = math.radians(p.max_pitch_deg)
        return {"speed": SetpointRange(0.0, p.max_rpm / p.rpm_per_mps, "m/s"),
                "depth": SetpointRange(0.0, p.max_depth, "m"),
                "pitch": SetpointRange(-max_pitch, max_pitch, "rad"),
                "heading": SetpointRange(-math.pi, math.pi, "rad", wrap=True)}

    async def prepare(self) -> None:
        p = self.params
        fin = math.radians(p.fin_limit_deg)
        max_pitch = math.radians(p.max_pitch_deg)
        self.speed_loop = RateLoop(p.speed_kp, p.speed_ki, 0.0, 0.0, p.max_rpm,
                                   integral_limit=p.speed_integral_limit_rpm)
        self.depth_loop = RateLoop(p.depth_kp, p.depth_ki, p.depth_kd, -max_pitch, max_pitch,
                                   integral_limit=math.radians(p.depth_integral_limit_deg))
        self.pitch_loop = RateLoop(p.pitch_kp, p.pitch_ki, p.pitch_kq, -fin, fin)
        self.heading_loop = RateLoop(p.heading_kp, p.heading_ki, p.heading_kr, -fin, fin, wrap=True,
                                     integral_limit=math.radians(p.heading_integral_limit_deg),
                                     integral_zone=math.radians(p.heading_integral_zone_deg))
        self.feedforward_only = False
        self.theta_d: float | None = None  # the pitch command in force (rad), for inspection
        self.depth_source: str | None = None

    def on_all_stop(self) -> None:
        """No integral winds up while the envelope holds the vehicle stopped."""
        self.speed_loop.reset()
        self.depth_loop.reset()
        self.pitch_loop.reset()
        self.heading_loop.reset()

    # -- the loops ---------------------------------------------------------------------------------------------

    def control(self, now: float, dt: float) -> dict[str, float]:
        return {"n_rpm": self._speed(dt), "stern_plane_rad": self._depth_pitch(dt),
                "rudder_rad": self._heading(dt)}

    def _speed(self, dt: float) -> float:
        p = self.params
        u_d = self.setpoints.get("speed")
        if u_d is None:
            self.speed_loop.reset()
            return 0.0
        ff = p.rpm_per_mps * u_d
        u = self._surge(p.max_age_velocity) if p.speed_feedback else None
        if u is None:
            if p.speed_feedback and not self.feedforward_only:
                self.ctx.event("autopilot.feedforward_only", f"{self.ctx.name}: no surge measurement (velocity or "
                               f"navigation); speed by feed-forward alone ({p.rpm_per_mps:g} rpm per m/s)",
                               "warning", loop="speed")
            self.feedforward_only = True
            return max(0.0, min(p.max_rpm, ff))
        if self.feedforward_only:
            self.feedforward_only = False
            self.ctx.event("autopilot.resumed", f"{self.ctx.name}: surge measured again; speed PI resumes", "info",
                           loop="speed")
        return self.speed_loop.update(u_d, u, 0.0, dt, ff=ff)

    def _depth_pitch(self, dt: float) -> float:
        p = self.params
        z_d = self.setpoints.get("depth")
        pitch_sp = self.setpoints.get("pitch") if z_d is None else None
        if z_d is None and pitch_sp is None:
            self.depth_loop.reset()
            self.pitch_loop.reset()
            self.theta_d = None
            return 0.0
        attitude = self._attitude(("theta", "q"), p.max_age_attitude)
        depth = self._depth(attitude) if z_d is not None else ()
        if attitude is not None and depth is None:
            # No depth estimate at all: fly level rather than let the trim take the vehicle anywhere.
            self._measured("depth", None, "depth (pressure or navigation)")
            self.depth_loop.reset()
            self.theta_d = 0.0
            return -self.pitch_loop.update(0.0, attitude[0], attitude[1], dt)
        if not self._measured("depth", depth if attitude is not None else None,
                              "depth and attitude" if z_d is not None else "attitude"):
            self.depth_loop.reset()
            self.pitch_loop.reset()
            self.theta_d = None
            return 0.0
        assert attitude is not None and depth is not None
        theta, q = attitude
        if z_d is not None:
            z, z_rate = depth
            theta_d = -self.depth_loop.update(z_d, z, z_rate, dt)  # nose down (theta < 0) to go deeper
        else:
            self.depth_loop.reset()
            theta_d = float(pitch_sp)  # type: ignore[arg-type]
        self.theta_d = theta_d
        return -self.pitch_loop.update(theta_d, theta, q, dt)  # a positive stern plane pitches the nose down

    def _attitude(self, fields: tuple[str, str], max_age: float) -> tuple[float, ...] | None:
        """(angle, rate) from the ``attitude`` representation, else from a ``navigation`` one that carries them
        (an INS's solution)."""
        got = self._read("attitude", fields, max_age)
        return got if got is not None else self._read("navigation", fields, max_age)

    def _depth(self, attitude: tuple[float, ...] | None) -> tuple[float, float] | None:
        """(depth m, depth rate m/s): the pressure depth, else the navigation estimate's z (its rate from the
        body velocity and the pitch), so that a vehicle whose pressure sensor is invalidated still surfaces."""
        p = self.params
        depth = self._read("depth", ("depth", "rate"), p.max_age_depth)
        if depth is not None:
            if self.depth_source != "depth":
                self._switch_depth_source("depth")
            return depth  # type: ignore[return-value]
        nav = self._read("navigation", ("z", "u", "w"), p.max_age_depth)
        if nav is None or attitude is None:
            return None
        if self.depth_source != "navigation":
            self._switch_depth_source("navigation")
        z, u, w = nav
        theta = attitude[0]
        return z, -u * math.sin(theta) + w * math.cos(theta)

    def _switch_depth_source(self, source: str) -> None:
        if self.depth_source is not None:
            self.ctx.event("autopilot.depth_source", f"{self.ctx.name}: depth now from the {source} representation",
                           "warning" if source == "navigation" else "info", source=source)
        self.depth_source = source

    def _heading(self, dt: float) -> float:
        p = self.params
        psi_d = self.setpoints.get("heading")
        if psi_d is None:
            self.heading_loop.reset()
            return 0.0
        attitude = self._attitude(("psi", "r"), p.max_age_attitude)
        if not self._measured("heading", attitude, "attitude"):
            self.heading_loop.reset()
            return 0.0
        psi, r = attitude  # type: ignore[misc]
        return -self.heading_loop.update(psi_d, psi, r, dt)  # a positive rudder turns the bow to port
