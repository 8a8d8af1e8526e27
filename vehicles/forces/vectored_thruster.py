"""The Searazor's vectored thruster (seed 000, "Thruster", Figures 9-10, equations 8-9).

A constant thrust F_th whose direction alpha is set by a position servo. The
thruster sits at the upper end of the chassis, body ``(L, 0, z)``; alpha is the
thrust's angle from the chassis axis (body x), positive turning it towards
body -z (off the hull), so that in the body frame

    F = F_th (cos alpha, 0, -sin alpha),     M = r_th x F,
    M_y = F_th L sin alpha                   (eq. 8, the moment about the wheel axis, for z = 0)

and, resolved in the surface (trajectory) frame with theta the chassis-to-surface
angle (``surface_pitch``),

    F_x = F_th cos(theta + alpha)  along the surface,
    F_z = F_th sin(theta + alpha)  off the surface          (eq. 9).

Sign convention: our theta and alpha are positive about body +y (SNAME pitch,
nose off the surface). The paper measures both, and M, about the opposite sense
of the wheel axis (its Z_t points into the surface), so its theta = -23 deg hold is
our theta = +23 deg (chassis lifted 23 deg off the hull), and its alpha and M are
minus ours; equations 8-9 read the same in either convention.

The servo: the command passes a rate limiter (``max_rate``, rad/s), then a
first-order lag of time constant ``time_constant`` (the cut-off frequency
1/(2 pi T)), both integrated exactly over each step in ``advance``; the angle
is held in ``[-max_angle, max_angle]``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from eaauvs import Contributor, Environment, PlantState, PlateHull

__all__ = ["VectoredThruster", "surface_pitch", "servo_step"]


def surface_pitch(r: np.ndarray, n_out: np.ndarray) -> float:
    """The angle (rad) between the chassis axis (body x) and the hull surface: asin(x_b . n_out).

    Positive when the nose is off the surface; zero when the chassis lies parallel to it,
    whatever the heading on the surface.
    """
    s = float(r[:, 0] @ n_out)
    return math.asin(min(1.0, max(-1.0, s)))


@njit(cache=True)
def _thrust(thrust: float, alpha: float, r_th: np.ndarray) -> np.ndarray:
    """F = F_th (cos alpha, 0, -sin alpha) at r_th, and M = r_th x F (eq. 8), body frame."""
    f0, f1, f2 = thrust * math.cos(alpha), 0.0, -thrust * math.sin(alpha)
    r0, r1, r2 = r_th[0], r_th[1], r_th[2]
    tau = np.empty(6)
    tau[0], tau[1], tau[2] = f0, f1, f2
    tau[3] = r1 * f2 - r2 * f1
    tau[4] = r2 * f0 - r0 * f2
    tau[5] = r0 * f1 - r1 * f0
    return tau


# The servo's state and constants as one vector (see VectoredThruster.servo).
SV_LIMITED, SV_ALPHA, SV_CMD, SV_STEP, SV_LAG, SV_HAS_LAG = range(6)


@njit(cache=True)
def servo_step(sv: np.ndarray) -> None:
    """One step of :meth:`VectoredThruster.advance`'s servo on ``sv``, in place: the same operations
    (Python's min and max written out: the first argument unless the second is strictly beyond it)."""
    step = sv[SV_STEP]
    d = sv[SV_CMD] - sv[SV_LIMITED]
    lo = -step
    m = d if d > lo else lo  # max(-step, d)
    m = m if m < step else step  # min(step, m)
    limited = sv[SV_LIMITED] + m
    sv[SV_LIMITED] = limited
    if sv[SV_HAS_LAG] > 0.0:
        sv[SV_ALPHA] = sv[SV_ALPHA] + sv[SV_LAG] * (limited - sv[SV_ALPHA])
    else:
        sv[SV_ALPHA] = limited


class VectoredThruster(Contributor):
    """``thrust`` N (constant), ``position`` m (body), ``max_rate`` rad/s, ``time_constant`` s,
    ``max_angle`` rad. Command input: ``thruster_angle_rad``."""

    name = "vectored_thruster"
    input = "thruster_angle_rad"

    def __init__(self, thrust: float, position: Sequence[float], *, max_rate: float, time_constant: float,
                 max_angle: float = math.pi / 2, alpha0: float = 0.0) -> None:
        if thrust < 0.0 or max_rate <= 0.0 or time_constant < 0.0 or max_angle <= 0.0:
            raise ValueError("vectored thruster: thrust and time constant must be >= 0, rate and range > 0")
        self.thrust = float(thrust)
        self.r_th = np.asarray(position, dtype=float)
        self.max_rate = float(max_rate)
        self.time_constant = float(time_constant)
        self.max_angle = float(max_angle)
        self.alpha = self._clip(alpha0)
        self.limited = self.alpha  # the rate limiter's output, the lag's input
        self.cmd = self.alpha
        self._theta = 0.0
        self._theta_at: tuple[np.ndarray, np.ndarray] | None = None  # (R, n_out) of the last advance
        self._normal_of: tuple[object, np.ndarray] | None = None

    def _clip(self, a: float) -> float:
        return min(self.max_angle, max(-self.max_angle, float(a)))

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return _thrust(self.thrust, self.alpha, self.r_th)

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        self.take_command(inputs)
        step = self.max_rate * dt
        self.limited += min(step, max(-step, self.cmd - self.limited))
        if self.time_constant > 0.0:
            self.alpha += (1.0 - math.exp(-dt / self.time_constant)) * (self.limited - self.alpha)
        else:
            self.alpha = self.limited
        self.seen_at(state.R, state.x, env)

    def take_command(self, inputs: dict[str, float]) -> None:
        """The newest angle command, clipped to the range (a non-finite one leaves the last)."""
        cmd = inputs.get(self.input, self.cmd)
        if math.isfinite(cmd):
            self.cmd = self._clip(cmd)

    def servo(self, dt: float) -> np.ndarray:
        """The servo as :func:`servo_step` takes it for steps of ``dt``: (limited, alpha, cmd, rate step,
        lag factor, 1 with the lag / 0 without); ``take_command`` first."""
        lag = self.time_constant > 0.0
        return np.array((self.limited, self.alpha, self.cmd, self.max_rate * dt,
                         (1.0 - math.exp(-dt / self.time_constant)) if lag else 0.0, 1.0 if lag else 0.0))

    def seen_at(self, r: np.ndarray, x: np.ndarray, env: Environment) -> None:
        """Keep the attitude of the last step (R, and the hull's normal at the position) for ``theta``."""
        hull = env.hull
        if hull is not None:  # theta is computed when reported
            cached = self._normal_of
            if cached is not None and cached[0] is hull:  # a plate: one normal everywhere
                n_out = cached[1]
            else:
                n_out = np.asarray(hull.normal(x[0:3]), dtype=float)
                self._normal_of = (hull, n_out) if type(hull) is PlateHull else None
            self._theta_at = (r, n_out)

    @property
    def theta(self) -> float:
        """The chassis-to-surface angle at the last ``advance`` (:func:`surface_pitch`), rad."""
        if self._theta_at is not None:
            self._theta = surface_pitch(*self._theta_at)
            self._theta_at = None
        return self._theta

    @property
    def moment(self) -> float:
        """M_y about the wheel axis (N m), eq. 8: (r_th x F)_y, as ``_thrust`` computes it."""
        r0, _, r2 = self.r_th.tolist()
        a = self.alpha
        return r2 * (self.thrust * math.cos(a)) - r0 * (-self.thrust * math.sin(a))

    def internal(self) -> dict[str, float]:
        a = self.alpha
        return {
            "thruster_angle_rad": a,
            "thruster_angle_cmd_rad": self.cmd,
            "thruster_angle_limited_rad": self.limited,  # the rate limiter's output, before the lag
            "thruster_moment_nm": self.moment,
            "thruster_force_along_surface_n": self.thrust * math.cos(self.theta + a),  # eq. 9, F_x
            "thruster_force_off_surface_n": self.thrust * math.sin(self.theta + a),  # eq. 9, F_z
            "theta_surface_rad": self.theta,
        }
