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

The value is {x, y, z, psi, u, v, w, sigma_x, sigma_y, sigma_z}.

:func:`acquisition_context` is the helper every perception agent here uses to
fill an :class:`~eaauvs.messages.AcquisitionContext` from the latest valid
representations (position from ``navigation``, depth, attitude, altitude).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import AcquisitionContext, Representation
from eaauvs.perception import PerceptionAgent, PerceptionParams

if TYPE_CHECKING:
    from eaauvs.representations import RepresentationDB

__all__ = ["Navigation", "NavigationParams", "NavigationFilter", "acquisition_context", "chi_square_gate",
           "odometry_direction", "rotation_zyx"]

Vec3 = tuple[float, float, float]
CONTEXT_MAX_AGE_S = 1.0

# np.linalg.inv / solve without their Python wrappers (array checks, type promotion, errstate): the same
# LAPACK gufuncs numpy calls, so the same results to the bit (tests/test_performance_invariants.py). The
# matrices here are innovation covariances H P H^T + R with R positive definite, never singular. The
# callers check the NIS they compute from the result: a non-finite one (a singular S, or a NaN that got in)
# sends them through np.linalg again, which raises its LinAlgError where it did before.
try:
    from numpy.linalg import _umath_linalg as _gufuncs

    def _inv(a: np.ndarray) -> np.ndarray:
        return _gufuncs.inv(a, signature="d->d")

    def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return (_gufuncs.solve1 if b.ndim == 1 else _gufuncs.solve)(a, b, signature="dd->d")
except ImportError:  # pragma: no cover - a numpy without the private module
    _inv, _solve = np.linalg.inv, np.linalg.solve


def acquisition_context(reps: "RepresentationDB", stamp: float, *, position: Vec3 | None = None,
                        depth: float | None = None, attitude: Vec3 | None = None, altitude: float | None = None,
                        max_age: float = CONTEXT_MAX_AGE_S) -> AcquisitionContext:
    """The context of a sample taken at ``stamp``: what the caller knows, the rest from the best valid
    representations no older than ``max_age`` (s)."""
    if position is None:
        nav = reps.best("navigation", max_age=max_age)
        if nav is not None:
            v = nav.value
            position = (float(v["x"]), float(v["y"]), float(v["z"]))  # type: ignore[arg-type]
    if depth is None:
        rep = reps.best("depth", max_age=max_age)
        if rep is not None:
            depth = float(rep.value["depth"])  # type: ignore[arg-type]
    if attitude is None:
        rep = reps.best("attitude", max_age=max_age)
        if rep is not None:
            v = rep.value
            attitude = (float(v["phi"]), float(v["theta"]), float(v["psi"]))  # type: ignore[arg-type]
    if altitude is None:
        rep = reps.best("altitude", max_age=max_age)
        if rep is not None:
            altitude = float(rep.value["altitude"])  # type: ignore[arg-type]
    return AcquisitionContext(stamp=stamp, position=position, depth=depth, attitude=attitude, altitude=altitude)


def chi_square_gate(sigma: float, dof: int) -> float:
    """The NIS threshold with the tail probability of a ``sigma``-sigma Gaussian, for ``dof`` dimensions."""
    from scipy.special import chdtri, ndtr  # light: scipy.special only

    return float(chdtri(dof, 2.0 * ndtr(-sigma)))


