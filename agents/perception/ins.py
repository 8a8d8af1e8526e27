"""Navigation from an inertial navigation system, with confidence from the INS's own position uncertainty.

An INS (``vehicles/sensors/ins.py``: a DVL- and depth-aided INS such as iXblue
PHINS) hands out a whole navigation solution, so there is nothing to fuse:
each sample on ``sensor/ins`` becomes one ``navigation`` representation,
what MOOS-IvP's helm reads as NAV_*. Its value keeps the names and meanings
of the navigation filter's (``navigation.py``) and adds the rest of the
solution:

    {x, y, z}          NED position (m), the sample's ``position``
    {u, v, w}          body-frame velocity over the ground (m/s), the sample's ``velocity``
    {phi, theta, psi}  ZYX Euler angles (rad), the sample's ``attitude`` (psi in [-pi, pi))
    {p, q, r}          body rates (rad/s), the sample's ``angular_rate``
    sigma_x, sigma_y   the sample's ``position_std`` (m, 1 sigma, per axis)
    sigma_z            ``depth_sigma_m`` (m, 1 sigma): the INS is depth-aided and reports no vertical sigma

Its context is the sample's own: stamp, position, depth (z) and attitude.

Confidence. The INS knows how far its position has drifted since its last
fix; a position it no longer trusts itself earns less:

    c = 1 / (1 + (sigma / sigma_ref)^2),   sigma = position_std,  sigma_ref = ``sigma_ref_m``

so c = 1 at a fix, 0.5 at sigma_ref (5 m, the sigma at which the navigation
filter's confidence halves too), 0.2 at twice that. With the sensor's default
walk (0.03 m/sqrt(s)) sigma reaches 5 m after 7.7 hours.

Validation. A sample with a value outside its physical range (see the
params: a position beyond ``max_range_m``, a depth outside [``min_depth``,
``max_depth``], a speed beyond ``max_speed``, a rate beyond ``max_rate``, a
roll outside [-pi, pi], a pitch outside [-pi/2, pi/2]) is refused by
:meth:`~eaauvs._perception.PerceptionAgent.admit` (counted, reported by a
``sensor.implausible`` event) and published as a ``navigation``
representation with ``valid=False``, confidence 0, every value None and the
reason "implausible <field>", so the representation database and the
diagnostic agent see the loss sample by sample; ``reps.best("navigation")``
never returns it. A heading outside [-pi, pi) (a faulted INS's, a bias pushes
it over) is wrapped, not refused: it is the same heading. Samples not newer
than the last one are dropped.
"""

from __future__ import annotations

import math
from typing import ClassVar

from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import InsSample, PerceptionAgent, PerceptionParams, make_context

__all__ = ["NavigationFromIns", "NavigationFromInsParams", "ins_confidence"]

_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
_NONE = {name: None for name in ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r", "sigma_x",
                                 "sigma_y", "sigma_z")}


class NavigationFromInsParams(PerceptionParams):
    sigma_ref_m: PositiveFloat = Field(5.0, description="m; the INS's position_std that halves the confidence "
                                       "(the navigation filter's sigma_scale_m)")
    depth_sigma_m: NonNegativeFloat = Field(0.02, description="m (1 sigma), published as sigma_z: the INS's "
                                            "depth-aided vertical error (the sensor's depth_noise_m)")
    max_range_m: PositiveFloat = Field(1e5, description="m; a north or east position farther from the origin is "
                                       "impossible (assumed: 100 km, beyond any mission's area)")
    min_depth: float = Field(-1.0, le=0.0, description="m; shallower is impossible (depth-from-pressure's)")
    max_depth: PositiveFloat = Field(300.0, description="m; deeper is impossible (depth-from-pressure's rated "
                                     "range)")
    max_speed: PositiveFloat = Field(5.0, description="m/s per axis; faster is impossible (velocity-from-dvl's "
                                     "rated DVL speed)")
    max_rate: PositiveFloat = Field(10.0, description="rad/s per axis; faster is impossible (assumed: far beyond "
                                    "any AUV's turn, within a fibre-optic gyro's range)")


def ins_confidence(position_std: float, sigma_ref: float) -> float:
    """1 / (1 + (sigma / sigma_ref)^2): 1 at a fix, 1/2 at sigma_ref."""
    r = position_std / sigma_ref
    return 1.0 / (1.0 + r * r)


