"""The pressure depth against the DVL heave: the change of the pressure depth over each DVL interval against the
trapezoid integral of the DVL's velocity in NED, w_NED = -sin(theta) u + cos(theta) sin(phi) v +
cos(theta) cos(phi) w (Fossen 2021, eq. 2.18), with the attitude interpolated at each DVL sample's time. Its
CUSUM is metres of depth change the DVL does not explain, beyond ``drift_allowance`` m/s; the shape of its
growth (a constant rate, or a rate growing in time) tells a depth drift from a velocity drift
(see ``checks/residual.py``)."""

from __future__ import annotations

import math

from ..geometry import Vec3
from ..inputs import Inputs
from ..params import PhysicsParams
from .residual import DvlIntervalCheck, dvl_sigma, speed_of

__all__ = ["VerticalCheck"]

GROWTH_SKIP_BLOCKS = 1.0  # blocks after a fitted onset left out of the test of the residual's growth


class VerticalCheck(DvlIntervalCheck):
    """The pressure depth's change against the DVL heave integrated in NED (module docstring)."""

    sensors = ("pressure", "dvl", "imu")

    def __init__(self, p: PhysicsParams, inputs: Inputs, source: str) -> None:
        super().__init__(p, 1, p.drift_threshold, inputs)
        self.source = source
        self.quadratic_run: float | None = None  # the run (its start) in which the residual grew quadratically
        self.linear_since: float | None = None  # since when the residual's shape has been a constant rate
        self.speed = 0.0
        self.rate: float | None = None  # the residual rate (m/s) over the run, for the event

    def covered_until(self) -> float:
        return min(self.inputs.last_imu(), self.inputs.last_depth(self.source))

    def interval(self, ta: float, va: Vec3, tb: float, vb: Vec3) -> bool:
        p, n, ins = self.p, self.p.noise, self.inputs
        za = ins.depth_at(self.source, ta, 0.5)
        zb = ins.depth_at(self.source, tb, 0.5)
        aa = ins.attitude_at(ta, p.imu_max_gap)
        ab = ins.attitude_at(tb, p.imu_max_gap)
        if za is None or zb is None or aa is None or ab is None:
            return False
        if min(za, zb) < p.drift_min_depth:
            return False
        wa, wb = _heave(va, aa), _heave(vb, ab)
        span = tb - ta
        e = (zb - za) - 0.5 * (wa + wb) * span
        sa = math.hypot(dvl_sigma(n, va), speed_of(va) * n.attitude_rad)
        sb = math.hypot(dvl_sigma(n, vb), speed_of(vb) * n.attitude_rad)
        heave_var = 0.25 * span * span * (sa * sa + sb * sb)
        sigma = math.sqrt(2.0 * n.depth_m ** 2 + heave_var)
        self.speed = 0.5 * (speed_of(va) + speed_of(vb))
        self._judge(tb, (e,), (sigma,), (p.drift_allowance * span,), heave_var)
        return True

    def shape(self, t: float) -> tuple[str, float, float, float] | None:
        """How the unexplained depth grew: at a constant rate from some onset t_f (a depth drift, a heave
        bias) or at a rate growing in time (a velocity drift: the DVL's, or a drifting pitch).

        The residual's rates over blocks of the recent past (30 blocks at most, 0.4-5 s each, over up to 150 s:
        three times the current run) are independent, with sigmas from the noise model; a step
        r = d H(t - t_f) and a ramp r = c (t - t_f)+ are fitted by weighted least squares (t_f on the block
        grid). The ramp is taken only when its chi-square is lower by 9 (3 sigma of evidence, scaled by the
        fits' own scatter when the noise model under-predicts it) and the rate still grows after the onset a
        step would have: a depth rate that settles is the pressure sensor's. Returns (kind, t_f, the rate now, the block
        length), None with too few blocks.
        """
        h = self.history
        began = self.run_began()
        if len(h.t) < 10 or began is None:
            return None
        window = min(150.0, max(12.0, 3.0 * (t - began)))
        block = min(5.0, max(0.4, window / 30.0))
        t0 = max(h.t[0], t - window)
        blocks: list[tuple[float, float, float]] = []  # (mid time, rate, weight 1/sigma^2)
        while t0 + block <= t + 1e-9:
            r = h.rate(t0, t0 + block)
            if r is not None and r[2] > 0.5 * block:
                sigma = math.hypot(r[1], 2.0 * self.p.noise.depth_m / r[2])
                blocks.append((t0 + 0.5 * block, r[0][0], 1.0 / (sigma * sigma)))
            t0 += block
        if len(blocks) < 6:
            return None
        best: dict[str, tuple[float, float, float]] = {}
        tf = blocks[0][0] - 0.5 * block
        while tf <= t - 2.0 * block:
            for kind in ("step", "ramp"):
                xs = [(1.0 if tm > tf else 0.0) if kind == "step" else max(0.0, tm - tf) for tm, _, _ in blocks]
                sxx = sum(w * x * x for x, (_, _, w) in zip(xs, blocks))
                if sxx <= 0.0:
                    continue
                c = sum(w * x * r for x, (_, r, w) in zip(xs, blocks)) / sxx
                chi2 = sum(w * (r - c * x) ** 2 for x, (_, r, w) in zip(xs, blocks))
                if kind not in best or chi2 < best[kind][0]:
                    best[kind] = (chi2, tf, c if kind == "step" else c * (t - tf))
            tf += block
        if len(best) < 2:
            return None
        (cs, fs, rs), (cr, fr, rr) = best["step"], best["ramp"]
        scale = max(1.0, min(cs, cr) / max(1, len(blocks) - 2))
        if t - min(fs, fr) < 4.0 * block:
            return None  # too few blocks after the onset to tell a ramp from a step
        # the ramp that would reach the level by now; judged from the onset and from a block after it (a healthy
        # residual's wander before a depth drift can move the fitted onset by a block, and make a step's first
        # seconds look like a ramp's): flat if either look finds it flat (a ramp is flat from neither: its halves
        # part by 4 sigmas), growing only if both find it growing
        slope = rs / max(t - fs, 1e-3)
        looks = [self._growth(fs, t, slope, k * block) for k in (0.0, GROWTH_SKIP_BLOCKS)]
        growth = "flat" if "flat" in looks else ("growing" if all(g == "growing" for g in looks) else None)
        if cr + 9.0 * scale < cs and growth == "growing":
            return "quadratic", fr, rr, block
        if growth == "flat":
            return "linear", fs, rs, block
        return None


    def _growth(self, t0: float, t1: float, slope: float, skip: float = 0.0) -> str | None:
        """How the residual's rate behaves after the onset t0 a step would have, from its rates over the two
        halves of [t0 + skip, t1] (``skip``, a block, at most a quarter of the span: the fitted onset is
        on a block grid, and a healthy residual's own wander before a depth drift moves it, which would make a
        step's first seconds look slower, as a ramp's are): 'growing' when the second exceeds the first by
        25 % and by 3 sigmas; 'flat' when they agree within 2 sigmas and a ramp of ``slope`` (m/s^2, the ramp
        fit's) would have parted them by 4 sigmas (a step's halves agree; a ramp's would not have); else None
        (not yet clear)."""
        t0 += min(skip, 0.25 * (t1 - t0))
        mid = 0.5 * (t0 + t1)
        early, late = self.history.rate(t0, mid), self.history.rate(mid, t1)
        if early is None or late is None:
            return None
        e, l_ = early[0][0], late[0][0]
        sigma = math.hypot(early[1], late[1]) + 2.0 * math.sqrt(2.0) * self.p.noise.depth_m / max(mid - t0, 1e-3)
        if e * l_ > 0.0 and abs(l_) > 1.25 * abs(e) and abs(l_ - e) > 3.0 * sigma:
            return "growing"
        if abs(l_ - e) < 2.0 * sigma and abs(slope) * (mid - t0) >= 4.0 * sigma:
            return "flat"
        return None


def _heave(v: Vec3, att: tuple[float, float]) -> float:
    """w_NED = -sin(theta) u + cos(theta) sin(phi) v + cos(theta) cos(phi) w (Fossen 2021, eq. 2.18)."""
    phi, theta = att
    ct = math.cos(theta)
    return -math.sin(theta) * v[0] + ct * math.sin(phi) * v[1] + ct * math.cos(phi) * v[2]
