"""The estimation filters' numba kernels (agents/perception/filter_kernels/) against numpy written afresh.

The references below are written from the equations of the module docs of
agents/perception/ahrs.py and agents/perception/navigation.py (and the Ahrs
and Navigation classes' confidence formulas), with numpy's matrix products,
np.linalg.solve and inv, and no code shared with the kernels: quaternions as
matrices, R_zyx as Rz Ry Rx, T^-1 as the inverse of Fossen's T_Theta, the
chi-square gates from scipy.stats. Both run the same inputs, a few hundred steps
of a rotating, accelerating vehicle with its sensors' noise, outliers
included, and must agree to 1e-9 relative at every step; the outliers must be
rejected by both. The kernels' flat vectors are laid out from one declaration each; the offsets
they give are checked against the numbers the kernels were written with.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from agents.perception import filter_kernels as fk
from agents.perception.ahrs import NIS_CLIP_FACTOR, AhrsParams, AttitudeFilter
from agents.perception.filter_kernels import ahrs as fk_ahrs, layout as fk_layout, navigation as fk_navigation
from agents.perception.filter_kernels.layout import Layout
from agents.perception.filter_kernels.update import _clear_measurement, _inv_pd
from agents.perception.navigation import NavigationFilter, NavigationParams

RTOL = 1e-9
G = 9.81


def gate(sigma: float, dof: int) -> float:
    return float(stats.chi2.isf(2.0 * stats.norm.sf(sigma), dof))


def close(a, b, what: str, k: int) -> None:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1e-300, float(np.max(np.abs(b))))
    err = float(np.max(np.abs(a - b))) / scale
    assert err <= RTOL, f"step {k}: {what} off by {err:.3g} relative\n{a}\n{b}"


# -- rotations, written independently of the modules --------------------------------------------


def skew(v: np.ndarray) -> np.ndarray:
    return np.array(((0.0, -v[2], v[1]), (v[2], 0.0, -v[0]), (-v[1], v[0], 0.0)))


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (x) b as the left-multiplication matrix of a applied to b."""
    a0, a1, a2, a3 = a
    L = np.array(((a0, -a1, -a2, -a3), (a1, a0, -a3, a2), (a2, a3, a0, -a1), (a3, -a2, a1, a0)))
    return L @ b


def qexp(v: np.ndarray) -> np.ndarray:
    """The unit quaternion of the rotation vector v."""
    angle = float(np.linalg.norm(v))
    if angle == 0.0:
        return np.array((1.0, 0.0, 0.0, 0.0))
    return np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * v / angle))


def qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array((1.0, -1.0, -1.0, -1.0))


def dcm(q: np.ndarray) -> np.ndarray:
    """Body to NED."""
    q0, v = q[0], q[1:]
    return (q0 * q0 - v @ v) * np.eye(3) + 2.0 * np.outer(v, v) + 2.0 * q0 * skew(v)


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c)))


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c)))


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


def r_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    return rz(psi) @ ry(theta) @ rx(phi)


def q_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    ez, ey, ex = np.array((0.0, 0.0, 1.0)), np.array((0.0, 1.0, 0.0)), np.array((1.0, 0.0, 0.0))
    return qmul(qmul(qexp(psi * ez), qexp(theta * ey)), qexp(phi * ex))


def euler(q: np.ndarray) -> tuple[float, float, float]:
    r = dcm(q)
    return math.atan2(r[2, 1], r[2, 2]), -math.asin(max(-1.0, min(1.0, r[2, 0]))), math.atan2(r[1, 0], r[0, 0])


def t_theta(phi: float, theta: float) -> np.ndarray:
    """Fossen's T_Theta: body rates to Euler-angle rates."""
    sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    return np.array(((1.0, sf * tt, cf * tt), (0.0, cf, -sf), (0.0, sf / ct, cf / ct)))


# -- the AHRS ------------------------------------------------------------------------------------


