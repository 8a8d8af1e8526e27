"""The odometry's yaw rate against the gyro's r: a CUSUM on the mean residual over ``yaw_window`` s times the
slow step (rad of unexplained turn), ``sensor.inconsistent`` on the odometry beyond ``yaw_threshold``. While
the IMU itself is held faulty, the gyro is no witness against the odometer."""

from __future__ import annotations

from collections import deque
from typing import Callable

from eaauvs import Cusum, Representation

from ..alarm import Alarm
from ..own_motion import OwnMotion
from ..params import DiagnosticParams
from ..values import clipped, extract
from .base import Check, Evidence, Findings

__all__ = ["YawRateCheck", "YawRateResidual"]


class YawRateResidual:
    """Odometry yaw rate against the gyro r: CUSUM on the mean residual times dt (rad of unexplained turn)."""

    def __init__(self, window: float, allowance: float, threshold: float, dt: float) -> None:
        self.window = window
        self.dt = dt
        self.cusum = Cusum(k=allowance * dt, h=threshold)
        self.residual: float | None = None
        self.condition = False

    def tick(self, odometry: list[tuple[float, float]], gyro: list[tuple[float, float]]) -> None:
        self.residual = None
        if len(odometry) < 3 or len(gyro) < 3:
            return
        self.residual = sum(v for _, v in odometry) / len(odometry) - sum(v for _, v in gyro) / len(gyro)
        self.condition = clipped(self.cusum, self.residual * self.dt)

    def fraction(self) -> float:
        return min(1.0, max(self.cusum.high, self.cusum.low) / self.cusum.h)


class YawRateCheck(Check):
    """One :class:`YawRateResidual` and its alarm per odometry source that reports a yaw rate."""

    kinds = frozenset({"odometry"})

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm], motion: OwnMotion, dt: float,
                 imu_held: Callable[[], bool]) -> None:
        self.p = p
        self.make_alarm = make_alarm
        self.motion = motion
        self.dt = dt
        self.imu_held = imu_held
        self.yaw: dict[str, deque[tuple[float, float]]] = {}
        self.checks: dict[str, tuple[YawRateResidual, Alarm]] = {}

    def on_rep(self, t: float, arrival: float, rep: Representation) -> Findings:
        yaw_rate = extract(rep.value, "yaw_rate")
        if yaw_rate is not None:
            self.yaw.setdefault(rep.source, deque(maxlen=500)).append((t, yaw_rate))
        return ()

    def tick(self, now: float) -> Findings:
        p = self.p
        if not self.yaw:
            return  # no odometer reports a yaw rate: nothing to hold the gyro against
        t1 = now - p.yaw_window
        gyro = _since(self.motion.gyro_r, t1)
        imu_suspect = self.imu_held()
        for source, series in self.yaw.items():
            entry = self.checks.get(source)
            if entry is None:
                ident = ("odometry", source)
                entry = self.checks[source] = (
                    YawRateResidual(p.yaw_window, p.yaw_allowance, p.yaw_threshold, self.dt),
                    self.make_alarm("sensor.inconsistent", f"odometry/{source} yaw rate vs gyro", 0.0, 5.0,
                                    targets=lambda ident=ident: (ident,)))
            check, alarm = entry
            check.tick([(t, v) for t, v in series if t >= t1], gyro)
            # while the IMU itself is held faulty, the gyro is no witness against the odometer
            yield Evidence(alarm, now, check.condition and not imu_suspect, {"residual_rad_s": check.residual})


def _since(samples: deque[tuple[float, float]], t0: float) -> list[tuple[float, float]]:
    """The (t, v) samples with t >= t0, oldest first, of a deque kept in time order (samples are appended as
    they are acquired): walked from the newest end, so a long history costs only the window."""
    out = []
    for s in reversed(samples):
        if s[0] < t0:
            break
        out.append(s)
    out.reverse()
    return out
