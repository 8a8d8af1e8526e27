"""Navigation: an EKF on the representations of attitude, velocity, depth and odometry.

It reads representations (``ctx.reps``), never raw sensors, on the fast
loop, so it fuses whatever the perception agents of this vehicle produce,
each measurement weighted by the confidence its producer earned.

State X = (x, y, z, u, v, w): NED position (m) of the body origin and the
body-frame velocity over the ground (m/s). The attitude (phi, theta, psi)
of the best ``attitude`` representation (else the ``heading``, level) is an
input, the rotation R = R_zyx(phi, theta, psi) body to NED (Fossen 2021,
Section 2.2.1). Over dt:

    p_{k+1} = p_k + R v_k dt,      v_{k+1} = v_k + a dt,   a white, std ``accel_std``

    F = [[I, R dt], [0, I]],
    Q = s_a^2 [[dt^3/3 I, dt^2/2 R], [dt^2/2 R^T, dt I]] + (J s_psi dt)(J s_psi dt)^T,  J = dR/dpsi v

(J carries the heading's uncertainty ``heading_sigma_deg``, taken as white).
Measurements, each used once (a newer stamp than the last one used), with
noise R_m / c for a representation of confidence c (not used below
``min_confidence``), and rejected when its NIS passes the chi-square
quantile with the tail of a ``gate_sigma`` Gaussian (5 sigma: 25 for one
dimension, 31.8 for three):

- ``velocity`` (a DVL with bottom lock): (u, v, w), H = [0, I];
- ``odometry`` (wheels on a hull): speed t_b, H = [0, I], t_b the body
  direction the wheels move the axle along (:func:`odometry_direction`):
  body x projected on the hull when ``hull_normal`` is given (exact however
  the chassis pitches off the surface), else body x; noise ``odometry_sigma``
  along t_b, ``constraint_sigma`` across it (no sideways sliding, no lift-off);
- ``depth``: z + (now - stamp) z_dot, H = (0, 0, 1, 0, 0, 0): the sample moved
  to now along the predicted vertical speed z_dot = (R v)_z.

The confidence comes from the covariance (see the class).

The arithmetic is in numba kernels (:mod:`.filter_kernels`): one call per
tick does the prediction, the updates and the confidence. A measurement whose
innovation covariance S is not positive definite (a covariance gone wrong) is
rejected and counted, like one beyond the gate.

The value is {x, y, z, psi, u, v, w, sigma_x, sigma_y, sigma_z}.

:func:`acquisition_context` is the helper every perception agent here uses to
fill an :class:`~eaauvs._messages.AcquisitionContext` from the latest valid
representations (position from ``navigation``, depth, attitude, altitude).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import PerceptionAgent, PerceptionParams, Representation, acquisition_context, rotation_zyx

from . import filter_kernels as fk

__all__ = ["Navigation", "NavigationParams", "NavigationFilter", "chi_square_gate", "odometry_direction"]

Vec3 = tuple[float, float, float]


def chi_square_gate(sigma: float, dof: int) -> float:
    """The NIS threshold with the tail probability of a ``sigma``-sigma Gaussian, for ``dof`` dimensions."""
    from scipy.special import chdtri, ndtr  # light: scipy.special only

    return float(chdtri(dof, 2.0 * ndtr(-sigma)))


def _d_rotation_d_psi(phi: float, theta: float, psi: float) -> np.ndarray:
    """dR_zyx / dpsi = S(e_z) R."""
    r = rotation_zyx(phi, theta, psi)
    return np.array(((-r[1, 0], -r[1, 1], -r[1, 2]), (r[0, 0], r[0, 1], r[0, 2]), (0.0, 0.0, 0.0)))


class NavigationParams(PerceptionParams):
    initial_position: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="NED, m; z is taken "
                                                         "from the first depth when there is one")
    initial_sigma_m: PositiveFloat = Field(1.0, description="m (1 sigma) on x and y at the start")
    initial_speed_sigma: PositiveFloat = Field(1.0, description="m/s (1 sigma) on u, v, w at the start")
    accel_std: PositiveFloat = Field(0.05, description="m/s^2 /sqrt(Hz), white body acceleration")
    heading_sigma_deg: NonNegativeFloat = Field(0.5, description="deg; the heading's error, taken as white")
    dvl_sigma: PositiveFloat = Field(0.01, description="m/s (1 sigma) per axis of a velocity of confidence 1")
    odometry_sigma: PositiveFloat = Field(0.005, description="m/s (1 sigma) of the wheel speed along x")
    constraint_sigma: PositiveFloat = Field(0.02, description="m/s (1 sigma): sideways and normal speed on a hull")
    hull_normal: tuple[float, float, float] | None = Field(
        None, description="NED outward normal of the hull the wheels roll on, e.g. (-1, 0, 0) for a wall "
        "facing south; none: the wheels move the axle along body x")
    depth_sigma: PositiveFloat = Field(0.01, description="m (1 sigma) of a depth of confidence 1")
    min_confidence: float = Field(0.05, gt=0.0, le=1.0, description="measurements below it are not used")
    gate_sigma: PositiveFloat = Field(5.0, description="chi-square gate on each update, in sigma")
    max_age: PositiveFloat = Field(0.5, description="s; older representations are not used")
    sigma_scale_m: PositiveFloat = Field(5.0, description="m; the sigma_xy that halves confidence")


class NavigationFilter:
    """The EKF of the module doc: pure arithmetic, no I/O, in the kernels of :mod:`.filter_kernels`.

    X and P live in one float64 vector, ``state``; ``x`` and ``P`` are views of it.
    """

    def __init__(self, p: NavigationParams, z0: float) -> None:
        self.p = p
        self.gate2 = {m: chi_square_gate(p.gate_sigma, m) for m in (1, 3)}
        n = p.hull_normal
        normal = None if n is None else np.asarray(n, dtype=float) / max(1e-12, math.hypot(*n))
        self.config = fk.nav_config(p.accel_std, math.radians(p.heading_sigma_deg), self.gate2[1], self.gate2[3],
                                    p.dvl_sigma, p.odometry_sigma, p.constraint_sigma, p.depth_sigma,
                                    p.sigma_scale_m, normal)
        self.state = np.zeros(fk.NAV_STATE)
        self.work = np.zeros(fk.WORK)
        self._x = self.state[fk.N_X:fk.N_X + 6]
        self._P = self.state[fk.N_P:fk.N_P + 36].reshape(6, 6)
        self._x[:] = (*p.initial_position[:2], z0, 0.0, 0.0, 0.0)
        s0, sv = p.initial_sigma_m, p.initial_speed_sigma
        self._P[:] = np.diag((s0 * s0, s0 * s0, s0 * s0, sv * sv, sv * sv, sv * sv))
        self.rejected = 0

    @property
    def x(self) -> np.ndarray:
        return self._x

    @x.setter
    def x(self, value: np.ndarray) -> None:
        self._x[:] = value

    @property
    def P(self) -> np.ndarray:
        return self._P

    @P.setter
    def P(self, value: np.ndarray) -> None:
        self._P[:] = value

    def predict(self, dt: float, attitude: Vec3) -> None:
        fk.nav_predict(self.state, self.config, self.work, float(dt), *map(float, attitude))

    def update(self, z: np.ndarray, H: np.ndarray, R: np.ndarray) -> bool:
        """A measurement z = H X + noise(R), of 1 to 3 dimensions; False (and counted) when the gate rejects it
        (or when S = H P H^T + R is not positive definite)."""
        z = np.ascontiguousarray(z, dtype=float).reshape(-1)
        m = len(z)
        if not 1 <= m <= 3:
            raise ValueError(f"the navigation filter takes measurements of 1 to 3 dimensions, not {m}")
        gate = self.gate2.get(m)
        if gate is None:
            gate = self.gate2[m] = chi_square_gate(self.p.gate_sigma, m)
        ok = fk.nav_update(self.state, self.work, z, np.ascontiguousarray(H, dtype=float).reshape(m, 6),
                        np.ascontiguousarray(R, dtype=float).reshape(m, m), gate)
        if not ok:
            self.rejected += 1
        return ok


def odometry_direction(attitude: Vec3, hull_normal: np.ndarray | None) -> np.ndarray:
    """The body-frame unit vector the wheels move the axle along.

    On a known hull (outward unit normal n, NED) it is the body x axis projected on the surface,
    t = (x - (x.n) n) / |...|, seen in the body frame, R^T t: exact however the chassis pitches off the
    surface. Without one it is body x (the chassis taken as parallel to the surface).
    """
    if hull_normal is None:
        return np.array((1.0, 0.0, 0.0))
    r = rotation_zyx(*attitude)
    x_ned = r[:, 0]
    t = x_ned - (x_ned @ hull_normal) * hull_normal
    norm = float(np.linalg.norm(t))
    if norm < 1e-6:  # the chassis stands on its nose: no rolling direction
        return np.array((1.0, 0.0, 0.0))
    return r.T @ (t / norm)


class Navigation(PerceptionAgent[NavigationParams]):
    """Fuses attitude, velocity, depth and odometry representations into 'navigation'.

    Without velocity or odometry it dead-reckons on its last velocity and the
    covariance grows (velocity as s_a sqrt(t), position as s_a t^1.5/sqrt(3)).
    Confidence from the horizontal covariance:

        sigma_xy = sqrt(P_xx + P_yy),   confidence = 1 / (1 + sigma_xy / ``sigma_scale_m``)
    """

    Params = NavigationParams
    loop = "fast"
    kinds = ("navigation",)
    cost_s: ClassVar[float] = 6e-5  # measured in torpedo-survey, publishing included: 50-60 us a tick (kernel: 3-6)

    async def prepare(self) -> None:
        self.filter: NavigationFilter | None = None
        self.t_last: float | None = None
        self.used: dict[tuple[str, str], tuple[float, int]] = {}
        self.attitude: Vec3 | None = None

    def step(self) -> None:
        self.process(None)

    def _new(self, kind: str) -> Representation | None:
        """The best fresh valid representation of ``kind`` not used yet, if its confidence is worth it."""
        p = self.params
        rep = self.ctx.reps.best(kind, max_age=p.max_age)
        if rep is None or rep.confidence < p.min_confidence:
            return None
        mark = (rep.stamp, rep.seq)
        key = (kind, rep.source)
        last = self.used.get(key)
        if last is not None and mark <= last:
            return None
        self.used[key] = mark
        return rep

    def _attitude(self) -> Vec3 | None:
        reps, p = self.ctx.reps, self.params
        rep = reps.best("attitude", max_age=p.max_age)  # type: ignore[attr-defined]
        if rep is not None:
            v = rep.value
            return (float(v["phi"]), float(v["theta"]), float(v["psi"]))  # type: ignore[arg-type]
        rep = reps.best("heading", max_age=p.max_age)  # type: ignore[attr-defined]
        if rep is not None:
            return (0.0, 0.0, float(rep.value["heading"]))  # type: ignore[arg-type]
        return self.attitude

    def on_sample(self, _tick: None) -> None:
        p = self.params
        ctx = self.ctx
        now = ctx.now()
        attitude = self._attitude()
        if attitude is None:
            return  # nothing to rotate a velocity with yet
        self.attitude = attitude
        f = self.filter
        if f is None:
            depth = ctx.reps.best("depth", max_age=p.max_age)
            z0 = float(depth.value["depth"]) if depth is not None else p.initial_position[2]  # type: ignore[arg-type]
            f = self.filter = NavigationFilter(p, z0)
            dt = 0.0
        else:
            dt = now - (self.t_last if self.t_last is not None else now)
        self.t_last = now
        vel = self._new("velocity")
        if vel is not None and vel.valid:
            v = vel.value
            mu, mv, mw = float(v["u"]), float(v["v"]), float(v["w"])  # type: ignore[arg-type]
            has_vel, c_vel = True, vel.confidence
        else:
            has_vel, mu, mv, mw, c_vel = False, 0.0, 0.0, 0.0, 1.0
        odo = self._new("odometry")
        if odo is not None:
            has_odo, speed, c_odo = True, float(odo.value["speed"]), odo.confidence  # type: ignore[arg-type]
        else:
            has_odo, speed, c_odo = False, 0.0, 1.0
        depth = self._new("depth")
        if depth is not None:  # the sample is older than now by its latency: moved along the predicted z_dot
            has_depth, mz, latency, c_depth = (True, float(depth.value["depth"]),  # type: ignore[arg-type]
                                               now - depth.context.stamp, depth.confidence)
        else:
            has_depth, mz, latency, c_depth = False, 0.0, 0.0, 1.0
        # one kernel: predict, the velocity, odometry and depth updates, the covariance's sigmas and confidence
        x, y, z, u, v, w, sx, sy, sz, confidence, rejected = fk.nav_tick(
            f.state, f.config, f.work, dt, attitude[0], attitude[1], attitude[2], has_vel, mu, mv, mw, c_vel,
            has_odo, speed, c_odo, has_depth, mz, latency, c_depth)
        f.rejected += rejected
        position = (x, y, z)
        ctx.represent("navigation", {
            "x": x, "y": y, "z": z, "psi": attitude[2],
            "u": u, "v": v, "w": w, "sigma_x": sx, "sigma_y": sy, "sigma_z": sz,
        }, confidence, acquisition_context(ctx.reps, now, position=position, attitude=attitude))
