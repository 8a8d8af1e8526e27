"""A DVL- and depth-aided inertial navigation system: one navigation solution a sample.

Survey AUVs (REMUS 600, HUGIN) navigate on such an INS (iXblue PHINS,
Kearfott SeaDeVil): its own filter fuses the gyros, the accelerometers, the
DVL and the depth sensor, and it hands out position, velocity, attitude and
rates together, with its own estimate of its position's uncertainty. This
sensor is that output, the way MOOS-IvP's simulator hands NAV_* to its helm;
the filter inside is not simulated, only the errors of its solution:

- attitude (phi, theta, psi) = the truth (``state.euler()``) plus white noise,
  roll and pitch ``roll_pitch_noise_deg``, heading ``heading_noise_deg``
  (1 sigma); psi is wrapped to [-pi, pi);
- angular rate (p, q, r) = nu[3:6] plus white noise ``rate_noise_rad_s``;
- velocity (u, v, w) = nu[0:3], the body-frame velocity over the ground (what
  the DVL measures, and what aids the INS), plus white noise
  ``velocity_noise_m_s``;
- position: north and east are the truth plus an error e that is a random
  walk, e_0 ~ N(0, s_0^2) at the first sample (``position_initial_std_m``,
  the fix the INS was initialised on) and e_k = e_{k-1} + s_w sqrt(dt) n_k
  (s_w = ``position_walk_m_per_sqrt_s``, m/sqrt(s)), so that
  Var(e(t)) = s_0^2 + s_w^2 (t - t_0) on each axis, t_0 the first sample;
  down is the truth plus white noise ``depth_noise_m`` (the INS is
  depth-aided, so its vertical error does not grow);
- ``position_std`` = sqrt(s_0^2 + s_w^2 (t - t_0)): the INS's own 1-sigma
  horizontal uncertainty (per axis), the standard deviation of e.

With the default s_w = 0.03 m/sqrt(s), a survey at 1.2 m/s for 10 minutes
(720 m) ends with sigma = 0.03 sqrt(600) = 0.73 m per axis, 0.10 % of the
distance travelled (1.04 m, 0.14 %, horizontally): the order commonly quoted
for DVL-aided navigation-grade INSs (0.1 % of distance travelled).

The INS is off by default (``enabled: false``): a vehicle lists it after its
other sensors, so that they keep their seeds, and a mission that does not
enable it samples nothing from it and publishes nothing on ``sensor/ins``.

Faults act on ``position``, ``velocity``, ``attitude`` and ``angular_rate``
(every axis of each), as on the IMU's fields; ``position_std`` is the INS's
own report about its solution, which a faulty solution does not change (a
stuck INS repeats the last one, its ``position_std`` included).

Noise is drawn through the base's :class:`eaauvs.NormalStream`,
all a sample needs in one request, in this order: the walk's two steps (north,
east; none when the step is 0), the three attitude errors, the three rate
errors, the three velocity errors, the depth error (each group only when its
scale is not 0); each value is ``0.0 + scale * z``, what ``rng.normal(0.0,
scale)`` gives.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Mapping

from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import InsSample, Sensor, SensorParams, make_ins_sample
from eaauvs.kinematics import quat_to_euler_floats

__all__ = ["Ins", "InsParams"]

_TWO_PI = 2.0 * math.pi


class InsParams(SensorParams):
    enabled: bool = Field(False, description="off by default: a mission enables it (the vehicle's other sensors "
                          "keep their seeds and samples either way)")
    rate_hz: PositiveFloat = Field(20.0, description="Hz; assumed: a torpedo autopilot's rate (such INSs output "
                                   "at up to 100-200 Hz; alpha-equivalent takes 10 Hz, against MOOS-IvP's 4 Hz NAV_*)")
    roll_pitch_noise_deg: NonNegativeFloat = Field(
        0.01, description="roll and pitch white noise, deg (1 sigma); PHINS-class (a fibre-optic INS's rated "
        "0.01 deg), assumed white")
    heading_noise_deg: NonNegativeFloat = Field(
        0.03, description="heading white noise, deg (1 sigma); PHINS-class (0.01 deg times the secant of the "
        "latitude when aided, 0.03 deg near 70 deg latitude), assumed white")
    rate_noise_rad_s: NonNegativeFloat = Field(0.001, description="body-rate white noise, rad/s (1 sigma); "
                                               "assumed, a fibre-optic gyro's output after the INS's filter")
    velocity_noise_m_s: NonNegativeFloat = Field(0.005, description="per-axis velocity white noise, m/s "
                                                 "(1 sigma); DVL-aided: the DVL's own noise floor (dvl.py's "
                                                 "velocity_noise_m_s)")
    depth_noise_m: NonNegativeFloat = Field(0.02, description="depth white noise, m (1 sigma); depth-aided: a "
                                            "pressure sensor's error of 0.01 % of a 200 m full scale, assumed")
    position_walk_m_per_sqrt_s: NonNegativeFloat = Field(
        0.03, description="random walk of the north and east position errors, m/sqrt(s); 0.73 m after 10 "
        "minutes, 0.1 % of the 720 m a torpedo covers at 1.2 m/s in that time (see the module)")
    position_initial_std_m: NonNegativeFloat = Field(
        0.0, description="north and east position error at the first sample, m (1 sigma); assumed 0: the INS "
        "initialised on an exact fix (a GNSS fix at the surface would be 1-3 m)")


class Ins(Sensor):
    """The INS of the module doc: position, velocity, attitude and rates with the errors of a DVL-aided INS."""

    name: ClassVar[str] = "ins"
    reads_internal: ClassVar[bool] = False
    block_normals: ClassVar[bool] = True
    Params: ClassVar[type[SensorParams]] = InsParams
    fields: ClassVar[tuple[str, ...]] = ("position", "velocity", "attitude", "angular_rate")
    field_sizes: ClassVar[Mapping[str, int]] = {"position": 3, "velocity": 3, "attitude": 3, "angular_rate": 3}
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py): theta, as the IMU's; it produces
    #: its own navigation source, not the navigation filter's, which fuses others
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"ins": {
        "sample": InsSample, "policy": {"field": "attitude.1", "spike_sigma_floor": 0.01},
        "produces": ["navigation/navigation-from-ins"]}}

    def __init__(self, params: InsParams | None = None, name: str | None = None) -> None:
        super().__init__(params, name)
        self._error: tuple[float, float] | None = None  # (north, east) position error, m; drawn at the first sample
        self._t0 = 0.0  # the first sample's time
        self._prev_t = 0.0
        self._scales_cache: tuple[InsParams, tuple[float, ...]] | None = None

    @property
    def position_error(self) -> tuple[float, float] | None:
        """The (north, east) position error of the last sample (m), None before the first."""
        return self._error

    def _scales(self, p: InsParams) -> tuple[Any, ...]:
        """(s_phi_theta, s_psi rad, s_rate, s_vel, s_depth, s_walk, s_0, the white draws a sample takes) for these
        params (kept while they hold)."""
        cached = self._scales_cache
        if cached is None or cached[0] is not p:
            s_rp, s_hd = math.radians(p.roll_pitch_noise_deg), math.radians(p.heading_noise_deg)
            white = ((3 if s_rp or s_hd else 0) + (3 if p.rate_noise_rad_s else 0) + (3 if p.velocity_noise_m_s else 0)
                     + (1 if p.depth_noise_m else 0))
            cached = self._scales_cache = (p, (
                s_rp, s_hd, p.rate_noise_rad_s, p.velocity_noise_m_s, p.depth_noise_m, p.position_walk_m_per_sqrt_s,
                p.position_initial_std_m, white))
        return cached[1]

    def measure(self, state: Any, env: Any) -> InsSample:
        p: InsParams = self.params  # type: ignore[assignment]
        s_rp, s_hd, s_rate, s_vel, s_depth, s_walk, s_0, white = self._scales(p)
        t = state.t
        n, e, d, qw, qx, qy, qz, u, v, w, rp, rq, rr = state.x[0:13].tolist()
        error = self._error
        if error is None:  # the first sample: the initial error, one "step" from zero
            self._t0 = t
            step = s_0
        else:
            dt = t - self._prev_t
            step = s_walk * math.sqrt(dt) if dt > 0.0 else 0.0
        self._prev_t = t
        z = self.normals.standard(white + 2 if step else white)
        k = 0
        if step:
            if error is None:
                error = (0.0 + step * z[0], 0.0 + step * z[1])
            else:
                error = (error[0] + (0.0 + step * z[0]), error[1] + (0.0 + step * z[1]))
            k = 2
        elif error is None:
            error = (0.0, 0.0)
        self._error = error
        phi, theta, psi = quat_to_euler_floats(qw, qx, qy, qz)  # state.euler(), to the bit
        if s_rp or s_hd:
            phi += 0.0 + s_rp * z[k]
            theta += 0.0 + s_rp * z[k + 1]
            psi += 0.0 + s_hd * z[k + 2]
            k += 3
        psi = math.remainder(psi, _TWO_PI)
        if psi >= math.pi:
            psi -= _TWO_PI  # [-pi, pi): remainder gives +pi as well as -pi
        if s_rate:
            rp += 0.0 + s_rate * z[k]
            rq += 0.0 + s_rate * z[k + 1]
            rr += 0.0 + s_rate * z[k + 2]
            k += 3
        if s_vel:
            u += 0.0 + s_vel * z[k]
            v += 0.0 + s_vel * z[k + 1]
            w += 0.0 + s_vel * z[k + 2]
            k += 3
        if s_depth:
            d += 0.0 + s_depth * z[k]
        std = math.sqrt(s_0 * s_0 + s_walk * s_walk * max(0.0, t - self._t0)) if s_walk or s_0 else 0.0
        return make_ins_sample(t, (n + error[0], e + error[1], d), (u, v, w), (phi, theta, psi), (rp, rq, rr),
                               std)