def rotation_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_zyx, body to NED (Fossen 2021, Section 2.2.1)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array((
        (cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st),
        (sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf),
        (-st, ct * sf, ct * cf),
    ))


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
    """The EKF of the module doc: pure arithmetic, no I/O."""

    def __init__(self, p: NavigationParams, z0: float) -> None:
        self.p = p
        self.x = np.array((*p.initial_position[:2], z0, 0.0, 0.0, 0.0))
        s0, sv = p.initial_sigma_m, p.initial_speed_sigma
        self.P = np.diag((s0 * s0, s0 * s0, s0 * s0, sv * sv, sv * sv, sv * sv))
        self.rejected = 0
        self.gate2 = {m: chi_square_gate(p.gate_sigma, m) for m in (1, 3)}

    def predict(self, dt: float, attitude: Vec3) -> None:
        if dt <= 0.0:
            return
        p = self.p
        r = rotation_zyx(*attitude)
        x, P = self.x, self.P
        x[0:3] += r @ x[3:6] * dt
        # F, Q entry by entry, each the same float operation as the block expressions they replace
        # (F = eye with R dt; Q = qa dt^3/3 I + j j^T, qa dt^2/2 R and its transpose, qa dt I)
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r.tolist()
        f01 = [[r00 * dt, r01 * dt, r02 * dt], [r10 * dt, r11 * dt, r12 * dt], [r20 * dt, r21 * dt, r22 * dt]]
        F = np.array(((1.0, 0.0, 0.0, *f01[0]), (0.0, 1.0, 0.0, *f01[1]), (0.0, 0.0, 1.0, *f01[2]),
                      (0.0, 0.0, 0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0, 1.0)))
        qa = p.accel_std * p.accel_std
        c3, c2, c1 = qa * dt ** 3 / 3.0, qa * dt * dt / 2.0, qa * dt
        dr = np.array(((-r10, -r11, -r12), (r00, r01, r02), (0.0, 0.0, 0.0)))  # dR/dpsi = S(e_z) R
        j0, j1, j2 = (dr @ x[3:6] * (math.radians(p.heading_sigma_deg) * dt)).tolist()
        q01 = [[c2 * r00, c2 * r01, c2 * r02], [c2 * r10, c2 * r11, c2 * r12], [c2 * r20, c2 * r21, c2 * r22]]
        d0, d1 = c3 * 1.0, c3 * 0.0  # c3 I, then + j j^T
        Q = np.array(((d0 + j0 * j0, d1 + j0 * j1, d1 + j0 * j2, *q01[0]),
                      (d1 + j1 * j0, d0 + j1 * j1, d1 + j1 * j2, *q01[1]),
                      (d1 + j2 * j0, d1 + j2 * j1, d0 + j2 * j2, *q01[2]),
                      (q01[0][0], q01[1][0], q01[2][0], c1 * 1.0, c1 * 0.0, c1 * 0.0),
                      (q01[0][1], q01[1][1], q01[2][1], c1 * 0.0, c1 * 1.0, c1 * 0.0),
                      (q01[0][2], q01[1][2], q01[2][2], c1 * 0.0, c1 * 0.0, c1 * 1.0)))
        self.P = F @ P @ F.T + Q

    def update(self, z: np.ndarray, H: np.ndarray, R: np.ndarray) -> bool:
        """A measurement z = H X + noise(R); False (and counted) when the gate rejects it."""
        y = z - H @ self.x
        HP = H @ self.P
        S = HP @ H.T + R
        nis = float(y @ _solve(S, y))
        if not math.isfinite(nis):  # a singular S raises as np.linalg does; otherwise the same values
            nis = float(y @ np.linalg.solve(S, y))
        m = len(z)
        gate = self.gate2.get(m)
        if gate is None:
            gate = self.gate2[m] = chi_square_gate(self.p.gate_sigma, m)
        if nis > gate:
            self.rejected += 1
            return False
        K = _solve(S, HP).T
        self.x = self.x + K @ y
        I_KH = _I6 - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T  # Joseph form: stays symmetric, positive
        return True


_I3 = np.eye(3)
_I6 = np.eye(6)
_H_VELOCITY = np.hstack((np.zeros((3, 3)), np.eye(3)))
_H_DEPTH = np.array(((0.0, 0.0, 1.0, 0.0, 0.0, 0.0),))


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


