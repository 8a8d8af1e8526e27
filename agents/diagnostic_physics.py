"""Cross-sensor checks that know their physics: depth, DVL and IMU judged against each other.

Each check compares like with like: two measurements of one physical
quantity over the same interval, from samples aligned by their acquisition
times (not their arrival), with only inputs the diagnostic agent has not
found faulty, and a residual whose noise is predicted from the sensors'
noise (:class:`NoiseModel`), so that a manoeuvre, however hard, leaves the
residual at its noise. Three residuals, each a two-sided CUSUM on its
increments (clipped at ``clip`` sigmas, so one outlier moves it by a bounded
amount) plus a test for steps (medians of blocks of samples, robust to a
single outlier):

- :class:`ImuCheck`, the IMU alone: the rotation between two of its attitude
  samples (body frame, from the quaternions of its Euler angles, so it holds
  on a crawler at theta = 90 deg) against the rotation its gyro integrates,
  less a gyro bias learned slowly (time constant ``imu_bias_tau``). An attitude
  channel that jumps (a bias, a spike train, a noise burst) is a step of the
  residual; a gyro bias or an attitude drift is a ramp.
- :class:`StrapdownCheck`, IMU against DVL: the change of the DVL's body
  velocity over each of its intervals against the integral of the
  kinematic acceleration the IMU gives, f + R^T g - omega x v (the specific
  force f is v_dot + omega x v - R^T g, as vehicles/sensors/imu.py makes it).
  Gravity makes it sensitive to roll and pitch errors (g * 0.02 rad is
  0.2 m/s^2) and the Coriolis term to gyro biases; per axis.
- :class:`VerticalCheck`, pressure against DVL heave: the change of the
  pressure depth over each DVL interval against the trapezoid integral of
  the DVL's velocity in NED, w_NED = -sin(theta) u + cos(theta) sin(phi) v +
  cos(theta) cos(phi) w (Fossen 2021, eq. 2.18), with the attitude
  interpolated at each DVL sample's time. Its CUSUM is metres of depth change
  the DVL does not explain, beyond ``allowance`` m/s.

**Isolation** (``agents/diagnostic_isolation.py``): the
three residuals respond to different faults. A pressure fault moves only the
vertical residual; a DVL fault the strapdown residual (and the vertical one
through w); an IMU fault the IMU's own residual (steps, gyro biases), the
strapdown residual (roll and pitch through gravity, 9.81 x the error) and
the vertical one (pitch, through u x the error). A pitch error shows in the
vertical and strapdown-x residuals in the ratio u / g; a DVL u error does
not. When the evidence singles out one sensor it is blamed; when it cannot
decide (a ramp of the vertical residual, which a DVL drift and a pitch
drift both give; a lateral strapdown residual, which roll and the DVL's v
both give) no one is blamed and every candidate's trust is lowered.

**Probation.** A check is suspended while one of its sensors has a fault
condition raised by another detector, and restarts afresh when it ends; a
sensor's alarm then clears only once every check that involves it has run
consistently (its CUSUM below half its threshold, no step, the mean
normalised innovation squared of its last increments within ``nis_gate``)
for the restoration window (``PhysicsChecks.confirmed``).

The shared samples, the noise model and the geometry are in ``agents/diagnostic_inputs.py``. Nothing here
publishes; the agent turns verdicts into alarms and trust.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections import deque
from typing import TYPE_CHECKING

from pydantic import Field, PositiveFloat

from eaauvs import Params

from .diagnostic_inputs import (MEDIAN_EFFICIENCY, Inputs, NoiseModel, Vec3, _Cusum, _History, _median,
                                body_attitude_noise, quat_zyx, rotation_between)

if TYPE_CHECKING:
    from .diagnostic_isolation import Verdict

__all__ = ["NoiseModel", "PhysicsParams", "ImuCheck", "StrapdownCheck", "VerticalCheck", "Inputs"]

WAIT_S = 4.0  # s an interval waits for its other inputs before it is skipped
GROWTH_SKIP_BLOCKS = 1.0  # blocks after a fitted onset left out of the test of the residual's growth


class PhysicsParams(Params):
    """Thresholds of the physics-aware cross checks (see agents/diagnostic_physics.py)."""

    noise: NoiseModel = Field(default_factory=NoiseModel)
    clip: PositiveFloat = Field(4.0, description="sigmas at which a residual increment is clipped before its "
                                "CUSUM (one outlier moves it by at most this)")
    nis_window: int = Field(25, ge=5, description="increments over which the mean NIS is taken")
    nis_gate: PositiveFloat = Field(3.0, description="mean NIS above which a residual is too noisy to confirm a "
                                    "sensor (chi-square of 25 dof: 2.4 at p = 1e-6)")
    cross_persist: float = Field(2.0, ge=0.0, description="s a cross check's verdict must hold before it is "
                                 "raised: a sensor's own detectors (stuck, timeout: 0.5-1.6 s) speak first")
    # IMU: attitude against gyro
    imu_block_s: PositiveFloat = Field(0.5, description="s; medians of the IMU residual over blocks this long")
    imu_step_floor: PositiveFloat = Field(0.012, description="rad; the smallest attitude step that is a fault")
    imu_step_sigma: PositiveFloat = Field(6.0, description="sigmas of the difference of the medians of two 1 s "
                                          "windows 1.5 s apart")
    imu_spike_floor: PositiveFloat = Field(0.03, description="rad; a sample whose rotation from the previous one "
                                           "is off the gyro's by more (and by 6 sigmas) is a spike, rejected")
    imu_noise_factor: PositiveFloat = Field(2.5, description="an attitude whose spread within a block exceeds "
                                            "this many times its noise (plus a third of the step floor) is noisy")
    imu_allowance: PositiveFloat = Field(0.004, description="rad/s of attitude-vs-gyro rate the CUSUM ignores")
    imu_threshold: PositiveFloat = Field(0.05, description="rad of unexplained rotation that is a fault")
    imu_bias_tau: PositiveFloat = Field(30.0, description="s; time constant of the learned gyro bias")
    imu_warmup: PositiveFloat = Field(10.0, description="s over which the gyro bias is learned before judging")
    imu_max_gap: PositiveFloat = Field(0.25, description="s; a longer gap between IMU samples restarts the checks")
    # IMU against DVL
    strap_allowance: PositiveFloat = Field(0.012, description="m/s^2 of unexplained acceleration the CUSUM "
                                           "ignores (plus the speed times the gyro bias tolerance)")
    strap_threshold: PositiveFloat = Field(0.1, description="m/s of unexplained velocity change that is a fault")
    strap_step_floor: PositiveFloat = Field(0.035, description="m/s; the smallest DVL velocity step that is a fault")
    strap_step_sigma: PositiveFloat = Field(4.0, description="sigmas of the block median difference")
    strap_block: int = Field(5, ge=3, description="DVL intervals per block of the step test")
    # pressure against DVL heave
    drift_allowance: PositiveFloat = Field(0.0025, description="m/s of depth rate the DVL need not explain: half "
                                           "the slowest drift to catch (0.005 m/s)")
    drift_threshold: PositiveFloat = Field(0.1, description="m of unexplained depth change that is a fault")
    drift_min_depth: float = Field(0.5, ge=0.0, description="m; shallower, the pressure depth clamps at 0")
    dvl_max_gap: PositiveFloat = Field(1.0, description="s; DVL samples further apart restart the checks")
    pitch_ratio_tolerance: float = Field(0.5, gt=0.0, lt=1.0, description="relative tolerance of the u/g ratio "
                                         "of the vertical and strapdown-x rates that marks a pitch error")


class _Check:
    """What every residual check shares: a restart, its consistency since when, its step and CUSUM state."""

    sensors: tuple[str, ...] = ()
    step_hold = 1.5  # s a step keeps the check tripped: its verdict must outlast the alarm's persistence

    def __init__(self, p: PhysicsParams, axes: int, threshold: float) -> None:
        self.p = p
        self.cusum = _Cusum(axes, threshold)
        self.nis: deque[float] = deque(maxlen=p.nis_window)
        self.history = _History()
        self.accumulated = [0.0] * axes
        self.acc_var = 0.0
        self.step_t: float | None = None  # the last step found
        self.step_axes: set[int] = set()
        self.consistent_since: float | None = None
        self.last_t: float | None = None  # sample time of the last increment judged
        self.run_start: list[float | None] = [None] * axes  # when the larger side of the CUSUM last left 0
        self.high_start: list[float | None] = [None] * axes
        self.low_start: list[float | None] = [None] * axes
        self.restarts = 0
        self.verdict: Verdict | None = None
        self.grace_since: float | None = None  # a restart's consistency counts from here (the fault's end)
        self.tripped_since: float | None = None  # the step since which the check has been tripped
        self.verdict_since: float | None = None  # the step since which its verdict has blamed whom it blames
        self.persist = p.cross_persist  # s tripped before its verdict is raised

    def restart(self, since: float | None = None) -> None:
        self.cusum.reset()
        self.nis.clear()
        self.history.clear()
        self.accumulated = [0.0] * len(self.accumulated)
        self.acc_var = 0.0
        self.step_t = None
        self.step_axes = set()
        self.consistent_since = None
        self.run_start = [None] * len(self.run_start)
        self.high_start = [None] * len(self.run_start)
        self.low_start = [None] * len(self.run_start)
        self.restarts += 1
        self.verdict = None
        self.grace_since = since

    def _judge(self, t: float, increments: tuple[float, ...], sigmas: tuple[float, ...],
               allowances: tuple[float, ...], var: float) -> None:
        """One increment per axis: NIS, clipped CUSUM, accumulated residual, run starts, consistency."""
        clip = self.p.clip
        nis = 0.0
        for i, (x, s, k) in enumerate(zip(increments, sigmas, allowances)):
            z = x / s
            nis += min(z * z, clip * clip)
            xc = max(-clip * s, min(clip * s, x))
            c = self.cusum
            high, low = c.high[i], c.low[i]
            c.add(i, xc, k)
            if c.high[i] == 0.0:
                self.high_start[i] = None
            elif high == 0.0 or self.high_start[i] is None:
                self.high_start[i] = t - (t - self.last_t if self.last_t is not None else 0.0)
            if c.low[i] == 0.0:
                self.low_start[i] = None
            elif low == 0.0 or self.low_start[i] is None:
                self.low_start[i] = t - (t - self.last_t if self.last_t is not None else 0.0)
            self.run_start[i] = self.high_start[i] if c.high[i] >= c.low[i] else self.low_start[i]
            self.accumulated[i] += x
        self.nis.append(nis / len(increments))
        self.acc_var += var
        self.history.append(t, tuple(self.accumulated), self.acc_var)
        self.last_t = t
        if self.inconsistent(t):
            self.consistent_since = None
            self.grace_since = None
        elif self.consistent_since is None:
            self.consistent_since = t if self.grace_since is None else min(t, self.grace_since)
            self.grace_since = None

    def mean_nis(self) -> float:
        return sum(self.nis) / len(self.nis) if len(self.nis) >= self.nis.maxlen // 2 else 0.0  # type: ignore

    def stepped(self, t: float, within: float) -> bool:
        return self.step_t is not None and t - self.step_t <= within

    def inconsistent(self, t: float) -> bool:
        return self.cusum.fraction() >= 0.5 or self.stepped(t, 2.0) or self.mean_nis() > self.p.nis_gate

    def tripped(self, t: float) -> bool:
        return bool(self.cusum.over()) or self.stepped(t, self.step_hold) or self.noisy()

    def noisy(self) -> bool:
        """Noisier than the sensors' models allow (the residual's variance test); judged by the checks that
        trip on it."""
        return False

    def fraction(self, t: float) -> float:
        return 1.0 if self.stepped(t, self.step_hold) else self.cusum.fraction()

    def raisable(self, now: float) -> bool:
        """Tripped for its persistence, with a verdict that has singled out the same sensor for a quarter of it."""
        return self.verdict is not None and self.verdict.blamed is not None and self.tripped_since is not None \
            and now - self.tripped_since >= self.persist - 1e-9 and self.verdict_since is not None \
            and now - self.verdict_since >= 0.25 * self.persist - 1e-9

    def run_began(self) -> float | None:
        starts = [s for s in self.run_start if s is not None]
        return min(starts) if starts else None


class ImuCheck(_Check):
    """The IMU's attitude against its own gyro (see the module's docstring). Fed in time order.

    e(t) sums, sample by sample, the rotation between two attitudes less the gyro's (trapezoid) rotation;
    a gyro bias b makes it a ramp of slope -b. The bias is learned from the slope of the block medians over
    ``BIAS_BASELINE`` blocks (first over the warm-up, then with time constant ``imu_bias_tau``, frozen
    while the residual is suspect) and taken out of both tests.
    """

    sensors = ("imu",)
    BIAS_BASELINE = 20  # blocks (10 s at 0.5 s): the slope's sigma is then about 3e-4 rad/s
    BIAS_SLOPE_SIGMA = 3e-4  # rad/s, that sigma

    def __init__(self, p: PhysicsParams) -> None:
        super().__init__(p, 3, p.imu_threshold)
        self.persist = 0.5  # a step of the attitude or a ramp against the gyro is the IMU's own evidence
        self.bias = [0.0, 0.0, 0.0]  # rad/s, body: the gyro's bias as learned against the attitude
        self.t0: float | None = None
        self.prev: tuple[float, tuple[float, float, float, float], Vec3] | None = None
        self.e = [0.0, 0.0, 0.0]
        self.block: list[list[float]] = [[], [], []]
        self.block_t0: float | None = None
        self.blocks: deque[tuple[float, Vec3, int]] = deque(maxlen=self.BIAS_BASELINE + 1)  # (t, medians, n)
        self.sigma: Vec3 = (p.noise.attitude_rad,) * 3  # type: ignore[assignment]
        self.paused = False  # while another detector holds the IMU faulty: nothing learned, nothing judged
        self.learned = False
        self.recent: deque[tuple[float, list[list[float]]]] = deque(maxlen=5)  # (t, samples) of the last blocks
        self.recent_unknown: deque[tuple[float, float, float]] = deque(maxlen=5)  # their integration's bound
        self.block_unknown = [0.0, 0.0, 0.0]
        self.good: Vec3 = (0.0, 0.0, 0.0)  # the last attitude taken
        self.rejected_run = 0
        self.rejected_in_block: set[int] = set()
        self.block_rejected = 0
        self.spike: tuple[float, int, float] | None = None  # (t, body axis, rad) of the last sample rejected
        # per body axis, the residual's level before a step (t, rad), while the attitude has not stepped back:
        # a bias is a step that stays, and its residual is consistent again after it, so without this the
        # IMU would be trusted again with its attitude still off (a roll bias of 0.06 rad on a REMUS
        # was restored after 18 s, and the vehicle broached)
        self.base: list[tuple[float, float] | None] = [None, None, None]
        self.held: dict[int, float] = {}  # axis -> the offset still held (rad)
        self.base_unknown = [0.0, 0.0, 0.0]

    def restart(self, since: float | None = None) -> None:
        super().restart(since)
        self._fresh()

    def _fresh(self) -> None:
        self.prev = None
        self.e = [0.0, 0.0, 0.0]
        self.block = [[], [], []]
        self.block_t0 = None
        self.blocks.clear()
        self.recent.clear()
        self.recent_unknown.clear()
        self.block_unknown = [0.0, 0.0, 0.0]
        self.base = [None, None, None]
        self.held = {}

    def inconsistent(self, t: float) -> bool:
        return super().inconsistent(t) or bool(self.held)

    def feed(self, t: float, att: Vec3, rate: Vec3) -> Vec3:
        """One IMU sample; returns the attitude to use for it: its own, or the last good one when the sample's
        rotation from the previous one is off the gyro's by more than ``imu_spike_floor`` and 6 sigmas (a
        spike, rejected, noted in ``spike``; three in a row are a step, taken)."""
        p = self.p
        if self.paused:
            self.prev = None
            return att
        q = quat_zyx(*att)
        prev = self.prev
        if prev is not None and t <= prev[0]:
            return att
        self.prev = (t, q, rate)
        if self.t0 is None:
            self.t0 = t
        if prev is None or t - prev[0] > p.imu_max_gap:
            self._fresh()
            self.prev = (t, q, rate)
            self.good = att
            return att
        dt = t - prev[0]
        d = rotation_between(prev[1], q)
        r0 = prev[2]
        b = self.bias
        miss = [d[i] - (0.5 * (r0[i] + rate[i]) - b[i]) * dt for i in range(3)]
        # what two gyro samples leave unknown of the rotation between them: the rate may change anywhere in the
        # interval (|delta omega| dt / 2), and rotations about different axes do not commute (|w0 x w1| dt^2 / 2)
        cx, cy, cz = (r0[1] * rate[2] - r0[2] * rate[1], r0[2] * rate[0] - r0[0] * rate[2],
                      r0[0] * rate[1] - r0[1] * rate[0])
        jitter = 3.0 * math.sqrt(2.0) * p.noise.gyro_rad_s  # the part of a rate change its white noise makes
        unknown = tuple(0.5 * max(0.0, abs(rate[i] - r0[i]) - jitter) * dt + 0.5 * abs(c) * dt * dt
                        for i, c in enumerate((cx, cy, cz)))
        worst = max(range(3), key=lambda i: abs(miss[i]) / self.sigma[i])
        if abs(miss[worst]) > max(p.imu_spike_floor, 6.0 * math.sqrt(2.0) * self.sigma[worst]) + unknown[worst] \
                and self.rejected_run < 2:
            self.rejected_run += 1
            self.block_rejected += 1
            self.rejected_in_block.add(worst)
            self.spike = (t, worst, miss[worst])
            self.prev = prev  # as if it had not come: the next sample's rotation and gyro span both intervals
            return self.good
        self.rejected_run = 0
        self.good = att
        e = self.e
        for i in range(3):
            e[i] += d[i] - 0.5 * (r0[i] + rate[i]) * dt
            self.block_unknown[i] += unknown[i]
        if self.block_t0 is None:
            self.block_t0 = t
        for i in range(3):
            self.block[i].append(e[i])
        if t - self.block_t0 >= p.imu_block_s:
            n = p.noise
            self.sigma = body_attitude_noise(att[0], att[1], n.attitude_rad, n.heading_rad)
            self._close_block(t)
        return att

    def block_rejections(self) -> int:
        return self.block_rejected

    def _close_block(self, t: float) -> None:
        p = self.p
        n = len(self.block[0])
        medians = (_median(self.block[0]), _median(self.block[1]), _median(self.block[2]))
        spread = tuple(1.4826 * _median([abs(x - m) for x in values]) for values, m in zip(self.block, medians))
        self.recent.append((t, self.block))
        self.recent_unknown.append(tuple(self.block_unknown))
        unknown = self.block_unknown
        self.block_unknown = [0.0, 0.0, 0.0]
        self.block = [[], [], []]
        self.block_t0 = None
        blocks = self.blocks
        allowance = p.imu_allowance + p.noise.gyro_bias_rad_s
        b = self.bias
        warm = self.t0 is not None and t - self.t0 < p.imu_warmup
        if blocks:
            tp, mp, np_ = blocks[-1]
            span = t - tp
            inc = tuple(medians[i] - mp[i] + b[i] * span for i in range(3))
            sig = tuple(MEDIAN_EFFICIENCY * self.sigma[i] * math.sqrt(1.0 / n + 1.0 / np_) for i in range(3))
            if not warm:
                var = sum(s * s for s in sig) / 3.0
                self._judge(t, inc, sig, tuple(allowance * span + unknown[i] for i in range(3)), var)
        steps = {i for i in range(3) if n >= 8 and spread[i] > p.imu_noise_factor * self.sigma[i] + p.imu_step_floor / 3}
        if len(self.rejected_in_block) and self.block_rejections() >= 3:
            steps |= self.rejected_in_block  # samples off their gyro again and again: a noisy attitude
        self.rejected_in_block = set()
        self.block_rejected = 0
        recent = self.recent
        if len(recent) == recent.maxlen:
            # the medians of the last two blocks and of two blocks before the one between (where a step may
            # fall), 1.5 s apart, corrected for the learned bias
            after = [recent[-2][1][i] + recent[-1][1][i] for i in range(3)]
            before = [recent[0][1][i] + recent[1][1][i] for i in range(3)]
            span = 0.5 * (recent[-1][0] + recent[-2][0]) - 0.5 * (recent[0][0] + recent[1][0])
            for i in range(3):
                na, nb = len(after[i]), len(before[i])
                if na < 8 or nb < 8:
                    continue
                sig = MEDIAN_EFFICIENCY * self.sigma[i] * math.sqrt(1.0 / na + 1.0 / nb)
                moving = sum(u[i] for u in self.recent_unknown)  # over the five blocks the windows span
                threshold = max(p.imu_step_floor, p.imu_step_sigma * sig) + p.noise.gyro_bias_rad_s * span + moving
                if abs(_median(after[i]) - _median(before[i]) + b[i] * span) > threshold:
                    steps.add(i)
        if steps and not warm:
            self.step_t, self.step_axes = t, steps
            for i in steps:
                if self.base[i] is None:  # the level before the step: the before windows', or the oldest block's
                    self.base_unknown[i] = 0.0
                    self.base[i] = (0.5 * (recent[0][0] + recent[1][0]), _median(before[i])) \
                        if len(recent) == recent.maxlen else ((blocks[0][0], blocks[0][1][i]) if blocks else None)
        for i in range(3):
            base = self.base[i]
            if base is None or warm:
                continue
            offset = medians[i] - base[1] + b[i] * (t - base[0])
            self.base_unknown[i] += unknown[i]
            # what the residual may have wandered since, healthy: the error of the learned gyro bias (frozen
            # since; its slope's sigma, BIAS_SLOPE_SIGMA), and the rotation two gyro samples leave unknown, summed
            # over the blocks since the step. The attitude's offset is thus held for as long as the gyro can
            # vouch for it: a 0.02 rad bias for about 30 s, a 0.06 rad one for about 160 s; beyond, the IMU-vs-DVL
            # check (gravity: 9.81 x the roll or pitch error) is the witness of roll and pitch, and nothing is of
            # the heading
            tolerance = p.imu_step_floor + self.BIAS_SLOPE_SIGMA * (t - base[0]) + self.base_unknown[i]
            if abs(offset) <= tolerance and not (self.stepped(t, self.step_hold) and i in self.step_axes):
                self.base[i] = None  # stepped back: the attitude agrees with its level before the step again
                self.held.pop(i, None)
            else:
                self.held[i] = offset
        # the bias is learned while nothing is suspect; not while a step is held (its baseline would span the step,
        # and the slope across it would be learned as a gyro bias that eats the offset)
        if blocks and (warm or not self.learned or (self.cusum.fraction() < 0.5 and not self.stepped(t, 4.0)
                                                     and not self.held)):
            t1, m1, _ = blocks[0]
            if t - t1 >= min(p.imu_warmup, 0.5 * self.BIAS_BASELINE * p.imu_block_s):
                observed = [-(medians[i] - m1[i]) / (t - t1) for i in range(3)]
                if warm or not self.learned:
                    self.bias = observed
                    self.learned = not warm
                else:
                    alpha = min(1.0, (t - blocks[-1][0]) / p.imu_bias_tau)
                    self.bias = [b[i] + alpha * (observed[i] - b[i]) for i in range(3)]
        blocks.append((t, medians, n))


def _dvl_sigma(n: NoiseModel, v: Vec3) -> float:
    return math.hypot(n.dvl_m_s, n.dvl_fraction * math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))


class _DvlIntervals(_Check):
    """A check judged on each interval between two locked DVL samples, once its other inputs cover it."""

    def __init__(self, p: PhysicsParams, axes: int, threshold: float, inputs: Inputs) -> None:
        super().__init__(p, axes, threshold)
        self.inputs = inputs
        self.cursor = -math.inf  # DVL sample time up to which intervals are done
        self.floor = -math.inf  # intervals that begin earlier (before a restart) are not judged
        self.processed_at = -math.inf  # the tick that last judged an interval

    def restart_at(self, t: float, since: float | None = None) -> None:
        self.restart(since)
        self.cursor = t
        self.floor = t

    def covered_until(self) -> float:
        raise NotImplementedError

    def interval(self, ta: float, va: Vec3, tb: float, vb: Vec3) -> bool:
        raise NotImplementedError

    def tick(self, now: float) -> None:
        ins = self.inputs
        ts = ins.dvl_t
        if not ts:
            return
        covered = self.covered_until()
        k = bisect_right(ts, self.cursor)
        if k == 0:
            k = 1
        while k < len(ts):
            ta, va = ins.dvl[k - 1]
            tb, vb = ins.dvl[k]
            if tb <= self.cursor:
                k += 1
                continue
            if tb > covered:
                if now - tb > WAIT_S:  # its other inputs never came: skip it
                    self.restart_at(tb)
                    k += 1
                    continue
                break
            self.cursor = tb
            k += 1
            if va is None or vb is None or tb - ta > self.p.dvl_max_gap or ta < self.floor:
                if self.last_t is not None and tb - self.last_t > self.p.dvl_max_gap:
                    self.restart_at(tb)
                continue
            if self.interval(ta, va, tb, vb):
                self.processed_at = now

    def running(self, now: float) -> bool:
        return now - self.processed_at <= 1.5


class StrapdownCheck(_DvlIntervals):
    """The DVL's body velocity change against the IMU's integrated kinematic acceleration (module docstring)."""

    sensors = ("dvl", "imu")
    step_hold = 4.0

    def __init__(self, p: PhysicsParams, inputs: Inputs) -> None:
        super().__init__(p, 3, p.strap_threshold, inputs)
        self.blocks: deque[tuple[float, tuple[float, ...], float]] = deque(maxlen=3)  # (t, medians, sigma)
        self.block: list[tuple[float, ...]] = []
        self.speed = 0.0
        self.previous_z: tuple[float, ...] | None = None
        self.spike: tuple[float, int, float] | None = None  # (t, axis, m/s) of a DVL sample out of line

    def restart(self, since: float | None = None) -> None:
        super().restart(since)
        self.blocks.clear()
        self.block = []

    def covered_until(self) -> float:
        return self.inputs.last_imu()

    def interval(self, ta: float, va: Vec3, tb: float, vb: Vec3) -> bool:
        p, n = self.p, self.p.noise
        got = self.inputs.integral(ta, tb)
        if got is None:
            return False
        a0, a1, a2, w0, w1, w2, dt_sq, phi, theta = got
        span = tb - ta
        # omega x v with v at the interval's middle: the linear part of v's change cancels over the interval
        m0, m1, m2 = 0.5 * (va[0] + vb[0]), 0.5 * (va[1] + vb[1]), 0.5 * (va[2] + vb[2])
        acc = (a0 - (w1 * m2 - w2 * m1), a1 - (w2 * m0 - w0 * m2), a2 - (w0 * m1 - w1 * m0))
        speed = 0.5 * (_speed(va) + _speed(vb))
        self.speed = speed
        s_ends = math.hypot(_dvl_sigma(n, va), _dvl_sigma(n, vb))
        g_att = n.g * n.attitude_rad
        tilt = abs(math.sin(theta)) + abs(math.sin(phi))
        white = (n.accel_m_s2 ** 2 + (speed * n.gyro_rad_s) ** 2)
        sig = tuple(math.sqrt(s_ends ** 2 + dt_sq * (white + g2)) for g2 in
                    (g_att ** 2, g_att ** 2, (g_att * tilt) ** 2))
        rho = tuple(vb[i] - va[i] - acc[i] for i in range(3))
        self._spike_of(ta, rho, sig)
        allowance = (p.strap_allowance + speed * n.gyro_bias_rad_s) * span
        walk = dt_sq * (white + g_att ** 2)
        self._judge(tb, rho, sig, (allowance,) * 3, walk)
        self._block(tb, s_ends, walk / span if span > 0 else 0.0)
        return True

    def _block(self, t: float, s_ends: float, walk_rate: float) -> None:
        p = self.p
        self.block.append(tuple(self.accumulated))
        if len(self.block) < p.strap_block:
            return
        n = len(self.block)
        medians = tuple(_median([b[i] for b in self.block]) for i in range(3))
        self.block = []
        sigma = MEDIAN_EFFICIENCY * s_ends / math.sqrt(2.0 * n)  # one DVL sample's noise, over n samples
        if len(self.blocks) >= 2:
            t2, m2, s2 = self.blocks[-2]
            span = t - t2
            sig = math.sqrt(sigma ** 2 + s2 ** 2 + walk_rate * span)
            drift = 0.5 * (p.strap_allowance + self.speed * p.noise.gyro_bias_rad_s) * span  # a healthy residual's
            threshold = max(p.strap_step_floor, p.strap_step_sigma * sig) + drift  # largest drift over the span
            steps = {i for i in range(3) if abs(medians[i] - m2[i]) > threshold}
            if steps:
                self.step_t, self.step_axes = t, steps
        self.blocks.append((t, medians, sigma))

    def noisy(self) -> bool:
        return self.mean_nis() > self.p.nis_gate

    def _spike_of(self, ta: float, rho: tuple[float, ...], sig: tuple[float, ...]) -> None:
        """One DVL sample off by s is in two intervals, +s then -s: two outliers of opposite signs that cancel
        (an IMU sample out of line is in one). Noted, as the spike gate notes a rejected sample."""
        z = tuple(r / s for r, s in zip(rho, sig))
        prev, self.previous_z = self.previous_z, z
        gate = 1.5 * self.p.clip
        if prev is None:
            return
        for i in range(3):
            if abs(z[i]) > gate and abs(prev[i]) > gate and z[i] * prev[i] < 0.0 and \
                    abs(z[i] + prev[i]) < 0.5 * max(abs(z[i]), abs(prev[i])):
                self.spike = (ta, i, -rho[i])
                return

    def steady(self, t: float, window: float = 2.0) -> set[int]:
        """The axes whose residual has stopped moving since the last step (at least 1 s, at most ``window``):
        a step, not a ramp."""
        if self.step_t is None or t - self.step_t < 1.0:
            return set()
        r = self.history.rate(max(self.step_t, t - window))
        if r is None:
            return set()
        rates, sigma, _ = r
        limit = self.p.strap_allowance + self.speed * self.p.noise.gyro_bias_rad_s + 3.0 * sigma
        return {i for i in range(3) if abs(rates[i]) <= max(limit, self.p.strap_step_floor / window)}


class VerticalCheck(_DvlIntervals):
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
        sa = math.hypot(_dvl_sigma(n, va), _speed(va) * n.attitude_rad)
        sb = math.hypot(_dvl_sigma(n, vb), _speed(vb) * n.attitude_rad)
        heave_var = 0.25 * span * span * (sa * sa + sb * sb)
        sigma = math.sqrt(2.0 * n.depth_m ** 2 + heave_var)
        self.speed = 0.5 * (_speed(va) + _speed(vb))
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


def _speed(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _heave(v: Vec3, att: tuple[float, float]) -> float:
    """w_NED = -sin(theta) u + cos(theta) sin(phi) v + cos(theta) cos(phi) w (Fossen 2021, eq. 2.18)."""
    phi, theta = att
    ct = math.cos(theta)
    return -math.sin(theta) * v[0] + ct * math.sin(phi) * v[1] + ct * math.cos(phi) * v[2]


