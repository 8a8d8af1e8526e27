"""A stream's spike gate (EKF2-style innovation gate): each sample against a line fitted to the last accepted
samples; a rejected sample never enters the prediction. One rejection is noted (an info ``sensor.spike``),
``spike_repeat`` within ``spike_window`` s are a fault; ``reseed_after`` in a row are a level shift, followed.
The gate lets through what the vehicle's measured motion explains (``motion``), and raises nothing while the
sensor that measures that motion is held faulty (``witness_lost``). A CUSUM on the normalised innovation and
the rejected fraction of the last samples (PX4's error density) are partial evidence: they lower the trust."""

from __future__ import annotations

import math
from collections import deque
from typing import Callable

from eaauvs import Cusum, SpikeGate

from ..alarm import Alarm
from ..params import StreamPolicy
from .base import Evidence

__all__ = ["SpikeCheck", "DENSITY_SAMPLES"]

DENSITY_SAMPLES = 100  # PX4 DataValidator's error-density window


class SpikeCheck:
    """The checked field of one stream against its recent line."""

    def __init__(self, policy: StreamPolicy, alarm: Alarm) -> None:
        self.policy = p = policy
        self.alarm = alarm
        self.gate = SpikeGate(gate=p.spike_gate, sigma_floor=p.spike_sigma_floor) \
            if p.field and p.spike_sigma_floor else None
        self.innovation = Cusum(k=p.innovation_k, h=p.innovation_h)
        self.history: deque[tuple[float, float]] = deque(maxlen=p.predict_samples)
        self.rejections: deque[float] = deque()
        self.outcomes: deque[bool] = deque(maxlen=DENSITY_SAMPLES)  # True for a rejected sample
        self._consecutive: list[tuple[float, float]] = []
        self._warm = 0
        self.pending: tuple[float, float, float] | None = None  # (t, value, ratio) of a single rejection
        # the largest acceleration of the field (its units per s^2) that the vehicle's measured motion gives
        # around t, for the line's extrapolation error it explains (see motion_sigma); None, no allowance.
        # motion_order: 2 for a position (depth), 1 for a velocity (the DVL's)
        self.motion: Callable[[float], float | None] | None = None
        self.motion_order = 2
        # True while the sensor that measures that motion is held faulty: what the motion explains is then
        # unknown, so rejections lower the trust but raise no spike (a crawler tumbling on a stuck IMU moves
        # its depth for real, and a stuck IMU cannot say so)
        self.witness_lost: Callable[[], bool] | None = None

    def forget(self) -> None:
        """Start afresh: the samples so far predict nothing (after a silence, or a value stuck and moving again)."""
        self.history.clear()
        self._consecutive.clear()

    def resume(self, t: float, timeout: float) -> None:
        """Values resume at ``t`` after a silence (or a spell without them) longer than ``timeout``: afresh."""
        if self.history and t - self.history[-1][0] > timeout:
            self.forget()

    def feed(self, t: float, value: float, gated: bool = True, floor: float | None = None) -> Evidence | None:
        """One value; ``gated=False`` accepts it without the gate (an angle at a singularity), ``floor`` raises
        the gate's sigma floor for it (a depth near the surface, where a broach moves it for real). None without
        a gate."""
        if self.gate is None or not gated:
            self.history.clear()
            return None
        return self._gate(t, value, floor)

    def _predict(self, t: float) -> float | None:
        """The least-squares line through the accepted history, evaluated at t."""
        h = self.history
        n = len(h)
        if n < 2:
            return None
        st = sv = 0.0
        for x, v in h:
            st += x
            sv += v
        tm, vm = st / n, sv / n
        stt = stv = 0.0
        for x, v in h:
            dx = x - tm
            stt += dx * dx
            stv += dx * (v - vm)
        return vm + (stv / stt) * (t - tm) if stt > 0.0 else h[-1][1]

    def _gate(self, t: float, value: float, floor_override: float | None = None) -> Evidence:
        p = self.policy
        gate = self.gate
        assert gate is not None
        if self.history and p.angular:  # unwrap against the previous accepted angle
            value = self.history[-1][1] + math.remainder(value - self.history[-1][1], math.tau)
        predicted = self._predict(t)
        if predicted is None:
            self._accept(t, value)
        elif self._warm < p.warmup_samples:  # learn the stream's innovation sigma before judging it
            self._warm += 1
            gate.test(innovation=value - predicted)
            self._accept(t, value)
        else:
            innovation = value - predicted
            floor = gate.sigma_floor
            moving = max(self.motion_sigma(t) or 0.0, floor_override or 0.0)
            if moving > floor:
                gate.sigma_floor = moving  # for this sample: what the measured motion can explain passes
            sigma = max(gate.sigma_floor, math.sqrt(gate.variance)) if gate.variance else gate.sigma_floor
            ok = gate.test(innovation)
            gate.sigma_floor = floor
            self.outcomes.append(not ok)
            if ok:
                self.innovation.sample(max(-3.0 * p.spike_gate, min(3.0 * p.spike_gate, innovation / sigma)))
                self._consecutive.clear()
                self._accept(t, value)
            else:
                self.rejections.append(t)
                self._consecutive.append((t, value))
                self.pending = (t, value, gate.ratio)
                if len(self._consecutive) >= p.reseed_after:  # a level shift: follow the new level
                    self.history.clear()
                    for tv in self._consecutive[-p.predict_samples:]:
                        self._accept(*tv)
                    self._consecutive.clear()
        while self.rejections and t - self.rejections[0] > p.spike_window:
            self.rejections.popleft()
        return Evidence(self.alarm, t, len(self.rejections) >= p.spike_repeat
                        and not (self.witness_lost is not None and self.witness_lost()))

    def motion_sigma(self, t: float) -> float | None:
        """The sigma that lets through the innovation a measured acceleration a explains, twice over, at the
        gate. A position: a line fitted to the history, extrapolated to t, misses z = a s^2 / 2 by
        a |L(0)| / 2, L the line fitted to the s_i^2 (s_i = t_i - t). A velocity: one that starts changing at a
        after the history's first sample is missed by up to a (t - t_first) / 2."""
        if self.motion is None or len(self.history) < 2:
            return None
        scale = self.motion(t)
        if scale is None:
            return None
        if self.motion_order == 1:
            return 2.0 * scale * 0.5 * (t - self.history[0][0]) / self.policy.spike_gate
        xs = [x - t for x, _ in self.history]
        n = len(xs)
        xm = sum(xs) / n
        ym = sum(x * x for x in xs) / n
        sxx = sum((x - xm) ** 2 for x in xs)
        if sxx <= 0.0:
            return None
        b = sum((x - xm) * (x * x - ym) for x in xs) / sxx
        miss = 0.5 * abs(ym - b * xm)  # |L(0)| / 2, per unit of acceleration
        return 2.0 * scale * miss / self.policy.spike_gate

    def last_accepted(self) -> float | None:
        return self.history[-1][1] if self.history else None

    def _accept(self, t: float, value: float) -> None:
        self.history.append((t, value))

    def trust(self) -> float:
        """1 - error density (PX4), lowered by half the innovation CUSUM's fraction of its threshold."""
        density = sum(self.outcomes) / len(self.outcomes) if self.outcomes else 0.0
        cusum = min(1.0, max(self.innovation.high, self.innovation.low) / self.innovation.h)
        return max(0.0, min(1.0 - density, 1.0 - 0.5 * cusum))