class RefMekf:
    """The MEKF of ahrs.py's module doc, in numpy."""

    def __init__(self, p: AhrsParams) -> None:
        self.p = p
        self.euler_var = np.radians((p.roll_pitch_sigma_deg, p.roll_pitch_sigma_deg, p.heading_sigma_deg)) ** 2
        self.floor2 = math.radians(p.reference_floor_deg) ** 2
        self.gate = gate(p.gate_sigma, 3)

    def r_reference(self, phi: float, theta: float) -> np.ndarray:
        t_inv = np.linalg.inv(t_theta(phi, theta))
        return t_inv @ np.diag(self.euler_var) @ t_inv.T + self.floor2 * np.eye(3)

    def start(self, attitude, gyro) -> None:
        self.q = q_from_euler(*attitude)
        self.b = np.zeros(3)
        self.gyro = np.array(gyro, dtype=float)
        self.P = np.zeros((6, 6))
        self.P[:3, :3] = self.r_reference(attitude[0], attitude[1])
        self.P[3:, 3:] = self.p.gyro_bias_sigma ** 2 * np.eye(3)
        self.nis = 3.0

    def propagate(self, dt: float, gyro) -> None:
        gyro = np.array(gyro, dtype=float)
        omega = 0.5 * (self.gyro + gyro) - self.b
        q = qmul(self.q, qexp(omega * dt))
        self.q = q / np.linalg.norm(q)
        phi = np.block([[np.eye(3) - skew(omega) * dt, -dt * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
        Q = np.diag([(self.p.gyro_noise_rad_s * dt) ** 2] * 3 + [self.p.gyro_bias_walk ** 2 * dt] * 3)
        self.P = phi @ self.P @ phi.T + Q
        self.gyro = gyro

    def update(self, y: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[bool, float]:
        S = H @ self.P @ H.T + R
        nis = float(y @ np.linalg.solve(S, y))
        if nis > self.gate:
            return False, nis
        K = self.P @ H.T @ np.linalg.inv(S)
        dx = K @ y
        A = np.eye(6) - K @ H
        self.P = A @ self.P @ A.T + K @ R @ K.T
        q = qmul(self.q, qexp(dx[:3]))
        self.q = q / np.linalg.norm(q)
        self.b = self.b + dx[3:]
        return True, nis

    def reference(self, attitude) -> bool:
        e = qmul(qconj(self.q), q_from_euler(*attitude))
        y = 2.0 * e[1:] * (1.0 if e[0] >= 0.0 else -1.0)  # the short way round
        ok, self.nis = self.update(y, np.hstack((np.eye(3), np.zeros((3, 3)))), self.r_reference(*attitude[:2]))
        return ok

    def gravity(self, f) -> bool:
        f = np.array(f, dtype=float)
        norm = float(np.linalg.norm(f))
        excess = abs(norm - self.p.g)
        if excess >= self.p.accel_gate:
            return False
        d = dcm(self.q).T @ np.array((0.0, 0.0, 1.0))
        sigma = (self.p.accel_sigma + excess) / self.p.g
        ok, _ = self.update(-f / norm - d, np.hstack((skew(d), np.zeros((3, 3)))), sigma ** 2 * np.eye(3))
        return ok

    def sigma_theta(self) -> float:
        return math.sqrt(max(0.0, float(np.max(np.diag(self.P)[:3]))))


def imu_trajectory(n: int, dt: float, seed: int, outliers: dict[int, tuple[float, float, float]]):
    """(gyro, IMU attitude, specific force) samples of a vehicle rolling, pitching and turning while it surges
    and sways, from a true quaternion integrated finely; the IMU attitude offset at the ``outliers`` steps."""
    rng = np.random.default_rng(seed)
    bias = np.array((0.01, -0.006, 0.008))
    q = q_from_euler(0.05, -0.1, 0.3)
    t = 0.0
    out = []
    for k in range(n):
        for _ in range(10):  # the truth, in sub-steps
            w = np.array((0.4 * math.sin(0.7 * t), 0.25 * math.cos(0.4 * t), 0.5 + 0.2 * math.sin(0.3 * t)))
            q = qmul(q, qexp(w * dt / 10))
            q /= np.linalg.norm(q)
            t += dt / 10
        w = np.array((0.4 * math.sin(0.7 * t), 0.25 * math.cos(0.4 * t), 0.5 + 0.2 * math.sin(0.3 * t)))
        gyro = w + bias + rng.normal(0.0, 0.005, 3)
        att = np.array(euler(q)) + rng.normal(0.0, 1.0, 3) * np.radians((0.2, 0.2, 0.5))
        att += outliers.get(k, (0.0, 0.0, 0.0))
        att[2] = math.remainder(att[2], math.tau)
        accel = np.array((0.3 * math.sin(1.3 * t), 0.2 * math.cos(0.9 * t), 0.1 * math.sin(2.0 * t)))
        if k % 50 == 25:
            accel = accel + dcm(q).T @ np.array((0.0, 0.0, 1.0))  # a heave of 1 m/s^2: |f| off g, gated
        f = accel - dcm(q).T @ np.array((0.0, 0.0, G)) + rng.normal(0.0, 0.02, 3)
        out.append((tuple(gyro.tolist()), tuple(att.tolist()), tuple(f.tolist())))
    return out


def same_quaternion(a, b, k: int) -> None:
    a, b = np.asarray(a), np.asarray(b)
    close(a * (1.0 if a @ b >= 0.0 else -1.0), b, "q", k)


def test_ahrs_kernels_follow_the_numpy_mekf() -> None:
    """AttitudeFilter's start, propagate, gravity and reference (the kernels) against RefMekf, 400 samples at
    50 Hz of a rotating, accelerating vehicle: gravity used and gated, two reference outliers rejected."""
    p = AhrsParams(g=G)
    dt = 0.02
    samples = imu_trajectory(400, dt, seed=1, outliers={150: (0.0, 0.0, 0.3), 151: (0.2, 0.0, 0.0)})
    f, ref = AttitudeFilter(p), RefMekf(p)
    gyro, att, _ = samples[0]
    f.start(0.0, att, np.array(gyro))
    ref.start(att, gyro)
    used = {"gravity": 0, "gated": 0, "reference": 0}
    rejected = []
    for k, (gyro, att, force) in enumerate(samples[1:], start=1):
        f.propagate(k * dt, np.array(gyro))
        ref.propagate(dt, gyro)
        same_quaternion(f.q, ref.q, k)
        close(f.P, ref.P, "P after the propagation", k)
        g_ok, g_ref = f.gravity(np.array(force)), ref.gravity(force)
        assert g_ok == g_ref, k
        used["gravity" if g_ok else "gated"] += 1
        r_ok, r_ref = f.reference(att), ref.reference(att)
        assert r_ok == r_ref, k
        if r_ok:
            used["reference"] += 1
        else:
            rejected.append(k)
        same_quaternion(f.q, ref.q, k)
        close(f.b, ref.b, "b", k)
        close(f.P, ref.P, "P", k)
        assert f.nis == pytest.approx(ref.nis, rel=RTOL), k
        assert f.sigma_theta == pytest.approx(ref.sigma_theta(), rel=RTOL), k
    assert rejected == [150, 151], rejected
    assert f.nis < ref.gate
    assert used["gravity"] > 300 and used["gated"] >= 7, used
    true_like = np.degrees(np.abs(np.array(euler(ref.q)) - np.array(samples[-1][1])))
    assert np.all(true_like < 2.0), true_like  # the filter tracks: a sanity check on the scenario itself


def test_ahrs_sample_kernel_gives_the_agents_outputs() -> None:
    """fk.ahrs_sample, the Ahrs agent's one call per sample: attitude, rates less the bias, the confidences of
    the Ahrs class doc, the status; a run of outliers restarts the filter on the max_rejections-th."""
    p = AhrsParams(g=G, max_rejections=5)
    dt = 0.02
    outliers = {k: (0.0, 0.0, 0.5) for k in range(200, 206)}
    samples = imu_trajectory(300, dt, seed=2, outliers=outliers)
    f, ref = AttitudeFilter(p), RefMekf(p)
    nis_mean, ref_nis_mean, consecutive = 3.0, 3.0, 0
    statuses = {}
    for k, (gyro, att, force) in enumerate(samples):
        start = k == 0
        out = fk.ahrs_sample(f.state, f.config, f.work, start, 0.0 if start else dt, consecutive, *att, *gyro,
                             *force, nis_mean)
        phi, theta, psi, wp, wq, wr, c_att, c_head, nis_mean, status = out
        # the reference, and the agent's bookkeeping around it
        if start:
            ref.start(att, gyro)
            expected = 0
        else:
            ref.propagate(dt, gyro)
            ref.gravity(force)
            if ref.reference(att):
                expected, consecutive = 0, 0
            else:
                consecutive += 1
                expected = 1
                if consecutive >= p.max_rejections:
                    ref.start(att, gyro)
                    expected, consecutive = 2, 0
        assert status == expected, k
        statuses[k] = status
        alpha = min(1.0, (0.0 if start else dt) / p.nis_window_s)
        ref_nis_mean += alpha * (min(ref.nis, NIS_CLIP_FACTOR * ref.gate) - ref_nis_mean)
        c_nis = math.exp(-max(0.0, ref_nis_mean - 3.0) / (2.0 * p.nis_softness * 3.0))
        c_cov = 1.0 / (1.0 + math.degrees(ref.sigma_theta()) / p.attitude_sigma_scale_deg)
        e = euler(ref.q)
        c_pitch = min(1.0, max(0.0, (90.0 - math.degrees(abs(e[1]))) / (90.0 - p.max_pitch_deg)))
        close((phi, theta, psi), e, "attitude", k)
        close((wp, wq, wr), np.array(gyro) - ref.b, "rates", k)
        close((c_att, c_head, nis_mean), (c_nis * c_cov, c_nis * c_cov * c_pitch, ref_nis_mean), "confidence", k)
    # the fifth outlier in a row restarts the filter on it; the sixth agrees with it; the true attitudes after
    # are then off the restarted filter's until the fifth of those restarts it again
    assert {k: s for k, s in statuses.items() if s} == {200: 1, 201: 1, 202: 1, 203: 1, 204: 2,
                                                        206: 1, 207: 1, 208: 1, 209: 1, 210: 2}


def test_a_covariance_gone_wrong_rejects_instead_of_raising() -> None:
    """An S that is not positive definite (here P is NaN) rejects the measurement with NIS = inf."""
    f = AttitudeFilter(AhrsParams())
    f.start(0.0, (0.0, 0.0, 0.0), np.zeros(3))
    f.P[:] = math.nan
    q = f.q
    assert not f.reference((0.0, 0.0, 0.0)) and f.nis == math.inf and f.q == q
    assert not f.gravity(np.array((0.0, 0.0, -AhrsParams().g)))
    n = NavigationFilter(NavigationParams(), 0.0)
    n.P = np.zeros((6, 6))
    x = n.x.copy()
    assert not n.update(np.array((1.0,)), np.array(((0.0, 0.0, 1.0, 0.0, 0.0, 0.0),)), np.zeros((1, 1)))
    assert n.rejected == 1 and np.array_equal(n.x, x)


def test_the_explicit_inverse_matches_numpy() -> None:
    rng = np.random.default_rng(3)
    out = np.zeros((3, 3))
    for m in (1, 2, 3):
        for _ in range(200):
            a = rng.normal(size=(m, m))
            s = a @ a.T + 0.01 * np.eye(m)
            work = np.zeros((3, 3))
            work[:m, :m] = s
            assert _inv_pd(work, m, out)
            close(out[:m, :m], np.linalg.inv(s), f"inv {m}x{m}", 0)
        assert not _inv_pd(-np.eye(3), m, out)


# -- the navigation filter -----------------------------------------------------------------------


class RefEkf:
    """The EKF of navigation.py's module doc, in numpy."""

    def __init__(self, p: NavigationParams, z0: float) -> None:
        self.p = p
        self.x = np.array((p.initial_position[0], p.initial_position[1], z0, 0.0, 0.0, 0.0))
        s0, sv = p.initial_sigma_m, p.initial_speed_sigma
        self.P = np.diag([s0 * s0] * 3 + [sv * sv] * 3)
        self.gates = {m: gate(p.gate_sigma, m) for m in (1, 3)}
        self.rejected = 0
        n = p.hull_normal
        self.normal = None if n is None else np.array(n) / np.linalg.norm(n)

    def predict(self, dt: float, attitude) -> None:
        R = r_zyx(*attitude)
        v = self.x[3:]
        self.x = np.concatenate((self.x[:3] + R @ v * dt, v))
        F = np.block([[np.eye(3), R * dt], [np.zeros((3, 3)), np.eye(3)]])
        qa = self.p.accel_std ** 2
        Q = qa * np.block([[dt ** 3 / 3 * np.eye(3), dt ** 2 / 2 * R], [dt ** 2 / 2 * R.T, dt * np.eye(3)]])
        J = np.concatenate((skew(np.array((0.0, 0.0, 1.0))) @ R @ v, np.zeros(3)))  # dR/dpsi v
        J = J * math.radians(self.p.heading_sigma_deg) * dt
        self.P = F @ self.P @ F.T + Q + np.outer(J, J)

    def update(self, z: np.ndarray, H: np.ndarray, R: np.ndarray) -> bool:
        y = z - H @ self.x
        S = H @ self.P @ H.T + R
        if float(y @ np.linalg.solve(S, y)) > self.gates[len(z)]:
            self.rejected += 1
            return False
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ y
        A = np.eye(6) - K @ H
        self.P = A @ self.P @ A.T + K @ R @ K.T
        return True

    def wheel_direction(self, attitude) -> np.ndarray:
        R = r_zyx(*attitude)
        if self.normal is None:
            return np.array((1.0, 0.0, 0.0))
        x = R[:, 0]
        t = x - (x @ self.normal) * self.normal
        return R.T @ (t / np.linalg.norm(t))

    def tick(self, dt, attitude, vel, odo, depth):
        """What the Navigation agent does with the representations of one tick."""
        if dt > 0.0:
            self.predict(dt, attitude)
        H_v = np.hstack((np.zeros((3, 3)), np.eye(3)))
        p = self.p
        if vel is not None:
            uvw, c = vel
            self.update(np.array(uvw), H_v, p.dvl_sigma ** 2 / c * np.eye(3))
        if odo is not None:
            speed, c = odo
            t = self.wheel_direction(attitude)
            tt = np.outer(t, t)
            self.update(speed * t, H_v, tt * p.odometry_sigma ** 2 / c + (np.eye(3) - tt) * p.constraint_sigma ** 2)
        if depth is not None:
            z, latency, c = depth
            z_dot = (r_zyx(*attitude) @ self.x[3:])[2]
            self.update(np.array((z + max(0.0, latency) * z_dot,)), np.array(((0, 0, 1.0, 0, 0, 0),)),
                        np.array(((p.depth_sigma ** 2 / c,),)))
        s = np.sqrt(np.maximum(0.0, np.diag(self.P)[:3]))
        return self.x, s, 1.0 / (1.0 + math.sqrt(self.P[0, 0] + self.P[1, 1]) / p.sigma_scale_m)


def vehicle_run(n: int, dt: float, seed: int, wheels: RefEkf | None = None):
    """Per tick: the attitude, and the measured body velocity and true position of a vehicle turning while it
    pitches, rolls, dives and surges (or, on ``wheels``' hull, rolls along its wheel direction)."""
    rng = np.random.default_rng(seed)
    pos = np.array((0.0, 0.0, 5.0))
    out = []
    for k in range(n):
        t = k * dt
        att = (0.05 * math.cos(0.7 * t), 0.1 * math.sin(0.4 * t), math.remainder(0.2 * t, math.tau))
        v = np.array((1.2 + 0.2 * math.sin(0.3 * t), 0.1 * math.cos(0.5 * t), 0.05 * math.sin(0.9 * t)))
        if wheels is not None:
            v = 0.3 * (1.0 + 0.2 * math.sin(0.3 * t)) * wheels.wheel_direction(att)
        pos = pos + r_zyx(*att) @ v * dt
        out.append((att, v + rng.normal(0.0, 0.003, 3), pos.copy(), rng))
    return out


@pytest.mark.parametrize("hull", [False, True])
def test_nav_tick_follows_the_numpy_ekf(hull: bool) -> None:
    """fk.nav_tick, the Navigation agent's one call per tick, against RefEkf over 400 ticks at 20 Hz: DVL at
    5 Hz, depth at 10 Hz with a latency, wheel odometry on a hull (with ``hull``), a depth and a velocity
    outlier rejected; then x, the sigmas, the confidence and the rejection counts agree."""
    normal = (-0.9, 0.1, -0.4) if hull else None
    p = NavigationParams(hull_normal=normal)
    dt = 0.05
    f, ref = NavigationFilter(p, 5.0), RefEkf(p, 5.0)
    rejected = 0
    for k, (att, v, pos, rng) in enumerate(vehicle_run(400, dt, seed=4 + hull, wheels=ref if hull else None)):
        vel = odo = depth = None
        if k % 4 == 0 and not hull:
            uvw = v + (np.array((1.0, 0.0, 0.0)) if k == 300 else 0.0)
            vel = (tuple(uvw.tolist()), 0.8)
        if k % 2 == 1 and hull:
            odo = (float(ref.wheel_direction(att) @ v) + (0.5 if k == 301 else 0.0), 0.9)
        if k % 2 == 0:
            depth = (float(pos[2] + rng.normal(0.0, 0.01)) + (3.0 if k == 200 else 0.0), 0.03, 0.9)
        out = fk.nav_tick(f.state, f.config, f.work, 0.0 if k == 0 else dt, *att,
                          vel is not None, *(vel[0] if vel else (0.0, 0.0, 0.0)), vel[1] if vel else 1.0,
                          odo is not None, *(odo if odo else (0.0, 1.0)),
                          depth is not None, *(depth if depth else (0.0, 0.0, 1.0)))
        rejected += out[10]
        x, s, confidence = ref.tick(0.0 if k == 0 else dt, att, vel, odo, depth)
        close(out[0:6], x, "x", k)
        close(f.x, x, "the state", k)
        close(f.P, ref.P, "P", k)
        close(out[6:9], s, "sigmas", k)
        assert out[9] == pytest.approx(confidence, rel=RTOL), k
        assert rejected == ref.rejected, k
    assert ref.rejected == 2 and rejected == 2
    assert np.linalg.norm(f.x[:3] - pos) < 0.5  # the estimate tracks: a sanity check on the scenario


def test_navigation_filter_methods_follow_the_numpy_ekf() -> None:
    """NavigationFilter.predict and update (explicit H and R) against RefEkf; an outlier rejected and counted."""
    p = NavigationParams()
    f, ref = NavigationFilter(p, 5.0), RefEkf(p, 5.0)
    H_v = np.hstack((np.zeros((3, 3)), np.eye(3)))
    H_d = np.array(((0.0, 0.0, 1.0, 0.0, 0.0, 0.0),))
    for k, (att, v, pos, rng) in enumerate(vehicle_run(300, 0.05, seed=6)):
        f.predict(0.05, att)
        ref.predict(0.05, att)
        if k % 3 == 0:
            R = 1e-4 / 0.7 * np.eye(3)
            assert f.update(v, H_v, R) == ref.update(v, H_v, R), k
        z = np.array((pos[2] + (2.0 if k == 150 else 0.0),))
        R1 = np.array(((1e-4,),))
        assert f.update(z, H_d, R1) == ref.update(z, H_d, R1), k
        close(f.x, ref.x, "x", k)
        close(f.P, ref.P, "P", k)
    assert f.rejected == ref.rejected == 1


# -- the layouts ---------------------------------------------------------------------------------------

#: per vector: its layout, the module whose kernels index it, the offsets and the size the kernels were first
#: written with (numbered by hand), and the name of the size's constant
WRITTEN_WITH = {
    "ahrs state": (fk_ahrs.AHRS_STATE_LAYOUT, fk_ahrs, {"A_Q": 0, "A_B": 4, "A_GYRO": 7, "A_P": 10, "A_NIS": 46},
                   47, "AHRS_STATE"),
    "ahrs config": (fk_ahrs.AHRS_CONFIG_LAYOUT, fk_ahrs, {
        "AC_EULER_SIGMA2": 0, "AC_FLOOR2": 3, "AC_GATE": 4, "AC_GYRO_NOISE": 5, "AC_BIAS_WALK": 6, "AC_BIAS_SIGMA": 7,
        "AC_ACCEL_SIGMA": 8, "AC_ACCEL_GATE": 9, "AC_G": 10, "AC_NIS_WINDOW": 11, "AC_NIS_SOFTNESS": 12,
        "AC_SIGMA_SCALE_DEG": 13, "AC_MAX_PITCH_DEG": 14, "AC_MAX_REJECTIONS": 15, "AC_NIS_CLIP": 16},
                    17, "AHRS_CONFIG"),
    "navigation state": (fk_navigation.NAV_STATE_LAYOUT, fk_navigation, {"N_X": 0, "N_P": 6}, 42, "NAV_STATE"),
    "navigation config": (fk_navigation.NAV_CONFIG_LAYOUT, fk_navigation, {
        "NC_ACCEL_VAR": 0, "NC_HEADING_SIGMA": 1, "NC_GATE_1": 2, "NC_GATE_3": 3, "NC_DVL_VAR": 4,
        "NC_ODOMETRY_VAR": 5, "NC_CONSTRAINT_VAR": 6, "NC_DEPTH_VAR": 7, "NC_SIGMA_SCALE": 8, "NC_HAS_HULL": 9,
        "NC_HULL": 10}, 13, "NAV_CONFIG"),
    "work": (fk_layout.WORK_LAYOUT, fk_layout, {
        "W_H": 0, "W_R": 18, "W_Y": 27, "W_Z": 30, "W_PHT": 33, "W_S": 51, "W_SINV": 60, "W_K": 69, "W_DX": 87,
        "W_A": 93, "W_M": 129, "W_KR": 165, "W_ROT": 183, "W_TOP": 192}, 210, "WORK"),
}


@pytest.mark.parametrize("vector", WRITTEN_WITH)
def test_a_layout_gives_the_offsets_the_kernels_were_written_with(vector: str) -> None:
    """The declared fields give the hand-numbered offsets and size, and the module constants the kernels read
    (in their own module and re-exported by the package) are those offsets, each under its field's name."""
    layout, module, offsets, size, size_name = WRITTEN_WITH[vector]
    assert {f.name: f.offset for f in layout.fields} == offsets
    assert layout.size == size
    for f in layout.fields:
        assert type(getattr(module, f.name)) is int  # a plain int: numba freezes it as a constant
        assert getattr(module, f.name) == getattr(fk, f.name) == f.offset, f.name
    assert getattr(module, size_name) == getattr(fk, size_name) == size


@pytest.mark.parametrize("vector", WRITTEN_WITH)
def test_a_layout_covers_its_vector_once_without_overlap_or_gap(vector: str) -> None:
    layout = WRITTEN_WITH[vector][0]
    covered = np.zeros(layout.size, dtype=int)
    for f in layout.fields:
        assert f.size > 0 and 0 <= f.offset and f.end <= layout.size, f
        covered[f.offset:f.end] += 1
    assert np.all(covered == 1), covered
    assert [f.offset for f in layout.fields] == [0] + [f.end for f in layout.fields[:-1]]


def test_the_measurement_is_one_run_at_the_start_of_the_work_vector() -> None:
    """_clear_measurement zeroes H, R, y, z as one run, from W_H to the end of W_Z."""
    names = [f.name for f in fk_layout.WORK_LAYOUT.fields]
    assert names[:4] == ["W_H", "W_R", "W_Y", "W_Z"]
    assert fk.W_H == 0 and fk_layout.WORK_LAYOUT["W_Z"].end == fk.W_Z + 3
    w = np.ones(fk.WORK)
    _clear_measurement(w)
    assert np.all(w[:fk.W_Z + 3] == 0.0) and np.all(w[fk.W_Z + 3:] == 1.0)


def test_a_field_added_to_a_layout_moves_only_the_fields_after_it() -> None:
    before = Layout(("a", 3), ("b", 1), ("c", 36))
    after = Layout(("a", 3), ("new", 2), ("b", 1), ("c", 36))
    assert before.offsets == (0, 3, 4) and before.size == 40
    assert after.offsets == (0, 3, 5, 6) and after.size == 42
    assert after["a"] == before["a"] and after["c"].offset == before["c"].offset + 2


def test_a_layout_refuses_a_field_declared_twice_or_without_a_positive_size() -> None:
    with pytest.raises(ValueError, match="'a' declared twice"):
        Layout(("a", 1), ("b", 2), ("a", 3))
    for size in (0, -1, 1.0):
        with pytest.raises(ValueError, match="positive int"):
            Layout(("a", size))
    with pytest.raises(KeyError):
        Layout(("a", 1))["b"]