class NavigationFromIns(PerceptionAgent[NavigationFromInsParams]):
    """Turns INS samples into 'navigation' representations {x, y, z, u, v, w, phi, theta, psi, p, q, r,
    sigma_x, sigma_y, sigma_z}, confidence from the INS's position_std (see the module)."""

    Params = NavigationFromInsParams
    kinds = ("navigation",)
    sensor = "ins"
    sample_model = InsSample
    cost_s: ClassVar[float] = 1e-5  # measured in an INS-only torpedo (simulated clock), publishing included: 8-9 us

    async def prepare(self) -> None:
        self.t_prev = -math.inf
        self._bounds_cache: tuple[NavigationFromInsParams, tuple[float, ...]] | None = None

    def _bounds(self, p: NavigationFromInsParams) -> tuple[float, ...]:
        """(max_range, min_depth, max_depth, max_speed, max_rate, sigma_ref, sigma_z) of these params (kept while
        they hold)."""
        cached = self._bounds_cache
        if cached is None or cached[0] is not p:
            cached = self._bounds_cache = (p, (p.max_range_m, p.min_depth, p.max_depth, p.max_speed, p.max_rate,
                                               p.sigma_ref_m, p.depth_sigma_m))
        return cached[1]

    def on_sample(self, sample: InsSample) -> None:
        p = self.params
        t = sample.t
        if t <= self.t_prev:
            return
        self.t_prev = t
        position = sample.position
        x, y, z = position
        u, v, w = sample.velocity
        attitude = sample.attitude
        phi, theta, psi = attitude
        rp, rq, rr = sample.angular_rate
        std = sample.position_std
        xy, z_min, z_max, s, rate, sigma_ref, sigma_z = self._bounds(p)
        # the plain case in chained comparisons (a NaN fails them all); anything else to admit, which refuses
        # and reports it
        if not (-xy <= x <= xy and -xy <= y <= xy and z_min <= z <= z_max and -s <= u <= s and -s <= v <= s
                and -s <= w <= s and -math.pi <= phi <= math.pi and -_HALF_PI <= theta <= _HALF_PI
                and -math.pi <= psi < math.pi and -rate <= rp <= rate and -rate <= rq <= rate
                and -rate <= rr <= rate and 0.0 <= std < math.inf):
            if self._refused(sample, p):
                return
            if not -math.pi <= psi < math.pi:  # a finite heading outside [-pi, pi): the same heading, wrapped
                psi = math.remainder(psi, _TWO_PI)
                if psi >= math.pi:
                    psi -= _TWO_PI
                attitude = (phi, theta, psi)
        r = std / sigma_ref
        self.ctx.represent("navigation", {
            "x": x, "y": y, "z": z, "u": u, "v": v, "w": w, "phi": phi, "theta": theta, "psi": psi,
            "p": rp, "q": rq, "r": rr, "sigma_x": std, "sigma_y": std, "sigma_z": sigma_z,
        }, 1.0 / (1.0 + r * r), make_context(t, position, z, attitude))  # ins_confidence(std, sigma_ref)

    def _refused(self, sample: InsSample, p: NavigationFromInsParams) -> bool:
        """Whether ``admit`` refuses the sample (then the invalid representation is published)."""
        xy, s, rate = p.max_range_m, p.max_speed, p.max_rate
        x, y, z = sample.position
        u, v, w = sample.velocity
        phi, theta, psi = sample.attitude
        rp, rq, rr = sample.angular_rate
        checks = [("x", x, -xy, xy), ("y", y, -xy, xy), ("z", z, p.min_depth, p.max_depth),
                  ("u", u, -s, s), ("v", v, -s, s), ("w", w, -s, s), ("phi", phi, -math.pi, math.pi),
                  ("theta", theta, -_HALF_PI, _HALF_PI), ("psi", psi, -math.inf, math.inf),
                  ("p", rp, -rate, rate), ("q", rq, -rate, rate), ("r", rr, -rate, rate),
                  ("position_std", sample.position_std, 0.0, math.inf)]
        if self.admit(checks):  # a heading outside [-pi, pi) only: admitted, to be wrapped
            return False
        name = next(n for n, value, low, high in checks if not (math.isfinite(value) and low <= value <= high))
        self.ctx.represent("navigation", dict(_NONE), 0.0, make_context(sample.t), valid=False,
                           reason=f"implausible {name}")
        return True
