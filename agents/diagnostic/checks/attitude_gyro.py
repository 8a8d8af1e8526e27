"""The IMU's attitude against its own gyro: the rotation between two attitude samples (from the quaternions of
their Euler angles, so it holds on a crawler at theta = 90 deg) against the rotation the gyro integrates, less a
gyro bias learned slowly. An attitude channel that jumps (a bias, a spike train, a noise burst) is a step of the
residual; a gyro bias or an attitude drift is a ramp (see ``checks/residual.py`` for what the cross checks
share)."""

from __future__ import annotations

import math
from collections import deque

from ..geometry import Vec3, body_attitude_noise, quat_zyx, rotation_between
from ..params import PhysicsParams
from .residual import MEDIAN_EFFICIENCY, ResidualCheck, median

__all__ = ["ImuCheck"]


class ImuCheck(ResidualCheck):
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
        medians = (median(self.block[0]), median(self.block[1]), median(self.block[2]))
        spread = tuple(1.4826 * median([abs(x - m) for x in values]) for values, m in zip(self.block, medians))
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
                if abs(median(after[i]) - median(before[i]) + b[i] * span) > threshold:
                    steps.add(i)
        if steps and not warm:
            self.step_t, self.step_axes = t, steps
            for i in steps:
                if self.base[i] is None:  # the level before the step: the before windows', or the oldest block's
                    self.base_unknown[i] = 0.0
                    self.base[i] = (0.5 * (recent[0][0] + recent[1][0]), median(before[i])) \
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
