"""The vehicle's own motion as the diagnostic agent's checks see it: the latest attitude, angular rate and speed
over ground, and the gyro's yaw rate over the last samples. From the ``attitude``, ``velocity`` and ``odometry``
representations, and from the raw IMU while no attitude representation arrives."""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from eaauvs import Representation

from .geometry import Vec3
from .values import extract, field_value

__all__ = ["OwnMotion"]


class OwnMotion:
    """What the checks need of the vehicle's motion; fed in time order."""

    kinds = frozenset({"attitude", "velocity", "odometry"})

    def __init__(self) -> None:
        self.attitude: tuple[float, float, float] | None = None  # t, phi, theta
        self.gyro_r: deque[tuple[float, float]] = deque(maxlen=1000)
        self.omega: tuple[float, Vec3] | None = None  # t, (p, q, r) rad/s
        self.speed: tuple[float, float] | None = None  # t, speed over ground m/s

    def on_rep(self, t: float, rep: Representation) -> None:
        kind, value = rep.kind, rep.value
        if kind == "attitude":  # 50-100 Hz: the fields read directly, as extract() reads them
            phi, theta, r = field_value(value, "phi"), field_value(value, "theta"), field_value(value, "r")
            if phi is not None and theta is not None:
                self.attitude = (t, phi, theta)
            if r is not None:
                self.gyro_r.append((t, r))
                p_, q_ = field_value(value, "p"), field_value(value, "q")
                if p_ is not None and q_ is not None:
                    self.omega = (t, (p_, q_, r))
        elif kind == "velocity":
            u, v, w = (extract(value, k) for k in "uvw")
            if rep.valid and u is not None and v is not None and w is not None:
                self.speed = (t, math.sqrt(u * u + v * v + w * w))
        elif kind == "odometry":
            speed = extract(value, "speed")
            if rep.valid and speed is not None:
                self.speed = (t, abs(speed))

    def on_imu(self, t: float, sample: Any) -> None:
        """A raw IMU sample, standing in for the attitude representation."""
        self.attitude = (t, sample.attitude[0], sample.attitude[1])
        self.gyro_r.append((t, sample.angular_rate[2]))
        self.omega = (t, sample.angular_rate)

    def pitch(self) -> float | None:
        """theta (rad) of the latest attitude."""
        return self.attitude[2] if self.attitude is not None else None
