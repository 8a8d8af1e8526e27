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

- :class:`~.attitude_gyro.ImuCheck` (``checks/attitude_gyro.py``), the IMU
  alone: the rotation between two of its attitude samples (body frame, from
  the quaternions of its Euler angles, so it holds on a crawler at
  theta = 90 deg) against the rotation its gyro integrates, less a gyro bias
  learned slowly (time constant ``imu_bias_tau``). An attitude channel that
  jumps (a bias, a spike train, a noise burst) is a step of the residual; a
  gyro bias or an attitude drift is a ramp.
- :class:`~.strapdown.StrapdownCheck` (``checks/strapdown.py``), IMU against
  DVL: the change of the DVL's body velocity over each of its intervals
  against the integral of the kinematic acceleration the IMU gives,
  f + R^T g - omega x v (the specific force f is v_dot + omega x v - R^T g, as
  vehicles/sensors/imu.py makes it). Gravity makes it sensitive to roll and
  pitch errors (g * 0.02 rad is 0.2 m/s^2) and the Coriolis term to gyro
  biases; per axis.
- :class:`~.vertical.VerticalCheck` (``checks/vertical.py``), pressure against
  DVL heave: the change of the pressure depth over each DVL interval against
  the trapezoid integral of the DVL's velocity in NED, w_NED = -sin(theta) u +
  cos(theta) sin(phi) v + cos(theta) cos(phi) w (Fossen 2021, eq. 2.18), with
  the attitude interpolated at each DVL sample's time. Its CUSUM is metres of
  depth change the DVL does not explain, beyond ``drift_allowance`` m/s.

**Isolation** (``agents/diagnostic/isolation.py``): the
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

This module holds what the three share: :class:`ResidualCheck` (restart, CUSUM, steps, consistency, verdict),
:class:`DvlIntervalCheck` (judged on each interval between two DVL samples) and their statistics. The shared
samples and the noise model are in ``agents/diagnostic/inputs.py``, the geometry in ``geometry.py``, the
thresholds (:class:`~agents.diagnostic.params.PhysicsParams`) in ``params.py``. Nothing here publishes:
:class:`~.cross.CrossCheck` turns the verdicts into evidence for the alarms, and trust.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import math
from bisect import bisect_right
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..geometry import Vec3
from ..inputs import Inputs, NoiseModel
from ..params import PhysicsParams

if TYPE_CHECKING:
    from ..isolation import Verdict

__all__ = ["ResidualCheck", "DvlIntervalCheck", "AxesCusum", "History", "median", "MEDIAN_EFFICIENCY", "dvl_sigma",
           "speed_of", "WAIT_S"]

WAIT_S = 4.0  # s an interval waits for its other inputs before it is skipped
MEDIAN_EFFICIENCY = 1.2533  # sigma of a median of n normal samples ~ 1.2533 sigma / sqrt(n)
HISTORY_S = 300.0  # s of accumulated residuals kept for the isolation's rates


def median(values: list[float]) -> float:
    s = sorted(values)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


class AxesCusum:
    """A two-sided CUSUM per axis on residual increments, with an allowance per unit time and clipping of the
    sums (at ``cap`` thresholds) so that a fault that ends is forgotten in bounded time."""

    def __init__(self, axes: int, threshold: float, cap: float = 2.0) -> None:
        self.h = threshold
        self.cap = cap
        self.high = [0.0] * axes
        self.low = [0.0] * axes

    def reset(self) -> None:
        self.high = [0.0] * len(self.high)
        self.low = [0.0] * len(self.low)

    def add(self, i: int, x: float, allowance: float) -> None:
        cap = self.cap * self.h
        self.high[i] = min(cap, max(0.0, self.high[i] + x - allowance))
        self.low[i] = min(cap, max(0.0, self.low[i] - x - allowance))

    def over(self) -> list[int]:
        return [i for i in range(len(self.high)) if self.high[i] > self.h or self.low[i] > self.h]

    def fraction(self) -> float:
        return min(1.0, max(max(self.high), max(self.low)) / self.h)

    def sign(self, i: int) -> float:
        return 1.0 if self.high[i] >= self.low[i] else -1.0


@dataclass
class History:
    """The accumulated (unclipped) residual of a check, per axis, with its variance, for rates over a window."""

    t: deque[float] = field(default_factory=deque)
    value: deque[tuple[float, ...]] = field(default_factory=deque)
    var: deque[float] = field(default_factory=deque)  # accumulated variance of the increments (random walk)

    def append(self, t: float, value: tuple[float, ...], var: float) -> None:
        self.t.append(t)
        self.value.append(value)
        self.var.append(var)
        while self.t and t - self.t[0] > HISTORY_S:
            self.t.popleft()
            self.value.popleft()
            self.var.popleft()

    def clear(self) -> None:
        self.t.clear()
        self.value.clear()
        self.var.clear()

    def rate(self, t0: float, t1: float | None = None) -> tuple[tuple[float, ...], float, float] | None:
        """(mean rate per axis, its sigma, span) over [t0, t1], from the accumulated residual; None if too short."""
        if len(self.t) < 3:
            return None
        i0 = max(0, bisect_right(self.t, t0) - 1)
        i1 = len(self.t) - 1 if t1 is None else max(i0, bisect_right(self.t, t1) - 1)
        span = self.t[i1] - self.t[i0]
        if span <= 0.0:
            return None
        v0, v1 = self.value[i0], self.value[i1]
        sigma = math.sqrt(max(0.0, self.var[i1] - self.var[i0])) / span
        return tuple((b - a) / span for a, b in zip(v0, v1)), sigma, span


class ResidualCheck:
    """What every residual check shares: a restart, its consistency since when, its step and CUSUM state."""

    sensors: tuple[str, ...] = ()
    step_hold = 1.5  # s a step keeps the check tripped: its verdict must outlast the alarm's persistence

    def __init__(self, p: PhysicsParams, axes: int, threshold: float) -> None:
        self.p = p
        self.cusum = AxesCusum(axes, threshold)
        self.nis: deque[float] = deque(maxlen=p.nis_window)
        self.history = History()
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


def dvl_sigma(n: NoiseModel, v: Vec3) -> float:
    return math.hypot(n.dvl_m_s, n.dvl_fraction * math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))


class DvlIntervalCheck(ResidualCheck, ABC):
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

    @abstractmethod
    def covered_until(self) -> float:
        """The time up to which this check's other inputs are in (an interval ending later waits)."""

    @abstractmethod
    def interval(self, ta: float, va: Vec3, tb: float, vb: Vec3) -> bool:
        """Judge the interval between the locked DVL samples ``(ta, va)`` and ``(tb, vb)``."""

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


def speed_of(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])

