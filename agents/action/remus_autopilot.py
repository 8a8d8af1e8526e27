"""Fossen's REMUS 100 depth and heading autopilots, as two action agents.

A reproduction of ``remus100.depthHeadingAutopilot`` of Fossen's
PythonVehicleSimulator (``vehicles/remus100.py``, with ``integralSMC`` from
``lib/control.py`` and ``refModel3`` from ``lib/guidance.py``; MIT licence;
Fossen 2021, *Handbook of Marine Craft Hydrodynamics and Motion Control*,
2nd ed., eq. 16.479 for the heading law), written from its structure and gains:

- **depth** (``remus-depth-autopilot``), successive loop closure: a
  first-order low-pass of the depth setpoint, z_d <- e^{-h w} z_d +
  (1 - e^{-h w}) z_ref (w = ``wn_d_z``), a PI outer loop from the depth
  error to a pitch command, theta_d = Kp_z ((z - z_d) + int(z - z_d) / T_z),
  and a PID inner loop from the pitch error to the stern planes,
  delta_s = -Kp_theta ssa(theta - theta_d) - Kd_theta q - Ki_theta
  int ssa(theta - theta_d) - K_w w;
- **heading** (``remus-heading-autopilot``), integral sliding mode control
  on the Nomoto model T r_dot + r = K delta with a third-order reference
  model (psi_d, r_d, a_d) whose rate is limited to r_max:
  sigma = e_r + 2 lambda ssa(e_psi) + lambda^2 int ssa(e_psi),
  delta_r = (T v_r_dot + v_r - K_d sigma - K_sigma sat(sigma / phi_b)) / K.

The integrals are Euler's, updated after the law as in Fossen's code.

**Signs.** Fossen's autopilot returns ``u_control = [delta_r, -delta_s, n]``:
his plant's pitch moment is M = -x_s Z_s, so the law's delta_s is negated
before it reaches the fins. Our ``remus100`` plant has the same fin forces
(Z_s = -1/2 rho U^2 A_s CL delta_s, M = -x_s Z_s, Y_r likewise, N = x_r Y_r),
so ``stern_plane_rad`` is published as -delta_s of the law (a positive stern
plane pitches the nose down) and ``rudder_rad`` as delta_r (a positive
rudder turns to starboard).

**Differences from Fossen's.** His autopilot reads truth; these agents read
the best ``depth`` and ``attitude`` representations (noisy sensors), so:
the setpoint filter and the reference model start from the first measured
depth and heading (his start from 0, where his vehicle starts); the
reference model tracks the target the short way round (psi_d + ssa(psi_ref
- psi_d)), since the measured heading is wrapped; the heave-velocity term
K_w w needs a ``velocity`` representation (field ``w``, body frame) and is
left out while there is none (without it, his own run to 30 m differs by
less than 3 mm); the command is clipped to the fin limit, which his plant
does instead. Fossen's law differentiates nothing (it uses the gyro's q
and r), so nothing is filtered: a low-pass on q and r was tried and hurt.
With 0.1 s the actual fins' standard deviation after settling rose from
0.48 / 0.57 deg (stern / rudder) to 0.93 / 0.80 deg; with 0.2 s on q the
stern planes fell into a +-15 deg limit cycle (the pitch loop has little
phase to spare). The fins' own 0.1 s lag smooths the noisy commands.

**Holding.** With a representation missing, stale (older than its
``max_age``), invalid or non-finite, an agent publishes its last command
and freezes its integrators and reference model; a non-finite law output is
refused the same way. Both agents publish on every fast-loop step and their
safe state is a zero fin angle.

**Setpoints and the safety envelope.** Each agent is an
:class:`~eaauvs._action.ActionAgent`. The depth agent's z_ref is, in this
order, the envelope's ``depth`` override at ``hold`` and ``surface``, a
``setpoint/depth``, else ``target`` (its mission parameter); the heading
agent's psi_ref likewise from ``heading`` and ``target_deg``. A new psi_ref
enters through the reference model, a new z_ref from a setpoint through
Fossen's setpoint low-pass. The envelope's depth override is a new manoeuvre
instead: the depth loop restarts from the measured depth (z_d = z, its
integrals at zero) and z_d moves to the override at ``override_rate_m_s``
(0.3 m/s). Through the 50 s low-pass, a REMUS diving at 0.2 m/s when a
20 m limit's hold begins (at 20.23 m) went on to 20.84 m and was still
beyond the limit when the envelope escalated the hold to surface 30 s
later; restarting the loop alone gave 20.39 m and the same escalation; with
the ramp it turns at 20.38 m, is back inside the clear depth (19.5 m) 10 s
after the hold began, and holds 19 m within 0.1 m (tests/test_action_envelope.py).
At ``all_stop`` the fins go to zero and the integrators, the filter and the
reference model restart from the measurements when it clears.

**The propeller** (``remus-speed-autopilot``). Fossen's autopilot returns a
constant n = n_d with the fins; this agent publishes that ``n_rpm``, or, for
a speed setpoint (a ``setpoint/speed``, or the envelope's ``speed`` override
at hold and surface), the rpm of this plant's steady surge at that speed,
interpolated in :data:`STEADY_SURGE` (the remus100 plant's steady states,
asserted in ``tests/test_remus100.py``). It is feed-forward only, as Fossen's
n_d is. The fins steer only with way on (their force grows with U^2), so a
REMUS under a safety envelope needs ``hold_speed_m_s`` and
``surface_speed_m_s`` in the envelope's parameters: at the default 0 m/s it
stops its propeller and coasts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Generic, TypeVar

from pydantic import ConfigDict, Field, PositiveFloat, model_validator

from eaauvs import ActionAgent, ActionParams, SetpointRange
from eaauvs.preflight import Command, Target

__all__ = ["DepthPitchLoop", "IntegralSMC", "ReferenceModel3", "RemusDepthAutopilot", "RemusDepthParams",
           "RemusHeadingAutopilot", "RemusHeadingParams", "RemusSpeedAutopilot", "RemusSpeedParams",
           "STEADY_SURGE", "rpm_for_speed", "ssa"]

FOSSEN = "PythonVehicleSimulator remus100.py"

# (n rpm, steady surge u m/s) of the remus100 plant, from rest with no current (tests/test_remus100.py asserts
# each to 1e-3 m/s); 1525 rpm is the propeller's limit
STEADY_SURGE: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (250.0, 0.3976), (500.0, 0.8314), (750.0, 1.2542), (1000.0, 1.6741), (1250.0, 2.0930),
    (1525.0, 2.5536))


def rpm_for_speed(u: float) -> float:
    """The rpm whose steady surge is ``u`` m/s, interpolated linearly in :data:`STEADY_SURGE` (clipped to it)."""
    if u <= 0.0:
        return 0.0
    for (n0, u0), (n1, u1) in zip(STEADY_SURGE, STEADY_SURGE[1:]):
        if u <= u1:
            return n0 + (n1 - n0) * (u - u0) / (u1 - u0)
    return STEADY_SURGE[-1][0]


def ssa(angle: float) -> float:
    """The smallest signed angle, in [-pi, pi) (Fossen's ``gnc.ssa``)."""
    return (angle + math.pi) % math.tau - math.pi


# -- the laws, as plain objects (no bus, no clock) -----------------------------------------------------------------


@dataclass
class ReferenceModel3:
    """Fossen's ``refModel3``: a third-order reference model with a velocity limit, forward Euler.

    jerk = wn^3 (r - x) - (2 zeta + 1) wn^2 v - (2 zeta + 1) wn a; x, v, a advance by h; |v| <= v_max.
    """

    wn: float
    zeta: float
    v_max: float
    x: float = 0.0
    v: float = 0.0
    a: float = 0.0

    def update(self, r: float, h: float) -> None:
        k = 2.0 * self.zeta + 1.0
        jerk = self.wn ** 3 * (r - self.x) - k * self.wn ** 2 * self.v - k * self.wn * self.a
        self.x += h * self.v
        self.v += h * self.a
        self.a += h * jerk
        self.v = max(-self.v_max, min(self.v_max, self.v))


@dataclass
class IntegralSMC:
    """Fossen's ``integralSMC`` heading law (eq. 16.479) with its reference model; rudder in rad.

    ``update(psi, r, psi_ref, h)`` returns delta_r for the heading ``psi`` and
    yaw rate ``r`` (rad, rad/s), then integrates ssa(e_psi) and moves the
    reference model towards ``psi_ref`` the short way round.
    """

    t_nomoto: float
    k_nomoto: float
    lam: float
    phi_b: float
    k_d: float
    k_sigma: float
    ref: ReferenceModel3
    e_int: float = 0.0

    def law(self, psi: float, r: float) -> float:
        ref, lam = self.ref, self.lam
        e_psi = ssa(psi - ref.x)
        e_r = r - ref.v
        v_r_dot = ref.a - 2.0 * lam * e_r - lam ** 2 * e_psi
        v_r = ref.v - 2.0 * lam * e_psi - lam ** 2 * self.e_int
        sigma = e_r + 2.0 * lam * e_psi + lam ** 2 * self.e_int
        switching = max(-1.0, min(1.0, sigma / self.phi_b))  # sign(sigma) outside the boundary layer
        return (self.t_nomoto * v_r_dot + v_r - self.k_d * sigma - self.k_sigma * switching) / self.k_nomoto

    def update(self, psi: float, r: float, psi_ref: float, h: float) -> float:
        delta = self.law(psi, r)
        self.e_int += h * ssa(psi - self.ref.x)
        self.ref.update(self.ref.x + ssa(psi_ref - self.ref.x), h)
        return delta


@dataclass
class DepthPitchLoop:
    """Fossen's depth autopilot: setpoint low-pass, PI depth -> pitch command, PID pitch -> stern plane.

    ``update`` returns Fossen's delta_s (rad, *his* law's sign: the plant gets -delta_s). With ``ramp``
    (m/s), z_d moves towards z_ref at that rate instead of through the low-pass (the envelope's overrides).
    """

    wn_d_z: float
    kp_z: float
    t_z: float
    kp_theta: float
    kd_theta: float
    ki_theta: float
    k_w: float
    z_d: float = 0.0
    z_int: float = 0.0
    theta_int: float = 0.0
    theta_d: float = 0.0

    def update(self, z: float, theta: float, q: float, w: float | None, z_ref: float, h: float,
               ramp: float | None = None) -> float:
        if ramp is None:
            blend = math.exp(-h * self.wn_d_z)
            self.z_d = blend * self.z_d + (1.0 - blend) * z_ref
        else:
            step = ramp * h
            self.z_d += max(-step, min(step, z_ref - self.z_d))
        self.theta_d = self.kp_z * ((z - self.z_d) + self.z_int / self.t_z)
        e_theta = ssa(theta - self.theta_d)
        delta_s = -self.kp_theta * e_theta - self.kd_theta * q - self.ki_theta * self.theta_int
        if w is not None:
            delta_s -= self.k_w * w
        self.z_int += h * (z - self.z_d)
        self.theta_int += h * e_theta
        return delta_s


# -- the agents ------------------------------------------------------------------------------------------------


class _FiniteParams(ActionParams):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


FP = TypeVar("FP", bound=_FiniteParams)


class _FinAutopilot(ActionAgent[FP], Generic[FP]):
    """Common to both: read, update or hold, clip, publish every step, zero at all-stop and when safe."""

    actuator: ClassVar[str] = ""

    async def prepare(self) -> None:
        self.restart()

    def restart(self) -> None:
        """From the next measurement on, as at the start: the command at zero, the law's state reset."""
        self.command = 0.0
        self.last_update: float | None = None  # clock time of the last law update
        self.holding = False
        self.updated_last_step = False

    def on_all_stop(self) -> None:
        """Nothing winds up while stopped; the law starts again from the measurements when the stop clears."""
        self.restart()

    def read(self, kind: str, fields: tuple[str, ...], max_age: float) -> tuple[float, ...] | None:
        """The fields of the best valid ``kind`` no older than ``max_age``; None if any is absent or non-finite."""
        return self._read(kind, fields, max_age)

    def law(self, h: float) -> float | None:
        """Read the representations and advance the law by h; None to hold."""
        raise NotImplementedError(f"{type(self).__name__} must implement law(h)")

    def control(self, now: float, dt: float) -> dict[str, float]:
        ctx = self.ctx
        period = ctx.period or 0.02
        h = now - self.last_update if self.updated_last_step and self.last_update is not None else period
        value = self.law(h) if h > 0.0 else None
        updated = value is not None and math.isfinite(value)
        if updated:
            limit = math.radians(self.params.limit_deg)
            self.command = max(-limit, min(limit, value))  # type: ignore[arg-type]
            self.last_update = now
            if self.holding:
                ctx.event("autopilot.resumed", f"{self.actuator}: representations back, control resumed", "info")
        elif self.last_update is not None and not self.holding:
            ctx.event("autopilot.holding", f"{self.actuator}: representations missing, stale or non-finite; "
                      f"holding {self.command:.4f} rad", "warning")
        self.holding = not updated and self.last_update is not None
        self.updated_last_step = updated
        return {self.actuator: self.command}


class RemusDepthParams(_FiniteParams):
    target: float = Field(30.0, ge=0.0, description="m, the depth setpoint z_ref (Fossen's standard case: 30)")
    wn_d_z: PositiveFloat = Field(0.02, description=f"1/s, the setpoint low-pass rate ({FOSSEN})")
    kp_z: float = Field(0.1, ge=0.0, description=f"rad/m, outer-loop proportional gain ({FOSSEN})")
    t_z: PositiveFloat = Field(100.0, description=f"s, outer-loop integral time ({FOSSEN})")
    kp_theta: float = Field(5.0, ge=0.0, description=f"pitch proportional gain, rad/rad ({FOSSEN})")
    kd_theta: float = Field(2.0, ge=0.0, description=f"s, pitch-rate gain ({FOSSEN})")
    ki_theta: float = Field(0.3, ge=0.0, description=f"1/s, pitch integral gain ({FOSSEN})")
    k_w: float = Field(5.0, ge=0.0, description=f"rad s/m, heave-velocity gain; used only with a 'velocity' "
                       f"representation ({FOSSEN})")
    limit_deg: PositiveFloat = Field(15.0, le=90.0, description=f"deg, stern-plane limit ({FOSSEN})")
    max_age_depth: PositiveFloat = Field(0.5, description="s; older depth is not used (pressure is at 10 Hz)")
    max_age_attitude: PositiveFloat = Field(0.2, description="s; older attitude is not used")
    max_age_velocity: PositiveFloat = Field(0.5, description="s; older velocity is not used")
    max_depth: PositiveFloat = Field(100.0, description="m, the deepest depth setpoint accepted (the REMUS 100's "
                                     "rating)")
    override_rate_m_s: PositiveFloat = Field(0.3, description="m/s at which z_d moves to the safety envelope's "
                                             "depth override (hold, surface), instead of through the low-pass")

    @model_validator(mode="after")
    def _target_within(self) -> "RemusDepthParams":
        if self.target > self.max_depth:
            raise ValueError(f"target ({self.target:g} m) is deeper than max_depth ({self.max_depth:g} m)")
        return self


class RemusDepthAutopilot(_FinAutopilot[RemusDepthParams]):
    """Fossen's REMUS 100 depth autopilot: depth -> pitch command -> stern planes (``stern_plane_rad``)."""

    Params = RemusDepthParams
    actuator = "stern_plane_rad"
    actuators = {"stern_plane_rad": 0.0}
    units = {"stern_plane_rad": "rad"}

    @classmethod
    def preflight_targets(cls, params: RemusDepthParams) -> list[Target | Command]:
        return [Target(("target",), depth=params.target, what="the depth target"), Command((), cls.actuator)]

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        return {"depth": SetpointRange(0.0, self.params.max_depth, "m")}

    def default_setpoints(self) -> dict[str, float]:
        return {"depth": self.params.target}

    def restart(self) -> None:
        super().restart()
        p = self.params
        self.pitch_loop = DepthPitchLoop(p.wn_d_z, p.kp_z, p.t_z, p.kp_theta, p.kd_theta, p.ki_theta, p.k_w)
        self.started = False
        self.override: float | None = None  # the envelope's depth override in force, m

    def law(self, h: float) -> float | None:
        p = self.params
        z_ref = self.setpoints.get("depth")
        depth = self.read("depth", ("depth",), p.max_age_depth)
        attitude = self.read("attitude", ("theta", "q"), p.max_age_attitude)
        if z_ref is None or depth is None or attitude is None:
            return None
        velocity = self.read("velocity", ("w",), p.max_age_velocity) if p.k_w > 0.0 else None
        if not self.started:  # Fossen's filter starts where his vehicle does
            self.pitch_loop.z_d = depth[0]
            self.started = True
        override = z_ref if self.setpoints.overridden("depth") else None
        if override != self.override:  # the envelope's override began or changed: a new manoeuvre from here
            self.override = override
            if override is not None:
                loop = self.pitch_loop
                loop.z_d, loop.z_int, loop.theta_int = depth[0], 0.0, 0.0
        w = None if velocity is None else velocity[0]
        ramp = p.override_rate_m_s if override is not None else None
        delta_s = self.pitch_loop.update(depth[0], attitude[0], attitude[1], w, z_ref, h, ramp)
        return -delta_s  # Fossen's u_control = [delta_r, -delta_s, n]


class RemusHeadingParams(_FiniteParams):
    target_deg: float = Field(50.0, ge=-360.0, le=360.0, description="deg from north, psi_ref "
                              "(Fossen's standard case: 50)")
    wn_d: PositiveFloat = Field(0.1, description=f"rad/s, reference-model natural frequency ({FOSSEN})")
    zeta_d: PositiveFloat = Field(1.0, description=f"reference-model damping ratio ({FOSSEN})")
    r_max_deg_s: PositiveFloat = Field(5.0, description=f"deg/s, reference-model yaw-rate limit ({FOSSEN})")
    k_nomoto: PositiveFloat = Field(0.25, description=f"1/s, Nomoto gain K = r_max / delta_max ({FOSSEN})")
    t_nomoto: PositiveFloat = Field(1.0, description=f"s, Nomoto time constant = T_yaw ({FOSSEN})")
    lam: PositiveFloat = Field(0.1, description=f"1/s, lambda of the sliding surface ({FOSSEN})")
    phi_b: PositiveFloat = Field(0.1, description=f"rad/s, boundary-layer thickness ({FOSSEN})")
    k_d: float = Field(0.5, ge=0.0, description=f"the sigma feedback gain ({FOSSEN})")
    k_sigma: float = Field(0.05, ge=0.0, description=f"rad/s, the switching gain ({FOSSEN})")
    limit_deg: PositiveFloat = Field(15.0, le=90.0, description=f"deg, rudder limit ({FOSSEN})")
    max_age: PositiveFloat = Field(0.2, description="s; older attitude is not used")


class RemusHeadingAutopilot(_FinAutopilot[RemusHeadingParams]):
    """Fossen's REMUS 100 heading autopilot: integral SMC with a reference model -> rudder (``rudder_rad``)."""

    Params = RemusHeadingParams
    actuator = "rudder_rad"
    actuators = {"rudder_rad": 0.0}
    units = {"rudder_rad": "rad"}

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        return {"heading": SetpointRange(-math.pi, math.pi, "rad", wrap=True)}

    def default_setpoints(self) -> dict[str, float]:
        return {"heading": math.radians(self.params.target_deg)}

    def restart(self) -> None:
        super().restart()
        p = self.params
        ref = ReferenceModel3(p.wn_d, p.zeta_d, math.radians(p.r_max_deg_s))
        self.smc = IntegralSMC(p.t_nomoto, p.k_nomoto, p.lam, p.phi_b, p.k_d, p.k_sigma, ref)
        self.started = False

    def law(self, h: float) -> float | None:
        p = self.params
        psi_ref = self.setpoints.get("heading")
        attitude = self.read("attitude", ("psi", "r"), p.max_age)
        if psi_ref is None or attitude is None:
            return None
        psi, r = attitude
        if not self.started:  # Fossen's reference model starts where his vehicle points
            self.smc.ref.x = psi
            self.started = True
        return self.smc.update(psi, r, psi_ref, h)


class RemusSpeedParams(_FiniteParams):
    n_rpm: float = Field(1525.0, ge=0.0, le=STEADY_SURGE[-1][0], description=f"rpm while no speed setpoint is in "
                         f"force: Fossen's n_d (his standard case: 1525, the limit) ({FOSSEN})")


class RemusSpeedAutopilot(ActionAgent[RemusSpeedParams]):
    """The REMUS 100's propeller: Fossen's constant n_d, or the steady rpm of a speed setpoint (``n_rpm``)."""

    Params = RemusSpeedParams
    actuators = {"n_rpm": 0.0}
    units = {"n_rpm": "rpm"}

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        return {"speed": SetpointRange(0.0, STEADY_SURGE[-1][1], "m/s")}

    def control(self, now: float, dt: float) -> dict[str, float]:
        u_d = self.setpoints.get("speed")
        return {"n_rpm": self.params.n_rpm if u_d is None else rpm_for_speed(u_d)}