class Navigation(PerceptionAgent):
    """Fuses attitude, velocity, depth and odometry representations into 'navigation'.

    Without velocity or odometry it dead-reckons on its last velocity and the
    covariance grows (velocity as s_a sqrt(t), position as s_a t^1.5/sqrt(3)).
    Confidence from the horizontal covariance:

        sigma_xy = sqrt(P_xx + P_yy),   confidence = 1 / (1 + sigma_xy / ``sigma_scale_m``)
    """

    Params = NavigationParams
    loop = "fast"
    kinds = ("navigation",)
    cost_s: ClassVar[float] = 1.2e-4  # measured in a mission, publishing included: 110-130 us a tick

    async def prepare(self) -> None:
        self.filter: NavigationFilter | None = None
        self.t_last: float | None = None
        self.used: dict[str, tuple[float, int]] = {}
        self.attitude: Vec3 | None = None
        n = self.params.hull_normal  # type: ignore[attr-defined]
        self.hull_normal = None if n is None else np.asarray(n, dtype=float) / max(1e-12, math.hypot(*n))

    def step(self) -> None:
        self.process(None)

    def _new(self, kind: str) -> Representation | None:
        """The best fresh valid representation of ``kind`` not used yet, if its confidence is worth it."""
        p: NavigationParams = self.params  # type: ignore[assignment]
        rep = self.ctx.reps.best(kind, max_age=p.max_age)
        if rep is None or rep.confidence < p.min_confidence:
            return None
        mark = (rep.stamp, rep.seq)
        last = self.used.get(f"{kind}/{rep.source}")
        if last is not None and mark <= last:
            return None
        self.used[f"{kind}/{rep.source}"] = mark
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
        p: NavigationParams = self.params  # type: ignore[assignment]
        ctx = self.ctx
        now = ctx.now()
        attitude = self._attitude()
        if attitude is None:
            return  # nothing to rotate a velocity with yet
        self.attitude = attitude
        if self.filter is None:
            depth = ctx.reps.best("depth", max_age=p.max_age)
            z0 = float(depth.value["depth"]) if depth is not None else p.initial_position[2]  # type: ignore[arg-type]
            self.filter = NavigationFilter(p, z0)
        else:
            self.filter.predict(now - (self.t_last if self.t_last is not None else now), attitude)
        self.t_last = now
        f = self.filter
        vel = self._new("velocity")
        if vel is not None and vel.valid:
            v = vel.value
            z = np.array((float(v["u"]), float(v["v"]), float(v["w"])))  # type: ignore[arg-type]
            f.update(z, _H_VELOCITY, _I3 * (p.dvl_sigma ** 2 / vel.confidence))
        odo = self._new("odometry")
        if odo is not None:
            t_b = odometry_direction(attitude, self.hull_normal)
            along = np.outer(t_b, t_b)
            R = along * (p.odometry_sigma ** 2 / odo.confidence) + (np.eye(3) - along) * p.constraint_sigma ** 2
            f.update(float(odo.value["speed"]) * t_b, _H_VELOCITY, R)  # type: ignore[arg-type]
        depth = self._new("depth")
        if depth is not None:
            # the sample is older than now by its latency: move it along the predicted vertical speed
            z_dot = float(rotation_zyx(*attitude)[2] @ f.x[3:6])
            z = float(depth.value["depth"]) + max(0.0, now - depth.context.stamp) * z_dot  # type: ignore[arg-type]
            f.update(np.array((z,)), _H_DEPTH, np.array(((p.depth_sigma ** 2 / depth.confidence,),)))
        x, P = f.x, f.P
        sx, sy, sz = (math.sqrt(max(0.0, float(P[i, i]))) for i in range(3))
        sigma_xy = math.hypot(sx, sy)
        confidence = 1.0 / (1.0 + sigma_xy / p.sigma_scale_m)
        position = (float(x[0]), float(x[1]), float(x[2]))
        ctx.represent("navigation", {
            "x": position[0], "y": position[1], "z": position[2], "psi": attitude[2],
            "u": float(x[3]), "v": float(x[4]), "w": float(x[5]), "sigma_x": sx, "sigma_y": sy, "sigma_z": sz,
        }, confidence, acquisition_context(ctx.reps, now, position=position, attitude=attitude))
